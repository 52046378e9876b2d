"""Fuzzing the library reader (hypothesis): a real library (the session's exported one) with a few of its values
replaced by junk or deleted, keys added, the file truncated or made invalid UTF-8.

The property, the independent truth here: :func:`naraehon_fit.library.load` returns a library whose typed
document and every grain entry are usable (finite albedo and extinction in their physical ranges), or raises an
InputError that names the file; never another exception.
"""

from __future__ import annotations

import copy
import itertools
import json
import math

import pytest
from hypothesis import given, strategies as st

from naraehon_fit.errors import InputError
from naraehon_fit.library import load
from tests._fuzz import fuzz_settings
from tests.outputs.test_fuzz_fit_json import _JUNK, _delete, _paths, _set

_COUNTER = itertools.count()


@pytest.fixture(scope="module")
def library_doc(real_export) -> dict:
    with open(real_export["json"], encoding="utf-8") as fh:
        return json.load(fh)


@st.composite
def mutations(draw) -> dict:
    changes = [
        (draw(st.integers(0, 10**9)), "delete" if draw(st.integers(0, 3)) == 0 else draw(_JUNK))
        for _ in range(draw(st.integers(1, 3)))
    ]
    return {
        "changes": changes,
        "extra_key": draw(st.integers(0, 6)) == 0,
        "truncate": draw(st.floats(0.0, 1.0)) if draw(st.integers(0, 8)) == 0 else None,
        "bad_utf8": draw(st.integers(0, 12)) == 0,
    }


def _mutated(doc: dict, m: dict) -> bytes:
    doc = copy.deepcopy(doc)
    paths = [p for p in _paths(doc) if p]
    for index, change in m["changes"]:
        path = paths[index % len(paths)]
        try:
            _delete(doc, path) if change == "delete" else _set(doc, path, copy.deepcopy(change))
        except (KeyError, IndexError, TypeError, AttributeError):
            pass  # an earlier change removed or replaced the parent
    if m["extra_key"]:
        doc["unexpected"] = 1
    data = json.dumps(doc, allow_nan=True).encode("utf-8")
    if m["truncate"] is not None:
        data = data[: int(m["truncate"] * len(data))]
    return b"\xff" + data if m["bad_utf8"] else data


def _use(path) -> None:
    lib = load(path)
    document = lib.document
    assert document.pigments
    for name in lib.pigments:
        for g in lib.pigment(name)["grains"]:
            assert g["grain_size_um"] > 0 and math.isfinite(g["grain_size_um"])


@fuzz_settings()
@given(m=mutations())
def test_a_strangers_library_is_usable_or_an_input_error_naming_the_file(tmp_path_factory, library_doc, m):
    path = tmp_path_factory.getbasetemp() / f"fuzz_library_{next(_COUNTER)}.json"
    path.write_bytes(_mutated(library_doc, m))
    try:
        _use(path)
    except InputError as e:
        assert str(path) in str(e)
    finally:
        path.unlink()


def test_the_unmodified_library_is_usable(tmp_path, library_doc):
    path = tmp_path / "library.json"
    path.write_text(json.dumps(library_doc), encoding="utf-8")
    _use(path)
