"""Fuzzing the reader of the project's JSON measurement form (hypothesis): documents with keys missing, extra or
of the wrong type, empty and one-point spectra, NaN/Infinity literals, unsorted or duplicated wavelengths, std of
the wrong length or negative, odd geometry values, deep nesting, invalid UTF-8 and truncated files.

The property, the independent truth here (as for the CSV/TSV reader): :func:`read_measurement` returns a
Measurement that keeps the promises a Measurement makes (checked by ``_check_measurement``, written without the
reader's code), or raises an InputError naming the file; never another exception, and within a bounded time.
"""

from __future__ import annotations

import itertools
import json
import time
import warnings

from hypothesis import given, strategies as st

from naraehon_fit import InputWarning, read_measurement
from naraehon_fit.errors import InputError
from naraehon_fit.spectra.measurement import JSON_FORMAT
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings
from tests.spectra.test_fuzz_readers import _check_measurement

_NUMBER = st.one_of(
    st.floats(min_value=-0.05, max_value=1.2),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.sampled_from([0, 1, -1, 1e308, -1e308, 5e-324]),
)
_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=8),
    st.just({}),
    st.just([[]]),
    st.lists(st.text(max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@st.composite
def _wavelengths(draw) -> list:
    n = draw(st.integers(0, 12))
    start = draw(st.sampled_from([300.0, 380.0, 400.0, 0.5, 1e300]))
    step = draw(st.sampled_from([10.0, 1.0, 1e-9, -5.0, 0.0]))
    wl: list = [start + step * i for i in range(n)]
    for _ in range(draw(st.integers(0, 2)) if n else 0):
        wl[draw(st.integers(0, n - 1))] = draw(st.one_of(_NUMBER, _JUNK))
    return wl


@st.composite
def documents(draw) -> bytes:
    """A JSON measurement document, mostly well-formed, with a few things wrong (or none)."""
    wl = draw(_wavelengths())
    n = len(wl)
    doc: dict = {
        "format": draw(st.sampled_from([JSON_FORMAT, JSON_FORMAT, "other", 1])),
        "version": draw(st.sampled_from([1, 1, 2, "1", None])),
        "wavelength_nm": wl,
        "values": draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)),
    }
    for _ in range(draw(st.integers(0, 2)) if n else 0):
        doc["values"][draw(st.integers(0, n - 1))] = draw(st.one_of(_NUMBER, _JUNK))
    if draw(st.booleans()):
        size = draw(st.sampled_from([n, n, max(n - 1, 0), n + 1]))
        doc["std"] = draw(st.lists(st.one_of(st.floats(0.0, 0.01), _NUMBER), min_size=size, max_size=size))
    if draw(st.booleans()):
        geometry = {
            "incidence_deg": draw(st.one_of(st.floats(-10, 100), _JUNK)),
            "view_deg": draw(st.one_of(st.floats(0, 89), _JUNK)),
            "spot_radius_mm": draw(st.one_of(st.none(), st.floats(-1, 2), _JUNK)),
            "kind": draw(st.sampled_from(["bidirectional", "hemispherical", "sideways"])),
        }
        doc["geometry"] = {k: v for k, v in geometry.items() if draw(st.booleans())}
    for key in ("grain", "grain_size_um", "sample", "provenance"):
        if draw(st.integers(0, 3)) == 0:
            doc[key] = draw(st.one_of(_NUMBER, _JUNK))
    if draw(st.integers(0, 5)) == 0:
        doc[draw(st.text(min_size=1, max_size=6))] = 1
    for key in list(doc):
        if draw(st.integers(0, 10)) == 0:
            del doc[key]
    text = json.dumps(doc, allow_nan=True)
    if draw(st.integers(0, 8)) == 0:
        depth = draw(st.sampled_from([10, 100_000]))
        text = text[:-1] + ', "sample": ' + "[" * depth + "]" * depth + "}"
    data = text.encode("utf-8")
    if draw(st.integers(0, 6)) == 0:
        data = data.replace(b'"', b'"\xff', 1)  # invalid UTF-8
    if draw(st.integers(0, 6)) == 0:
        data = data[: draw(st.integers(0, len(data)))]  # truncated
    return data


_COUNTER = itertools.count()


@fuzz_settings()
@given(data=documents())
def test_json_reader_returns_a_valid_measurement_or_names_the_file(tmp_path_factory, data):
    path = tmp_path_factory.getbasetemp() / f"fuzz_json_{next(_COUNTER)}.json"
    path.write_bytes(data)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputWarning)
            m = read_measurement(path)
    except InputError as e:
        assert str(path) in str(e)
    else:
        _check_measurement(m)
        assert m.grain is None or (type(m.grain) is int and m.grain > 0)
        assert m.grain_size_um is None or 0 < m.grain_size_um < float("inf")
        assert isinstance(m.sample, dict)
    finally:
        path.unlink()
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS


def test_a_directory_or_unreadable_bytes_are_input_errors_naming_the_file(tmp_path):
    folder = tmp_path / "a.json"
    folder.mkdir()
    for path in (folder, tmp_path / "missing.json"):
        try:
            read_measurement(path)
        except InputError as e:
            assert str(path) in str(e)
        else:
            raise AssertionError(f"{path} was read")
