"""A small Viterbi solver: the cheapest path through per-frame discrete states (sign and mirror choices)."""

from __future__ import annotations

import numpy as np

FORBIDDEN = 1e12  # a transition cost that no path takes while an allowed one exists (finite: no inf arithmetic)


def viterbi(unary: np.ndarray, pairwise: np.ndarray) -> np.ndarray:
    """Minimise ``Σ_t unary[t, s_t] + Σ_t pairwise[t - 1, s_{t-1}, s_t]`` over state sequences.

    Args:
        unary: ``(F, S)`` cost of each state in each frame.
        pairwise: ``(F - 1, S, S)`` cost of going from state ``i`` at frame ``t - 1`` to ``j`` at ``t``
            (``[t - 1, i, j]``), or ``(S, S)`` for the same costs everywhere.

    Returns:
        ``(F,)`` int states. Ties go to the lowest state index, so state 0 is the default choice.
    """
    unary = np.asarray(unary, np.float64)
    n, s = unary.shape
    pairwise = np.asarray(pairwise, np.float64)
    if pairwise.ndim == 2:
        pairwise = np.broadcast_to(pairwise, (max(n - 1, 0), s, s))
    cost = unary[0].copy()
    back = np.zeros((n, s), np.int64)
    for t in range(1, n):
        total = cost[:, None] + pairwise[t - 1]  # (S_prev, S_next)
        back[t] = np.argmin(total, axis=0)
        cost = total[back[t], np.arange(s)] + unary[t]
    path = np.zeros(n, np.int64)
    path[-1] = int(np.argmin(cost))
    for t in range(n - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path


__all__ = ["FORBIDDEN", "viterbi"]
