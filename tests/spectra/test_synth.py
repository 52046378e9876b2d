"""The synthetic example set: it is what its truth file says (checked by rebuilding the truth from truth.json alone),
its noise is what its stated std says (z-scores), it shows the paper's trends, and it is deterministic."""

import itertools
import json
import pathlib
import re

import jax.numpy as jnp
import numpy as np
import pytest

from naraehon_fit import Geometry, load_config
from naraehon_fit.physics.pigment import PigmentParameters, predict_spectrum
from naraehon_fit.spectra.synth import SERIES, main, make_series

REPO = pathlib.Path(__file__).resolve().parents[2]
SYNTH = REPO / "data" / "measurements" / "synthetic"
CONFIG_OF = {
    "gunjo-artificial": "gunjo",
    "gunjo-natural": "gunjo-natural",
    "rokusho-natural": "rokusho",
    "gunryoku-artificial": "gunryoku",
}


@pytest.fixture(scope="module")
def truth_file():
    return json.loads((SYNTH / "truth.json").read_text())


def _truth_spectrum(t, wl, d_um):
    """The truth rebuilt from truth.json's stated formulas only (not the generator's arrays or code)."""
    wl = np.asarray(wl, dtype=np.float64)
    sa = t["sigma_a_parameters"]
    sigma_a = sa["a0"] + sum(A * np.exp(-0.5 * ((wl - c) / w) ** 2) for A, c, w in sa["bands"])
    ss = t["sigma_s_prime_parameters"]
    sigma_s = ss["s0"] * (wl / 550.0) ** (-ss["b"])
    np.testing.assert_allclose(sigma_a, np.interp(wl, t["wavelength_nm"], t["sigma_a_mm"]), rtol=1e-12)
    p = PigmentParameters(
        jnp.asarray(sigma_a),
        jnp.asarray(sigma_s),
        jnp.asarray(t["eta"]),
        jnp.asarray(t["m_ref"]),
        jnp.asarray(t["beta"]),
        jnp.asarray(t["k"]),
        jnp.asarray(t["gamma"]),
        t["d_ref_um"],
    )
    return t["instrument_scale"] * np.asarray(
        predict_spectrum(p, Geometry(**t["geometry"]), d_um, t["grain_law"], t["beckmann_normalization"])
    )


@pytest.mark.parametrize("name", SERIES)
def test_noise_free_series_is_the_stated_truth(name, truth_file):
    ms, truth = make_series(name, noise=False, wavelength_nm=np.arange(400.0, 701.0, 10.0))
    t = truth_file["series"][name]
    assert truth["d_ref_um"] == t["d_ref_um"] == min(g["grain_size_um"] for g in t["grains"])
    for m, g in zip(ms, t["grains"]):
        assert m.grain == g["grain"] and m.grain_size_um == g["grain_size_um"]
        np.testing.assert_allclose(m.values, _truth_spectrum(t, m.wavelength_nm, m.grain_size_um), rtol=1e-12)
        assert np.all(m.std > 0)


@pytest.mark.parametrize("name", SERIES)
def test_shipped_files_scatter_as_their_std_says(name, truth_file, monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    t = truth_file["series"][name]
    cfg = load_config(REPO / "configs" / f"{CONFIG_OF[name]}.yaml")
    z = []
    for m in cfg.load_measurements():
        z.append((m.values - _truth_spectrum(t, m.wavelength_nm, m.grain_size_um)) / m.std)
    z = np.concatenate(z)
    n = z.size
    # independent points: mean ~ N(0, 1/n), variance ~ 1 +- sqrt(2/n); allow 5 sigma (reference noise is shared)
    assert abs(z.mean()) < 5 / np.sqrt(n) + 0.05
    assert abs(z.std() - 1.0) < 5 * np.sqrt(2.0 / n) + 0.03


def test_in_memory_noisy_series_equals_the_files(monkeypatch):
    monkeypatch.delenv("NARAEHON_DATA", raising=False)
    ms, _ = make_series("gunjo-natural", noise=True, seed=0)
    files = load_config(REPO / "configs" / "gunjo-natural.yaml").load_measurements()
    for a, b in zip(ms, files):
        np.testing.assert_array_equal(a.wavelength_nm, b.wavelength_nm)
        np.testing.assert_allclose(a.values, b.values, atol=2e-5)  # counts are written with 2 decimals
        np.testing.assert_allclose(a.std, b.std, rtol=1e-3)
    other, _ = make_series("gunjo-natural", noise=True, seed=1)
    assert not np.allclose(other[0].values, ms[0].values, atol=1e-4)


def _peak(m, lo, hi):
    sel = (m.wavelength_nm >= lo) & (m.wavelength_nm <= hi)
    return m.wavelength_nm[sel][np.argmax(m.values[sel])]


@pytest.mark.parametrize("name", SERIES)
def test_paper_trends(name):
    ms, _ = make_series(name, noise=False)
    ms = sorted(ms, key=lambda m: m.grain_size_um)  # finest first
    vis = [(m.wavelength_nm >= 400) & (m.wavelength_nm <= 700) for m in ms]
    mean = [m.values[v].mean() for m, v in zip(ms, vis)]
    assert all(a > b for a, b in itertools.pairwise(mean)), "finer grains must be brighter"
    for m in ms:
        if name.startswith("gunjo"):
            assert 470 <= _peak(m, 420, 640) <= 520  # azurite blue
        else:
            assert 510 <= _peak(m, 420, 640) <= 550  # malachite green
        if name.endswith("artificial"):
            r = dict(zip(m.wavelength_nm, m.values))
            assert r[700.0] > r[650.0] > 0  # the artificial pigments' rise towards 700 nm


def test_generator_is_deterministic_and_marks_synthetic(tmp_path):
    assert main(["--out", str(tmp_path), "--seed", "0"]) == 0
    made = sorted(p.name for p in tmp_path.iterdir())
    shipped = sorted(p.name for p in SYNTH.iterdir() if p.name != "README.md")
    assert made == shipped
    for n in made:
        _assert_same_up_to_rounding((tmp_path / n).read_text(), (SYNTH / n).read_text(), n)
        assert "SYNTHETIC" in (tmp_path / n).read_text()[:400], n
    assert "SYNTHETIC" in (SYNTH / "README.md").read_text()
    total = sum((SYNTH / n).stat().st_size for n in shipped)
    assert total < 3_000_000


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")

# Floating point is not bit-identical across CPUs and XLA builds: the same seed gives the same noise draws, but a
# model value may differ by a few ulp (relative ~1e-15), and after printing that can flip the last printed digit.
# So every number must agree to 1e-9 relative (a million times the ulp-level spread, far below any change a code
# edit would make to the generator: those move values by >= 1e-6 relative) plus one unit of its last printed
# decimal place (a rounding flip); everything that is not a number must be identical.
_REL_TOL = 1e-9


def _last_place(token: str) -> float:
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (-decimals + (int(exponent) if exponent else 0))


def _assert_same_up_to_rounding(made: str, shipped: str, name: str) -> None:
    assert _NUMBER.split(made) == _NUMBER.split(shipped), f"{name}: the text around the numbers differs"
    a, b = _NUMBER.findall(made), _NUMBER.findall(shipped)
    assert len(a) == len(b), name
    for x, y in zip(a, b):
        tol = _REL_TOL * max(abs(float(x)), abs(float(y))) + max(_last_place(x), _last_place(y))
        assert abs(float(x) - float(y)) <= tol, f"{name}: {x} against {y} (tolerance {tol:g})"


def test_rounding_comparison_detects_a_changed_value():
    """The tolerant comparison above still fails on a real change (and on changed text)."""
    _assert_same_up_to_rounding("350.00\t1620.08\n", "350.00\t1620.09\n", "one flip")
    with pytest.raises(AssertionError):
        _assert_same_up_to_rounding("350.00\t1620.08\n", "350.00\t1620.10\n", "two units")
    with pytest.raises(AssertionError):
        _assert_same_up_to_rounding('"eta": 4.041361007276066', '"eta": 4.041361017276066', "json")
    with pytest.raises(AssertionError):
        _assert_same_up_to_rounding("a 1.0", "b 1.0", "text")
