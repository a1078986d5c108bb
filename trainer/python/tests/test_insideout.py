"""The Python package against the command line, the golden blob, and bad input."""

import json
import math
import pickle
import threading
import time

import numpy as np
import pytest

import insideout
from insideout import BlobError, DataError, InsideoutError, Model

from conftest import EVERY_PATH_BLOB, GOLDEN_BLOB, read_csv_columns

SMALL = dict(hidden=6, seconds=3.0, epochs=30)


@pytest.fixture(scope="module")
def small_model():
    return insideout.train(seed=4, **SMALL)


# --- blobs -------------------------------------------------------------------------------------------------------


def test_the_golden_blob_loads_to_its_documented_provenance_and_round_trips(tmp_path):
    golden = GOLDEN_BLOB.read_bytes()
    model = Model.load(GOLDEN_BLOB)
    assert model.to_bytes() == golden
    assert model.sensory_set == "bio"
    assert model.hidden == 15
    assert model.inputs == [
        "motor1_angle_rad",
        "motor1_velocity_rad_per_s",
        "motor2_angle_rad",
        "motor2_velocity_rad_per_s",
        "tendon1_tension_n",
        "tendon2_tension_n",
    ]
    info = model.info
    assert info["seed"] == 20_210_527
    assert info["plant_preset"] == "low"
    assert info["stop_reason"] == "min_gradient"
    assert (info["epochs_run"], info["best_epoch"]) == (2900, 2894)
    assert info["parameters"] == 121
    assert info["bytes"] == len(golden)
    assert info["crc32"] == golden[-4:][::-1].hex(), "the CRC the blob ends with (little-endian)"
    assert Model.from_bytes(golden) == model
    out = tmp_path / "copy.postcard"
    model.save(out)
    assert out.read_bytes() == golden
    assert pickle.loads(pickle.dumps(model)) == model
    assert not [p for p in tmp_path.iterdir() if p.name != "copy.postcard"], "save left a temporary file"


def test_a_corrupt_blob_raises_blob_error_with_the_decoders_message():
    golden = bytearray(GOLDEN_BLOB.read_bytes())
    golden[40] ^= 0x01
    with pytest.raises(BlobError, match="CRC"):
        Model.from_bytes(bytes(golden))
    with pytest.raises(BlobError, match="magic"):
        Model.from_bytes(b"not a blob at all")
    with pytest.raises(BlobError):
        Model.from_bytes(GOLDEN_BLOB.read_bytes()[:30])
    with pytest.raises(BlobError):
        Model.from_bytes(b"")
    with pytest.raises(TypeError):
        Model.from_bytes("IOWB")
    assert issubclass(BlobError, InsideoutError) and issubclass(BlobError, ValueError)


def test_loading_a_missing_file_names_it(tmp_path):
    with pytest.raises(OSError, match="nope.postcard"):
        Model.load(tmp_path / "nope.postcard")


# --- the command line gives the same numbers ------------------------------------------------------------------------


def test_simulate_babble_equals_the_cli_csv_bit_for_bit(cli, tmp_path):
    for sensors in ("ideal", "typical"):
        csv = tmp_path / f"babble-{sensors}.csv"
        cli("simulate", "babble", "--seconds", 2, "--seed", 5, "--sensors", sensors, "--out", csv, "--quiet")
        expected = read_csv_columns(csv)
        got = insideout.simulate_babble(2.0, 5, sensors=sensors)
        assert list(got) == list(expected)
        for name in expected:
            assert got[name].dtype == np.float64
            np.testing.assert_array_equal(got[name], expected[name], err_msg=f"{sensors}: {name}")


def test_simulate_movement_equals_the_cli_csv_bit_for_bit(cli, tmp_path):
    csv = tmp_path / "movement.csv"
    cli("simulate", "movement", "angle-sin-stiff-step", "--seed", 3, "--out", csv, "--quiet")
    expected = read_csv_columns(csv)
    got = insideout.simulate_movement("angle_sin_stiff_step", 3)
    assert list(got) == list(expected)
    for name in expected:
        np.testing.assert_array_equal(got[name], expected[name], err_msg=name)


def test_train_gives_the_cli_blob_byte_for_byte(cli, tmp_path):
    out = tmp_path / "cli"
    cli("train", "--hidden", 6, "--babble-seconds", 3, "--epochs", 30, "--seed", 7, "--no-plots", "--out", out, "-q")
    expected = (out / "model.postcard").read_bytes()
    model = insideout.train(seed=7, **SMALL)
    assert model.to_bytes() == expected
    assert model.info["crc32"] != insideout.train(seed=8, **SMALL).info["crc32"]
    assert Model.load(out / "model.postcard") == model


def test_training_on_arrays_and_on_a_log_gives_the_cli_log_blob(cli, tmp_path):
    csv = tmp_path / "log.csv"
    cli("simulate", "babble", "--seconds", 3, "--seed", 9, "--out", csv, "--quiet")
    out = tmp_path / "cli"
    cli("train", "--data", csv, "--hidden", 6, "--epochs", 20, "--seed", 2, "--no-plots", "--out", out, "-q")
    expected = (out / "model.postcard").read_bytes()
    from_log = insideout.train(log=csv, hidden=6, epochs=20, seed=2)
    assert from_log.to_bytes() == expected
    assert from_log.info["trained_on_log"]
    # The arrays' CRC is that of the CSV the simulator writes for them, so the blob (provenance included) is the same.
    from_arrays = insideout.train(data=insideout.simulate_babble(3.0, 9), hidden=6, epochs=20, seed=2)
    assert from_arrays.to_bytes() == expected


def test_a_log_through_a_toml_column_map_trains_as_the_cli_does(cli, tmp_path):
    columns = insideout.simulate_babble(3.0, 11)
    raw = tmp_path / "robot.csv"
    counts = 4096
    with open(raw, "w") as f:
        f.write("t_ms,angle,enc1,enc2,load1,load2\n")
        for k in range(len(columns["time_s"])):
            f.write(
                f"{float(columns['time_s'][k] * 1000)!r},{float(columns['joint_angle_rad'][k])!r},"
                f"{round(columns['motor1_angle_rad'][k] / (2 * math.pi) * counts)},"
                f"{round(columns['motor2_angle_rad'][k] / (2 * math.pi) * counts)},"
                f"{float(columns['tendon1_tension_n'][k])!r},{float(columns['tendon2_tension_n'][k])!r}\n"
            )
    mapping = tmp_path / "map.toml"
    mapping.write_text(
        '[time_s]\ncolumn = "t_ms"\nunit = "ms"\n'
        '[joint_angle_rad]\ncolumn = "angle"\n'
        f'[motor1_angle_rad]\ncolumn = "enc1"\ncounts_per_rev = {counts}\n'
        f'[motor2_angle_rad]\ncolumn = "enc2"\ncounts_per_rev = {counts}\n'
        '[tendon1_tension_n]\ncolumn = "load1"\n'
        '[tendon2_tension_n]\ncolumn = "load2"\n'
    )
    out = tmp_path / "cli"
    cli("train", "--data", raw, "--map", mapping, "--hidden", 6, "--epochs", 10, "--no-plots", "--out", out, "-q")
    model = insideout.train(log=raw, map=mapping, hidden=6, epochs=10)
    assert model.to_bytes() == (out / "model.postcard").read_bytes()


def test_evaluate_returns_the_cli_json_metrics(cli, tmp_path, small_model):
    blob = tmp_path / "model.postcard"
    small_model.save(blob)
    report = tmp_path / "eval.json"
    cli("evaluate", "--model", blob, "--movement-seed", 1, "--json", report)
    expected = json.loads(report.read_text())["movements"]
    got = insideout.evaluate(small_model, movement_seed=1)
    assert got == expected
    assert set(got) == set(insideout.MOVEMENTS)


# --- closed loop ----------------------------------------------------------------------------------------------------


def test_closed_loop_runs_as_the_cli_does(cli, tmp_path, small_model):
    blob = tmp_path / "model.postcard"
    small_model.save(blob)
    out = tmp_path / "cl"
    try:
        cli("closed-loop", "--model", blob, "--movement", "angle-sin-stiff-sin", "--seconds", 1, "--out", out, "-q")
    except AssertionError:
        pass  # a 30-epoch network may lose the movement: the CLI then exits 1 and keeps the samples
    expected = read_csv_columns(out / "closed_loop_angle_sin_stiff_sin.csv")
    got = insideout.closed_loop(small_model, "angle_sin_stiff_sin", seconds=1)
    assert got["feedback"] == "predictor, measured-rates tensions, 1 sample delay"
    estimate = got["estimate"]
    for name in ("time_s", "joint_angle_rad", "estimated_joint_angle_rad", "motor1_torque_nm", "tendon2_tension_n"):
        assert np.array_equal(estimate[name], expected[name]), name
    assert got["true_state"]["ended_early"] is None
    assert len(got["true_state"]["time_s"]) == 1001
    assert got["same_controller"] is not None
    flagged, made = got["extrapolating"]
    assert 0 <= flagged <= made and made >= len(estimate["time_s"])
    paper = insideout.closed_loop(small_model, "angle_sin_stiff_sin", seconds=0.2, tensions="model")
    assert paper["same_controller"] is None and paper["feedback"].startswith("predictor, model tensions")


def test_closed_loop_runs_the_portable_controllers_as_the_cli_does(cli, tmp_path, small_model):
    blob = tmp_path / "model.postcard"
    small_model.save(blob)
    out = tmp_path / "cl-pd"
    try:
        cli("closed-loop", "--model", blob, "--movement", "angle-sin-stiff-sin", "--seconds", 1, "--controller", "pd",
            "--sensors", "typical", "--out", out, "-q")
    except AssertionError:
        pass  # a 30-epoch network may lose the movement: the CLI then exits 1 and keeps the samples
    expected = read_csv_columns(out / "closed_loop_angle_sin_stiff_sin.csv")
    got = insideout.closed_loop(small_model, "angle_sin_stiff_sin", seconds=1, controller="pd", sensors="typical")
    assert got["controller"] == "pd"
    assert got["feedback"] == "observer-40hz, measured-rates tensions, 1 sample delay"
    for name in ("time_s", "joint_angle_rad", "motor1_torque_nm", "motor2_torque_nm"):
        assert np.array_equal(got["estimate"][name], expected[name]), name
    assert got["same_controller"] is not None
    f64 = insideout.closed_loop(small_model, "angle_sin_stiff_sin", seconds=1, controller="pd", sensors="typical",
                                precision="f64")
    assert not np.array_equal(f64["estimate"]["motor1_torque_nm"], got["estimate"]["motor1_torque_nm"])
    with pytest.raises(ValueError, match="controller="):
        insideout.closed_loop(small_model, "angle_sin_stiff_sin", controller="lqr")
    with pytest.raises(ValueError, match="precision="):
        insideout.closed_loop(small_model, "angle_sin_stiff_sin", controller="pd", precision="f16")


def test_closed_loop_refuses_load_cells_a_motor_only_network_lacks():
    motor_only = insideout.train(set="motor-pos-vel", seed=4, **SMALL)
    with pytest.raises(ValueError, match="motor-pos-vel"):
        insideout.closed_loop(motor_only, "angle_sin_stiff_sin", seconds=0.1, tensions="measured-rates")
    with pytest.raises(ValueError, match="joint observer"):
        insideout.closed_loop(motor_only, "angle_sin_stiff_sin", seconds=0.1, filter="observer")
    with pytest.raises(ValueError, match="tensions="):
        insideout.closed_loop(motor_only, "angle_sin_stiff_sin", tensions="load-cells")
    with pytest.raises(ValueError, match="seconds="):
        insideout.closed_loop(motor_only, "angle_sin_stiff_sin", seconds=-1)
    run = insideout.closed_loop(motor_only, "angle_sin_stiff_sin", seconds=0.3)
    assert run["feedback"].startswith("predictor, model tensions")
    # A portable controller's observer runs on the tension law where there are no load cells.
    run = insideout.closed_loop(motor_only, "angle_sin_stiff_sin", seconds=0.3, controller="pd")
    assert run["feedback"].startswith("observer-2hz, model tensions")


# --- estimate -------------------------------------------------------------------------------------------------------


def test_estimate_scores_as_evaluate_and_takes_arrays_or_columns(small_model):
    movement = insideout.simulate_movement("angle_step_stiff_sin", 0)
    angles, flags = small_model.estimate(movement)
    assert angles.dtype == np.float32 and flags.dtype == np.bool_
    assert angles.shape == flags.shape == movement["time_s"].shape
    truth = movement["joint_angle_rad"]
    mae_deg = float(np.mean(np.abs(truth - angles.astype(np.float64)))) * 180 / math.pi
    scored = insideout.evaluate(small_model)["angle_step_stiff_sin"]
    assert mae_deg == pytest.approx(scored["mae_deg"], rel=1e-12)
    assert float(flags.mean()) == scored["extrapolating_fraction"]
    rows64 = np.column_stack([movement[c] for c in small_model.inputs])
    rows32 = rows64.astype(np.float32)
    for rows in (rows64, rows32, np.asfortranarray(rows32)):
        a, f = small_model.estimate(rows)
        np.testing.assert_array_equal(a, angles)
        np.testing.assert_array_equal(f, flags)


def test_estimate_gives_the_bits_of_cli_evaluate_on_every_sample_of_the_test_movements(cli, tmp_path):
    # One blob, one activation on every path: the package's f32 estimates are those of `insideout evaluate` (the
    # trainer's evaluation, which tests/tests/every_path.rs checks against the host estimator, the C library, the
    # exported C and the firmware), bit for bit, over the four test movements as one stream each.
    out = tmp_path / "estimates.csv"
    cli("evaluate", "--model", EVERY_PATH_BLOB, "--estimates", out, "--quiet")
    by_movement = {}
    with open(out) as f:
        assert f.readline().strip() == "movement,time_s,estimated_joint_angle_rad"
        for line in f:
            name, _, angle = line.rstrip("\n").split(",")
            by_movement.setdefault(name, []).append(float(angle))
    model = Model.load(EVERY_PATH_BLOB)
    assert sorted(by_movement) == sorted(insideout.MOVEMENTS)
    rows = 0
    for name in insideout.MOVEMENTS:
        angles, _ = model.estimate(insideout.simulate_movement(name, 0))
        expected = np.array(by_movement[name], dtype=np.float64).astype(np.float32)
        assert angles.shape == expected.shape, name
        differing = int(np.count_nonzero(angles.view(np.uint32) != expected.view(np.uint32)))
        assert differing == 0, f"{name}: {differing} of {len(angles)} estimates differ from insideout evaluate"
        rows += len(angles)
    assert rows >= 200_000


def test_extrapolation_is_flagged(small_model):
    movement = insideout.simulate_movement("angle_sin_stiff_sin", 0)
    rows = np.column_stack([movement[c] for c in small_model.inputs])[:10].copy()
    rows[3, 4] = 5000.0  # tendon 1 far beyond anything babbled
    _, flags = small_model.estimate(rows)
    assert flags[3] and not flags[2]


def test_estimate_refuses_bad_shapes_dtypes_and_nan(small_model):
    good = np.zeros((4, 6), dtype=np.float32)
    with pytest.raises(ValueError, match=r"shape \(rows, 6\)"):
        small_model.estimate(np.zeros((4, 5), dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        small_model.estimate(np.zeros(6, dtype=np.float32))
    with pytest.raises(TypeError, match="int64"):
        small_model.estimate(np.zeros((4, 6), dtype=np.int64))
    with pytest.raises(TypeError, match="numpy array"):
        small_model.estimate([[0.0] * 6])
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(DataError, match="row 2"):
        small_model.estimate(bad)
    with pytest.raises(ValueError, match="tendon2_tension_n"):
        small_model.estimate({c: np.zeros(3) for c in small_model.inputs[:-1]})
    angles, _ = small_model.estimate(np.zeros((0, 6)))
    assert angles.shape == (0,)


# --- train: settings, progress, GIL, bad input ------------------------------------------------------------------------


def test_progress_sees_every_epoch_and_its_exceptions_are_re_raised():
    seen = []
    model = insideout.train(seed=1, progress=seen.append, **SMALL)
    assert [e["epoch"] for e in seen] == list(range(model.info["epochs_run"] + 1))
    assert all(e["train_mse_rad2"] > 0 for e in seen)

    def fails(_):
        raise KeyError("stop here")

    with pytest.raises(KeyError, match="stop here"):
        insideout.train(seed=1, progress=fails, **SMALL)
    with pytest.raises(TypeError, match="callable"):
        insideout.train(seed=1, progress=3, **SMALL)


def test_training_releases_the_gil():
    ticks = 0
    done = threading.Event()

    def work():
        insideout.train(seed=3, hidden=15, seconds=15.0, epochs=600, threads=1)
        done.set()

    thread = threading.Thread(target=work)
    thread.start()
    started = time.perf_counter()
    while not done.is_set():
        ticks += 1
    thread.join()
    elapsed = time.perf_counter() - started
    # With the GIL held for the whole training the loop above could not run while it does.
    assert elapsed > 0.2, f"training too short to tell ({elapsed:.3f} s)"
    assert ticks > 10_000, f"the main thread ran {ticks} times in {elapsed:.2f} s"


def test_bad_arguments_raise_with_the_choices():
    with pytest.raises(ValueError, match="motor-pos-vel"):
        insideout.train(set="spindles")
    with pytest.raises(ValueError, match="hidden units"):
        insideout.train(hidden=0)
    with pytest.raises(ValueError, match="epoch"):
        insideout.train(epochs=0)
    with pytest.raises(ValueError, match="typical"):
        insideout.simulate_babble(1.0, sensors="great")
    with pytest.raises(ValueError, match="low/1x"):
        insideout.simulate_babble(1.0, plant="soft")
    with pytest.raises(ValueError, match="angle_sin_stiff_sin"):
        insideout.simulate_movement("wave")
    with pytest.raises(ValueError, match="positive"):
        insideout.simulate_babble(-1.0)
    with pytest.raises(ValueError, match="not both"):
        insideout.train(data={}, log="x.csv")
    with pytest.raises(ValueError, match="sensors"):
        insideout.train(data={}, sensors="typical")


def test_bad_training_data_raise_data_error_naming_the_column_or_row(tmp_path):
    columns = insideout.simulate_babble(3.0, 2)
    with_nan = dict(columns)
    with_nan["tendon1_tension_n"] = columns["tendon1_tension_n"].copy()
    with_nan["tendon1_tension_n"][17] = np.nan
    with pytest.raises(DataError, match=r"tendon1_tension_n.*row 17"):
        insideout.train(data=with_nan, **SMALL)
    missing = {k: v for k, v in columns.items() if k != "tendon2_tension_n"}
    with pytest.raises(DataError, match="tendon2_tension_n"):
        insideout.train(data=missing, **SMALL)
    jittered = dict(columns)
    jittered["time_s"] = columns["time_s"].copy()
    jittered["time_s"][100] += 0.0004
    with pytest.raises(DataError, match="time"):
        insideout.train(data=jittered, **SMALL)
    short = dict(columns)
    short["motor1_angle_rad"] = columns["motor1_angle_rad"][:-1]
    with pytest.raises(DataError, match="motor1_angle_rad"):
        insideout.train(data=short, **SMALL)
    with pytest.raises(ValueError, match="one-dimensional"):
        insideout.train(data={**columns, "motor1_angle_rad": np.zeros((3, 2))}, **SMALL)
    with pytest.raises(TypeError, match="mapping"):
        insideout.train(data=[1, 2, 3], **SMALL)
    with pytest.raises(DataError, match="nope.csv"):
        insideout.train(log=tmp_path / "nope.csv", **SMALL)
    with pytest.raises(DataError, match="map.json"):
        bad_map = tmp_path / "map.json"
        bad_map.write_text("{not json")
        csv = tmp_path / "log.csv"
        csv.write_text("time_s,joint_angle_rad\n0,3\n0.001,3\n")
        insideout.train(log=csv, map=bad_map, **SMALL)


def test_a_model_trained_on_arrays_is_scored_on_arrays_not_on_a_simulated_plant():
    model = insideout.train(data=insideout.simulate_babble(3.0, 6), hidden=6, epochs=10)
    with pytest.raises(ValueError, match="data= or log="):
        insideout.evaluate(model)
    movement = insideout.simulate_movement("angle_sin_stiff_sin", 0)
    scored = insideout.evaluate(model, data=movement)
    assert scored["<arrays>"]["samples"] == len(movement["time_s"])
    assert scored["<arrays>"]["mae_deg"] < 5.0


# --- input low-pass -------------------------------------------------------------------------------------------------


def test_sensor_presets_train_behind_the_recipe_low_pass_as_the_cli_does(cli, tmp_path):
    out = tmp_path / "cli"
    cli("train", "--hidden", 6, "--babble-seconds", 3, "--epochs", 30, "--seed", 7, "--sensors", "typical",
        "--no-plots", "--out", out, "-q")
    model = insideout.train(seed=7, sensors="typical", **SMALL)
    assert model.to_bytes() == (out / "model.postcard").read_bytes()
    assert model.info["format_version"] == 2
    assert model.info["input_lowpass"]["time_constant_s"] == pytest.approx(1.5e-3)
    assert model.info["input_lowpass"]["sample_period_s"] == pytest.approx(1e-3)
    assert insideout.train(seed=7, sensors="typical", input_lowpass_ms="off", **SMALL).info["input_lowpass"] is None
    assert insideout.train(seed=7, **SMALL).info["input_lowpass"] is None
    chosen = insideout.train(seed=7, input_lowpass_ms=2.0, **SMALL).info["input_lowpass"]
    assert chosen["time_constant_s"] == pytest.approx(2e-3)
    # estimate filters the rows in order, as one stream, as evaluate (and the MCU) does.
    movement = insideout.simulate_movement("angle_sin_stiff_step", 0, sensors="typical")
    angles, _ = model.estimate(movement)
    mae_deg = float(np.mean(np.abs(movement["joint_angle_rad"] - angles.astype(np.float64)))) * 180 / math.pi
    scored = insideout.evaluate(model, sensors="typical")["angle_sin_stiff_step"]
    assert mae_deg == pytest.approx(scored["mae_deg"], rel=1e-12)
    for bad in (-1.0, "fast", float("nan")):
        with pytest.raises(ValueError, match="input_lowpass_ms"):
            insideout.train(input_lowpass_ms=bad, **SMALL)
