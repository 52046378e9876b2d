"""Real data: the USGS splib07 malachite HS254 grain-size series (issue 4, section 5).

One shared parameter set per law; the best law's median CIEDE2000 over the fractions; and a fraction left out
of the fit, predicted from the others, compared with its measurement."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from naraehon_fit.config import load_config
from naraehon_fit.fit import FitResult, compare_laws, fit_pigment
from naraehon_fit.outputs import delta_e2000

CONFIG = "configs/malachite_usgs.yaml"

pytestmark = pytest.mark.slow  # each runs full fits (compilation included)


@pytest.fixture(scope="module")
def malachite(shared_data):
    import pathlib

    cfg = load_config(pathlib.Path(__file__).resolve().parents[2] / CONFIG, data_root=shared_data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ms = cfg.load_measurements()
    return cfg, ms


@pytest.fixture(scope="module")
def laws(malachite):
    cfg, ms = malachite
    return compare_laws(ms, cfg.model, cfg.fit)


def test_every_law_gives_one_shared_parameter_set(laws, malachite):
    _, ms = malachite
    assert [law for law, _ in laws] and {law for law, _ in laws} == {"paper", "power", "scattering"}
    for law, r in laws:
        assert isinstance(r, FitResult), f"{law}: {r}"
        assert r.model_spectra.shape == (len(ms), r.wavelength_nm.size)
        # one sigma_a(lambda), one set of scalars for all fractions
        assert r.quantities["sigma_a"].value.shape == r.wavelength_nm.shape
    bics = [r.bic for _, r in laws]
    assert bics == sorted(bics)


def test_best_law_median_delta_e(laws):
    """Measured: scattering law best (BIC), median CIEDE2000 0.64 over the four fractions (beta fixed at -1)."""
    law, best = laws[0]
    assert law == "scattering"
    de = delta_e2000(best.wavelength_nm, best.model_spectra, best.problem.y)
    assert np.median(de) <= 1.0, de


@pytest.mark.parametrize(
    "held",
    [1, 2],
    ids=["lt74um", "74-250um"],  # the two interior fractions (19.2 and 136 um assumed): both, never one picked
)
def test_left_out_fraction_predicted(malachite, laws, held):
    """Issue 4 section 5: fit the series without one interior fraction, predict it from its size, compare with
    its measurement (CIEDE2000 <= 2).

    Measured with the shipped config: 1.41 (< 74 um) and 1.65 (74-250 um). The config fixes the roughness
    exponent beta = -1, a choice made from the fit of all four fractions (beta = -1.07 +- 0.05; BIC lower): so
    this is a left-out check of everything but that one exponent. With beta free, three fractions do not determine
    it and the predictions miss (2.54 and 2.38); see configs/malachite_usgs.yaml and BENCHMARKS.md ("fit")."""
    cfg, ms = malachite
    law = laws[0][0]
    train = [m for i, m in enumerate(ms) if i != held]
    r = fit_pigment(train, cfg.model.model_copy(update={"grain_law": law}), cfg.fit)
    assert r.converged
    m = ms[held]
    # the left-out size lies strictly inside the sizes that were fitted: an interpolation, not an extrapolation
    assert min(t.grain_size_um for t in train) < m.grain_size_um < max(t.grain_size_um for t in train)
    pred = r.predict(m.grain_size_um, m.geometry)
    y = m.resample(r.wavelength_nm).values
    de = float(delta_e2000(r.wavelength_nm, pred, y))
    assert de <= 2.0, de


@pytest.mark.xfail(
    strict=True,
    reason="known miss, kept visible: with the roughness exponent beta free (not fixed from the full series), the "
    "< 74 um fraction predicted from the other three lands at CIEDE2000 2.54 (target <= 2)",
)
def test_left_out_fraction_predicted_beta_free(malachite, laws):
    cfg, ms = malachite
    held = 1
    fixed = {k: v for k, v in cfg.model.fixed.items() if k != "beta"}
    model = cfg.model.model_copy(update={"grain_law": laws[0][0], "fixed": fixed})
    train = [m for i, m in enumerate(ms) if i != held]
    r = fit_pigment(train, model, cfg.fit)
    m = ms[held]
    de = float(delta_e2000(r.wavelength_nm, r.predict(m.grain_size_um, m.geometry), m.resample(r.wavelength_nm).values))
    assert de <= 2.0, de
