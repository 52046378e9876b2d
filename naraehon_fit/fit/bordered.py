"""Least squares through the fit's structure: per-wavelength blocks bordered by a few shared parameters.

The spectrum at lambda depends on the spectral values at lambda only. Where a spectral block has one value per
wavelength (``spectral_basis: grid``, ``scattering_basis: grid``), the Jacobian J of the residuals, whose rows are
(spectrum m, wavelength l) flattened m-major, splits into

* the *local* columns: k = 1 or 2 per wavelength (logit alpha'(l), log sigma_s'(l)), non-zero on the rows of their
  own wavelength only;
* the *border* columns: the p shared parameters (eta, m_ref, beta, the law's exponent, instrument scales and the
  coefficients of a spectral block on a B-spline basis), dense.

A QR factorisation follows that structure (:func:`factor`): a QR of each wavelength's local columns L_l, stacked
over the damping rows of its local parameters where there are any, rotates that wavelength's rows into k rows

    [R_l  T_l | c_l]        (R_l upper triangular, k x k)

and n_meas rows that no longer involve the local parameters; those reduced rows of every wavelength, with the
border's damping rows, are one tall least-squares problem in the p border parameters, whose QR gives R_b, c_b. So
J = Q R with R block upper triangular,

    x_bord = R_b^+ c_b,        x_l = R_l^+ (c_l - T_l x_bord),

at a cost O(n_wl n_meas (k + p)^2) instead of the dense O(n_wl^3): linear in wavelengths (issue 19 §2). Unlike the
normal equations (J^T J, whose condition number is the square of J's), the factorisation keeps J's conditioning:
on the gunjo series the sigma_s' coefficients are fixed only along directions with singular values 1e-11 of the
largest, which Dogleg's Gauss--Newton step must resolve as optimistix's dense SVD does. Rank deficiency is handled by a
pseudo-inverse (SVD) of the p x p border triangle and by back substitution through the k x k local triangles that
leaves a direction alone where its pivot is small, both cut at ``rcond`` times the largest diagonal entry (as
lineax's SVD); a local column that vanishes (a saturated alpha') is dropped before the factorisation, its value left
unchanged by the step.

The blocks come from k + p products of the Jacobian with tangent vectors (column colouring: a tangent of ones over a
local block gives all its columns at once), so the Jacobian never needs to be dense. :func:`make_bordered_solver` is
this as a lineax solver, for optimistix's Levenberg--Marquardt (whose damped operator is J stacked over a diagonal)
and Dogleg (J alone); :func:`lstsq` serves the global search's short solves
(:mod:`naraehon_fit.fit.global_search`); :func:`compress` gives the square R with J's singular values for the
stationarity test (:func:`naraehon_fit.fit.solve.gauss_newton_decrease`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.fit.problem import FitProblem

__all__ = [
    "BorderedLayout",
    "Factor",
    "back_substitute",
    "bordered_layout",
    "bordered_pieces",
    "compress",
    "factor",
    "lstsq",
    "make_bordered_solver",
    "pieces_of_dense",
]


@dataclasses.dataclass(frozen=True)
class BorderedLayout:
    """Where the per-wavelength (local) and shared (border) parameters sit in theta (static).

    Attributes:
        n_meas: number of spectra (rows are (spectrum, wavelength), spectrum-major).
        n_wl: number of wavelengths.
        local: the start in theta of each local block (one value per wavelength from there), k = len(local).
        border: the indices in theta of the border parameters, p = len(border).
    """

    n_meas: int
    n_wl: int
    local: tuple[int, ...]
    border: tuple[int, ...]

    @property
    def size(self) -> int:
        """The length of theta."""
        return len(self.local) * self.n_wl + len(self.border)

    def local_index(self) -> np.ndarray:
        """theta's index of local slot s at wavelength l, shape (n_wl, k)."""
        return np.stack([np.arange(self.n_wl) + s for s in self.local], axis=1)

    def colouring(self, dtype) -> Float[Array, "k_plus_p n"]:
        """The probing tangents: ones over each local block, then a unit vector per border parameter."""
        t = np.zeros((len(self.local) + len(self.border), self.size))
        for s, start in enumerate(self.local):
            t[s, start : start + self.n_wl] = 1.0
        for j, idx in enumerate(self.border):
            t[len(self.local) + j, idx] = 1.0
        return jnp.asarray(t, dtype)


def bordered_layout(problem: FitProblem) -> BorderedLayout | None:
    """The structure of ``problem``'s Jacobian, or None where no spectral block is per wavelength (then theta is
    short, a dense solve is cheap and the local/border split would gain nothing)."""
    param = problem.param
    n_wl = problem.wavelength_nm.size
    if problem.n_data != len(problem.measurements) * n_wl:
        return None
    local = []
    for block, basis in (("logit_albedo", param.basis), ("log_sigma_s", param.basis_s)):
        if basis is None:
            local.append(param.slices[block].start)
    if not local:
        return None
    in_local = np.zeros(param.size, bool)
    for start in local:
        in_local[start : start + n_wl] = True
    border = tuple(int(i) for i in np.flatnonzero(~in_local))
    return BorderedLayout(len(problem.measurements), n_wl, tuple(local), border)


def bordered_pieces(layout: BorderedLayout, probes: Float[Array, "k_plus_p n_data"]):
    """(local columns (n_meas, n_wl, k), border columns (n_meas, n_wl, p)) from the Jacobian's products with
    :meth:`BorderedLayout.colouring`, each probe a row of ``probes``."""
    k = len(layout.local)
    shaped = jnp.reshape(probes, (probes.shape[0], layout.n_meas, layout.n_wl))
    return jnp.moveaxis(shaped[:k], 0, -1), jnp.moveaxis(shaped[k:], 0, -1)


class Factor(NamedTuple):
    """The bordered QR factor of J (stacked over its damping rows), with the rotated right-hand side.

    Attributes:
        r_loc: R_l, (n_wl, k, k), upper triangular; t: T_l, (n_wl, k, p); c_loc: c_l, (n_wl, k);
        r_bord: R_b, (p, p), upper triangular; c_bord: c_b, (p,).
    """

    r_loc: Float[Array, "n_wl k k"]
    t: Float[Array, "n_wl k p"]
    c_loc: Float[Array, "n_wl k"]
    r_bord: Float[Array, "p p"]
    c_bord: Float[Array, " p"]


def _cut(loc, bord, rcond: float | None):
    """The absolute cut-off of a column norm or a singular value: ``rcond`` (default: machine epsilon times the
    larger dimension, as lineax's SVD) times the largest column norm of J."""
    n_meas, n_wl, k = loc.shape
    p = bord.shape[-1]
    rc = float(jnp.finfo(loc.dtype).eps) * max(n_meas * n_wl, n_wl * k + p) if rcond is None else rcond
    largest = jnp.sqrt(jnp.max(jnp.sum(loc * loc, axis=0)))
    if p:
        largest = jnp.maximum(largest, jnp.sqrt(jnp.max(jnp.sum(bord * bord, axis=(0, 1)))))
    return rc * largest


def factor(loc, bord, r, damping=None, rcond: float | None = None) -> Factor:
    """The bordered QR of min |J x - r|^2 + |D x - v|^2 (the module docstring).

    Arguments:
        loc, bord: J's local (n_meas, n_wl, k) and border (n_meas, n_wl, p) columns; r: (n_meas * n_wl,).
        damping: None, or ((D_loc (n_wl, k), D_bord (p,)), (v_loc (n_wl, k), v_bord (p,))): a diagonal D and its
            right-hand side v.
        rcond: the relative cut-off below which a local column counts as zero (:func:`_cut`).
    """
    n_meas, n_wl, k = loc.shape
    p = bord.shape[-1]
    dt = loc.dtype
    lo = jnp.moveaxis(loc, 0, 1)  # (n_wl, n_meas, k)
    dead = jnp.sqrt(jnp.sum(lo * lo, axis=1)) <= _cut(loc, bord, rcond)  # (n_wl, k): a vanishing local column
    lo = jnp.where(dead[:, None, :], 0.0, lo)
    rest = jnp.concatenate([jnp.moveaxis(bord, 0, 1), jnp.reshape(r, (n_meas, n_wl)).T[:, :, None]], axis=2)
    d_loc = v_loc = jnp.zeros((n_wl, k), dt)
    bord_rows = []  # the border's damping rows [diag(D_bord) | v_bord]
    if damping is not None:
        (d_loc, d_bord), (v_loc, v_bord) = damping
        bord_rows.append(jnp.concatenate([jnp.diag(d_bord), v_bord[:, None]], axis=1))
    # k more rows per wavelength: the local damping, or a unit row for a dead column (its step is then 0)
    lo = jnp.concatenate([lo, jax.vmap(jnp.diag)(jnp.where(dead, 1.0, d_loc))], axis=1)
    extra = jnp.concatenate([jnp.zeros((n_wl, k, p), dt), jnp.where(dead, 0.0, v_loc)[:, :, None]], axis=2)
    rest = jnp.concatenate([rest, extra], axis=1)
    r_l, rot = _householder(lo, rest)  # R_l and Q_l^T [B_l | r_l], (n_wl, n_meas + k, p + 1)
    reduced = [jnp.reshape(rot[:, k:], (-1, p + 1)), jnp.zeros((p + 1, p + 1), dt), *bord_rows]  # >= p + 1 rows
    r_b = jnp.linalg.qr(jnp.concatenate(reduced), mode="r")
    return Factor(r_l[:, :k], rot[:, :k, :p], rot[:, :k, p], r_b[:p, :p], r_b[:p, p])


def _householder(lo, rest):
    """The QR of each wavelength's few local columns, applied to the rest of its rows: (R_l (n_wl, k, k), Q_l^T
    rest (n_wl, m, c)) for lo (n_wl, m, k), rest (n_wl, m, c), m >= k. k Householder reflections, each vectorised
    over the wavelengths (a batch of LAPACK QRs of 10 x 1 matrices costs more in calls than in arithmetic)."""
    k = lo.shape[2]
    both = jnp.concatenate([lo, rest], axis=2)
    for j in range(k):
        x = both[:, j:, j]
        norm = jnp.sqrt(jnp.sum(x * x, axis=1))
        alpha = -jnp.where(x[:, 0] < 0, -1.0, 1.0) * norm  # the sign that avoids cancellation
        u = x.at[:, 0].add(-alpha)
        uu = jnp.sum(u * u, axis=1)
        beta = jnp.where(uu > 0, 2.0 / jnp.where(uu > 0, uu, 1.0), 0.0)  # a zero column: no reflection
        sub = both[:, j:, j:]
        sub = sub - (beta[:, None, None] * u[:, :, None]) * jnp.einsum("lm,lmc->lc", u, sub)[:, None, :]
        both = both.at[:, j:, j:].set(sub)
    r_l = jnp.triu(both[:, :k, :k])
    return r_l, both[:, :, k:]


def _triangular_solve(r, c, cut):
    """x with R x = c for small upper-triangular R (n_wl, k, k), by back substitution; a pivot at or below ``cut``
    gives x_i = 0 (that direction is left alone)."""
    k = r.shape[-1]
    x = jnp.zeros_like(c)
    for i in reversed(range(k)):
        piv = r[:, i, i]
        ok = jnp.abs(piv) > cut
        rhs = c[:, i] - jnp.sum(r[:, i, i + 1 :] * x[:, i + 1 :], axis=1)
        x = x.at[:, i].set(jnp.where(ok, rhs / jnp.where(ok, piv, 1.0), 0.0))
    return x


def _pinv(m, cut):
    """Pseudo-inverse (batched over leading axes), singular values at or below ``cut`` counted as zero."""
    u, sv, vt = jnp.linalg.svd(m, full_matrices=False)
    inv = jnp.where(sv > cut, 1.0 / jnp.where(sv > cut, sv, 1.0), 0.0)
    return jnp.einsum("...ji,...j,...kj->...ik", vt, inv, u)


def back_substitute(f: Factor, rcond: float | None = None) -> tuple[Array, Array]:
    """(x_loc (n_wl, k), x_bord (p,)) from the factor: x_bord = R_b^+ c_b (SVD), x_l = R_l^{-1} (c_l - T_l x_bord)
    (back substitution), singular values and pivots cut at ``rcond`` (default as :func:`_cut`) times the largest
    diagonal entry of the triangles."""
    n_wl, k, p = f.t.shape
    rc = float(jnp.finfo(f.t.dtype).eps) * max(n_wl * k + p, 1) if rcond is None else rcond
    scale = jnp.max(jnp.abs(jnp.diagonal(f.r_loc, axis1=1, axis2=2)))
    if p:
        scale = jnp.maximum(scale, jnp.max(jnp.abs(jnp.diag(f.r_bord))))
    x_b = _pinv(f.r_bord, rc * scale) @ f.c_bord if p else f.c_bord
    x_l = _triangular_solve(f.r_loc, f.c_loc - jnp.einsum("lip,p->li", f.t, x_b), rc * scale)
    return x_l, x_b


def lstsq(layout: BorderedLayout, loc, bord, r, d=None, v=None) -> Float[Array, " n"]:
    """x minimising |J x - r|^2 + |diag(d) x - v|^2 (d, v of theta's length, or None), J given by its local and
    border columns (:func:`bordered_pieces`), through :func:`factor` and :func:`back_substitute`."""
    damping = None
    if d is not None:
        v = jnp.zeros_like(d) if v is None else v
        damping = (_split_diag(layout, d), _split_diag(layout, v))
    return _assemble(layout, *back_substitute(factor(loc, bord, r, damping)), r.dtype)


def _assemble(layout: BorderedLayout, x_loc, x_bord, dtype) -> Float[Array, " n"]:
    x = jnp.zeros((layout.size,), dtype)
    x = x.at[jnp.asarray(layout.local_index())].set(x_loc)
    return x.at[jnp.asarray(layout.border, dtype=int)].set(x_bord)


def _split_diag(layout: BorderedLayout, d) -> tuple[Array, Array]:
    """A diagonal (n,) as its local (n_wl, k) and border (p,) parts."""
    return d[jnp.asarray(layout.local_index())], d[jnp.asarray(layout.border, dtype=int)]


def pieces_of_dense(layout: BorderedLayout, jac: Float[Array, "n_data n"]):
    """(local columns (n_meas, n_wl, k), border columns (n_meas, n_wl, p)) read off a dense Jacobian."""
    rows = jnp.reshape(jac, (layout.n_meas, layout.n_wl, layout.size))
    idx = jnp.asarray(layout.local_index())  # (n_wl, k)
    loc = jnp.take_along_axis(rows, jnp.broadcast_to(idx[None], (layout.n_meas, *idx.shape)), axis=2)
    return loc, rows[:, :, jnp.asarray(layout.border, dtype=int)]


def compress(layout: BorderedLayout, loc, bord, r) -> tuple[Float[Array, "n n"], Float[Array, " n"]]:
    """(R, c) with J = Q R and c = Q^T r on J's range, from the bordered columns: a QR of each wavelength's local
    columns, the border rows it leaves reduced by one more QR. R (n, n) has J's singular values and right singular
    vectors, and U_R^T c = U_J^T r, so whatever depends on J and r only through those (the Gauss--Newton decrease,
    a covariance) can be computed from the square R: O(n_wl n_meas (k + p)^2) for the compression, instead of an
    SVD of the tall (n_data, n) J. Rows of theta in R are ordered as in theta.

    Arguments:
        layout: the structure; loc, bord: the local and border columns (:func:`bordered_pieces`,
            :func:`pieces_of_dense`); r: the residuals (n_data,).
    """
    n_meas, n_wl, k = loc.shape
    p = bord.shape[-1]
    if n_meas < k:
        raise ValueError(f"compress: needs at least {k} spectra (k values per wavelength), got {n_meas}")
    # the plain QR, no column dropped: a vanishing column keeps its zero singular value
    rest = jnp.concatenate([jnp.moveaxis(bord, 0, 1), jnp.reshape(r, (n_meas, n_wl)).T[:, :, None]], axis=2)
    r_loc, rot = _householder(jnp.moveaxis(loc, 0, 1), rest)  # (n_wl, k, k), Q_l^T [B_l | r_l] (n_wl, n_meas, p + 1)
    reduced = jnp.concatenate([jnp.reshape(rot[:, k:], (-1, p + 1)), jnp.zeros((p + 1, p + 1), loc.dtype)])
    r_b = jnp.linalg.qr(reduced, mode="r")  # the reduced rows (zero rows appended: at least p + 1), (p + 1, p + 1)
    big = jnp.zeros((layout.size, layout.size + 1), loc.dtype)
    idx = jnp.asarray(layout.local_index())  # (n_wl, k)
    bidx = jnp.asarray(layout.border, dtype=int)
    cols = jnp.concatenate([idx, jnp.broadcast_to(bidx, (n_wl, p)), jnp.full((n_wl, 1), layout.size)], axis=1)
    top = jnp.concatenate([r_loc, rot[:, :k]], axis=2)  # (n_wl, k, k + p + 1)
    big = big.at[idx[:, :, None], cols[:, None, :]].set(top)
    big = big.at[bidx[:, None], jnp.append(bidx, layout.size)[None, :]].set(r_b[:p])
    return big[:, :-1], big[:, -1]


def make_bordered_solver(layout: BorderedLayout, rcond: float | None = None) -> Any:
    """A lineax linear solver for the fit's bordered Jacobian (least squares, see the module docstring).

    It accepts the operators optimistix's least-squares solvers hand over: the Jacobian J (theta -> residuals,
    Dogleg's Gauss--Newton step) or J stacked over a diagonal D (theta -> (J theta, D theta), Levenberg--Marquardt's
    damped step), and solves min |J x - r|^2 + |D x - v|^2 through the bordered QR (:func:`factor`,
    :func:`back_substitute`). The operator is probed with :meth:`BorderedLayout.colouring`; the diagonal is read off
    the same probes.

    Arguments:
        layout: the problem's structure (:func:`bordered_layout`).
        rcond: the relative cut-off of the pseudo-inverses (default: machine epsilon times the larger dimension).
    """
    return _solver_class()(layout, rcond)


@functools.cache
def _solver_class():
    # lineax and equinox are imported here, when a program is traced: a warm run that calls a cached program
    # imports neither (naraehon_fit.fit.solvers).
    import equinox as eqx
    import lineax as lx

    class BorderedSolver(lx.AbstractLinearSolver):
        layout: BorderedLayout = eqx.field(static=True)
        rcond: float | None = eqx.field(static=True, default=None)

        def init(self, operator, options):
            del options
            dtype = jax.tree_util.tree_leaves(operator.in_structure())[0].dtype
            probes = jax.vmap(operator.mv)(self.layout.colouring(dtype))
            if isinstance(probes, tuple):  # (J t, D t): the damped operator
                jt, dt = probes
                diag = jnp.sum(dt, axis=0)  # each probe's D t: D's entries on the probe's support
            else:
                jt, diag = probes, None
            loc, bord = bordered_pieces(self.layout, jt)
            return loc, bord, diag

        def compute(self, state, vector, options):
            del options
            loc, bord, diag = state
            r, v = vector if isinstance(vector, tuple) else (vector, None)
            if diag is not None:
                # optimistix damps by sqrt(finfo.max) where its step size vanishes: keep the squares within range
                # (the step is ~0 there either way)
                diag = jnp.minimum(diag, jnp.sqrt(jnp.finfo(diag.dtype).max) / (16.0 * self.layout.size))
            damping = None if diag is None else (_split_diag(self.layout, diag), _split_diag(self.layout, v))
            f = factor(loc, bord, r, damping, self.rcond)
            x = _assemble(self.layout, *back_substitute(f, self.rcond), r.dtype)
            ok = jnp.all(jnp.isfinite(x))
            result = lx.RESULTS.where(ok, lx.RESULTS.successful, lx.RESULTS.singular)
            return jnp.where(ok, x, 0.0), result, {}

        def transpose(self, state, options):
            raise NotImplementedError("BorderedSolver: the fit never differentiates through its linear solves")

        def conj(self, state, options):
            return state, options

        def assume_full_rank(self):
            return False

    return BorderedSolver
