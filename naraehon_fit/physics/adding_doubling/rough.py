# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""The rough boundary (Torrance--Sparrow/Beckmann, Eqs. 5-8) as flux operators on the solver's quadrature.

Outside directions are carried, as for the smooth boundary (:mod:`.boundary`), by the cone node of their
conjugate inside direction (Snell: 1 - mu_o^2 = eta^2 (1 - mu^2)), whose outside flux measure is
mu_o dmu_o = eta^2 mu dmu. Each regular node j owns the bin of its quadrature piece between the cumulative sums of
the weights (it contains the node); the kernels of :mod:`.kernels` are averaged over pairs of bins with
``n_sub`` Gauss--Legendre points per bin,

.. math:: K_{ij} = \frac{2\pi}{w_j\mu_j}\int_{\mathrm{bin}\,i}\int_{\mathrm{bin}\,j}
          \bar f(\mu, \mu')\,\mu\,\mu'\,d\mu\,d\mu',

the flux into bin i from unit flux spread over bin j, so that K_ij w_j mu_j = K_ji w_i mu_i (reciprocity) for a
reciprocal kernel. A zero-weight node (the probe: the refracted incidence) has an empty bin (nothing is scattered
into it) and a point column (a collimated beam). The lobe on the diagonal (within a bin) is not resolved by a
point rule as m -> 0; the operators are therefore closed by their energy budget, which is exact:

* from outside, a column j reflects R(mu_o) and transmits T(mu_o): for the model's boundary ("eq3")
  R = 1 - rho_dt and T = rho_dt of Eq. (3) (:func:`~naraehon_fit.physics.rho_dt.rho_dt`: shadowed light counts
  as transmitted, as in the dipole model); for the lossy variants the microfacet BSDF's own budget
  (:func:`.energy.boundary_budget`). Transmission T_down = K_t diag(q), q = T / sum(K_t): the BTDF's shape,
  its integral set to the budget;
* from inside, the transmission is its reciprocal, T_up[j, i] = T_down[i, j] w_j mu_j / (w_i mu_i), t_in its
  column sums; the reflection is R_in = D K_r D, D the diagonal for which every column sums to its budget
  (1 - t_in for "eq3": lossless; 1 - t_in - (1 - R - T) for the lossy variants, R and T the BSDF's own, so that
  each direction loses what the BSDF loses), found by a symmetric Sinkhorn
  scaling: reciprocal (R_in[i, j] w_j mu_j symmetric) and non-negative.

As m -> 0 the lobes shrink into the diagonal bins and the operators tend to the smooth boundary's diag(F),
diag(1 - F). The beam's column is blended to the smooth refraction below m = M_SMOOTH (its point column is not
resolved by the bins there).
"""

from __future__ import annotations

import functools
from typing import Literal, NamedTuple, cast

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from naraehon_fit.physics.adding_doubling.boundary import Interface
from naraehon_fit.physics.adding_doubling.energy import boundary_budget
from naraehon_fit.physics.adding_doubling.kernels import Shadowing, reflection_kernel, transmission_kernel
from naraehon_fit.physics.adding_doubling.quadrature import SlabQuadrature
from naraehon_fit.physics.rho_dt import rho_dt

__all__ = ["M_SMOOTH", "N_SUB", "SINKHORN_STEPS", "BoundaryModel", "RoughBoundary", "outside_cosine", "rough_boundary"]

#: The rough boundary's variants (:func:`rough_boundary`): the model's (Eq. 3 budget, V-cavity), the lossy
#: V-cavity, and Smith's shadowing, lossy (a path tracer's rough dielectric).
BoundaryModel = Literal["eq3", "vcavity", "smith"]
_SHADOWING: dict[str, Shadowing] = {"eq3": "vcavity", "vcavity": "vcavity", "smith": "smith"}

# Gauss-Legendre points per bin for the bin averages of the kernels.
N_SUB = 4
# Fixed-point steps of the symmetric scaling of the inside reflection (converged to ~1e-12 in float64).
SINKHORN_STEPS = 40
# Below M_SMOOTH[0] the beam's column is the smooth refraction, above M_SMOOTH[1] the kernel's (cubic blend).
M_SMOOTH = (0.01, 0.04)


class RoughBoundary(NamedTuple):
    """The two surfaces of a slab under the rough boundary, and its view column.

    Attributes:
        top: outside above, slab below (:class:`~.boundary.Interface`, (k, k) each).
        bottom: slab above, outside below.
        view_bins: flux into each inside bin from a unit beam outside at the view direction (the resolved part).
        view_direct: the rest of that beam's transmitted flux, carried by the refracted view direction.
    """

    top: Interface
    bottom: Interface
    view_bins: Float[Array, " k"]
    view_direct: Float[Array, ""]


@functools.cache
def _gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def outside_cosine(mu: Float[Array, "..."], eta: Float[Array, ""]) -> Float[Array, "..."]:
    """The outside cosine of the conjugate of the inside cosine ``mu`` (Snell), sqrt(1 - eta^2 (1 - mu^2)); 0
    outside the cone (gradient-safe)."""
    arg = 1.0 - eta * eta * (1.0 - mu) * (1.0 + mu)
    ok = arg > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, arg, 1.0)), 0.0)


def _bins(quad: SlabQuadrature, n_sub: int) -> tuple[Array, Array, Array]:
    """(S, W, V): points and weights (k, n_sub) of each node's bin (empty for the probe), and the column weights
    V = W S / (w mu) (a point column for the probe)."""
    n = quad.mu.shape[0] - 1
    half = n // 2
    w = quad.w[:n]
    split = jnp.sum(w[:half])
    edges_lo = jnp.concatenate([jnp.zeros((1,), w.dtype), jnp.cumsum(w[:half])])
    edges_hi = split + jnp.concatenate([jnp.zeros((1,), w.dtype), jnp.cumsum(w[half:])])
    lo = jnp.concatenate([edges_lo[:-1], edges_hi[:-1], quad.mu[-1:]])
    hi = jnp.concatenate([edges_lo[1:], edges_hi[1:], quad.mu[-1:]])
    x, v = _gauss01(n_sub)
    x = jnp.asarray(x, w.dtype)
    v = jnp.asarray(v, w.dtype)
    s = lo[:, None] + (hi - lo)[:, None] * x[None, :]
    wts = (hi - lo)[:, None] * v[None, :]
    regular = quad.w > 0
    wmu = jnp.where(regular, quad.w * quad.mu, 1.0)
    cols = jnp.where(regular[:, None], wts * s / wmu[:, None], jnp.broadcast_to(v, s.shape))
    return s, wts, cols


def _bin_average(kernel: Array, s: Array, wts: Array, cols: Array) -> Array:
    """K_ij = 2 pi sum_kl W_ik S_ik kernel[i, k, j, l] V_jl (module docstring)."""
    return 2.0 * jnp.pi * jnp.einsum("ik,ikjl,jl->ij", wts * s, kernel, cols)


def _close(k: Array, target: Array, rows: Array, cols: Array) -> Array:
    """rows_i offdiag(K)_ij cols_j plus the diagonal that makes column j sum to target_j."""
    eye = jnp.eye(k.shape[0], dtype=k.dtype)
    off = rows[:, None] * (k * (1.0 - eye)) * cols[None, :]
    return off + jnp.diag(target - jnp.sum(off, axis=0))


def _ratio(target: Array, total: Array) -> Array:
    """target / total clipped to [0, 4] (1 where total is 0).

    The quotient is formed only where it lies below the clip (double-where): at a tiny total (a nearly smooth
    boundary, m ~ 1e-3) target / total overflows, and its gradient, inf times the clip's 0, would be NaN."""
    ok = total > 0
    inside = ok & (target <= 4.0 * total)
    quotient = jnp.where(inside, target, 1.0) / jnp.where(inside, total, 1.0)
    return jnp.where(inside, jnp.clip(quotient, 0.0, 4.0), jnp.where(ok, 4.0, 1.0))


def _blend(m: Array) -> Array:
    """0 below M_SMOOTH[0], 1 above M_SMOOTH[1], a cubic smoothstep between."""
    x = jnp.clip((m - M_SMOOTH[0]) / (M_SMOOTH[1] - M_SMOOTH[0]), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _transmission_down(
    quad: SlabQuadrature,
    eta: Array,
    m: Array,
    rho_out: Array,
    bins: tuple[Array, Array, Array],
    alpha: Array,
    shadowing: Shadowing,
) -> Array:
    """T_down (outside column j -> inside row i), closed to rho_dt per column (module docstring)."""
    s, wts, cols = bins
    cone_cols = s > quad.mu_c
    mu_o = outside_cosine(s, eta)
    ker = transmission_kernel(
        s[:, :, None, None], jnp.where(cone_cols, mu_o, 1.0)[None, None], m, eta, shadowing=shadowing
    )
    ker = jnp.where(cone_cols[None, None], ker, 0.0)
    k = _bin_average(ker, s, wts, cols)
    q = _ratio(rho_out, jnp.sum(k, axis=0))
    q = q.at[-1].multiply(alpha)
    return _close(k, rho_out, jnp.ones_like(q), q)


def _transmission_up(
    quad: SlabQuadrature,
    eta: Array,
    m: Array,
    t_down: Array,
    bins: tuple[Array, Array, Array],
    alpha: Array,
    shadowing: Shadowing,
) -> Array:
    """T_up by reciprocity, T_up[j, i] = T_down[i, j] w_j mu_j / (w_i mu_i); the probe's column (an inside beam)
    from the kernel, f_t(t -> o) = f_t(o -> t) / eta^2, closed to the inside transmittance interpolated at it."""
    s, wts, _ = bins
    wmu = quad.w * quad.mu
    regular = quad.w > 0
    inv = jnp.where(regular, 1.0 / jnp.where(regular, wmu, 1.0), 0.0)
    t_up = t_down.T * wmu[:, None] * inv[None, :]
    t_in = jnp.sum(t_up, axis=0)
    n = quad.mu.shape[0] - 1
    t_in_p = jnp.interp(quad.mu[-1], quad.mu[:n], t_in[:n])
    cone = s > quad.mu_c
    ker = transmission_kernel(quad.mu[-1], jnp.where(cone, outside_cosine(s, eta), 1.0), m, eta, shadowing=shadowing)
    col = 2.0 * jnp.pi * jnp.sum(jnp.where(cone, ker, 0.0) * wts * s, axis=1)
    q = alpha * _ratio(t_in_p, jnp.sum(col))
    col = q * col
    col = col.at[-1].add(t_in_p - jnp.sum(col))
    return t_up.at[:, -1].set(col)


def _reflection_inside(
    quad: SlabQuadrature,
    eta: Array,
    m: Array,
    target: Array,
    bins: tuple[Array, Array, Array],
    alpha: Array,
    shadowing: Shadowing,
) -> Array:
    """R_in, symmetric scaling closed to ``target`` per column (module docstring)."""
    s, wts, cols = bins
    ker = reflection_kernel(s[:, :, None, None], s[None, None], m, eta, inside=True, shadowing=shadowing)
    # the probe's column is a point: its points all sit at the probe's cosine (s[-1] = mu_p)
    k = _bin_average(ker, s, wts, cols)
    n = k.shape[0] - 1
    block = k[:n, :n]
    d = _symmetric_scaling(block, target[:n])
    block = d[:, None] * block * d[None, :]
    block = block + jnp.diag(target[:n] - jnp.sum(block, axis=0))
    col = alpha * _ratio(target[-1], jnp.sum(k[:, -1])) * k[:, -1]
    col = col.at[-1].add(target[-1] - jnp.sum(col))
    out = jnp.zeros_like(k).at[:n, :n].set(block)
    return out.at[:, -1].set(col)


def _symmetric_scaling(k: Array, target: Array) -> Array:
    """d > 0 with d_j sum_i d_i k_ij = target_j (k_ij w_j mu_j symmetric, positive diagonal), by SINKHORN_STEPS
    damped fixed-point steps d_j <- sqrt(d_j target_j / sum_i d_i k_ij) from d = 1 (symmetric Sinkhorn-Knopp)."""

    def step(_: int, d: Array) -> Array:
        col = d @ k
        ok = col > 0
        return jnp.sqrt(d * jnp.where(ok, target, 1.0) / jnp.where(ok, col, 1.0))

    return cast(Array, jax.lax.fori_loop(0, SINKHORN_STEPS, step, jnp.ones_like(target)))


def _budget_out(mu_o: Array, m: Array, eta: Array, model: BoundaryModel) -> tuple[Array, Array]:
    """(reflected, transmitted) fractions for light from outside at cosines ``mu_o``."""
    if model == "eq3":
        rho = rho_dt(mu_o, m, eta)
        return 1.0 - rho, rho
    return boundary_budget(mu_o, m, eta, _SHADOWING[model])


def rough_boundary(
    quad: SlabQuadrature,
    eta: Float[Array, ""],
    m: Float[Array, ""],
    mu_view: Float[Array, ""],
    *,
    model: BoundaryModel = "eq3",
    n_sub: int = N_SUB,
) -> RoughBoundary:
    """The rough surfaces of the slab on ``quad`` (its probe: the refracted incidence), index ``eta`` (>= 1),
    Beckmann ``m`` (> 0), and the view column for the outside cosine ``mu_view`` (module docstring).

    ``model``: ``"eq3"``, the V-cavity (Eq. 6) with the energy budget of Eq. (3), shadowed light transmitted
    (the dipole model's boundary); ``"vcavity"``, the same BSDF with shadowed light lost; ``"smith"``, Smith's
    masking-shadowing, shadowed light lost (Mitsuba's ``roughdielectric``); :func:`.energy.boundary_budget`."""
    shadowing = _SHADOWING[model]
    bins = _bins(quad, n_sub)
    alpha = _blend(m)
    cone = quad.cone
    mu_o = jnp.where(cone, outside_cosine(quad.mu, eta), 1.0)
    # one evaluation of the budget for the nodes and the view direction (one trace of rho_dt to compile)
    refl_all, trans_all = _budget_out(jnp.concatenate([mu_o, mu_view[None]]), m, eta, model)
    refl_out = jnp.where(cone, refl_all[:-1], 0.0)
    trans_out = jnp.where(cone, trans_all[:-1], 0.0)
    t_down = _transmission_down(quad, eta, m, trans_out, bins, alpha, shadowing)
    t_up = _transmission_up(quad, eta, m, t_down, bins, alpha, shadowing)
    t_in = jnp.sum(t_up, axis=0)
    if model == "eq3":
        refl_in = 1.0 - t_in
    else:
        # the BSDF's own loss per direction, 1 - R - T, with the transmission that reciprocity gives
        r_b, t_b = boundary_budget(quad.mu, m, 1.0 / eta, shadowing)
        refl_in = jnp.clip(r_b + t_b - t_in, 0.0, 1.0)
    r_in = _reflection_inside(quad, eta, m, refl_in, bins, alpha, shadowing)
    r_out = jnp.diag(refl_out)
    top = Interface(r_down=r_out, t_down=t_down, r_up=r_in, t_up=t_up)
    bottom = Interface(r_down=r_in, t_down=t_up, r_up=r_out, t_up=t_down)
    s, wts, _ = bins
    ker = transmission_kernel(s, mu_view, m, eta, shadowing=shadowing)
    view = 2.0 * jnp.pi * jnp.sum(ker * wts * s, axis=1)
    trans_v = trans_all[-1]
    q = alpha * _ratio(trans_v, jnp.sum(view))
    return RoughBoundary(top=top, bottom=bottom, view_bins=q * view, view_direct=trans_v - q * jnp.sum(view))
