# pyright: reportUnknownMemberType=false
# (jaxlib ships no types for its compiled extension: see [tool.pyright] in pyproject.toml)
r"""How far the dipole's subsurface term lies from the radiative transfer's: the shipped table, and its lookup.

A fit made with the dipole exports the dipole's sigma_a, sigma_s'; a volumetric path tracer solves the radiative
transfer of that medium, which :mod:`.adding_doubling` solves too. Their ratio

.. math:: q(\alpha', \eta, \theta_i) = \frac{S_{AD}(\alpha')}{S_{dipole}(\alpha')} - 1,

of the subsurface terms of Eq. (2) under wide illumination (the boundary's rho_dt cancels: it is
:math:`R_{AD}(\alpha', \eta, \cos\theta_i) / R_d(\alpha', \eta) - 1`), is tabulated over the reduced albedo
alpha', the relative index eta and the incidence angle in ``naraehon_fit/data/transport_difference.json``,
written by ``tools/build_transport_table.py`` (the one place it is computed) and checked against the solver by
``tests/physics/test_transport_difference.py``. q < 0: the path tracer renders the subsurface part darker than
the fit. The specular (first-surface) part of the reflectance factor is the boundary's and does not differ.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
from typing import Any

import numpy as np
from jaxtyping import ArrayLike

__all__ = ["TABLE_FILE", "dipole_vs_path_tracer", "table_axes"]

TABLE_FILE = "transport_difference.json"


@functools.cache
def _table() -> dict[str, Any]:
    ref = importlib.resources.files("naraehon_fit") / "data" / TABLE_FILE
    with ref.open("r", encoding="utf-8") as fh:
        doc: dict[str, Any] = json.load(fh)
    for k in ("albedo", "eta", "incidence_deg", "q"):
        doc[k] = np.asarray(doc[k], dtype=np.float64)
    return doc


def table_axes() -> dict[str, np.ndarray]:
    """The table's nodes: ``albedo`` (alpha'), ``eta`` and ``incidence_deg`` (degrees), each increasing."""
    t = _table()
    return {k: t[k] for k in ("albedo", "eta", "incidence_deg")}


def _bracket(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the lower node, weight of the upper one) of each x, clamped to the nodes' range."""
    x = np.clip(x, nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
    w = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, w


def dipole_vs_path_tracer(albedo: ArrayLike, eta: ArrayLike, incidence_deg: ArrayLike = 0.0) -> np.ndarray:
    r"""q(alpha', eta, theta_i): the relative difference of a path tracer's subsurface term from the dipole's
    (module docstring), trilinear in the table (alpha', eta, theta_i clamped to its nodes: alpha' in
    [0.01, 1], eta in [1, 3], theta_i in [0, 75] degrees).

    Arguments:
        albedo: reduced albedo alpha' (dimensionless).
        eta: relative refractive index.
        incidence_deg: incidence angle, degrees.

    Returns:
        q, dimensionless, broadcast over the inputs (-0.4: the path tracer's subsurface part is 40 % lower).
    """
    t = _table()
    a, e, th = np.broadcast_arrays(
        np.asarray(albedo, np.float64), np.asarray(eta, np.float64), np.asarray(incidence_deg, np.float64)
    )
    ia, wa = _bracket(t["albedo"], a)
    ie, we = _bracket(t["eta"], e)
    it, wt = _bracket(t["incidence_deg"], th)
    q: np.ndarray = t["q"]
    out = np.zeros(a.shape, dtype=np.float64)
    for da, fa in ((0, 1.0 - wa), (1, wa)):
        for de, fe in ((0, 1.0 - we), (1, we)):
            for dt, ft in ((0, 1.0 - wt), (1, wt)):
                out += fa * fe * ft * q[ia + da, ie + de, it + dt]
    return out
