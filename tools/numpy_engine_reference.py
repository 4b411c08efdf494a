"""Write (or check) the torch take that the Blender tests hold the numpy engine to, in Blender's own Python.

    python tools/numpy_engine_reference.py           # writes blender_tests/data/numpy_engine_torch_take.npz
    python tools/numpy_engine_reference.py --check   # exit 1 when the stored take no longer matches torch

The take: the shipped default model on the bundled demo speech (12 s), a seeded random template, and a window plan
of 80 frames overlapping by 16, so that three windows are cut and blended. Run it again when the default model
changes (``tests/core/numpy_engine/test_blender_reference.py`` fails until then).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH  # noqa: E402
from sdt_core.formats.atomic import atomic_write  # noqa: E402
from sdt_core.inference.template_choice import TemplateChoice  # noqa: E402
from sdt_core.inference.window_plan import WindowConfig  # noqa: E402

STORED = REPO / "blender_tests" / "data" / "numpy_engine_torch_take.npz"
SEED = 7
WINDOWS = WindowConfig(window=80, overlap=16)


def torch_take():
    """The torch path's take of the demo speech with the stored settings."""
    from sdt_core.formats.checkpoint import load_model, model_id
    from sdt_core.inference.generate_file import generate_take

    return generate_take(load_model(DEFAULT_MODEL), DEMO_SPEECH, template=TemplateChoice("random"), seed=SEED,
                         model_id=model_id(DEFAULT_MODEL), windows=WINDOWS)


def stored() -> dict:
    with np.load(STORED, allow_pickle=False) as z:
        return {key: z[key] for key in z.files}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the stored take instead of writing it")
    args = parser.parse_args(argv)
    take = torch_take()
    if args.check:
        old = stored()
        worst = float(np.abs(old["keypoints"] - take.keypoints).max() / np.abs(take.keypoints).max())
        same = old["model_id"].item() == take.model_id and worst < 1e-5
        print(f"stored take {'matches' if same else 'DIFFERS FROM'} torch (relative difference {worst:.2e})")
        return 0 if same else 1
    arrays = {"keypoints": take.keypoints, "template": take.template, "model_id": np.asarray(take.model_id),
              "template_info": np.asarray(json.dumps(take.template_info)), "seed": np.asarray(SEED),
              "window": np.asarray(WINDOWS.window), "overlap": np.asarray(WINDOWS.overlap)}
    atomic_write(STORED, lambda f: np.savez_compressed(f, **arrays))
    print(STORED)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
