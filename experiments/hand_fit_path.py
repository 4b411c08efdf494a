"""The hand fit's path cost: curl smoothness, key count, accuracy and time per cost (docs/lifting.md §3.6).

    python experiments/hand_fit_path.py [--costs 0 0.002 0.005 0.01 0.02] [--repeats 2]

For each ``curl_step_cost`` of :func:`sdt_core.lifting.hands.fit_hand` (0: each frame's best grid cell on its
own, the fit before the path; 0.005: the shipped :data:`~sdt_core.lifting.hands.W_CURL_STEP`):

* on the default model's take of the paused test speech (the lifting tests' ``demo_take``, both hands): the
  curls' mean |first| and |second| difference (degrees per frame, per frame²), and the frames the key
  reduction keeps of the right index finger's base joint at 0.5°;
* on projected model hands with known curls (the hand tests' ``_model_hands``, 120 frames, each hand): the mean
  and 99th-percentile curl error (degrees);
* the wall time of fitting the demo take's right hand five times over (the best of ``--repeats``), with its
  ratio to cost 0 measured in the same run.

Prints a Markdown table, then the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sdt_core.keypoints import LEFT_HAND, RIGHT_HAND, shoulder_width
from sdt_core.lifting.hands import fit_hand, synthesize_hand
from sdt_core.lifting.key_reduction import reduce_keys
from tests.core.lifting.test_controls import demo_take
from tests.core.lifting.test_hands import _model_hands


def measure(cost: float, kp: np.ndarray, repeats: int) -> dict[str, float]:
    sw = float(np.median(shoulder_width(kp)))
    curls = np.stack([fit_hand(kp[:, list(h)], left=left, shoulder_width=sw, curl_step_cost=cost).curl
                      for h, left in ((RIGHT_HAND, False), (LEFT_HAND, True))], axis=1)  # (F, 2, 5, 3)
    deg = np.degrees(curls.reshape(len(curls), -1))
    index_base = curls[:, 0, 1, 0][:, None]
    kept = len(reduce_keys(index_base, "scalar", np.deg2rad(0.5)).kept)
    errs = []
    for left in (False, True):
        truth, rot = _model_hands(120, 3 + left, left=left)
        hand = synthesize_hand(truth, rot, 40.0, np.array([-150.0, 250.0]), left=left)
        e = np.degrees(np.abs(fit_hand(hand, left=left, shoulder_width=316.0, curl_step_cost=cost).curl - truth))
        errs.append(e.ravel())
    err = np.concatenate(errs)
    long_hand = np.concatenate([kp[:, list(RIGHT_HAND)]] * 5)
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fit_hand(long_hand, left=False, shoulder_width=sw, curl_step_cost=cost)
        best = min(best, time.perf_counter() - start)
    return {"cost": cost, "d1_deg": float(np.abs(np.diff(deg, axis=0)).mean()),
            "d2_deg": float(np.abs(np.diff(deg, 2, axis=0)).mean()), "index_base_keys": kept,
            "frames": len(curls), "err_mean_deg": float(err.mean()), "err_p99_deg": float(np.percentile(err, 99)),
            "fit_seconds": best, "fit_frames": len(long_hand)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--costs", nargs="+", type=float, default=[0.0, 0.002, 0.005, 0.01, 0.02])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    kp, _fps, _energy = demo_take()
    rows = [measure(c, kp, args.repeats) for c in args.costs]
    base = next((r["fit_seconds"] for r in rows if r["cost"] == 0.0), rows[0]["fit_seconds"])
    print("| curl step cost | mean abs d1 (deg/frame) | mean abs d2 (deg/frame^2) | index base keys | "
          "model-hand error mean / p99 (deg) | fit time (s) | time ratio |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['cost']:g} | {r['d1_deg']:.2f} | {r['d2_deg']:.2f} | {r['index_base_keys']}/{r['frames']} | "
              f"{r['err_mean_deg']:.2f} / {r['err_p99_deg']:.2f} | {r['fit_seconds']:.2f} | "
              f"{r['fit_seconds'] / base:.2f} |")
    print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
