"""Fuzzing the fit.json reader (hypothesis): a real fit.json (the shipped version-1 file) with a few of its
values replaced by junk (other types, NaN/Infinity, negative or huge numbers, empty lists and objects), keys
deleted or added, and the file truncated or made invalid UTF-8.

The property, the independent truth here: what an export does with a fit.json from a stranger ends one of two
ways: :func:`read_fit` gives a file whose typed document and fitted model are usable (the model predicts finite
spectra at its own grain sizes), or an InputError names the file; never another exception.
"""

from __future__ import annotations

import copy
import itertools
import json
import pathlib
import warnings

import numpy as np
from hypothesis import given, strategies as st

from naraehon_fit.errors import InputError
from naraehon_fit.outputs.fitfile import read_fit
from tests._fuzz import fuzz_settings

_FIXTURE = json.loads((pathlib.Path(__file__).parent / "data" / "fit_v1_pre_redesign.json").read_text("utf-8"))

_JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.sampled_from([0, -1, 1e308, float("nan"), float("inf"), -0.0, 1e-320, 10**40]),
    st.text(max_size=6),
    st.builds(list),
    st.builds(dict),
    st.builds(lambda: [None, "x"]),
    st.builds(lambda: {"value": "x"}),
)


def _paths(node, prefix=()):
    """Every path (tuple of keys/indices) to a node of ``node``, the top level's keys first."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list) and len(node) <= 4:  # long numeric arrays: their first entry and themselves only
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))
    elif isinstance(node, list) and node:
        yield from _paths(node[0], (*prefix, 0))


# the parts an export reads (the model and parameters) weigh as much as all the rest
_ALL = [p for p in _paths(_FIXTURE) if p]
_CORE = [p for p in _ALL if p[0] in ("model", "parameters", "wavelength_nm", "converged", "fit_json_version")]
_CORE += [p for p in _ALL if p[:3] == ("spectra", 0, "geometry")]


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    if isinstance(node, dict):
        del node[path[-1]]
    else:
        node.pop(path[-1])


@st.composite
def mutations(draw) -> dict:
    """A few changes to the fixture (small, so that hypothesis reports them readably), applied by ``_mutated``."""
    changes = []
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(_CORE if draw(st.booleans()) else _ALL))
        changes.append((path, "delete" if draw(st.integers(0, 3)) == 0 else draw(_JUNK)))
    truncate = draw(st.floats(0.0, 1.0)) if draw(st.integers(0, 8)) == 0 else None
    return {"changes": changes, "truncate": truncate, "bad_utf8": draw(st.integers(0, 12)) == 0}


def _mutated(m: dict) -> bytes:
    doc = copy.deepcopy(_FIXTURE)
    for path, change in m["changes"]:
        try:
            if change == "delete":
                _delete(doc, path)
            else:
                _set(doc, path, copy.deepcopy(change))
        except (KeyError, IndexError, TypeError, AttributeError):
            pass  # an earlier change removed or replaced the parent
    data = json.dumps(doc, allow_nan=True).encode("utf-8")
    if m["truncate"] is not None:
        data = data[: int(m["truncate"] * len(data))]
    return b"\xff" + data if m["bad_utf8"] else data


_COUNTER = itertools.count()


def _use(path: pathlib.Path) -> None:
    """What an export does with a fit.json: read it, type it, build its model and predict."""
    fit = read_fit(path)
    assert isinstance(fit.pigment_name, str) and fit.pigment_name
    fit.document  # noqa: B018 (the typed document is checked on first access)
    model = fit.model
    for size in (model.d_ref_um, 3.0 * model.d_ref_um):
        spectrum = np.asarray(model.predict(size))
        assert spectrum.shape == model.wavelength_nm.shape and np.all(np.isfinite(spectrum))


@fuzz_settings()
@given(m=mutations())
def test_a_strangers_fit_json_is_usable_or_an_input_error_naming_the_file(tmp_path_factory, m):
    path = tmp_path_factory.getbasetemp() / f"fuzz_fit_{next(_COUNTER)}.json"
    path.write_bytes(_mutated(m))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            _use(path)
    except InputError as e:
        assert str(path) in str(e)
    finally:
        path.unlink()


def test_the_unmodified_fixture_is_usable(tmp_path):
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(_FIXTURE), encoding="utf-8")
    _use(path)
