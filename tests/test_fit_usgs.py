"""Real data: the USGS splib07 malachite HS254 grain-size series (issue 4, section 5).

One shared parameter set per law; the best law's median CIEDE2000 over the fractions; and a fraction left out
of the fit, predicted from the others, compared with its measurement."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from naraehon_fit._config import load_config
from naraehon_fit._fit import FitResult, compare_laws, fit_pigment
from naraehon_fit._report import delta_e2000

CONFIG = "configs/malachite_usgs.yaml"

pytestmark = pytest.mark.slow  # each runs full fits (compilation included)


@pytest.fixture(scope="module")
def malachite(shared_data):
    import pathlib

    cfg = load_config(pathlib.Path(__file__).resolve().parents[1] / CONFIG, data_root=shared_data)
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
    """Measured: scattering law best (BIC), median CIEDE2000 0.61 over the four fractions."""
    law, best = laws[0]
    assert law == "scattering"
    de = delta_e2000(best.wavelength_nm, best.model_spectra, best.problem.y)
    assert np.median(de) <= 1.0, de


@pytest.mark.xfail(
    strict=True,
    reason="target not met: the < 74 um fraction (19.2 um assumed) predicted from the other three lands at "
    "CIEDE2000 2.54 (target <= 2); 2.46 with a scalar eta (BENCHMARKS.md, 'fit')",
)
def test_left_out_fraction_predicted(malachite, laws):
    cfg, ms = malachite
    law = laws[0][0]
    held = 1  # the < 74 µm fraction (19.2 µm assumed): inside the range of the others
    train = [m for i, m in enumerate(ms) if i != held]
    r = fit_pigment(train, cfg.model.model_copy(update={"grain_law": law}), cfg.fit)
    m = ms[held]
    pred = r.predict(m.grain_size_um, m.geometry)
    y = m.resample(r.wavelength_nm).values
    de = float(delta_e2000(r.wavelength_nm, pred, y))
    assert de <= 2.0, de
