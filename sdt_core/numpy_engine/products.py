"""The matrix products behind every convolution, and the choice of how to run them on this numpy.

A numpy linked to an optimised BLAS (the wheels on PyPI and Blender's own builds bundle OpenBLAS) multiplies
fastest with ``matmul``, which runs on all cores by itself. Debian's ``python3-numpy`` (Blender 3.4's system Python)
links the *reference* BLAS by default: its single-threaded loops run at about a quarter of the speed of numpy's own
SIMD ``einsum`` with the contraction over contiguous memory ('nk,ok->no'), so there the engine uses ``einsum`` and
splits the columns over a few threads (``einsum`` releases the GIL). :func:`default_products` times both once per
process on a product of the audio encoder's size and keeps the faster.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Kind = Literal["matmul", "einsum"]
MAX_THREADS = 4
EINSUM_MIN_K = 64  # shorter contractions (the first layer's 3x3 patches of one channel) run faster through matmul


@dataclass
class Products:
    """``cols (N, K) · weightᵀ`` with ``weight (O, K)`` -> ``(N, O)`` float32, by ``kind`` on ``threads`` threads."""

    kind: Kind = "matmul"
    threads: int = 1
    _pool: ThreadPoolExecutor | None = field(default=None, repr=False)

    def __call__(self, cols: np.ndarray, weight: np.ndarray) -> np.ndarray:
        if self.kind == "einsum" and cols.shape[1] >= EINSUM_MIN_K:
            return np.einsum("nk,ok->no", cols, weight)
        return cols @ weight.T

    def map(self, fn, items: list) -> None:
        """``fn(item)`` for every item, on this object's threads (in order on one thread)."""
        if self.threads <= 1 or len(items) <= 1:
            for item in items:
                fn(item)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="sdt-numpy")
        for _ in self._pool.map(fn, items):
            pass


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _best_time(fn, repeats: int = 2) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


_DEFAULT: Products | None = None


def default_products() -> Products:
    """The faster of ``matmul`` and threaded ``einsum`` on this numpy, measured once (about 0.05 s)."""
    global _DEFAULT
    if _DEFAULT is None:
        rng = np.random.default_rng(0)
        cols = rng.standard_normal((512, 576), dtype=np.float32)
        weight = rng.standard_normal((64, 576), dtype=np.float32)
        t_matmul = _best_time(lambda: cols @ weight.T)
        t_einsum = _best_time(lambda: np.einsum("nk,ok->no", cols, weight))
        threads = min(MAX_THREADS, _cpu_count())
        # an optimised BLAS wins by 4-10x even on one core; the reference BLAS loses by 3-4x
        _DEFAULT = Products("einsum", threads) if t_einsum < t_matmul else Products("matmul", 1)
    return _DEFAULT
