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

from naraehon_fit.fit.problem import FitProblem

__all__ = ["residual_function", "structured_jacobian"]


def residual_function(problem: FitProblem) -> tuple[Callable, Callable, Callable]:
    """The residuals as a function with an explicit Jacobian in its JVP rule.

    optimistix linearises the residual function at several places of its loop; with this rule each
    linearisation is the structured Jacobian (computed once) times the tangent, which keeps both the compiled
    program and the per-step cost to one Jacobian.

    Arguments:
        problem: the prepared problem.

    Returns:
        ``(residuals, plain, jacobian)``, each a function of ``(theta, y, w)``: the residuals with the JVP rule,
        the same without it, and the Jacobian (n_data, n).
    """

    def plain(theta, y, w):
        return problem.residuals(theta, y, w)

    @jax.custom_jvp
    def residuals(theta, y, w):
        return plain(theta, y, w)

    jacobian = structured_jacobian(problem)

    @residuals.defjvp
    def _jvp(primals, tangents):
        theta, y, w = primals
        d_theta, d_y, d_w = tangents
        jac = jacobian(theta, y, w)
        r = plain(theta, y, w)
        pred_minus_y = r / jnp.ravel(w)
        return r, jac @ d_theta - jnp.ravel(d_y * w) + pred_minus_y * jnp.ravel(d_w)

    return residuals, plain, jacobian


def structured_jacobian(problem: FitProblem, dense: bool = True) -> Callable:
    """The Jacobian of the weighted residuals with their structure used: the spectrum at lambda depends on the
    spectral values at lambda only, so their block is diagonal per wavelength (one JVP each for alpha' and
    sigma_s'), and only the few scalar parameters get a dense column (jax.jacfwd). ``dense=False``: the columns
    of the spectral blocks only (the profile solve of :mod:`naraehon_fit.fit.global_search`)."""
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
