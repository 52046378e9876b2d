"""Fuzzing the scene file (hypothesis): generated scenes with wrong types, NaN/Inf/huge numbers, unknown keys and
repeated key lines. The property, from load_scene's docstring: a Scene, or an InputError naming the file and the
key or line; never another exception, within a bounded time."""

from __future__ import annotations

import itertools
import time

import yaml
from hypothesis import given, strategies as st

from naraehon_fit.errors import InputError
from naraehon_fit.outputs.scene import Scene, load_scene
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings

_KEYS = ["renderer", "colour", "pigments", "tables", "swatch_geometry", "name", "grains", "grain_sizes_um"]
_KEYS += ["incidence_deg", "view_deg", "azimuth_deg", "spectral", "x"]
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from([10**400, -1, 0, 9, 14, 45, 1e308, float("nan"), float("inf"), -float("inf")]),
    st.floats(),
    st.sampled_from(["pbrt", "mitsuba", "rgb", "spectral", "profile", "swatches", "gunjo", "", "\x00"]),
    st.text(max_size=6),
)
_VALUES = st.recursive(
    _SCALARS,
    lambda kids: st.one_of(st.lists(kids, max_size=3), st.dictionaries(st.sampled_from(_KEYS), kids, max_size=4)),
    max_leaves=10,
)
_LISTS = st.one_of(st.lists(_SCALARS, max_size=3), _VALUES)
_PIGMENT = st.fixed_dictionaries(
    {}, optional={"name": _SCALARS, "grains": _LISTS, "grain_sizes_um": _LISTS, "x": _VALUES}
)
_GEOMETRY = st.fixed_dictionaries({}, optional={k: _SCALARS for k in ("incidence_deg", "view_deg", "azimuth_deg", "x")})
_SCENES = st.fixed_dictionaries(
    {},
    optional={
        "renderer": _SCALARS,
        "colour": _SCALARS,
        "pigments": st.one_of(st.lists(_PIGMENT, max_size=3), _VALUES),
        "tables": _LISTS,
        "swatch_geometry": st.one_of(_GEOMETRY, _VALUES),
        "x": _VALUES,
    },
)
_COUNTER = itertools.count()


@fuzz_settings(share=0.5)
@given(scene=_SCENES, repeat=st.integers(-1, 30))
def test_load_scene_returns_a_scene_or_names_file_and_key(tmp_path_factory, scene, repeat):
    lines = yaml.safe_dump(scene, sort_keys=False).splitlines()
    if 0 <= repeat < len(lines) and ":" in lines[repeat] and not lines[repeat].lstrip().startswith("-"):
        lines.insert(repeat + 1, lines[repeat])  # a repeated key line (or, inside a flow scalar, harmless)
    path = tmp_path_factory.getbasetemp() / f"scene_{next(_COUNTER)}.yaml"
    path.write_text("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    try:
        assert isinstance(load_scene(path), Scene)
    except InputError as e:
        assert str(path) in str(e) and (e.key is not None or e.line is not None), str(e)
    finally:
        path.unlink()
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS
