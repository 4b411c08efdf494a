"""A model's performance on speech it never heard: how much it moves, how smoothly, how its lips follow the voice
and how much its takes differ between templates (the shipped default model's product targets, issue 12).

:func:`measure_unseen` generates whole takes with ``sdt generate``'s own path (:func:`generate_take`, 24 s windows)
for every speech file and several template seeds, and measures them with :mod:`.motion` and :mod:`.metrics`.
:func:`espeak_sentences` makes test speech with the espeak-ng synthesiser (a voice unlike any training reader);
it needs the ``espeak-ng`` program and is used by the model card's tools and tests only.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ..audio.decode import load_audio
from ..errors import AudioError, KeypointError
from ..inference.generate_file import generate_take
from ..inference.template_choice import TemplateChoice
from ..inference.window_plan import WindowConfig
from ..keypoints import lip_opening
from ..models.sdt import SDTModel
from .metrics import lip_energy_correlation
from .motion import WRISTS, motion_stats, shoulder_width

# Unseen text for espeak-ng (written for this project; short declarative sentences of ordinary speech).
ESPEAK_SENTENCES: Final = (
    "The bridge across the river was finished last spring, two years later than anyone had planned.",
    "If you want my honest opinion, we should start again from the beginning and do it properly this time.",
    "Three things matter here: the weather, the cost of the trip, and whether the children can come along.",
    "She opened the window, looked down at the busy street, and decided that today she would walk to work.",
)


@dataclass(frozen=True)
class UnseenFigures:
    """Figures of a model's takes on unseen speech (percent of the shoulder width where lengths).

    Attributes:
        files: speech files measured; seeds: template seeds per file (one take each).
        window_std_pct, speed_pct, high_share: :func:`~.motion.motion_stats` over every take.
        lip_energy_r: mean over takes of the Pearson r of mouth opening and frame energy (dB).
        diversity_px: mean pairwise L1 per keypoint (pixels) between takes of one file with different templates.
        wrist_gap_pct: mean distance between the two takes' wrist positions, in % of the shoulder width.
        seconds: total speech duration measured.
    """

    files: tuple[str, ...]
    seeds: tuple[int, ...]
    window_std_pct: float
    speed_pct: float
    high_share: float
    lip_energy_r: float
    diversity_px: float
    wrist_gap_pct: float
    seconds: float

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def measure_unseen(model: SDTModel, speech: Sequence[str | Path], seeds: Sequence[int] = (0, 1, 2), *,
                   windows: WindowConfig | None = None, template: TemplateChoice | None = None) -> UnseenFigures:
    """Generate a take per file and seed (the seed draws the template) and measure them together; ``windows``: the
    generation windows (default: ``sdt generate``'s); ``template``: how each seed chooses its template (default:
    ``sdt generate``'s)."""
    if len(seeds) < 2:
        raise KeypointError("measuring takes needs at least two template seeds (for the diversity)")
    takes, rs, div, gaps, seconds = [], [], [], [], 0.0
    for path in speech:
        audio = load_audio(path)
        seconds += len(audio) / 16000
        per_seed = [generate_take(model, path, seed=s, windows=windows, template=template).keypoints.astype(np.float64)
                    for s in seeds]
        n = min(len(p) for p in per_seed)
        per_seed = [p[:n] for p in per_seed]
        takes += per_seed
        rs += [lip_energy_correlation(lip_opening(p), audio) for p in per_seed]
        sw = shoulder_width(per_seed)
        for i in range(len(per_seed)):
            for j in range(i + 1, len(per_seed)):
                a, b = per_seed[i], per_seed[j]
                div.append(float(np.abs(a - b).sum(axis=-1).mean()))
                gaps.append(float(np.linalg.norm(a[:, list(WRISTS)] - b[:, list(WRISTS)], axis=-1).mean() / sw))
    stats = motion_stats(takes)
    return UnseenFigures(tuple(Path(p).name for p in speech), tuple(int(s) for s in seeds),
                         100 * stats.window_std, 100 * stats.speed, stats.high_share, float(np.mean(rs)),
                         float(np.mean(div)), 100 * float(np.mean(gaps)), seconds)


def espeak_sentences(out_dir: str | Path, sentences: Sequence[str] = ESPEAK_SENTENCES, *, voice: str = "en-us",
                     words_per_minute: int = 160) -> list[Path]:
    """Speak each sentence with espeak-ng into ``out_dir/espeak_<k>.wav`` (22.05 kHz mono); returns the paths."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise AudioError("espeak-ng is not installed (apt-get install espeak-ng): it synthesises the unseen test "
                         "speech")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, text in enumerate(sentences):
        path = out / f"espeak_{k}.wav"
        subprocess.run([exe, "-v", voice, "-s", str(words_per_minute), "-w", str(path), text], check=True,
                       capture_output=True, timeout=120)
        paths.append(path)
    return paths


__all__ = ["ESPEAK_SENTENCES", "UnseenFigures", "espeak_sentences", "measure_unseen"]
