# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
"""The angular quadrature of the adding-doubling solver: nodes and weights in mu = cos(theta) inside the slab.

The hemisphere mu in (0, 1] is split at the cosine of the critical angle, mu_c = sqrt(1 - 1/eta^2), with n/2
Gauss-Legendre nodes on each side (Prahl 1995, section 2.4: the internal radiance is discontinuous at mu_c under
a mismatched boundary, so each piece is smooth). Each piece integrates polynomials of degree n - 1 exactly, so
the Legendre series of the phase function (n terms) is normalised exactly on the discrete sphere and the
discrete transport conserves energy.

One more node of weight 0, the *probe*, sits at the refracted direction of the collimated incidence: nothing is
scattered into it, but its column of every operator is the response to a beam in that direction. Nodes and
weights are affine images of fixed reference nodes, so they are differentiable functions of eta and mu_i.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

__all__ = ["MU_SPLIT_FLOOR", "SlabQuadrature", "gauss_legendre_unit", "refracted_cosine", "slab_quadrature"]

# Lowest split point: for eta -> 1, mu_c -> 0 and the lower piece would collapse onto mu = 0.
MU_SPLIT_FLOOR = 0.1


class SlabQuadrature(NamedTuple):
    """Nodes of the solver, inside the slab.

    Attributes:
        mu: the cosines, shape (n + 1,): n/2 nodes below the split, n/2 above, the probe last.
        w: the weights on [0, 1] (sum 1 over the first n nodes; 0 for the probe).
        cone: True for the nodes that have a direction outside (mu > mu_c), the probe included.
        mu_c: the cosine of the critical angle inside (0 for eta = 1).
    """

    mu: Float[Array, " k"]
    w: Float[Array, " k"]
    cone: Bool[Array, " k"]
    mu_c: Float[Array, ""]


def gauss_legendre_unit(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (numpy, float64), n >= 1."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def refracted_cosine(mu_out: ArrayLike, eta: ArrayLike) -> Float[Array, "..."]:
    """Cosine inside the slab of the direction refracted from cosine ``mu_out`` outside (Snell's law),
    mu_in = sqrt(1 - (1 - mu_out^2) / eta^2)."""
    mu_out = jnp.asarray(mu_out)
    eta = jnp.asarray(eta)
    return jnp.sqrt(1.0 - (1.0 - mu_out * mu_out) / (eta * eta))


def critical_cosine(eta: Float[Array, ""]) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """(mu_c, split): the cosine of the critical angle, sqrt((eta^2 - 1)) / eta, and the split point of the
    quadrature, max(mu_c, MU_SPLIT_FLOOR); gradient-safe at eta = 1 (the square root is not differentiated at 0)."""
    arg = (eta - 1.0) * (eta + 1.0) / (eta * eta)
    floor2 = MU_SPLIT_FLOOR * MU_SPLIT_FLOOR
    above = arg > floor2
    split = jnp.where(above, jnp.sqrt(jnp.where(above, arg, 1.0)), MU_SPLIT_FLOOR)
    positive = arg > 0
    mu_c = jnp.where(positive, jnp.sqrt(jnp.where(positive, arg, 1.0)), 0.0)
    return mu_c, split.astype(eta.dtype)


def slab_quadrature(n_quad: int, eta: Float[Array, ""], mu_i: Float[Array, ""]) -> SlabQuadrature:
    """The quadrature for ``n_quad`` (even) nodes on (0, 1] and the probe at the refracted incidence.

    Arguments:
        n_quad: number of nodes on the hemisphere (static, even, >= 4).
        eta: relative refractive index of the slab (inside over outside), >= 1 (scalar array).
        mu_i: cosine of the collimated incidence outside, in (0, 1] (scalar array).

    Returns:
        The :class:`SlabQuadrature`, in the dtype of ``eta``.
    """
    dtype = eta.dtype
    x, w = gauss_legendre_unit(n_quad // 2)
    x = jnp.asarray(x, dtype=dtype)
    w = jnp.asarray(w, dtype=dtype)
    mu_c, split = critical_cosine(eta)
    lower = split * x
    upper = split + (1.0 - split) * x
    probe = refracted_cosine(mu_i, eta)
    mu = jnp.concatenate([lower, upper, probe[None]])
    weights = jnp.concatenate([split * w, (1.0 - split) * w, jnp.zeros((1,), dtype=dtype)])
    cone = mu > jax.lax.stop_gradient(mu_c)
    return SlabQuadrature(mu=mu, w=weights, cone=cone, mu_c=mu_c)
