"""Where the files shipped inside the package live."""

from __future__ import annotations

from pathlib import Path

from ..errors import CheckpointError

DATA_DIR = Path(__file__).resolve().parent
DEMO_SPEECH = DATA_DIR / "demo_speech.wav"
SPEAKER_STATS = DATA_DIR / "speakers_stat.json"
DEFAULT_MODEL = DATA_DIR / "default_model.safetensors"


def resolve_model_path(path: str | Path | None = None) -> Path:
    """The model file to use: ``path`` when given, else the shipped default model."""
    if path:
        return Path(path)
    if DEFAULT_MODEL.is_file():
        return DEFAULT_MODEL
    raise CheckpointError("no model given and no default model is installed; pass --model FILE "
                          "(an .safetensors model, or a reference .pth converted with `sdt import-reference`)")
