"""The fastest the same network could run on this CPU: its floating-point operations over the CPU's
measured matrix-multiply rate.

A speed target a bench misses says little on its own: the code may be slow, or the machine may be
too small for any code. The network's operation count (PyTorch's ``FlopCounterMode``: convolutions,
matrix products and attention as stock ACT computes them) divided by the best rate of one large
matrix product in the same float type at the same thread count is a time no dense implementation
of that arithmetic gets under. Only less arithmetic (Winograd or FFT convolutions, sparsity, a
smaller network) or a narrower type (int8, bf16 where the CPU has no bf16 units) could, and those
change the numbers the policy computes.
"""

from __future__ import annotations

import time
from collections.abc import Callable

GEMM_SIZE = 2048  # large enough that oneDNN/MKL run at their peak, small enough for ~1 s in float32
GEMM_REPEATS = 10  # best of: bursts of load from other jobs (seen here: 80 against 130 GFLOP/s) only slow a run


def gemm_gflops(dtype=None, n: int = GEMM_SIZE, repeats: int = GEMM_REPEATS) -> float:
    """Best rate of an ``n`` x ``n`` matrix product in ``dtype`` (default float32) at torch's current
    thread count, GFLOP/s (2 n^3 operations per product)."""
    import torch

    dtype = dtype or torch.float32
    g = torch.Generator().manual_seed(0)
    a = torch.randn(n, n, generator=g).to(dtype)
    b = torch.randn(n, n, generator=g).to(dtype)
    a @ b  # warm-up: the library's kernels and thread pool
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best / 1e9


def count_gflop(fn: Callable[[], object]) -> float:
    """Floating-point operations of ``fn()`` (forward and any backward it runs), GFLOP."""
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops() / 1e9
