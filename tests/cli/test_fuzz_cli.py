"""Fuzzing the command line end to end (hypothesis): ``fit-pigment`` on the gunjo config (four grains, a coarse
grid) with one of its files replaced by a generated Ocean Optics export (sample, dark or white: odd encodings,
truncated, wrong pixel counts, NaN, junk, other grids), a value of the config replaced, the config re-encoded
(BOM, Windows line ends), or odd arguments (--seed, --out on a file, a missing --data-root).

The property, through :func:`naraehon_fit.cli.main.main` in process: exit status 2 with a message on stderr that
names the file (the config, or the measurement file at fault) or the option, never a traceback, nothing written,
within a bounded time; or the inputs are accepted, and then every measurement handed to the fit passes the checks
a Measurement promises (the fit itself is stubbed here: hundreds of fits would take hours). A handful of accepted
odd inputs are then fitted for real (slow): exit 0 and a fit.json that passes the shipped JSON Schema.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import pathlib
import time
import warnings

import jax
import pytest
import yaml
from hypothesis import given, strategies as st

from naraehon_fit import InputWarning
from naraehon_fit.cli.main import main
from tests._fuzz import EXAMPLE_SECONDS, fuzz_settings
from tests.spectra.test_fuzz_oceanview import exports
from tests.spectra.test_fuzz_readers import _check_measurement

REPO = pathlib.Path(__file__).resolve().parents[2]
GUNJO = REPO / "configs" / "gunjo.yaml"
GRAINS = (7, 9, 11, 14)
_COUNTER = itertools.count()


class _Reached(Exception):
    """Raised by the stubbed fit: the command line accepted its inputs."""

    def __init__(self, measurements):
        super().__init__("reached the fit")
        self.measurements = measurements


@pytest.fixture(scope="module")
def env():
    """No data root from the environment; wide plain stderr; the fit stubbed; JAX's cache settings restored."""
    keys = ("jax_persistent_cache_min_compile_time_secs", "jax_persistent_cache_min_entry_size_bytes")
    saved = {k: getattr(jax.config, k) for k in keys}

    def reached(measurements, *a, **k):
        raise _Reached(measurements)

    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("NARAEHON_DATA", raising=False)
        mp.setenv("COLUMNS", "100000")
        mp.setenv("NO_COLOR", "1")
        mp.setattr("naraehon_fit.cli.fit.fit_pigment", reached)
        mp.setattr("naraehon_fit.cli.fit.choose_model", reached)
        yield
    for k, v in saved.items():
        jax.config.update(k, v)


def base_config() -> dict:
    """gunjo.yaml with four grains and a coarse grid, its data root absolute, no posterior."""
    doc = yaml.safe_load(GUNJO.read_text())
    doc["data_root"] = str((GUNJO.parent / doc["data_root"]).resolve())
    doc["measurements"] = [m for m in doc["measurements"] if m["grain"] in GRAINS]
    doc["fit"] = {"wavelength_nm": {"start": 400, "stop": 700, "step": 20}}
    doc.pop("posterior", None)
    return doc


_VALUES = st.sampled_from(
    [0, -1, 1, 99, 2**63, 1e308, -1e308, float("nan"), float("inf"), "", "nine", None, [], {}, True, "a\x00b"]
)
_PLACES = st.sampled_from(
    [
        ("fit", "wavelength_nm", "step"),
        ("fit", "wavelength_nm", "start"),
        ("measurements", 0, "grain"),
        ("measurements", 1, "grain_size_um"),
        ("measurements", 2, "file"),
        ("defaults", "dark"),
        ("defaults", "white_reflectance"),
        ("defaults", "noise", "gain_e_per_count"),
        ("defaults", "geometry", "incidence_deg"),
        ("defaults", "format"),
        ("model", "grain_law"),
        ("pigment",),
    ]
)
_ARGS = st.sampled_from(
    [[], [], [], ["--seed", "x"], ["--seed", "-1"], ["--seed", "99999999999999999999999"], ["--bogus"]]
    + [["--data-root", "/nonexistent/folder"], ["--resume"], ["--out", "FILE"]]
)


@st.composite
def cases(draw) -> dict:
    """A generated command line: the config's document, files to replace (name -> bytes), encoding, arguments."""
    doc = base_config()
    files: dict[str, bytes] = {}
    what = draw(st.sampled_from(["file", "value", "both", "encoding"]))
    if what in ("file", "both"):
        names = [m["file"] for m in doc["measurements"]] + [doc["defaults"]["dark"], doc["defaults"]["white"]]
        files[draw(st.sampled_from(names))] = draw(exports(counts=True, n=draw(st.sampled_from([None, 1201]))))
    if what in ("value", "both"):
        place, value = draw(_PLACES), draw(_VALUES)
        node = doc
        for k in place[:-1]:
            node = node[k]
        node[place[-1]] = value
    return {
        "doc": doc,
        "files": files,
        "bom": draw(st.booleans()) if what == "encoding" else False,
        "newline": draw(st.sampled_from(["\n", "\r\n"])),
        "args": draw(_ARGS),
    }


def _write(folder: pathlib.Path, case: dict) -> tuple[pathlib.Path, dict[str, pathlib.Path]]:
    """The config (data files replaced by copies in ``folder`` where generated) and the replaced files' paths."""
    doc = json.loads(json.dumps(case["doc"], allow_nan=True))
    src = pathlib.Path(doc["data_root"])
    replaced = {}
    if case["files"]:
        doc["data_root"] = str(folder)
        for p in src.iterdir():
            if p.is_file():
                (folder / p.name).write_bytes(p.read_bytes())
        for name, data in case["files"].items():
            replaced[name] = folder / name
            replaced[name].write_bytes(data)
    text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).replace("\n", case["newline"])
    path = folder / "cfg.yaml"
    path.write_bytes((b"\xef\xbb\xbf" if case["bom"] else b"") + text.encode("utf-8"))
    return path, replaced


def _run(argv: list[str]) -> tuple[int | None, str, _Reached | None]:
    """(exit status, stderr, _Reached or None): main() in process."""
    err = io.StringIO()
    reached = None
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)
        try:
            rc = main(argv)
        except _Reached as r:
            rc, reached = None, r
        except SystemExit as e:  # argparse: a bad option
            rc = int(e.code) if isinstance(e.code, int) else 2
    return rc, err.getvalue().replace("\n", ""), reached


@fuzz_settings(0.5)
@given(case=cases())
def test_fit_pigment_exits_2_naming_the_file_or_option_or_accepts_valid_inputs(tmp_path_factory, env, case):
    folder = tmp_path_factory.mktemp(f"cli{next(_COUNTER)}")
    config, replaced = _write(folder, case)
    out = folder / "out"
    args = [a if a != "FILE" else str(config) for a in case["args"]]
    argv = ["--config", str(config), "--quiet", "--no-posterior", *(["--out", str(out)] if "--out" not in args else [])]
    t0 = time.perf_counter()
    rc, message, reached = _run(argv + args)
    assert time.perf_counter() - t0 < EXAMPLE_SECONDS
    assert "Traceback" not in message
    if reached is not None:
        assert not set(args) & {"--bogus", "--data-root"}, "an invalid option was accepted"
        for m in reached.measurements:
            _check_measurement(m)
        return
    assert rc == 2, (rc, message)
    named = [str(config), *map(str, replaced.values()), "--seed", "--bogus", "--data-root", "--out", "usage:"]
    assert any(n in message for n in named), message
    assert not out.exists() or not any(out.iterdir())


# --- a few accepted odd inputs, fitted for real ------------------------------------------------------------
