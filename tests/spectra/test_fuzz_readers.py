"""Fuzzing the CSV/TSV reader (hypothesis): generated tables with odd encodings and BOMs, Windows and old-Mac line
ends, empty and one-point spectra, non-monotonic or duplicated wavelengths, NaN/Inf/huge/negative cells, words,
very long lines, truncated files.

The property, the independent truth here: :func:`read_measurement` returns a Measurement that passes the checks a
Measurement promises (at least two points, finite strictly increasing wavelengths, finite values, a finite
non-negative std, a JSON round trip), or raises an InputError that names the file; never another exception (and,
with warnings as errors, never a NumPy warning), and within a bounded time.
"""

from __future__ import annotations

import codecs
import itertools
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, strategies as st

from naraehon_fit import InputWarning, Measurement, read_measurement
from naraehon_fit.errors import InputError
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings

_JUNK = st.one_of(
    st.sampled_from(
        ["", " ", "nan", "NaN", "inf", "-Infinity", "1e999", "-1e999", "abc", "1,5", "0x10", "1_000", "١٢", "½", "—"]
        + ["\x00", '"0.5"', "'0.5'", "1e-400", "+.5", "5.", "-0", "1e308", "-1e308", "9" * 400, "0." + "1" * 5000]
    ),
    st.text(max_size=6),
)
_VALUE = st.one_of(
    st.floats(min_value=-0.02, max_value=1.2).map(lambda x: f"{x:.6g}"),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(min_value=0, max_value=100).map(lambda x: f"{x:.3f}"),  # percent-like
    _JUNK,
)
_COMMENTS = st.lists(
    st.sampled_from(
        ["# unit: percent", "# unit: fraction", "# unit: furlongs", "# wavelength_unit: um", "# wavelength_unit: nm"]
        + ["# wavelength_unit: angstrom", "# wavelength_unit: parsec", "# instrument: rig", "#", "# :", "", "  "]
    ),
    max_size=3,
)
_ENCODINGS = ["utf-8", "utf-8-sig", "utf-16", "utf-16-le", "latin-1", "cp1252", "utf-32"]
_NEWLINES = ["\n", "\r\n", "\r"]


def _wavelengths(draw, n: int) -> list[str]:
    """A grid of n wavelengths (nm-, um- or angstrom-like), then swapped, duplicated and junk cells."""
    start = draw(st.sampled_from([0.4, 300.0, 380.0, 4000.0, 1e306])) + draw(st.floats(0, 100))
    step = draw(st.sampled_from([1e-12, 0.01, 1.0, 5.0, 10.0, 1e300]))
    wl = [f"{start + step * i!r}" for i in range(n)]
    for _ in range(draw(st.integers(0, 3)) if n else 0):
        i = draw(st.integers(0, n - 1))
        kind = draw(st.sampled_from(["swap", "duplicate", "junk", "negative"]))
        if kind == "swap":
            j = draw(st.integers(0, n - 1))
            wl[i], wl[j] = wl[j], wl[i]
        elif kind == "duplicate":
            wl.insert(i, wl[i])
        elif kind == "junk":
            wl[i] = draw(_JUNK)
        else:
            wl[i] = "-" + wl[i]
    return wl


class _Table(dict):
    """A generated table (a dict) whose repr in a failure report is short: the bytes' length and ends."""

    def __repr__(self) -> str:
        d = self["data"]
        data = repr(d) if len(d) <= 400 else f"{d[:300]!r} ... {d[-60:]!r} ({len(d)} bytes)"
        return f"table(data={data}, " + ", ".join(f"{k}={v!r}" for k, v in self.items() if k != "data") + ")"


@st.composite
def tables(draw) -> dict:
    """A generated table file: its bytes, its suffix and the reader's arguments."""
    n = draw(st.integers(0, 30))
    wl = _wavelengths(draw, n)
    with_std = draw(st.booleans())
    suffix = draw(st.sampled_from([".csv", ".tsv"]))
    delim = "\t" if suffix == ".tsv" else draw(st.sampled_from([",", ";", "\t", " "]))
    names = [draw(st.sampled_from(["wavelength_nm", "wl", "lambda", "nm", "", "wavelength_nm\x00"]))]
    names.append(draw(st.sampled_from(["r", "R (%)", "sample A", "", '"quoted, name"'])))
    if with_std:
        names.append("sd")
    rows = []
    for w in wl:
        cells = [w, draw(_VALUE)] + ([draw(st.one_of(_VALUE, st.just("0.001")))] if with_std else [])
        rows.append(delim.join(cells[: draw(st.sampled_from([len(cells)] * 4 + [1, len(cells) + 1]))]))
    lines = draw(_COMMENTS) + [delim.join(names)] + rows
    if draw(st.booleans()) and lines:  # a very long line: a comment, a cell or a header
        i = draw(st.integers(0, len(lines) - 1))
        body = draw(st.sampled_from(["#", "0.", "x"])) + draw(st.sampled_from("19 ,")) * draw(st.integers(1, 300_000))
        lines.insert(i, body)
    text = draw(st.sampled_from(_NEWLINES)).join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))
    data = text.encode(draw(st.sampled_from(_ENCODINGS)), errors="replace")
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]  # truncated
    fit_range = draw(st.one_of(st.none(), st.tuples(st.sampled_from([300.0, 400.0, 1e308]), st.just(700.0))))
    return _Table(data=data, suffix=suffix, std_column="sd" if with_std else None, fit_range_nm=fit_range)


def _check_measurement(m: Measurement) -> None:
    """What a Measurement read from a file promises (checked independently of the reader's own checks)."""
    wl, v = m.wavelength_nm, m.values
    assert wl.ndim == 1 and v.shape == wl.shape and wl.size >= 2
    assert np.all(np.isfinite(wl)) and np.all(np.diff(wl) > 0), wl
    assert np.all(np.isfinite(v)), v
    if m.std is not None:
        assert m.std.shape == wl.shape and np.all(np.isfinite(m.std)) and np.all(m.std >= 0)
    back = Measurement.from_json(m.to_json())  # JSON refuses NaN/Inf (allow_nan=False)
    np.testing.assert_array_equal(back.wavelength_nm, wl)
    np.testing.assert_array_equal(back.values, v)


_COUNTER = itertools.count()


@fuzz_settings()
@given(table=tables())
def test_csv_tsv_reader_returns_a_valid_measurement_or_names_the_file(tmp_path_factory, table):
    path = tmp_path_factory.getbasetemp() / f"fuzz_{next(_COUNTER)}{table['suffix']}"
    path.write_bytes(table["data"])
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputWarning)  # the reader's own: dropped rows; all others stay errors
            m = read_measurement(path, std_column=table["std_column"], fit_range_nm=table["fit_range_nm"])
    except InputError as e:
        assert str(path) in str(e)
    else:
        _check_measurement(m)
        assert m.provenance is not None and m.provenance.path == str(path)
    finally:
        path.unlink()
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS


@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16", "utf-16-be", "utf-32", "latin-1"])
@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_every_encoding_and_line_end_reads_the_same_values(tmp_path, encoding, newline):
    """One table written in each encoding (with its byte-order mark where it has one) and line end: the same
    values as the numbers written. UTF-16 without a BOM is not told from Latin-1 and is left out."""
    wl = np.arange(400.0, 701.0, 50.0)
    r = 0.1 + wl / 10000.0
    text = newline.join(
        ["# instrument: rig µ", "wavelength_nm,r"] + [f"{float(w)!r},{float(v)!r}" for w, v in zip(wl, r)]
    )
    bom = codecs.BOM_UTF16_BE if encoding == "utf-16-be" else b""
    path = tmp_path / "t.csv"
    path.write_bytes(bom + (text + newline).encode(encoding))
    m = read_measurement(path)
    np.testing.assert_array_equal(m.wavelength_nm, wl)
    np.testing.assert_array_equal(m.values, r)
    assert m.sample["instrument"] == "rig µ"
