"""corner.png: the posterior of the non-spectral parameters and of alpha', sigma_t' at a few wavelengths."""

from __future__ import annotations

import os
import pathlib

import numpy as np

from naraehon_fit.files import write_atomic
from naraehon_fit.posterior.summary import PosteriorResult, physical_quantities

__all__ = ["write_corner"]

# scalar quantities shown when the fit leaves them free
_SCALARS = ("eta", "eta_A", "eta_B", "m_ref", "beta", "k", "gamma")
# the largest number of draws plotted
_MAX_DRAWS = 20000


def _columns(res: PosteriorResult, n_wavelengths: int) -> tuple[np.ndarray, list[str]]:
    """The plotted draws (n, columns) and their labels: free scalars, the instrument scales, and alpha' and
    log10 sigma_t' at ``n_wavelengths`` wavelengths (the quantiles of the fit range); constant columns dropped."""
    if res.fit is None:
        raise ValueError("write_corner needs a result from sample_posterior")
    q = physical_quantities(res.fit.problem.param, res.flat_theta[:_MAX_DRAWS])
    wl = res.wavelength_nm
    picks = np.unique(np.round(np.linspace(0, wl.size - 1, n_wavelengths + 2)[1:-1]).astype(int))
    cols, labels = [], []
    for k in _SCALARS:
        if k in q and np.ndim(q[k]) == 1 and np.std(q[k]) > 0:
            cols.append(q[k])
            labels.append(k)
    if "scale" in q:
        for j in range(q["scale"].shape[1]):
            cols.append(q["scale"][:, j])
            labels.append(f"scale[{j}]")
    for i in picks:
        cols.append(q["albedo"][:, i])
        labels.append(f"alpha'({wl[i]:g} nm)")
        cols.append(np.log10(q["sigma_t"][:, i]))
        labels.append(f"log10 sigma_t'({wl[i]:g} nm)")
    data = np.stack(cols, axis=1)
    keep = np.ptp(data, axis=0) > 1e-12 * np.maximum(np.abs(data).max(axis=0), 1e-300)  # corner needs a range
    return data[:, keep], [lab for lab, k in zip(labels, keep) if k]


def write_corner(res: PosteriorResult, path: str | os.PathLike, n_wavelengths: int = 3) -> pathlib.Path:
    """Write corner.png of a posterior, atomically.

    The non-spectral parameters and alpha', sigma_t' at a few representative wavelengths (the quartiles of the
    fit range), from the thinned posterior draws, with 16/50/84% quantiles.

    **Arguments:** ``res``: a result of :func:`naraehon_fit.sample_posterior`; ``path``: the PNG file;
    ``n_wavelengths``: how many wavelengths to show.

    **Returns:** ``path``.
    """
    # matplotlib and corner are imported here, not with the package (tests/outputs/test_api.py keeps
    # `import naraehon_fit` free of them); the Agg backend is chosen before pyplot is imported
    import matplotlib

    matplotlib.use("Agg")
    import corner
    import matplotlib.pyplot as plt

    data, labels = _columns(res, n_wavelengths)
    fig = corner.corner(
        data,
        labels=labels,
        quantiles=[0.16, 0.5, 0.84],
        show_titles=True,
        title_fmt=".3g",
        label_kwargs={"fontsize": 8},
        title_kwargs={"fontsize": 7},
    )
    fig.suptitle(f"posterior ({res.chain.sampler}, {'converged' if res.converged else 'NOT CONVERGED'})", y=1.0)
    try:
        return write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=80))
    finally:
        plt.close(fig)
