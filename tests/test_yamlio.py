"""The strict YAML loader: what ``yaml.safe_load`` accepts it loads the same (the shipped configs, anchors and
merge keys), and it refuses, naming file and line, what ``safe_load`` silently mangles or takes minutes over
(duplicate keys, alias bombs, recursive aliases, deep nesting)."""

from __future__ import annotations

import pathlib
import time

import pytest
import yaml

from naraehon_fit import load_config
from naraehon_fit.errors import InputError
from naraehon_fit.outputs.scene import load_scene
from naraehon_fit.yamlio import MAX_DEPTH, MAX_NODES, load_yaml

REPO = pathlib.Path(__file__).resolve().parents[1]


def _bomb(width: int = 10, depth: int = 9) -> str:
    lines = ['a0: &a0 ["lol"' + ', "lol"' * (width - 1) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, depth)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("path", sorted((REPO / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_configs_load_as_safe_load_loads_them(path):
    text = path.read_text()
    assert load_yaml(text, str(path))[0] == yaml.safe_load(text)


def test_anchors_aliases_and_merge_keys_load_as_safe_load_loads_them():
    text = "base: &b {x: 1, y: [1, 2]}\nuse: *b\nmerged:\n  <<: *b\n  x: 3\n"
    assert load_yaml(text, "f.yaml")[0] == yaml.safe_load(text)


def test_a_duplicate_key_names_file_second_line_key_path_and_first_line(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("pigment: a\nmeasurements:\n  - file: a.csv\n    grain: 9\n    grain: 10\n")
    e = pytest.raises(InputError, load_config, p).value
    assert e.file == str(p) and e.line == 5 and e.key == "measurements[0].grain"
    assert "duplicate key 'grain' (first given on line 4)" in str(e) and f"{p}:5" in str(e)
    # the same in a scene file
    s = tmp_path / "scene.yaml"
    s.write_text("renderer: pbrt\ncolour: rgb\nrenderer: mitsuba\n")
    e = pytest.raises(InputError, load_scene, s).value
    assert e.line == 3 and e.key == "renderer" and "duplicate key" in str(e)


def test_keys_equal_as_loaded_are_duplicates():
    e = pytest.raises(InputError, load_yaml, "a: 1\n'a': 2\n", "f.yaml").value
    assert e.line == 2
    e = pytest.raises(InputError, load_yaml, "x: {1: a, 0x1: b}\n", "f.yaml").value
    assert e.key == "x.0x1"


def test_an_alias_bomb_is_refused_quickly(tmp_path):
    p = tmp_path / "bomb.yaml"
    p.write_text("pigment: p\nmeasurements: [{file: a.csv, grain: 9}]\n" + _bomb())  # 10**9 strings expanded
    t0 = time.perf_counter()
    e = pytest.raises(InputError, load_config, p).value
    assert time.perf_counter() - t0 < 1.0
    assert f"more than {MAX_NODES} nodes" in str(e) and str(p) in str(e) and e.line is not None
    s = tmp_path / "scene.yaml"
    s.write_text(_bomb())
    t0 = time.perf_counter()
    assert "alias bomb" in str(pytest.raises(InputError, load_scene, s).value)
    assert time.perf_counter() - t0 < 1.0


def test_aliases_within_the_limit_load():
    data, _ = load_yaml(_bomb(10, 4), "f.yaml")  # 10**4 strings
    assert len(data["a3"]) == 10 and data["a3"][0][0][0] == ["lol"] * 10


@pytest.mark.parametrize("text", ["a: &x [1, *x]\n", "a: &x {b: {c: *x}}\n"])
def test_a_recursive_alias_is_refused(text):
    e = pytest.raises(InputError, load_yaml, text, "f.yaml").value
    assert "recursive alias" in str(e) and e.line == 1


@pytest.mark.parametrize(
    "text",
    [
        "a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "\n",
        "a: &a " + "[" * 40 + "1" + "]" * 40 + "\nb: [" * 1 + "[" * 30 + "*a" + "]" * 31 + "\n",
    ],
    ids=["written", "through-aliases"],
)
def test_deep_nesting_is_refused(text):
    e = pytest.raises(InputError, load_yaml, text, "f.yaml").value
    assert f"deeper than {MAX_DEPTH}" in str(e) and e.line is not None


@pytest.mark.parametrize(
    "text,line,what",
    [
        ("a: 1\nb: " + "9" * 5000 + "\n", 2, "4300 digits"),
        ("a: 2001-13-01\n", 1, "month"),
        ("a: 1\nb: x\x07y\n", 2, "special characters"),
        ("a: &x 1\nb: &x 2\n", 2, "duplicate anchor"),
        ("a: !!python/object/apply:os.system ['echo pwned']\n", 1, "constructor"),
    ],
)
def test_other_bad_yaml_is_an_input_error_with_its_line(text, line, what):
    e = pytest.raises(InputError, load_yaml, text, "f.yaml").value
    assert e.line == line and "invalid YAML" in str(e) and what in str(e)
