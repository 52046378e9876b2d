"""Fuzzing the Ocean Optics reader (hypothesis): OceanView and SpectraSuite text exports with odd headers (pixel
counts that disagree, ``XAxis mode: Pixels``, scans that are words or huge, missing or doubled Begin lines, end
markers), odd encodings and BOMs, Windows and old-Mac line ends, NaN/Inf/huge/negative cells, one-point and empty
spectra, non-monotonic wavelengths, very long lines, truncated files; and raw counts reduced with a dark and a
white reference on other grids, equal to the sample's, or with white <= dark.

The property, the independent truth here: :func:`read_measurement` returns a Measurement that passes the checks a
Measurement promises (:func:`tests.spectra.test_fuzz_readers._check_measurement`), or raises an InputError that
names the file; never another exception (with warnings as errors, never a NumPy warning either), within a bounded
time. For files whose header and rows are well formed, the values read are the numbers written (to the last bit).
"""

from __future__ import annotations

import itertools
import time
import warnings

import numpy as np
from hypothesis import given, strategies as st

from naraehon_fit import InputWarning, read_measurement
from naraehon_fit.errors import InputError
from naraehon_fit.spectra.readers.oceanoptics import read_oceanoptics
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings
from tests.spectra.test_fuzz_readers import _JUNK, _VALUE, _check_measurement

_ENCODINGS = ["utf-8", "utf-8-sig", "utf-16", "latin-1", "cp1252", "utf-32"]
_NEWLINES = ["\n", "\r\n", "\r"]
_BEGIN = [">>>>>Begin Spectral Data<<<<<", ">>>>>Begin Processed Spectral Data<<<<<", ">>>>>begin spectral data<<<<<"]
_END = ["", ">>>>>End Spectral Data<<<<<", ">>>>>End Processed Spectral Data<<<<<", ">>>>>"]
_HEADER = st.sampled_from(
    ["Data from test Node", "", "Spectrometer: FLMS00000", "XAxis mode: Wavelengths", "XAxis mode: Pixels"]
    + ["Date: Mon Jan 01 00:00:00 UTC 2024", "# comment", "Integration Time (sec): 1.000000E-1", ":", "::::"]
    + ["Scans to average: 10", "Scans to average: ten", "Scans to average: 1e999", "Spectra Averaged: 50 (USB)"]
    + ["Spectra Averaged: ", "Number of Pixels in Spectrum: 9999", "Number of Pixels in Spectrum: -1"]
    + ["Number of Pixels in Spectrum: x", "unit: percent", "wavelength_unit: um", "wavelength_unit: parsec"]
)


def _rows(draw, n: int, counts: bool) -> list[str]:
    """n data rows: a wavelength grid (perhaps swapped, duplicated or junk cells) and values or counts."""
    start = draw(st.sampled_from([300.0, 380.0, 0.4, 4000.0])) + draw(st.floats(0, 50))
    step = draw(st.sampled_from([0.1, 0.5, 1.0, 5.0, 1e-12]))
    wl = [repr(start + step * i) for i in range(n)]
    for _ in range(draw(st.integers(0, 2)) if n else 0):
        i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, n - 1))
        kind = draw(st.sampled_from(["swap", "duplicate", "junk"]))
        if kind == "swap":
            wl[i], wl[j] = wl[j], wl[i]
        elif kind == "duplicate":
            wl[j] = wl[i]
        else:
            wl[i] = draw(_JUNK)
    value = st.floats(0, 60000).map(repr) if counts else st.floats(-0.02, 1.2).map(lambda x: f"{x:.6g}")
    sep = draw(st.sampled_from(["\t"] * 4 + [" ", "  ", "\t\t", ","]))
    rows = [sep.join([w, draw(st.one_of(value, _VALUE) if draw(st.integers(0, 19)) == 0 else value)]) for w in wl]
    if rows and draw(st.integers(0, 4)) == 0:  # a row of one or three cells
        rows[draw(st.integers(0, n - 1))] += draw(st.sampled_from(["", sep + "1.0"]))
        rows[-1] = rows[-1].split(sep)[0]
    return rows


@st.composite
def exports(draw, counts: bool = False, n: int | None = None) -> bytes:
    """The bytes of a generated OceanView / SpectraSuite export."""
    n = draw(st.integers(0, 25)) if n is None else n
    head = draw(st.lists(_HEADER, max_size=6))
    if draw(st.booleans()):
        head.append(f"Number of Pixels in Spectrum: {n + draw(st.sampled_from([0, 0, 0, 1, -1]))}")
    begin = [] if draw(st.integers(0, 20)) == 0 else [draw(st.sampled_from(_BEGIN))]
    lines = head + begin + _rows(draw, n, counts) + [draw(st.sampled_from(_END))]
    if draw(st.integers(0, 3)) == 0 and lines:  # a very long line
        i = draw(st.integers(0, len(lines) - 1))
        lines.insert(i, draw(st.sampled_from(["#", "0.", "Key: "])) + "9" * draw(st.integers(1, 200_000)))
    text = draw(st.sampled_from(_NEWLINES)).join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))
    data = text.encode(draw(st.sampled_from(_ENCODINGS)), errors="replace")
    if draw(st.integers(0, 3)) == 0:
        data = data[: draw(st.integers(len(data) // 2, len(data)))]  # truncated
    return data


_COUNTER = itertools.count()


def _read(tmp, files: dict[str, bytes], **kw):
    """Write the files, read the sample ("s.txt") with ``kw``; returns (Measurement or the InputError, the path)."""
    n = next(_COUNTER)
    paths = {k: tmp / f"ov{n}_{k}.txt" for k in files}
    for k, data in files.items():
        paths[k].write_bytes(data)
    refs = {k: paths[k] for k in ("dark", "white") if k in paths}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputWarning)  # the reader's own: dropped rows; all others stay errors
            out = read_measurement(paths["s"], kw.pop("format", "oceanview"), **refs, **kw)
    except InputError as e:
        out = e
    finally:
        for p in paths.values():
            p.unlink()
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS
    return out, paths


@fuzz_settings()
@given(data=exports(), fmt=st.sampled_from(["oceanview", "spectrasuite"]), unit=st.sampled_from([None, "percent"]))
def test_oceanview_reader_returns_a_valid_measurement_or_names_the_file(tmp_path_factory, data, fmt, unit):
    out, paths = _read(tmp_path_factory.getbasetemp(), {"s": data}, format=fmt, unit=unit)
    if isinstance(out, InputError):
        assert str(paths["s"]) in str(out)
    else:
        _check_measurement(out)


@fuzz_settings()
@given(
    sample=exports(counts=True, n=12),
    dark=st.one_of(exports(counts=True, n=12), exports(counts=True)),
    white=st.one_of(exports(counts=True, n=12), exports(counts=True)),
    r_white=st.sampled_from([None, 0.99, 1.5, 2.0, 0.0, -1.0, float("nan")]),
    fit_range=st.sampled_from([None, (380.0, 700.0), (381.0, 385.0)]),
)
def test_counts_with_references_give_a_valid_measurement_or_name_a_file(
    tmp_path_factory, sample, dark, white, r_white, fit_range
):
    """Dark and white references of other lengths, grids, encodings, or with white <= dark: an InputError that
    names one of the three files (or the white reflectance), or a valid Measurement."""
    kw = {} if r_white is None else {"white_reflectance": r_white}
    out, paths = _read(
        tmp_path_factory.getbasetemp(), {"s": sample, "dark": dark, "white": white}, fit_range_nm=fit_range, **kw
    )
    if isinstance(out, InputError):
        assert any(str(p) in str(out) for p in paths.values()) or "white_reflectance" in str(out), str(out)
    else:
        _check_measurement(out)


@fuzz_settings(0.2)
@given(
    wl=st.lists(st.floats(300, 1000), min_size=2, max_size=40, unique=True).map(sorted),
    data=st.data(),
    spectrasuite=st.booleans(),
    newline=st.sampled_from(_NEWLINES),
    encoding=st.sampled_from(["utf-8", "utf-8-sig", "utf-16", "utf-32"]),
)
def test_well_formed_exports_read_the_numbers_written(tmp_path_factory, wl, data, spectrasuite, newline, encoding):
    """A well-formed export in any line end and Unicode encoding: the wavelengths and values read are the
    numbers written, bit for bit (their repr round-trips), and the pixel count and scans are honoured."""
    values = data.draw(st.lists(st.floats(-1e6, 1e6), min_size=len(wl), max_size=len(wl)))
    scans = data.draw(st.integers(1, 10_000))
    if spectrasuite:
        head = [f"Spectra Averaged: {scans} (USB2G00000)", f"Number of Pixels in Processed Spectrum: {len(wl)}"]
        head.append(_BEGIN[1])
    else:
        head = [f"Scans to average: {scans}", f"Number of Pixels in Spectrum: {len(wl)}", _BEGIN[0]]
    body = [f"{w!r}\t{v!r}" for w, v in zip(wl, values)]
    path = tmp_path_factory.getbasetemp() / f"ov_ok{next(_COUNTER)}.txt"
    path.write_bytes(newline.join(["Data from test Node", *head, *body, _END[1]]).encode(encoding))
    t = read_oceanoptics(path)
    path.unlink()
    np.testing.assert_array_equal(t.wavelength_nm, wl)
    np.testing.assert_array_equal(t.values, values)
    assert t.scans == scans
