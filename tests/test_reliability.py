"""Reliability (issue 16 §2, §3): concurrent writers, damaged caches, SIGKILL, a full disk, names from strangers,
nothing loaded executes code, input size limits.

The long trials (20 kills of each kind, concurrent fit-pigment runs) are ``benchmarks/reliability.py`` (``make
stress``); the tests here run one or two trials of the same probes. Truths: a file's embedded SHA-256 of its own
body (one complete version), numbers computed without the cache, the resolved paths of the files written.
"""

from __future__ import annotations

import errno
import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from benchmarks import reliability
from naraehon_fit.errors import InputError
from naraehon_fit.files import MAX_INPUT_BYTES, WriteFailed, read_input, write_atomic, write_text_atomic
from naraehon_fit.spectra.readers.base import read_lines

REPO = pathlib.Path(__file__).resolve().parents[1]

# --- atomic writes: concurrent writers, SIGKILL, a full disk -----------------------------------------------


def test_concurrent_writers_leave_complete_versions_and_no_temporaries(tmp_path):
    probe = reliability.concurrent_writers(3, tmp_path, seconds=2.0)
    assert not probe.failures, probe.failures
    assert probe.trials > 10  # reads made while the three wrote


def test_sigkill_mid_write_keeps_the_old_version_and_the_next_write_cleans_up(tmp_path):
    probe = reliability.kill_writer(2, tmp_path, seed=1)
    assert probe.trials == 2 and not probe.failures, probe.failures


def test_a_live_writers_temporary_file_is_not_removed(tmp_path):
    """Another live process's temporary file (this process's id: alive) survives a write of the same file."""
    target = tmp_path / "fit.json"
    write_text_atomic(target, "{}")
    pending = tmp_path / f".fit.json.{reliability_host()}-{os.getpid()}.abcd.tmp"
    pending.write_text("half")
    dead = tmp_path / f".fit.json.{reliability_host()}-{_dead_pid()}.efgh.tmp"
    dead.write_text("half")
    write_text_atomic(target, '{"a": 1}')
    assert pending.exists() and not dead.exists()
    assert json.loads(target.read_text()) == {"a": 1}


def reliability_host() -> str:
    """The host part of this process's temporary names."""
    import socket

    return "".join(c if c.isalnum() else "-" for c in socket.gethostname())[:32]


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


@pytest.mark.parametrize("where", ["write", "fsync", "replace"])
def test_full_disk_is_a_clear_error_and_nothing_is_half_written(tmp_path, monkeypatch, where):
    """ENOSPC in the write, the fsync or the rename: WriteFailed (an InputError and an OSError) naming the file
    and the cause; the earlier version untouched; no temporary file left."""
    target = tmp_path / "fit.json"
    write_text_atomic(target, '{"old": true}')

    def enospc(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def write(tmp: str) -> None:
        pathlib.Path(tmp).write_text('{"new": ')  # half of it
        if where == "write":
            enospc()

    if where != "write":
        monkeypatch.setattr(f"naraehon_fit.files.os.{where}", enospc)
    with pytest.raises(WriteFailed) as info:
        write_atomic(target, write)
    e = info.value
    assert isinstance(e, InputError) and isinstance(e, OSError) and e.errno == errno.ENOSPC
    assert str(target) in str(e) and os.strerror(errno.ENOSPC) in str(e)
    monkeypatch.undo()
    assert json.loads(target.read_text()) == {"old": True}
    assert reliability.stray_temporaries(tmp_path) == []


def test_full_disk_in_an_export_exits_2_with_the_file_named(tmp_path, monkeypatch, capsys):
    from naraehon_fit.cli.main import main
    from tests.outputs._export_fixtures import write_truth_fit

    fit = write_truth_fit(tmp_path / "fit")

    def enospc(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("naraehon_fit.files.os.fsync", enospc)
    out = tmp_path / "lib" / "library.json"
    scene = tmp_path / "scene.yaml"
    scene.write_text("tables: []\n")  # the library alone
    assert main(["export", "--fit", fit, "--scene", str(scene), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and str(out) in err and "Traceback" not in err
    assert not out.exists() and reliability.stray_temporaries(tmp_path) == []


# --- caches: concurrent writers, damaged entries -------------------------------------------------------------

_CACHED = textwrap.dedent(
    """
    import json, sys, warnings
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from naraehon_fit.startup.jax_cache import enable_compilation_cache
    from naraehon_fit.startup.programs import call_cached
    caught = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        enable_compilation_cache()
        x = jnp.linspace(0.0, 1.0, 64)
        make = lambda: jax.jit(lambda x: jnp.cumsum(jnp.sin(3 * x) ** 2) @ x)
        stats = {}
        out = call_cached(make, ["tests/test_reliability", sys.argv[1]], x, stats=stats)
    names = sorted({type(w.message).__name__ for w in caught})
    from naraehon_fit.startup.programs import _environment_digest  # the package's source: other edits change it
    print(json.dumps({"out": float(out), "cache": stats["program_cache"], "warnings": names, "src": _environment_digest()}))
    """
)


def _truth() -> float:
    """The cached function's value, computed without JAX (NumPy, float64)."""
    x = np.linspace(0.0, 1.0, 64)
    return float(np.cumsum(np.sin(3 * x) ** 2) @ x)


def _run_cached(script: pathlib.Path, cache: pathlib.Path, key: str, n: int = 1) -> list[dict]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "NARAEHON_FIT_CACHE_DIR": str(cache)}
    procs = [
        subprocess.Popen([sys.executable, str(script), key], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        for _ in range(n)
    ]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err.decode()[-2000:]
        outs.append(json.loads(out.decode().strip().splitlines()[-1]))
    return outs


def _entries(cache: pathlib.Path) -> list[pathlib.Path]:
    return [*cache.glob("*-cache"), *cache.glob("naraehon_fit_programs/*.jaxexport")]


def test_caches_survive_concurrent_writers(tmp_path):
    """Two processes fill an empty cache folder at once (the same program): all get the true value and leave
    one valid program file and no temporaries; a later run hits."""
    script = tmp_path / "cached.py"
    script.write_text(_CACHED)
    cache = tmp_path / "cache"
    first = _run_cached(script, cache, "k1", n=2)
    for r in first:
        assert r["out"] == pytest.approx(_truth(), rel=1e-12) and r["warnings"] == []
    assert len(list(cache.glob("naraehon_fit_programs/*.jaxexport"))) == len({r["src"] for r in first})
    assert reliability.stray_temporaries(cache) == []
    (hit,) = _run_cached(script, cache, "k1")
    # (a program is keyed by the package's source: where someone edited it meanwhile, a new key is stored)
    assert hit["cache"] == ("hit" if hit["src"] == first[-1]["src"] else "stored") and hit["warnings"] == []


def test_damaged_caches_warn_give_the_same_value_and_are_rebuilt(tmp_path):
    """Every entry of both caches truncated or overwritten: a CacheWarning, the true value again, and the entries
    rebuilt (the run after is silent and hits)."""
    import random

    script = tmp_path / "cached.py"
    script.write_text(_CACHED)
    cache = tmp_path / "cache"
    _run_cached(script, cache, "k2")
    assert reliability.damage_caches(cache, random.Random(3)) >= 2
    (damaged,) = _run_cached(script, cache, "k2")
    assert damaged["out"] == pytest.approx(_truth(), rel=1e-12)
    assert damaged["warnings"] == ["CacheWarning"] and damaged["cache"] == "stored"
    for p in _entries(cache):  # settled, so that the next run checks the rebuilt entries too
        os.utime(p, (time.time() - 3600, time.time() - 3600))
    (again,) = _run_cached(script, cache, "k2")
    assert again["warnings"] == [] and again["cache"] == ("hit" if again["src"] == damaged["src"] else "stored")
    assert again["out"] == pytest.approx(_truth(), rel=1e-12)


def test_damaged_jax_entries_are_removed_once_and_young_ones_left(tmp_path):
    from naraehon_fit.startup.jax_cache import CacheWarning, discard_damaged_entries

    good = tmp_path / "a-cache"
    good.write_bytes(__import__("zlib").compress(b"x" * 1000))
    bad = tmp_path / "b-cache"
    bad.write_bytes(b"garbage")
    young = tmp_path / "c-cache"
    young.write_bytes(b"being written")
    for p in (good, bad):
        os.utime(p, (time.time() - 3600, time.time() - 3600))
    with pytest.warns(CacheWarning, match="b-cache"):
        assert discard_damaged_entries(tmp_path) == ["b-cache"]
    assert good.exists() and not bad.exists() and young.exists()
    assert discard_damaged_entries(tmp_path) == []  # checked once: the record holds a-cache


# --- SIGKILL while sampling, then resume ------------------------------------------------------------------


def test_sigkill_while_sampling_then_resume_loses_no_step(tmp_path):
    probe = reliability.kill_sampler(1, tmp_path, seed=2)
    assert probe.trials == 1 and not probe.failures, probe.failures


# --- files from strangers: names, code, sizes -------------------------------------------------------------

STRANGE_NAMES = [
    "../../escaped",
    "/etc/passwd",
    "a/../../b",
    "..",
    "C:\\Windows\\system32",
    "nul\x00byte",
    "CON",
    "NUL",
    "AUX",
    "com1",
    "x" * 400,
    "ünïcødé 絵本",
    "",
    " ",
    "$(rm -rf ~)",
]


@pytest.mark.parametrize("name", STRANGE_NAMES)
def test_material_ids_are_safe_file_names(name):
    from naraehon_fit.outputs.renderers import material_id

    mid = material_id(name, {"grain": 9})
    assert re.fullmatch(r"[A-Za-z0-9_]{1,80}", mid), mid  # no separator, dot or NUL; short enough for any FS


@pytest.mark.parametrize("name", STRANGE_NAMES)
def test_safe_names_cannot_leave_their_folder(tmp_path, name):
    from naraehon_fit.files import safe_name

    s = safe_name(name)
    assert re.fullmatch(r"[A-Za-z0-9_]{0,64}", s), s
    assert s.upper() not in ("CON", "PRN", "AUX", "NUL", "COM1", "LPT1")
    if s:
        assert (tmp_path / s).resolve().parent == tmp_path.resolve()
    assert safe_name("x" * 400) != safe_name("x" * 401)  # long names stay distinct (their digest)


@pytest.mark.parametrize("fmt", ["pbrt", "mitsuba", "blender", "json", "exr"])
def test_an_export_writes_only_inside_its_folder_whatever_the_pigment_name(tmp_path, fmt):
    from naraehon_fit.outputs.export import export
    from naraehon_fit.outputs.scene import Scene
    from tests.outputs._export_fixtures import truth_fit_doc

    fits = []
    for i, name in enumerate(STRANGE_NAMES[:4] + ["x" * 400, "CON"]):
        doc = truth_fit_doc()
        doc["pigment"] = name
        (tmp_path / f"fit{i}").mkdir()
        fits.append(str(tmp_path / f"fit{i}" / "fit.json"))
        pathlib.Path(fits[-1]).write_text(json.dumps(doc))
    out = tmp_path / "export" / "inside"
    target = out if fmt != "json" else out / "library.json"
    scene = Scene(tables=()) if fmt == "json" else None
    written = export(fits, str(target), fmt=fmt, scene=scene)
    assert written
    for w in written:
        assert pathlib.Path(w).resolve().is_relative_to(out.resolve()), w
    outside = {p for p in tmp_path.rglob("*") if p.is_file()} - {pathlib.Path(w) for w in written}
    assert all(p.name == "fit.json" for p in outside), outside


def test_default_output_folder_stays_inside_out_whatever_the_pigment(tmp_path):
    from naraehon_fit.config import load_config

    cfg = tmp_path / "c.yaml"
    cfg.write_text("pigment: ../../escaped\nmeasurements:\n  - {file: a.csv, grain: 9}\n")
    assert load_config(cfg).output_dir.is_relative_to((tmp_path / "out").resolve())


def test_a_plain_pigment_name_keeps_its_folder_name(tmp_path):
    from naraehon_fit.config import load_config

    cfg = tmp_path / "c.yaml"
    cfg.write_text("pigment: gunjo-artificial_9.5\nmeasurements:\n  - {file: a.csv, grain: 9}\n")
    assert load_config(cfg).output_dir == (tmp_path / "out" / "gunjo-artificial_9.5").resolve()


_UNSAFE = [
    (r"\bimport pickle\b|\bpickle\.load|\bcPickle\b|\bdill\b|\bshelve\b|\bmarshal\.load", "pickle-like loaders"),
    (r"(?<![\w.])eval\(|(?<![\w.])exec\(|\bcompile\([^)]*['\"]exec['\"]", "eval/exec"),
    (r"yaml\.load\((?![^)]*SafeLoader)|yaml\.unsafe_load|yaml\.full_load|Loader=yaml\.Loader", "unsafe YAML"),
    (r"allow_pickle\s*=\s*True", "np.load with pickles"),
    (r"torch\.load|joblib\.load|__import__\(", "other code-executing loaders"),
]


#: the one use allowed, and why: the colour helper's requests and replies between the fit-pigment process and the
#: child it started itself, over a pipe only those two hold (never a file, never another process's data)
_ALLOWED = {"naraehon_fit/startup/helper.py": ("import pickle", "pickle.loads(_read_exact(fd, n, deadline))")}


@pytest.mark.parametrize(("pattern", "what"), _UNSAFE)
def test_nothing_loaded_executes_code(pattern, what):
    """No module of the package uses a loader that can execute code from a file (pickle, eval/exec, unsafe YAML,
    np.load with pickles); the launcher neither. The one exception (:data:`_ALLOWED`) is an in-process pipe."""
    hits = []
    for root in ("naraehon_fit", "naraehon_fit_cli"):
        for p in sorted((REPO / root).rglob("*.py")):
            for i, line in enumerate(p.read_text("utf-8").splitlines(), 1):
                code = line.split("#", 1)[0]
                allowed = _ALLOWED.get(str(p.relative_to(REPO)), ())
                if re.search(pattern, code) and not any(a in code for a in allowed):
                    hits.append(f"{p.relative_to(REPO)}:{i}: {line.strip()}")
    assert not hits, f"{what}:\n" + "\n".join(hits)


def test_the_unsafe_patterns_catch_what_they_name():
    """The control of the grep: each pattern finds its own example."""
    examples = ["import pickle", "eval(s)", "yaml.load(f)", "np.load(p, allow_pickle=True)", "torch.load(p)"]
    for (pattern, _), ex in zip(_UNSAFE, examples):
        assert re.search(pattern, ex), (pattern, ex)
    assert not re.search(_UNSAFE[2][0], "yaml.load(f, Loader=yaml.SafeLoader)")
    assert not re.search(_UNSAFE[1][0], "jnp.asarray(x).eval_shape(f)")


def test_inputs_beyond_the_size_limit_devices_and_pipes_are_refused_before_reading(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # sparse: no disk used
        fh.truncate(MAX_INPUT_BYTES + 1)
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=f"at most {MAX_INPUT_BYTES} bytes") as info:
        read_lines(big)
    assert str(big) in str(info.value) and time.perf_counter() - t0 < 1.0
    with pytest.raises(InputError, match="not a regular file"):
        read_input("/dev/zero")
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):  # opening it would block forever
        read_lines(fifo)
    ok = tmp_path / "ok.csv"
    ok.write_bytes(b"x" * 1000)
    assert read_input(ok, limit=1000) == b"x" * 1000
    with pytest.raises(InputError, match="at most 999 bytes"):
        read_input(ok, limit=999)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::naraehon_fit.errors.FitWarning")  # the coarse 4-grain fit: a bound reached
def test_full_disk_during_a_fit_exits_2_with_the_file_named(tmp_path, monkeypatch, capsys):
    """fit-pigment (in process) with every fsync failing with ENOSPC: exit 2, the message names the output file
    and the cause, no traceback, no fit.json and no temporary file left."""
    from naraehon_fit.cli.main import main

    cfg = reliability.fit_config(tmp_path)

    def enospc(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("naraehon_fit.files.os.fsync", enospc)
    out = tmp_path / "out"
    assert main(["--config", str(cfg), "--out", str(out), "--quiet", "--no-posterior"]) == 2
    err = capsys.readouterr().err.replace("\n", "")
    assert "No space left on device" in err and str(out) in err and "Traceback" not in err, err
    assert not (out / "fit.json").exists() and reliability.stray_temporaries(tmp_path) == []
