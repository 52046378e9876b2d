"""The fit's residuals and their structured Jacobian.

The spectrum at lambda depends on the spectral values at lambda only, so the Jacobian's block of the spectral
parameters is diagonal per wavelength (one JVP each for alpha' and sigma_s', times the bases), and only the few
scalars get dense columns. :func:`residual_function` carries that Jacobian in a JVP rule, so that each of
optimistix's linearisations costs one Jacobian.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from naraehon_fit.fit.bordered import bordered_layout
from naraehon_fit.fit.problem import FitProblem

__all__ = ["residual_function", "residuals_and_jacobian", "residuals_and_pieces", "structured_jacobian"]


def residual_function(problem: FitProblem) -> tuple[Callable, Callable, Callable]:
    """The residuals as a function with an explicit Jacobian in its JVP rule.

    optimistix linearises the residual function at several places of its loop; with this rule each
    linearisation is the structured Jacobian (computed once) times the tangent, which keeps both the compiled
    program and the per-step cost to one Jacobian. Where the problem has per-wavelength blocks
    (:func:`~naraehon_fit.fit.bordered.bordered_layout`) the rule keeps the Jacobian in its bordered pieces and
    never forms it dense: a product with a tangent then costs O(n_data (k + p)), not O(n_data n).

    Arguments:
        problem: the prepared problem.

    Returns:
        ``(residuals, plain, jacobian)``, each a function of ``(theta, y, w)``: the residuals with the JVP rule,
        the same without it, and the dense Jacobian (n_data, n).
    """

    def plain(theta, y, w):
        return problem.residuals(theta, y, w)

    @jax.custom_jvp
    def residuals(theta, y, w):
        return plain(theta, y, w)

    jacobian = structured_jacobian(problem)
    linearised = _linearised(problem, jacobian)

    @residuals.defjvp
    def _jvp(primals, tangents):
        theta, y, w = primals
        d_theta, d_y, d_w = tangents
        r, jvp_theta = linearised(theta, y, w)
        pred_minus_y = r / jnp.ravel(w)
        return r, jvp_theta(d_theta) - jnp.ravel(d_y * w) + pred_minus_y * jnp.ravel(d_w)

    return residuals, plain, jacobian


def _linearised(problem: FitProblem, jacobian: Callable) -> Callable:
    """``(theta, y, w) -> (r, d_theta -> J d_theta)``: through the bordered pieces where the problem has them, else
    the dense Jacobian."""
    layout = bordered_layout(problem)
    if layout is None:

        def dense(theta, y, w):
            jac = jacobian(theta, y, w)
            return problem.residuals(theta, y, w), lambda d: jac @ d

        return dense
    pieces = residuals_and_pieces(problem)
    local_index = jnp.asarray(layout.local_index())
    border = jnp.asarray(layout.border, dtype=int)

    def bordered(theta, y, w):
        r, loc, bord = pieces(theta, y, w)

        def jvp(d):
            return (jnp.sum(loc * d[local_index][None], axis=-1) + bord @ d[border]).ravel()

        return r, jvp

    return bordered


def _batched_jvp(problem: FitProblem, dense: bool) -> tuple[Callable, np.ndarray]:
    """``(r, dp)(theta, y, w)``: the weighted residuals (n_meas, n_wl) and their derivatives along 2 + n_rest
    tangents (ones in logit alpha'(lambda), ones in log sigma_s'(lambda), a unit vector per later parameter), one
    ``jax.vmap`` of ``jax.jvp`` with the model's primal evaluated once; and the indices of those later parameters
    (the scalars and scales, or none with ``dense=False``)."""
    param = problem.param
    n_wl = problem.wavelength_nm.size
    sa, st = param.slices["logit_albedo"], param.slices["log_sigma_s"]
    assert sa.start == 0 and st.start == sa.stop, "theta layout: spectral blocks first"
    rest = np.arange(st.stop, param.size if dense else st.stop)
    n_dir = 2 + rest.size
    t_a = np.zeros((n_dir, n_wl))
    t_a[0] = 1.0
    t_s = np.zeros((n_dir, n_wl))
    t_s[1] = 1.0
    t_u = np.zeros((n_dir, rest.size))
    t_u[2:] = np.eye(rest.size)

    def both(theta, y, w):
        dt = theta.dtype
        spec = param.spectral_values(theta)
        idx = jnp.asarray(rest, dtype=int)

        def pred(a_wl, s_wl, u):
            return problem.predict_all(theta.at[idx].set(u), (a_wl, s_wl))

        def jvp(ta, ts, tu):
            return jax.jvp(pred, (spec[0], spec[1], theta[idx]), (ta, ts, tu))

        p, dp = jax.vmap(jvp, out_axes=(None, 0))(jnp.asarray(t_a, dt), jnp.asarray(t_s, dt), jnp.asarray(t_u, dt))
        w2 = jnp.reshape(w, p.shape)
        return (p - y) * w2, dp * w2[None]

    return both, rest


def residuals_and_jacobian(problem: FitProblem, dense: bool = True) -> Callable:
    """The weighted residuals and their Jacobian in one batched JVP, with their structure used.

    The spectrum at lambda depends on the spectral values at lambda only, so a tangent of ones in the
    per-wavelength logit alpha' (or log sigma_s') gives the whole diagonal of that block; the few scalars get a
    unit tangent each. All 2 + n_scalar tangents go through one ``jax.vmap`` of ``jax.jvp`` (the model's primal
    evaluated once), and the block columns are multiplied by the B-spline bases where there are any.

    Arguments:
        problem: the prepared problem.
        dense: include the columns of the parameters after the spectral blocks (scalars, scales); False gives
            the spectral blocks' columns only.

    Returns:
        ``both(theta, y, w) -> (r, jac)``: r = (model - y) w flattened (n_data,), jac (n_data, n) (or the
        spectral blocks' columns only).
    """
    param = problem.param
    n_wl = problem.wavelength_nm.size
    jvps, rest = _batched_jvp(problem, dense)

    def both(theta, y, w):
        dt = theta.dtype
        r, dp = jvps(theta, y, w)
        eye = jnp.eye(n_wl, dtype=dt)
        ja = (dp[0][:, :, None] * eye[None]).reshape(-1, n_wl)
        js = (dp[1][:, :, None] * eye[None]).reshape(-1, n_wl)
        if param.basis is not None:
            ja = ja @ jnp.asarray(param.basis, dt)
        if param.basis_s is not None:
            js = js @ jnp.asarray(param.basis_s, dt)
        cols = [ja, js]  # theta is laid out [logit_albedo, log_sigma_s, scalars..., scales...]
        if rest.size:
            cols.append(jnp.reshape(dp[2:], (rest.size, -1)).T)
        return r.ravel(), jnp.concatenate(cols, axis=1)

    return both


def residuals_and_pieces(problem: FitProblem) -> Callable:
    """The weighted residuals and their Jacobian in the bordered form of :mod:`naraehon_fit.fit.bordered`, from
    the same batched JVP as :func:`residuals_and_jacobian`, never dense.

    Returns:
        ``both(theta, y, w) -> (r, loc, bord)``: r (n_data,); the local columns (n_meas, n_wl, k) of the
        per-wavelength blocks (logit alpha' then log sigma_s', those without a basis); the border columns
        (n_meas, n_wl, p) in theta's order (the B-spline coefficients of a block with a basis, then the scalars
        and scales).
    """
    param = problem.param
    jvps, rest = _batched_jvp(problem, True)

    def both(theta, y, w):
        dt = theta.dtype
        r, dp = jvps(theta, y, w)
        loc, bord = [], []
        for i, basis in enumerate((param.basis, param.basis_s)):
            if basis is None:
                loc.append(dp[i][..., None])
            else:
                bord.append(dp[i][..., None] * jnp.asarray(basis, dt)[None])
        bord += [jnp.moveaxis(dp[2:], 0, -1)] if rest.size else []
        shape = dp.shape[1:]
        bord_cols = jnp.concatenate(bord, axis=-1) if bord else jnp.zeros((*shape, 0), dt)
        return r.ravel(), jnp.concatenate(loc, axis=-1), bord_cols

    return both


def structured_jacobian(problem: FitProblem, dense: bool = True) -> Callable:
    """The Jacobian of the weighted residuals with their structure used: the spectrum at lambda depends on the
    spectral values at lambda only, so their block is diagonal per wavelength (one JVP each for alpha' and
    sigma_s'), and only the few scalar parameters get a dense column (jax.jacfwd). ``dense=False``: the spectral
    blocks' columns only. The full solve keeps this form (the one its BENCHMARKS.md "fit" trajectories were measured
    with); the global search uses :func:`residuals_and_jacobian`, the same Jacobian in one batched JVP."""
    param = problem.param
    n_wl = problem.wavelength_nm.size
    sa, st = param.slices["logit_albedo"], param.slices["log_sigma_s"]
    assert sa.start == 0 and st.start == sa.stop, "theta layout: spectral blocks first"
    rest = np.arange(st.stop, param.size if dense else st.stop)

    def jacobian(theta, y, w):
        spec = param.spectral_values(theta)
        wflat = jnp.reshape(w, (-1, n_wl))

        def pred_spec(a_wl, t_wl):
            return problem.predict_all(theta, (a_wl, t_wl)) * wflat

        ones = jnp.ones_like(spec[0])
        zeros = jnp.zeros_like(spec[0])
        _, da = jax.jvp(pred_spec, spec, (ones, zeros))
        _, dt = jax.jvp(pred_spec, spec, (zeros, ones))
        eye = jnp.eye(n_wl, dtype=theta.dtype)
        ja = (da[:, :, None] * eye[None]).reshape(-1, n_wl)
        jt = (dt[:, :, None] * eye[None]).reshape(-1, n_wl)
        if param.basis is not None:
            ja = ja @ jnp.asarray(param.basis, theta.dtype)
        if param.basis_s is not None:
            jt = jt @ jnp.asarray(param.basis_s, theta.dtype)
        cols = [ja, jt]  # theta is laid out [logit_albedo, log_sigma_s, scalars..., scales...]
        if rest.size:

            def pred_rest(u):
                th = theta.at[jnp.asarray(rest)].set(u)
                return (problem.predict_all(th, spec) * wflat).ravel()

            cols.append(jax.jacfwd(pred_rest)(theta[jnp.asarray(rest)]))
        return jnp.concatenate(cols, axis=1)

    return jacobian
