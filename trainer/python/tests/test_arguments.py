"""The package's argument handling: bytes-like blobs, seeds, error messages, and the stubs and README against the
compiled module's signatures."""

import array
import ast
import inspect
import pathlib
import shutil
import subprocess

import pytest

import insideout
from insideout import BlobError, Model

from conftest import GOLDEN_BLOB, REPO

PACKAGE = pathlib.Path(__file__).resolve().parents[1]
STUB = PACKAGE / "python" / "insideout" / "_native.pyi"
README = PACKAGE / "README.md"


# --- bytes-like blobs ----------------------------------------------------------------------------------------------


def test_from_bytes_takes_bytearray_and_memoryview_as_it_takes_bytes():
    golden = GOLDEN_BLOB.read_bytes()
    model = Model.from_bytes(golden)
    assert Model.from_bytes(bytearray(golden)) == model
    assert Model.from_bytes(memoryview(golden)) == model
    assert Model.from_bytes(memoryview(bytearray(golden))) == model
    # A slice of a larger buffer, and a strided (non-contiguous) view.
    assert Model.from_bytes(memoryview(b"xx" + golden + b"yy")[2:-2]) == model
    doubled = bytes(b for pair in zip(golden, golden) for b in pair)
    assert Model.from_bytes(memoryview(doubled)[::2]) == model
    assert Model.from_bytes(bytearray(golden)).to_bytes() == golden


def test_from_bytes_refuses_what_is_not_bytes_like_naming_its_argument():
    with pytest.raises(TypeError, match=r"^data must be bytes, bytearray or memoryview, not str$"):
        Model.from_bytes("IOWB")
    with pytest.raises(TypeError, match="data must be bytes, bytearray or memoryview, not list"):
        Model.from_bytes(list(GOLDEN_BLOB.read_bytes()))
    # A memoryview of floats is not a blob's bytes (a cast to "B" is).
    floats = array.array("f", [1.0, 2.0])
    with pytest.raises(TypeError, match=r"data is a memoryview of something other than bytes \(format 'f'"):
        Model.from_bytes(memoryview(floats))
    with pytest.raises(BlobError):
        Model.from_bytes(memoryview(floats).cast("B"))


def test_a_bad_blob_from_bytes_names_the_argument_in_good_grammar():
    with pytest.raises(BlobError) as refused:
        Model.from_bytes(b"not a blob at all")
    message = str(refused.value)
    assert message.startswith("data (17 bytes) is not a valid insideout weight blob: "), message
    assert "the bytes is" not in message
    corrupt = bytearray(GOLDEN_BLOB.read_bytes())
    corrupt[40] ^= 0x01
    with pytest.raises(BlobError, match=rf"^data \({len(corrupt)} bytes\) is not a valid .*CRC"):
        Model.from_bytes(memoryview(corrupt))


# --- seeds ---------------------------------------------------------------------------------------------------------


def _golden():
    return Model.load(GOLDEN_BLOB)


SEEDED_CALLS = {
    "simulate_babble(seed)": ("seed", lambda s: insideout.simulate_babble(1.0, s)),
    "simulate_babble(seed=)": ("seed", lambda s: insideout.simulate_babble(1.0, seed=s)),
    "simulate_movement(seed=)": ("seed", lambda s: insideout.simulate_movement(insideout.MOVEMENTS[0], seed=s)),
    "train(seed=)": ("seed", lambda s: insideout.train(seed=s, hidden=3, seconds=1.0, epochs=1)),
    "evaluate(movement_seed=)": ("movement_seed", lambda s: insideout.evaluate(_golden(), movement_seed=s)),
    "closed_loop(sensor_seed=)": (
        "sensor_seed",
        lambda s: insideout.closed_loop(_golden(), insideout.MOVEMENTS[0], seconds=0.1, sensor_seed=s),
    ),
    "closed_loop(movement_seed=)": (
        "movement_seed",
        lambda s: insideout.closed_loop(_golden(), insideout.MOVEMENTS[0], seconds=0.1, movement_seed=s),
    ),
}


@pytest.mark.parametrize("call", sorted(SEEDED_CALLS))
@pytest.mark.parametrize("seed", [-1, -(2**70), 2**64])
def test_a_seed_out_of_range_raises_value_error_naming_its_argument(call, seed):
    name, run = SEEDED_CALLS[call]
    with pytest.raises(ValueError, match=rf"^{name}={seed}: a seed is an integer from 0 to 2\*\*64 - 1$"):
        run(seed)


@pytest.mark.parametrize(
    "spec, named",
    [
        ("friction,friction.coulomb_nm=-1", "friction.coulomb_nm = -1"),
        ("sticky", "ideal|friction|viscoelastic|backlash|drift|all"),
        ("backlash.width=1", "backlash.play_rad"),
    ],
)
def test_bad_plant_effects_raise_value_error_naming_the_field(spec, named):
    with pytest.raises(ValueError, match=r"^plant_effects=") as raised:
        insideout.simulate_babble(1.0, plant_effects=spec)
    assert named in str(raised.value)


def test_plant_effects_change_the_babbling_and_ideal_is_the_default():
    ideal = insideout.simulate_babble(2.0, seed=1)
    assert (insideout.simulate_babble(2.0, seed=1, plant_effects="ideal")["joint_angle_rad"] == ideal["joint_angle_rad"]).all()
    backlash = insideout.simulate_babble(2.0, seed=1, plant_effects="backlash")
    assert not (backlash["tendon1_tension_n"] == ideal["tendon1_tension_n"]).all()


def test_the_largest_seed_is_taken():
    columns = insideout.simulate_movement(insideout.MOVEMENTS[0], seed=2**64 - 1)
    assert len(columns["time_s"]) > 0


# --- the stubs and the README --------------------------------------------------------------------------------------


def _stub_functions():
    """{name: [parameter names]} of the stub's module-level functions and Model's methods (as Model.name)."""
    tree = ast.parse(STUB.read_text())
    found = {}

    def parameters(node):
        a = node.args
        return [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs if p.arg != "self"]

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            found[node.name] = parameters(node)
        elif isinstance(node, ast.ClassDef) and node.name == "Model":
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    found[f"Model.{item.name}"] = parameters(item)
    return found


def test_the_stub_has_every_parameter_of_every_function_in_order():
    stubbed = _stub_functions()
    assert "input_lowpass_ms" in stubbed["train"]
    for name in ["simulate_babble", "simulate_movement", "train", "evaluate", "closed_loop", "Model.from_bytes",
                 "Model.load", "Model.save", "Model.estimate"]:
        target = insideout
        for part in name.split("."):
            target = getattr(target, part)
        runtime = [p for p in inspect.signature(target).parameters if p != "self"]
        assert stubbed[name] == runtime, f"{name}: the stub has {stubbed[name]}, the module {runtime}"


def test_the_readme_table_lists_every_train_argument():
    row = next(line for line in README.read_text().splitlines() if line.startswith("| `train(*,"))
    listed = row.split("`")[1]
    for parameter in inspect.signature(insideout.train).parameters:
        assert parameter in listed, f"the README's train row lacks {parameter}: {listed}"


# --- the repository ------------------------------------------------------------------------------------------------


def test_no_python_bytecode_is_committed_and_it_is_ignored():
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    tracked = subprocess.run(
        ["git", "-C", str(REPO), "ls-files", "--", "trainer/python"], capture_output=True, text=True, check=True
    ).stdout.split()
    assert tracked, "git lists the package's files"
    assert not [p for p in tracked if p.endswith(".pyc") or "__pycache__" in p]
    for path in ["trainer/python/examples/__pycache__/quickstart.cpython-311.pyc",
                 "trainer/python/tests/__pycache__/conftest.cpython-311-pytest-8.0.0.pyc"]:
        ignored = subprocess.run(["git", "-C", str(REPO), "check-ignore", "-q", "--no-index", path])
        assert ignored.returncode == 0, f"{path} is not ignored"
