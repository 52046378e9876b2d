"""Grain number to grain size (Table 1 of the paper, read from package data) and the grain laws of section 4-3."""

from __future__ import annotations

import functools
import json
from importlib import resources
from types import MappingProxyType

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from naraehon_fit.physics.domain import check_range

__all__ = ["grain_size_table", "grain_size_um", "darkening_factor", "roughness_from_grain"]


@functools.lru_cache(maxsize=1)
def grain_size_table() -> MappingProxyType:
    """Table 1: grain number -> mean particle size in µm (read-only mapping)."""
    raw = json.loads(resources.files("naraehon_fit").joinpath("data/grain_sizes.json").read_text())
    return MappingProxyType({int(k): float(v) for k, v in raw["mean_size_um"].items()})


def grain_size_um(grain: int | None = None, grain_size_um: float | None = None) -> float:
    """The mean grain size in µm for a grain number, or the explicitly given size.

    An explicit ``grain_size_um`` always wins (a measured size beats the table). A grain number that Table 1
    does not list (e.g. #5 and #6, measured in the paper without a size) is an error asking for
    ``grain_size_um``.
    """
    if grain_size_um is not None:
        check_range("grain_size_um", grain_size_um, 0.0, float("inf"), lo_open=True, hi_open=True, unit="um")
        return float(grain_size_um)
    if grain is None:
        raise ValueError("give a grain number or grain_size_um (µm)")
    table = grain_size_table()
    if int(grain) not in table:
        known = ", ".join(f"#{g}" for g in sorted(table))
        raise ValueError(
            f"grain #{grain} has no mean size in Table 1 of the paper (known: {known}); "
            f"give grain_size_um for it explicitly"
        )
    return table[int(grain)]


def darkening_factor(d_um: ArrayLike, d_ref_um: ArrayLike, k: ArrayLike = 1.0) -> Float[Array, "..."]:
    r"""Grain-size darkening of the subsurface term, :math:`(d_{ref}/d)^k` (MODEL.md, note 4).

    k = 1 is the paper's R_d / sigma_p (section 4-3), the constant absorbed by the reference size d_ref.
    Sizes in µm (> 0)."""
    check_range("d_um", d_um, 0.0, float("inf"), lo_open=True, unit="um")
    check_range("d_ref_um", d_ref_um, 0.0, float("inf"), lo_open=True, unit="um")
    d_um = jnp.asarray(d_um)
    return jnp.exp(k * (jnp.log(d_ref_um) - jnp.log(d_um)))


def roughness_from_grain(d_um: ArrayLike, m_ref: ArrayLike, d_ref_um: ArrayLike, beta: ArrayLike) -> Float[Array, "..."]:
    r"""Beckmann roughness from grain size, :math:`m = m_{ref}(d/d_{ref})^\beta` (the paper gives no formula:
    this power law is the project's parametrisation). Sizes in µm, m_ref > 0."""
    check_range("d_um", d_um, 0.0, float("inf"), lo_open=True, unit="um")
    check_range("m_ref", m_ref, 0.0, float("inf"), lo_open=True)
    check_range("d_ref_um", d_ref_um, 0.0, float("inf"), lo_open=True, unit="um")
    d_um = jnp.asarray(d_um)
    return m_ref * jnp.exp(beta * (jnp.log(d_um) - jnp.log(d_ref_um)))
