"""Row-band parallelism for the per-pixel kernels (numba, ``nogil=True``): each thread shades
its own band of image rows, so N threads take about 1/N of the time on N free cores and no
threading runtime spins while waiting (plain Python threads, no OpenMP)."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Callable

__all__ = ["RowBands"]


class RowBands:
    """Runs ``kernel(v0, v1)`` over rows [0, height) in ``threads`` bands: ``threads − 1`` pool
    threads and the calling thread. ``threads`` = 1 runs the kernel once, inline."""

    def __init__(self, threads: int = 1):
        self.threads = max(1, int(threads))
        self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="sim-render") if self.threads > 1 else None

    def run(self, kernel: Callable[[int, int], None], height: int) -> None:
        if self._pool is None:
            kernel(0, height)
            return
        n = self.threads
        edges = [height * k // n for k in range(n + 1)]
        futures = [self._pool.submit(kernel, a, b) for a, b in zip(edges[:-2], edges[1:-1])]
        kernel(edges[-2], edges[-1])
        for fut in futures:
            fut.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


#: Runs everything inline (the default when no bands are given).
INLINE = RowBands(1)
