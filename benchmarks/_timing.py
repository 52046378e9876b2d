"""Timing helpers of the benchmarks: medians of repeated runs with their spread.

A *run* is one timed call of an already compiled (warm) function, blocked until its result is ready; calls shorter
than ``min_s`` are repeated ``number`` times within a run and divided, so that the timer's resolution and Python's
dispatch do not dominate. The spread is reported as min-max over the runs.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import time
from collections.abc import Callable

import jax


@dataclasses.dataclass(frozen=True)
class Timing:
    median: float  # seconds per call
    lo: float
    hi: float
    runs: int
    number: int

    def per(self, n: int) -> Timing:
        """The same timing per item of a batch of n."""
        return Timing(self.median / n, self.lo / n, self.hi / n, self.runs, self.number)

    def fmt(self, unit: str = "ms", digits: int = 3) -> str:
        k = {"s": 1.0, "ms": 1e3, "us": 1e6}[unit]
        return f"{self.median * k:.{digits}g} ({self.lo * k:.{digits}g}-{self.hi * k:.{digits}g})"


def measure(fn: Callable[[], object], runs: int = 5, *, min_s: float = 0.05, warmup: int = 1) -> Timing:
    """Median, min and max seconds per call of ``fn()`` over ``runs`` runs (``fn`` is called ``warmup`` times
    first, which compiles it)."""
    for _ in range(warmup):
        jax.block_until_ready(fn())
    t = time.perf_counter()
    jax.block_until_ready(fn())
    once = time.perf_counter() - t
    number = max(1, int(min_s / max(once, 1e-9))) if once < min_s else 1
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        for _ in range(number):
            out = fn()
        jax.block_until_ready(out)
        times.append((time.perf_counter() - t) / number)
    return Timing(statistics.median(times), min(times), max(times), runs, number)


def load() -> str:
    """The 1/5/15-minute load average, for stating next to timings."""
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "unknown"
