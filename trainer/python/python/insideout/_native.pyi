"""Type stubs of the compiled module ``insideout._native`` (re-exported by ``insideout``)."""

from os import PathLike
from typing import Any, Callable, Mapping, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
TIME_COLUMN: str
SENSORY_SETS: list[str]
MOVEMENTS: list[str]
SENSOR_PRESETS: list[str]

StrPath = Union[str, "PathLike[str]"]
Columns = dict[str, npt.NDArray[np.float64]]
ColumnsIn = Mapping[str, npt.ArrayLike]

class Epoch(TypedDict):
    epoch: int
    train_mse_rad2: float
    validation_mse_rad2: float
    test_mse_rad2: float
    mu: float
    gradient: float

class Metrics(TypedDict):
    samples: int
    mae_deg: float
    rmse_deg: float
    max_abs_deg: float

class MovementMetrics(TypedDict):
    samples: int
    excluded_out_of_bounds: int
    mae_deg: float
    rmse_deg: float
    max_abs_deg: float
    extrapolating_fraction: float
    f64: Optional[Metrics]
    f32_minus_f64_mae_deg: Optional[float]
    max_abs_f32_f64_difference_deg: Optional[float]

class EarlyEnd(TypedDict):
    step: int
    time_s: float
    reason: str

class LoopRun(TypedDict):
    time_s: npt.NDArray[np.float64]
    desired_joint_angle_rad: npt.NDArray[np.float64]
    joint_angle_rad: npt.NDArray[np.float64]
    estimated_joint_angle_rad: npt.NDArray[np.float64]
    fed_back_joint_angle_rad: npt.NDArray[np.float64]
    motor1_torque_nm: npt.NDArray[np.float64]
    motor2_torque_nm: npt.NDArray[np.float64]
    tendon1_tension_n: npt.NDArray[np.float64]
    tendon2_tension_n: npt.NDArray[np.float64]
    tracking_rms_deg: Optional[float]
    tracking_max_deg: Optional[float]
    ended_early: Optional[EarlyEnd]

class ClosedLoop(TypedDict):
    feedback: str
    controller: str
    sensors: str
    estimate: LoopRun
    true_state: LoopRun
    same_controller: Optional[LoopRun]
    extrapolating: Tuple[int, int]
    steps_per_s: float

class Model:
    """A weight blob: the f32 network an MCU runs, its sensory set and its provenance."""

    @staticmethod
    def load(path: StrPath) -> Model:
        """Reads a weight blob file; raises BlobError if it is not one, OSError if it cannot be read."""
    @staticmethod
    def from_bytes(data: Union[bytes, bytearray, memoryview]) -> Model:
        """A model from a weight blob's bytes (or a bytearray or memoryview of them); raises BlobError if they are
        not one, TypeError if ``data`` is not bytes-like."""
    def save(self, path: StrPath) -> None:
        """Writes the blob to ``path`` atomically."""
    def to_bytes(self) -> bytes:
        """The blob's bytes, as ``save`` writes them."""
    @property
    def sensory_set(self) -> str:
        """``all``, ``bio``, ``motor-pos-vel`` or ``all-motor``."""
    @property
    def inputs(self) -> list[str]:
        """The input columns, in the order ``estimate`` reads them."""
    @property
    def hidden(self) -> int:
        """Hidden units."""
    @property
    def info(self) -> dict[str, Any]:
        """Header and provenance: seed, babbling_seconds, plant_preset, MSEs, epochs_run, stop_reason, crc32, ..."""
    def estimate(
        self, inputs: Union[npt.NDArray[np.float32], npt.NDArray[np.float64], ColumnsIn]
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
        """(joint_angle_rad, extrapolating) of every row of a (rows, len(inputs)) array or a dict of columns.

        Bit-identical to the firmware's f32 estimate; float64 inputs are rounded to float32 first. A non-finite
        input raises DataError naming the row; a wrong shape ValueError; a wrong dtype TypeError.
        """

def simulate_babble(
    seconds: float = 15.0,
    seed: int = 0,
    *,
    plant: str = "low/1x",
    sensors: str = "ideal",
    sub_steps: int = 1,
    plant_effects: str = "ideal",
) -> Columns:
    """Motor babbling on the simulated plant (SPEC §4), measured by ``sensors``: a dict of float64 columns."""

def simulate_movement(
    movement: str,
    seed: int = 0,
    *,
    plant: str = "low/1x",
    sensors: str = "ideal",
    plant_effects: str = "ideal",
) -> Columns:
    """One test movement's scored window (SPEC §3.5), measured as ``evaluate`` measures it."""

def train(
    *,
    set: str = "bio",
    hidden: int = 15,
    seconds: float = 15.0,
    seed: int = 0,
    plant: str = "low/1x",
    sensors: str = "ideal",
    mode: str = "trainlm",
    epochs: int = 10_000,
    init: str = "uniform",
    sub_steps: int = 1,
    data: Optional[ColumnsIn] = None,
    log: Optional[StrPath] = None,
    map: Optional[StrPath] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[Epoch], Any]] = None,
    input_lowpass_ms: Union[None, str, float] = None,
    plant_effects: str = "ideal",
) -> Model:
    """Trains one network (simulated babbling, user columns ``data``, or a CSV ``log``); the GIL is released.

    ``input_lowpass_ms``: None or ``"auto"`` (the sensors' recipe), ``"off"`` or 0, or a time constant in ms.
    ``plant_effects``: ``preset[,key=value…]`` as ``insideout --plant-effects`` (docs/plant-effects.md).
    Seeds are integers from 0 to 2**64 - 1 (a negative one raises ValueError naming it).
    """

def evaluate(
    model: Model,
    *,
    movement_seed: int = 0,
    sensors: str = "ideal",
    data: Optional[ColumnsIn] = None,
    log: Optional[StrPath] = None,
    map: Optional[StrPath] = None,
) -> dict[str, MovementMetrics]:
    """Scores ``model`` as ``insideout evaluate`` does (the four test movements, or ``data``/``log``)."""

def closed_loop(
    model: Model,
    movement: str,
    *,
    seconds: Optional[float] = None,
    delay: int = 1,
    tensions: str = "auto",
    filter: str = "auto",
    observer_bandwidth_hz: Optional[float] = None,
    sensors: str = "ideal",
    sensor_seed: int = 0,
    movement_seed: int = 0,
    torque_limit_nm: float = 100.0,
    controller: str = "paper",
    precision: str = "f32",
) -> ClosedLoop:
    """Controls ``movement`` on ``model``'s estimate as ``insideout closed-loop`` does, beside true-state feedback."""
