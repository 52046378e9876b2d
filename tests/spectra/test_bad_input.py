"""Bad input: every case is an InputError whose message names the file and line (or key) and what is valid."""

import numpy as np
import pytest

from naraehon_fit import Geometry, read_measurement
from naraehon_fit.errors import InputError


def _csv(tmp_path, text, name="x.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _err(fn, *a, **k) -> InputError:
    with pytest.raises(InputError) as e:
        fn(*a, **k)
    assert isinstance(e.value, ValueError)
    return e.value


def test_missing_file(tmp_path):
    e = _err(read_measurement, tmp_path / "nope.csv")
    assert "nope.csv" in str(e) and "not found" in str(e)


def test_empty_file(tmp_path):
    e = _err(read_measurement, _csv(tmp_path, "  \n"))
    assert "x.csv" in str(e) and "empty" in str(e)


def test_non_numeric_cell(tmp_path):
    e = _err(read_measurement, _csv(tmp_path, "wavelength_nm,r\n400,0.1\n410,abc\n420,0.3\n"))
    assert e.line == 3 and "x.csv:3" in str(e) and "'r'" in str(e) and "'abc'" in str(e)


def test_empty_cell_inside_fit_range_is_an_error(tmp_path):
    p = _csv(tmp_path, "wavelength_nm,r\n400,0.1\n410,\n420,0.3\n430,0.3\n")
    e = _err(read_measurement, p, fit_range_nm=(400, 420))
    assert e.line == 3 and "empty cell" in str(e) and "400-420" in str(e)


def test_empty_cell_outside_fit_range_is_dropped_with_warning(tmp_path):
    p = _csv(tmp_path, "wavelength_nm,r\n400,0.1\n410,0.2\n420,0.3\n430,\n")
    with pytest.warns(UserWarning, match="line 5"):
        m = read_measurement(p, fit_range_nm=(400, 410))
    np.testing.assert_array_equal(m.wavelength_nm, [400, 410, 420])


@pytest.mark.parametrize("cell", ["nan", "NaN", "inf", "-Infinity"])
def test_nan_or_inf(tmp_path, cell):
    e = _err(read_measurement, _csv(tmp_path, f"wavelength_nm,r\n400,0.1\n410,{cell}\n"))
    assert e.line == 3 and "finite" in str(e)


def test_negative_beyond_noise(tmp_path):
    e = _err(read_measurement, _csv(tmp_path, "wavelength_nm,r\n400,0.1\n410,-0.05\n420,0.2\n"))
    assert e.line == 3 and "negative" in str(e)
    # within the noise level it stays (no clipping)
    m = read_measurement(_csv(tmp_path, "wavelength_nm,r\n400,0.1\n410,-0.002\n420,0.2\n", "ok.csv"))
    assert m.values[1] == -0.002
    # with a std column the tolerance is 5 sigma
    p = _csv(tmp_path, "wavelength_nm,r,s\n400,0.1,0.001\n410,-0.008,0.001\n", "s.csv")
    assert _err(read_measurement, p, column="r", std_column="s").line == 3


@pytest.mark.parametrize("rows,line", [("400,0.1\n410,0.2\n405,0.3\n", 4), ("400,0.1\n410,0.2\n410,0.3\n", 4)])
def test_wavelengths_not_increasing_or_duplicated(tmp_path, rows, line):
    e = _err(read_measurement, _csv(tmp_path, "wavelength_nm,r\n" + rows))
    assert e.line == line and ("not increasing" in str(e) or "duplicated" in str(e))


def test_wavelengths_look_like_um(tmp_path):
    e = _err(read_measurement, _csv(tmp_path, "wavelength,r\n0.4,0.1\n0.5,0.2\n"))
    assert "micrometres" in str(e) and "x.csv" in str(e)


def test_wavelengths_look_like_angstrom(tmp_path):
    e = _err(read_measurement, _csv(tmp_path, "wavelength,r\n4000,0.1\n5000,0.2\n"))
    assert "ngstr" in str(e)


def test_values_look_like_percent(tmp_path):
    p = _csv(tmp_path, "wavelength_nm,r\n400,12.5\n410,40.2\n420,35\n")
    e = _err(read_measurement, p)
    assert e.line == 3 and "percent" in str(e)
    # declared in the call (config) or in the header, it is accepted
    np.testing.assert_allclose(read_measurement(p, unit="percent").values, [0.125, 0.402, 0.35])
    q = _csv(tmp_path, "# unit: percent\nwavelength_nm,r\n400,12.5\n410,40.2\n", "h.csv")
    np.testing.assert_allclose(read_measurement(q).values, [0.125, 0.402])


@pytest.mark.parametrize("inc,view", [(90.0, 0.0), (-1.0, 0.0), (45.0, 95.0)])
def test_angles_outside_range(inc, view):
    with pytest.raises(ValueError, match=r"\[0, 90\)"):
        Geometry(inc, view)


def _ov(path, wl, counts):
    path.write_text(
        f"Number of Pixels in Spectrum: {len(wl)}\n>>>>>Begin Spectral Data<<<<<\n"
        + "".join(f"{w:.2f}\t{c:.2f}\n" for w, c in zip(wl, counts))
    )
    return path


def test_dark_not_below_white_in_fit_range(tmp_path):
    wl = np.arange(400.0, 710.0, 10.0)
    D = np.full(wl.size, 1000.0)
    W = D + 20000.0
    W[wl == 550.0] = 900.0  # a dead white pixel
    S = D + 5000.0
    for n, c in (("s", S), ("d", D), ("w", W)):
        _ov(tmp_path / f"{n}.txt", wl, c)
    e = _err(
        read_measurement, tmp_path / "s.txt", dark=tmp_path / "d.txt", white=tmp_path / "w.txt", fit_range_nm=(400, 700)
    )
    assert "w.txt" in str(e) and e.line == 2 + 16 and "550" in str(e) and "d.txt:18" in str(e)
    # outside the fit range the point is dropped (no reflectance is defined there)
    m = read_measurement(tmp_path / "s.txt", dark=tmp_path / "d.txt", white=tmp_path / "w.txt", fit_range_nm=(600, 700))
    assert 550.0 not in m.wavelength_nm


def test_dark_without_white(tmp_path):
    p = _ov(tmp_path / "s.txt", [400.0, 410.0], [1.0, 2.0])
    e = _err(read_measurement, p, dark=p)
    assert "both" in str(e)


def test_truncated_oceanview_export(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("Number of Pixels in Spectrum: 5\n>>>>>Begin Spectral Data<<<<<\n400\t0.1\n410\t0.2\n")
    assert "5 pixels" in str(_err(read_measurement, p))


def test_not_an_ocean_optics_file(tmp_path):
    p = tmp_path / "t.txt"
    p.write_text("hello\n400 0.1\n")
    assert "Begin Spectral Data" in str(_err(read_measurement, p))


def test_fit_range_beyond_data(tmp_path):
    m = read_measurement(_csv(tmp_path, "wavelength_nm,r\n450,0.1\n500,0.2\n650,0.3\n"))
    e = _err(m.resample, np.arange(400.0, 701.0, 10.0))
    assert "400-700" in str(e) and "450-650" in str(e) and "x.csv" in str(e)
