"""Build ``naraehon_fit/data/transport_difference.json``: the adding-doubling subsurface term over the dipole's.

q(alpha', eta, theta_i) = R_AD(alpha', eta, cos theta_i) / R_d(alpha', eta) - 1 on the nodes below, with R_AD
from :func:`naraehon_fit.physics.transport.solver_level.adding_doubling_level` and R_d the dipole's total
(:func:`naraehon_fit.physics.dipole.total_from_albedo`). See :mod:`naraehon_fit.physics.transport.difference`.

    python -m tools.build_transport_table
"""

from __future__ import annotations

import json
import math
import pathlib

import jax.numpy as jnp
import numpy as np

import naraehon_fit  # noqa: F401 (float64 on import)
from naraehon_fit.files import write_text_atomic
from naraehon_fit.physics.dipole import total_from_albedo
from naraehon_fit.physics.transport.difference import TABLE_FILE
from naraehon_fit.physics.transport.solver_level import N_QUAD, adding_doubling_level

ALBEDO = [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.93, 0.95, 0.97, 0.98, 0.99, 0.995, 0.998,
          0.999, 1.0]  # fmt: skip
ETA = [1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.4, 2.6, 2.8, 3.0]
INCIDENCE_DEG = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0]


def build() -> dict:
    """The table document."""
    a = jnp.asarray(ALBEDO)[:, None]
    e = jnp.asarray(ETA)[None, :]
    dipole = np.asarray(total_from_albedo(a, e))
    q = np.empty((len(ALBEDO), len(ETA), len(INCIDENCE_DEG)))
    for k, th in enumerate(INCIDENCE_DEG):
        level = np.asarray(adding_doubling_level(a, e, math.cos(math.radians(th))))
        q[:, :, k] = level / dipole - 1.0
    return {
        "description": (
            "q = S_AD / S_dipole - 1: the adding-doubling (path-tracer) subsurface term of Eq. (2) over the "
            "dipole's, wide illumination, semi-infinite layer, isotropic phase function; axes albedo (reduced, "
            "alpha'), eta, incidence_deg; q[albedo][eta][incidence]"
        ),
        "generator": "tools/build_transport_table.py",
        "n_quad": N_QUAD,
        "albedo": ALBEDO,
        "eta": ETA,
        "incidence_deg": INCIDENCE_DEG,
        "q": np.round(q, 6).tolist(),
    }


def main() -> None:
    path = pathlib.Path(__file__).resolve().parents[1] / "naraehon_fit" / "data" / TABLE_FILE
    write_text_atomic(str(path), json.dumps(build(), indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
