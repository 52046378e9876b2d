"""The strict JSON loader: what it refuses, each with the file (and line) named, and what it reads unchanged."""

from __future__ import annotations

import json

import pytest

from naraehon_fit.errors import InputError
from naraehon_fit.jsonio import parse_json, read_json


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b'{"a": 1, "a": 2}', "duplicate key 'a'"),
        (b'{"a": NaN}', "NaN is not JSON"),
        (b'{"a": [Infinity]}', "Infinity is not JSON"),
        (b'{"a": -Infinity}', "-Infinity is not JSON"),
        (b'{"a": \xff}', "not UTF-8"),
        (b'{"a": 1', "not valid JSON"),
        (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    ],
)
def test_refused_with_the_file_named(tmp_path, data, message):
    path = tmp_path / "x.json"
    path.write_bytes(data)
    with pytest.raises(InputError, match=message) as e:
        read_json(path)
    assert str(path) in str(e.value)


def test_folder_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        read_json(tmp_path, "fit file")
    with pytest.raises(InputError, match="fit file not found"):
        read_json(tmp_path / "none.json", "fit file")


def test_the_line_of_a_syntax_error_is_named():
    with pytest.raises(InputError) as e:
        parse_json(b'{\n "a": 1,\n "b": ]\n}', "f.json")
    assert str(e.value).startswith("f.json:3:")


def test_valid_json_reads_as_the_standard_library_reads_it():
    doc = {"a": [1, 2.5, None, True, "\u00e9"], "b": {"c": {"d": []}}, "e": 1e-300}
    text = json.dumps(doc)
    assert parse_json(text.encode("utf-8")) == json.loads(text)
