"""How one compiled program runs many problems of one structure: a loop inside the program, or ``vmap``.

Both are one program and one dispatch for all problems. They differ in what a problem costs:

- ``map`` (``jax.lax.map``): the problems run one after the other inside the program; each takes only its own
  solver steps.
- ``vmap``: the problems run side by side; the solvers' loops step until the slowest problem has converged (a
  finished problem's state is held), so the batch costs its slowest member's steps at the batch's width.

On a CPU a fit's step is compute-bound: a vmapped step costs about the sum of the single steps, and the held lanes
are lost work. On the fold fits of hematite GDS69 (7 folds, 8 candidate models) ``map`` took 17.6 s against
51.5 s for ``vmap`` (BENCHMARKS.md "batched fits"). On an accelerator the width is nearly free and ``vmap``
wins; ``auto`` picks ``map`` on the CPU backend and ``vmap`` elsewhere.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import jax

__all__ = ["BatchMode", "batch_mode", "over_problems"]

BatchMode = Literal["auto", "map", "vmap"]


def batch_mode(mode: BatchMode = "auto") -> Literal["map", "vmap"]:
    """``mode`` resolved: ``auto`` is ``map`` on JAX's CPU backend and ``vmap`` on any other."""
    if mode not in ("auto", "map", "vmap"):
        raise ValueError(f"batch mode {mode!r}: valid values are 'auto', 'map' and 'vmap'")
    if mode == "auto":
        return "map" if jax.default_backend() == "cpu" else "vmap"
    return mode


def over_problems(one: Callable, n_batched: int, mode: BatchMode = "auto") -> Callable:
    """``one(*batched, *shared)`` turned into a function of stacked arguments: its first ``n_batched`` arguments
    gain a leading problem axis, the rest are shared; the outputs gain the same axis (module docstring)."""
    resolved = batch_mode(mode)

    def many(*args):
        batched, shared = args[:n_batched], args[n_batched:]
        if resolved == "vmap":
            return jax.vmap(one, in_axes=(0,) * n_batched + (None,) * len(shared))(*batched, *shared)
        return jax.lax.map(lambda row: one(*row, *shared), batched)

    return many
