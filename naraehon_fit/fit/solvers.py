"""The least-squares solvers the fit runs (optimistix), registered by their ``fit.solver`` key.

Each :class:`Solver` builds its optimistix solver from the fit options and runs it (:meth:`Solver.run`); the
solve program (:mod:`naraehon_fit.fit.solve`) runs every selected solver from every start and never asks which
one it is. A run's optimistix result comes out of the program as an integer status code (an index into
:data:`STATUSES`, the public members of ``optimistix.RESULTS``), and :func:`status_message` turns a code back
into optimistix's message.

optimistix (with equinox and lineax) is imported by :func:`_optimistix` only, when a program is traced or a
failure's message is looked up: a warm command-line fit calls a cached program and imports none of them
(BENCHMARKS.md, "fit").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from naraehon_fit.fit.bordered import BorderedLayout, make_bordered_solver
from naraehon_fit.fit.options import FitOptions

__all__ = [
    "MAX_STEPS_REACHED",
    "SOLVERS",
    "STATUSES",
    "SUCCESSFUL",
    "RunOutput",
    "Solver",
    "selected_solvers",
    "status_message",
]

# The members of optimistix.RESULTS a run can end with, by name; a run's status code is the position here
# (len(STATUSES) for a member not listed).
STATUSES = (
    "successful",
    "nonlinear_max_steps_reached",
    "nonlinear_divergence",
    "nonfinite",
    "singular",
    "breakdown",
    "stagnation",
    "conlim",
    "nonfinite_input",
    "max_steps_reached",
)
SUCCESSFUL = STATUSES.index("successful")
MAX_STEPS_REACHED = STATUSES.index("nonlinear_max_steps_reached")


def _optimistix():
    # Function-local on purpose: importing optimistix (and equinox, lineax) costs a warm run ~0.3 s that a cached
    # program does not need (see the module docstring).
    import lineax
    import optimistix

    return optimistix, lineax


class RunOutput(NamedTuple):
    """One solver run from one start (traced; batched over starts under vmap).

    Attributes:
        theta: the end point, shape (n,).
        status: the status code (an index into :data:`STATUSES`).
        steps: the number of steps taken.
        cost: 1/2 |r|^2 at the end.
        residuals: r at the end, shape (n_data,).
        jacobian: dr/dtheta at the end, shape (n_data, n).
    """

    theta: Float[Array, " n"]
    status: Int[Array, ""]
    steps: Int[Array, ""]
    cost: Float[Array, ""]
    residuals: Float[Array, " n_data"]
    jacobian: Float[Array, "n_data n"]


def _bordered(fit: FitOptions, layout: BorderedLayout | None):
    """The bordered linear solver where the problem has per-wavelength blocks and ``fit.linear_solver`` allows it,
    else None."""
    if layout is None or fit.linear_solver == "dense":
        return None
    return make_bordered_solver(layout)


def _levenberg_marquardt(fit: FitOptions, layout: BorderedLayout | None = None):
    optx, _ = _optimistix()
    bordered = _bordered(fit, layout)
    if bordered is None:  # optimistix's default: QR of the damped operator
        return optx.LevenbergMarquardt(rtol=fit.rtol, atol=fit.atol)
    return optx.LevenbergMarquardt(rtol=fit.rtol, atol=fit.atol, linear_solver=bordered)


def _dogleg(fit: FitOptions, layout: BorderedLayout | None = None):
    optx, lx = _optimistix()
    # The undamped dogleg sub-problem is rank-deficient where the data do not fix a direction: SVD handles it, and
    # so do the bordered solver's pseudo-inverses.
    bordered = _bordered(fit, layout)
    return optx.Dogleg(rtol=fit.rtol, atol=fit.atol, linear_solver=lx.SVD() if bordered is None else bordered)


def _status_code(result) -> Int[Array, ""]:
    """The position of an optimistix result in :data:`STATUSES` (an integer array: it leaves the program)."""
    optx, _ = _optimistix()
    code = jnp.asarray(len(STATUSES))
    for i in reversed(range(len(STATUSES))):
        code = jnp.where(result == getattr(optx.RESULTS, STATUSES[i]), i, code)
    return code


@dataclasses.dataclass(frozen=True)
class Solver:
    """One least-squares solver of the fit.

    Attributes:
        key: its value of ``fit.solver``.
        name: the name reported in fit.json (optimistix's class name).
        build: (fit options, the problem's bordered layout or None) -> the optimistix solver.
    """

    key: str
    name: str
    build: Callable[[FitOptions, BorderedLayout | None], Any]

    def run(self, fn: Callable, theta0, args, fit: FitOptions, layout: BorderedLayout | None = None) -> RunOutput:
        """Solve min 1/2 |fn(theta, args)|^2 from ``theta0`` with forward-mode Jacobians, never raising.

        Arguments:
            fn: the residual function (theta, args) -> r.
            theta0: the start, shape (n,); args: the data arguments of ``fn``.
            fit: the fit options (tolerances, ``max_steps``, ``linear_solver``).
            layout: the Jacobian's per-wavelength structure (:func:`~naraehon_fit.fit.bordered.bordered_layout`),
                whose linear solves then cost O(wavelengths); None: dense solves.

        Returns:
            The run's end point, status, steps, cost, residuals and Jacobian.
        """
        optx, _ = _optimistix()
        sol = optx.least_squares(
            fn, self.build(fit, layout), theta0, args=args, options={"jac": "fwd"}, max_steps=fit.max_steps, throw=False
        )
        info = sol.state.f_info
        r = info.residual
        return RunOutput(
            sol.value, _status_code(sol.result), sol.stats["num_steps"], 0.5 * jnp.sum(r * r), r, info.jac.as_matrix()
        )


SOLVERS = {
    s.key: s for s in (Solver("lm", "LevenbergMarquardt", _levenberg_marquardt), Solver("dogleg", "Dogleg", _dogleg))
}


def selected_solvers(fit: FitOptions) -> tuple[Solver, ...]:
    """The solvers ``fit.solver`` selects, in the order they run (``both``: every registered solver)."""
    return tuple(SOLVERS.values()) if fit.solver == "both" else (SOLVERS[fit.solver],)


def status_message(code: int) -> str:
    """optimistix's message (its first line) for a status code; ``successful`` for success."""
    if not 0 <= code < len(STATUSES):
        return f"result code {int(code)}"
    optx, _ = _optimistix()
    msg = optx.RESULTS[getattr(optx.RESULTS, STATUSES[code])]
    return msg.split("\n")[0] if msg else "successful"
