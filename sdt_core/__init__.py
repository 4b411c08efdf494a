"""sdt_core: speech audio -> 2D upper-body keypoints (Speech Drives Templates, ICCV 2021). Never imports bpy."""

from .errors import (
    AudioError,
    CheckpointError,
    ConfigError,
    DataError,
    KeypointError,
    ProtocolError,
    SdtError,
    TemplateError,
)

__version__ = "0.1.0"

__all__ = ["AudioError", "CheckpointError", "ConfigError", "DataError", "KeypointError", "ProtocolError",
           "SdtError", "TemplateError", "__version__"]
