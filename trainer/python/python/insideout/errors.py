"""The exceptions insideout raises. Each carries the message of the Rust error behind it."""


class InsideoutError(Exception):
    """Base class of every insideout error."""


class BlobError(InsideoutError, ValueError):
    """Bytes or a file that are not a valid insideout weight blob (bad magic, version, CRC, dimensions, ...)."""


class DataError(InsideoutError, ValueError):
    """Data that cannot be trained on or scored: a NaN, a missing column, non-uniform time, a bad column map, ..."""


class SimulationError(InsideoutError, RuntimeError):
    """The plant simulation failed (no babbling run met the acceptance rule, a slack tendon, ...)."""


class TrainingError(InsideoutError, RuntimeError):
    """Levenberg-Marquardt training failed (divergence, ...)."""
