"""insideout: estimate the joint angle of a tendon-driven robot from its motor and tendon signals.

Simulate the paper's plant (``simulate_babble``, ``simulate_movement``), train the insideOut network by
Levenberg-Marquardt on simulated babbling, your own arrays or a recorded log (``train``), run the f32 estimator the
firmware runs (``Model.estimate``), score it (``evaluate``) and control a test movement on its estimate
(``closed_loop``). Columns are dicts of float64 numpy arrays named as
the simulator's CSV columns, units in the names (``time_s``, ``joint_angle_rad``, ``tendon1_tension_n``, ...).
"""

from ._native import (
    MOVEMENTS,
    SENSOR_PRESETS,
    SENSORY_SETS,
    TIME_COLUMN,
    Model,
    __version__,
    closed_loop,
    evaluate,
    simulate_babble,
    simulate_movement,
    train,
)
from .errors import BlobError, DataError, InsideoutError, SimulationError, TrainingError

__all__ = [
    "MOVEMENTS",
    "SENSOR_PRESETS",
    "SENSORY_SETS",
    "TIME_COLUMN",
    "BlobError",
    "DataError",
    "InsideoutError",
    "Model",
    "SimulationError",
    "TrainingError",
    "__version__",
    "closed_loop",
    "evaluate",
    "simulate_babble",
    "simulate_movement",
    "train",
]
