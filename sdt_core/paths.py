"""Where the files shipped inside the package live."""

from __future__ import annotations

from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"
DEMO_SPEECH = DATA_DIR / "demo_speech.wav"
SPEAKER_STATS = DATA_DIR / "speakers_stat.json"
DEFAULT_MODEL = DATA_DIR / "default_model.safetensors"
