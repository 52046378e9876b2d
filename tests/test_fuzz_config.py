"""Fuzzing the config loader and the command line with generated configs (hypothesis).

A valid config is mutated: values replaced by wrong types, NaN/Inf, huge or negative numbers, junk strings; keys
deleted or added (unknown, or known ones in the wrong place); a line repeated (a duplicate key); anchors, aliases
and alias bombs added. The independent truth is the promise of the loader's docstring: :func:`load_config`
returns a Config whose measurements load (or fail with an InputError naming the config), or raises an InputError
naming the file and the key or line; never another exception, within a bounded time. A duplicated key line is
always an error naming that line. Through the command line, in process, a bad config exits 2 with the message
on stderr.
"""

from __future__ import annotations

import contextlib
import copy
import io
import itertools
import re
import time
import warnings

import jax
import pytest
import yaml
from hypothesis import given, strategies as st

from naraehon_fit import InputWarning, load_config
from naraehon_fit.cli.main import main
from naraehon_fit.config import Config
from naraehon_fit.errors import InputError
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings

BASE = {
    "pigment": "fuzz",
    "data_root": ".",
    "defaults": {"format": "csv", "geometry": {"incidence_deg": 45, "view_deg": 0, "spot_radius_mm": 0.5}},
    "measurements": [{"file": "a.csv", "grain": 9}, {"file": "a.csv", "grain_size_um": 30.0, "label": "x"}],
    "model": {"grain_law": "paper", "n_basis": 8, "eta_bounds": {"lo": 1.0, "hi": 3.0}, "fixed": {"eta": 1.5}},
    "fit": {"wavelength_nm": {"start": 400, "stop": 700, "step": 10}, "rtol": 1e-8, "max_steps": 100},
    "posterior": {"enabled": False, "n_basis": 12},
    "output": "out",
}
_KEYS = ["pigment", "file", "grain", "grain_size_um", "geometry", "incidence_deg", "lo", "hi", "start", "step"]
_KEYS += ["wavelength_nm", "measurements", "defaults", "model", "fit", "enabled", "sample", "colum", "<<", "1"]
_JUNK_TEXT = st.sampled_from(["", " ", "a.csv", "missing.csv", "../a.csv", "/", "\x00", "a\x00b", "~", "é", "a" * 300])
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.sampled_from([0, -1, 1, 21, 10**30, -(10**30), 2**63]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, 0.0, -0.0]),
    st.text(max_size=10),
    _JUNK_TEXT,
)
_VALUES = st.recursive(
    _SCALARS,
    lambda kids: st.one_of(st.lists(kids, max_size=3), st.dictionaries(st.sampled_from(_KEYS), kids, max_size=3)),
    max_leaves=6,
)


def _paths(node, prefix=()):
    """Every key path of a nested dict/list (the containers' own paths too)."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _get(doc, path):
    for part in path:
        doc = doc[part]
    return doc


def _mutate(draw, doc: dict) -> None:
    """One structural or value mutation of ``doc`` in place."""
    paths = list(_paths(doc))[1:]
    leaves = [p for p in paths if not isinstance(_get(doc, p), (dict, list))]
    path = draw(st.sampled_from(leaves if leaves and draw(st.booleans()) else paths))
    parent = doc
    for part in path[:-1]:
        parent = parent[part]
    kind = draw(st.sampled_from(["value", "value", "delete", "add"]))
    if kind == "value":
        parent[path[-1]] = draw(_VALUES)
    elif kind == "delete":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[draw(st.one_of(st.sampled_from(_KEYS), st.text(min_size=1, max_size=8)))] = draw(_VALUES)
    else:
        parent.append(draw(_VALUES))


def _bomb(width: int, depth: int) -> str:
    """A 'billion laughs' block: ``width ** depth`` strings through ``depth`` levels of aliases."""
    out = ["bomb0: &b0 [" + ", ".join(["lol"] * width) + "]"]
    out += [f"bomb{i}: &b{i} [" + ", ".join([f"*b{i - 1}"] * width) + "]" for i in range(1, depth)]
    return "\n".join("  " + line for line in out)


@st.composite
def configs(draw) -> dict:
    """A generated config's text; ``duplicate``: the line number of a repeated key line (None if none)."""
    doc = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(0, 4))):
        if len(list(_paths(doc))) > 1:
            _mutate(draw, doc)
    extra = draw(st.sampled_from(["", "alias", "merge", "bomb", "sample-bomb", "recursive"]))
    if extra == "sample-bomb" and isinstance(doc.get("defaults"), dict):
        doc["defaults"]["sample"] = "BOMB_HERE"  # inside the free-form sample mapping, where it is valid
    lines = yaml.safe_dump(doc, sort_keys=False, allow_unicode=draw(st.booleans())).splitlines()
    end = len(lines)  # a repeated key line goes before any bomb (which the loader may refuse first)
    for i, line in enumerate(lines):
        m = re.match(r"^( *)sample: BOMB_HERE$", line)
        if m:
            end = i
            bomb = _bomb(draw(st.integers(2, 12)), draw(st.integers(1, 12)))
            lines[i : i + 1] = [f"{m[1]}sample:"] + [m[1] + b for b in bomb.splitlines()]
            break
    duplicate = None
    keyed = [i for i, line in enumerate(lines[:end]) if re.match(r"^ *[A-Za-z_]\w*:( |$)", line)]
    if keyed and draw(st.booleans()):
        i = draw(st.sampled_from(keyed))
        lines.insert(i + 1, lines[i])
        duplicate = i + 2
    if extra == "alias":
        lines += ["x-anchor: &g {incidence_deg: 45, view_deg: 0}", "x-use: *g"]
    elif extra == "merge":
        lines += ["x-base: &m {grain: 9}", "x-use: {<<: *m, grain: 10}"]
    elif extra == "bomb":
        lines += ["x-bomb:", _bomb(draw(st.integers(2, 12)), draw(st.integers(1, 12)))]
    elif extra == "recursive":
        lines += ["x-loop: &r [1, *r]"]
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    return {"text": newline.join(lines) + newline, "duplicate": duplicate}


_COUNTER = itertools.count()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A folder holding the data file the base config reads (380-720 nm, every 5 nm)."""
    d = tmp_path_factory.mktemp("fuzz_config").resolve()
    (d / "a.csv").write_text("wavelength_nm,r\n" + "".join(f"{w},{0.2 + 0.0003 * w}\n" for w in range(380, 721, 5)))
    return d


def _load(path):
    """The property's run: load the config, then its measurements, the fit grid and the output folder."""
    cfg = load_config(path)
    assert isinstance(cfg, Config)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        try:
            cfg.load_measurements(resample=True)
        except InputError as e:
            assert str(path) in str(e), str(e)
    cfg.output_dir  # noqa: B018 - the command line resolves it before writing


@fuzz_settings()
@given(generated=configs())
def test_load_config_returns_a_config_or_names_file_and_key(folder, generated, monkeypatch_env):
    path = folder / f"c{next(_COUNTER)}.yaml"
    path.write_bytes(generated["text"].encode())
    t0 = time.perf_counter()
    try:
        _load(path)
    except InputError as e:
        assert str(path) in str(e) and (e.key is not None or e.line is not None), str(e)
        if generated["duplicate"] is not None:
            assert re.search("duplicate (key|anchor)", str(e)) and e.line == generated["duplicate"], str(e)
    else:
        assert generated["duplicate"] is None, "a duplicate key was accepted"
    finally:
        path.unlink()
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS


@pytest.fixture(scope="module")
def monkeypatch_env():
    """No data root from the environment; wide, plain stderr; JAX's cache settings restored after the CLI runs."""
    keys = ("jax_persistent_cache_min_compile_time_secs", "jax_persistent_cache_min_entry_size_bytes")
    saved = {k: getattr(jax.config, k) for k in keys}
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("NARAEHON_DATA", raising=False)
        mp.setenv("COLUMNS", "100000")
        mp.setenv("NO_COLOR", "1")
        yield
    for k, v in saved.items():
        jax.config.update(k, v)


_BAD = st.sampled_from(
    [
        ("colour: red\n", "colour"),
        ("pigment: again\n", "pigment"),
        ("fit:\n  max_steps: many\n", "fit"),
        ("x-bomb:\n" + _bomb(10, 9) + "\n", "x-bomb"),
        ("model: {grain_law: cubic}\n", "model"),
        ("fit: {wavelength_nm: {start: .nan, stop: 700, step: 10}}\n", "fit"),
    ]
)


@fuzz_settings(share=0.05)
@given(bad=_BAD, where=st.integers(0, 20))
def test_cli_exits_2_with_the_message_on_stderr(folder, monkeypatch_env, bad, where):
    text, key = bad
    lines = yaml.safe_dump({k: v for k, v in BASE.items() if k not in ("model", "fit")}, sort_keys=False)
    lines = lines.splitlines(keepends=True)
    top = [i for i, line in enumerate(lines) if not line.startswith((" ", "-"))] + [len(lines)]
    i = top[where % len(top)]
    path = folder / f"cli{next(_COUNTER)}.yaml"
    path.write_text("".join(lines[:i]) + text + "".join(lines[i:]))
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err):
        rc = main(["--config", str(path), "--quiet", "--no-posterior", "--out", str(folder / "cli_out")])
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS
    assert rc == 2
    message = err.getvalue().replace("\n", "")
    assert "input error" in message and str(path) in message and key in message, message
    assert "Traceback" not in message
    assert not (folder / "cli_out").exists()
    path.unlink()
