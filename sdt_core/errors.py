"""One exception family for the whole core: every message names the bad value and what was expected."""


class SdtError(Exception):
    """Base class of every error the core raises on purpose (bad input, bad file, bad setting)."""


class AudioError(SdtError):
    """An audio file that cannot be read or used: unreadable, empty, too short, too long, non-finite."""


class KeypointError(SdtError):
    """Keypoint arrays or statistics of the wrong shape or content."""


class TakeError(SdtError):
    """A take (generated keypoints plus their provenance) or take file that is malformed, out of bounds or unsafe."""


class OutputError(SdtError, OSError):
    """A file that cannot be written: an unwritable or missing folder, a full disk, a path under a regular file,
    or a target that is one of the run's inputs. Also an :class:`OSError`, for callers that catch those."""


class CheckpointError(SdtError):
    """A model file that is missing, malformed, of an unknown version, or does not fit the model."""


class ConfigError(SdtError):
    """A configuration key or value that does not exist or is out of range."""


class TemplateError(SdtError):
    """A template request that the model cannot satisfy (row out of range, wrong vector size, ...)."""


class DataError(SdtError):
    """A training-data file or folder that is missing, malformed or unusable (index CSV, clip npz, raw video)."""


class ProtocolError(SdtError):
    """A worker request that is not valid: unreadable JSON, an unknown task or key, a missing or mistyped field."""
