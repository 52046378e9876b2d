"""Reliability trials (issue 16 §2): SIGKILL at random moments, concurrent runs into one folder, damaged caches.

    python -m benchmarks.reliability                 # make stress: 20 trials of each kill, 3 concurrent runs
    python -m benchmarks.reliability --trials 2      # fewer
    python -m benchmarks.reliability --only writer,sampler

Each probe is a function that runs its trials and returns a :class:`Probe` (trials run, failures, what was
checked); ``tests/test_reliability.py`` runs one or two trials of each through the same functions. The truths
checked are independent of the code under test: a file's embedded SHA-256 of its own body (a complete version),
the fit.json JSON Schema (checked with jsonschema), a PNG's chunk structure, an uninterrupted run's numbers.
Prints a markdown table (BENCHMARKS.md, "reliability").
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import pathlib
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import zlib

REPO = pathlib.Path(__file__).resolve().parents[1]
GUNJO = REPO / "configs" / "gunjo.yaml"


@dataclasses.dataclass
class Probe:
    """A probe's outcome: ``trials`` run, ``failures`` (each in words), ``checked`` (what a trial must hold)."""

    name: str
    trials: int = 0
    failures: list[str] = dataclasses.field(default_factory=list)
    checked: str = ""
    notes: list[str] = dataclasses.field(default_factory=list)

    def fail(self, what: str) -> None:
        self.failures.append(what)


def stray_temporaries(folder: pathlib.Path) -> list[str]:
    """Temporary files of the package's atomic writes (``.NAME.HOST-PID.XXXX.tmp*``) left in ``folder``."""
    return sorted(p.name for p in folder.rglob(".*.tmp*"))


def _env(cache: pathlib.Path | None) -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "NARAEHON_FIT_HELPER": "1"}
    env["NARAEHON_FIT_CACHE_DIR"] = str(cache) if cache is not None else "off"
    return env


# --- SIGKILL while writing a file ---------------------------------------------------------------------------

_WRITER = textwrap.dedent(
    """
    import hashlib, json, sys
    from naraehon_fit_cli import bare
    bare.install()  # naraehon_fit.files without the package's __init__ (which imports JAX)
    from naraehon_fit.files import write_text_atomic
    path, me = sys.argv[1], sys.argv[2]
    for i in range(10**9):
        body = json.dumps({"writer": me, "i": i, "payload": list(range(i % 7, 200_000, 3))})
        write_text_atomic(path, json.dumps({"sha256": hashlib.sha256(body.encode()).hexdigest(), "body": body}))
        if i == 0:
            print("wrote", flush=True)
    """
)


def complete_version(path: pathlib.Path) -> dict | None:
    """The body of a file the writer script wrote, if it is one complete version (its digest matches), else None."""
    try:
        doc = json.loads(path.read_text())
        body = doc["body"]
        ok = hashlib.sha256(body.encode()).hexdigest() == doc["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return json.loads(body) if ok else None


def kill_writer(trials: int, work: pathlib.Path, seed: int = 0) -> Probe:
    """SIGKILL a process rewriting a 1 MB file atomically in a loop, at a random moment: the file is one complete
    version, and the next write removes the killed process's temporary file."""
    probe = Probe(
        "SIGKILL while writing a file", checked="file = one complete version; no temporary left after the next write"
    )
    rng = random.Random(seed)
    script = work / "writer.py"
    script.write_text(_WRITER)
    for t in range(trials):
        folder = work / f"writer{t}"
        folder.mkdir()
        target = folder / "out.json"
        cmd = [sys.executable, str(script), str(target), "0"]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=_env(None), text=True)
        assert proc.stdout is not None
        proc.stdout.readline()  # one version written
        time.sleep(rng.uniform(0.0, 0.5))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        probe.trials += 1
        if complete_version(target) is None:
            probe.fail(f"trial {t}: {target} is not one complete version after the kill")
        from naraehon_fit.files import write_text_atomic

        write_text_atomic(target, json.dumps({"sha256": hashlib.sha256(b"{}").hexdigest(), "body": "{}"}))
        if stray_temporaries(folder):
            probe.fail(f"trial {t}: temporary files left after the next write: {stray_temporaries(folder)}")
    return probe


def concurrent_writers(n: int, work: pathlib.Path, seconds: float = 3.0) -> Probe:
    """``n`` processes rewriting one file atomically at once while this one reads it: every read is one complete
    version, and once they stop no temporary file is left."""
    probe = Probe(
        f"{n} processes writing one file at once", checked="every read = one complete version; no temporary left"
    )
    script = work / "writer.py"
    script.write_text(_WRITER)
    folder = work / "concurrent"
    folder.mkdir()
    target = folder / "out.json"
    procs = [
        subprocess.Popen(
            [sys.executable, str(script), str(target), str(k)], stdout=subprocess.PIPE, env=_env(None), text=True
        )
        for k in range(n)
    ]
    for p in procs:
        assert p.stdout is not None
        p.stdout.readline()
    t0, reads, writers = time.time(), 0, set()
    while time.time() - t0 < seconds:
        body = complete_version(target)
        reads += 1
        if body is None:
            probe.fail(f"read {reads}: not one complete version")
        else:
            writers.add(body["writer"])
    for p in procs:
        p.terminate()  # SIGTERM: Python dies without cleanup, like a kill, unless inside write_atomic's except
        p.wait()
        if p.stdout is not None:
            p.stdout.close()
    probe.trials = reads
    probe.notes.append(f"{reads} reads saw versions of {len(writers)} writers")
    from naraehon_fit.files import write_text_atomic

    write_text_atomic(target, "{}")  # the next write cleans up after the terminated ones
    if stray_temporaries(folder):
        probe.fail(f"temporary files left: {stray_temporaries(folder)}")
    return probe


# --- SIGKILL while sampling, then --resume -----------------------------------------------------------------

_SAMPLER = textwrap.dedent(
    """
    import sys
    import jax
    jax.config.update("jax_compilation_cache_dir", sys.argv[2])
    from tests.posterior.test_fuzz_chain import OPTS_KILL
    from tests.posterior.test_posterior import gauss_lp
    from naraehon_fit.posterior.emcee import run_emcee
    lp, mu, sd = gauss_lp(3)
    run_emcee(lp, mu, OPTS_KILL, chain_path=sys.argv[1], progress=lambda m: print(m, flush=True))
    """
)


def kill_sampler(trials: int, work: pathlib.Path, seed: int = 0) -> Probe:
    """SIGKILL emcee at a random moment after its first check, then resume in this process: the resumed run keeps
    every step reported before the kill and equals the uninterrupted run bit for bit (its random state is stored)."""
    import numpy as np

    from naraehon_fit.posterior.emcee import run_emcee
    from tests.posterior.test_fuzz_chain import OPTS_KILL
    from tests.posterior.test_posterior import gauss_lp

    probe = Probe(
        "SIGKILL while sampling, then resume", checked="no reported step lost; resumed chain = uninterrupted chain"
    )
    rng = random.Random(seed)
    lp, mu, _ = gauss_lp(3)
    reference = run_emcee(lp, mu, OPTS_KILL).samples
    script = work / "sampler.py"
    script.write_text(_SAMPLER)
    shared = os.environ.get("NARAEHON_FIT_CACHE_DIR", "")  # the test suite's cache: warm after its first run
    cache = pathlib.Path(shared) if shared.strip().lower() not in ("", "off", "none", "0") else work / "jax_cache"
    for t in range(trials):
        chain_file = work / f"chain{t}.h5"
        proc = subprocess.Popen(
            [sys.executable, str(script), str(chain_file), str(cache)],
            stdout=subprocess.PIPE,
            env=_env(None),
            text=True,
            cwd=REPO,
        )
        assert proc.stdout is not None
        reported = 0
        line = proc.stdout.readline()
        if line.startswith("emcee step"):
            reported = int(line.split()[2].split("/")[0])
        time.sleep(rng.uniform(0.0, 1.0))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        probe.trials += 1
        chain = run_emcee(lp, mu, OPTS_KILL, chain_path=chain_file, resume=True)
        if chain.resumed_from < reported:
            probe.fail(f"trial {t}: resumed from step {chain.resumed_from}, {reported} were reported")
        if not np.array_equal(chain.samples, reference):
            probe.fail(f"trial {t}: the resumed chain differs from the uninterrupted one")
        probe.notes.append(f"killed after step {chain.resumed_from}")
    return probe


# --- fit-pigment: kills, concurrent runs, damaged caches -----------------------------------------------------


def fit_config(folder: pathlib.Path) -> pathlib.Path:
    """gunjo.yaml with four grains and a coarse grid (the same synthetic files), no posterior, in ``folder``."""
    import yaml

    doc = yaml.safe_load(GUNJO.read_text())
    doc["data_root"] = str((GUNJO.parent / doc["data_root"]).resolve())
    doc["measurements"] = [m for m in doc["measurements"] if m["grain"] in (7, 9, 11, 14)]
    doc["fit"] = {"wavelength_nm": {"start": 400, "stop": 700, "step": 20}}
    doc.pop("posterior", None)
    p = folder / "cfg.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def fit_pigment(config: pathlib.Path, out: pathlib.Path, cache: pathlib.Path | None, *extra: str) -> subprocess.Popen:
    """``fit-pigment --config C --out D --no-posterior --quiet`` through the launcher, as a subprocess."""
    cmd = [sys.executable, "-m", "naraehon_fit_cli", "--config", str(config), "--out", str(out), "--no-posterior"]
    return subprocess.Popen([*cmd, "--quiet", *extra], env=_env(cache), cwd=REPO, stderr=subprocess.PIPE, text=True)


def valid_png(path: pathlib.Path) -> bool:
    """A PNG whose chunks are all present with valid CRCs, up to IEND (a complete file)."""
    data = path.read_bytes()
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return False
    i = 8
    while i + 12 <= len(data):
        n = int.from_bytes(data[i : i + 4], "big")
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        if len(body) != n or zlib.crc32(kind + body) != int.from_bytes(data[i + 8 + n : i + 12 + n], "big"):
            return False
        if kind == b"IEND":
            return i + 12 + n == len(data)
        i += 12 + n
    return False


def check_outputs(out: pathlib.Path) -> list[str]:
    """What is wrong with a fit's output folder: fit.json against the shipped schema (jsonschema), fit.png complete,
    no temporary files."""
    import jsonschema

    from naraehon_fit.outputs.schemas import fit_json_schema

    problems = []
    try:
        doc = json.loads((out / "fit.json").read_text())
        jsonschema.Draft202012Validator(fit_json_schema()).validate(doc)
    except (OSError, ValueError, jsonschema.ValidationError) as e:
        problems.append(f"fit.json: {type(e).__name__}: {str(e)[:200]}")
    if not (out / "fit.png").exists() or not valid_png(out / "fit.png"):
        problems.append("fit.png is missing or incomplete")
    return problems + [f"temporary file {t}" for t in stray_temporaries(out)]


def fitted_values(out: pathlib.Path) -> dict:
    """The fitted parameters and the cost of a fit.json (what a rerun must reproduce)."""
    doc = json.loads((out / "fit.json").read_text())
    return {k: doc[k] for k in ("parameters", "fit") if k in doc}


def _wait(proc: subprocess.Popen, what: str, probe: Probe) -> int:
    _, err = proc.communicate()
    if proc.returncode not in (0, -signal.SIGKILL) or "Traceback" in (err or ""):
        probe.fail(f"{what}: exit {proc.returncode}: {(err or '')[-300:]}")
    return proc.returncode


def kill_fit(trials: int, work: pathlib.Path, seed: int = 0) -> Probe:
    """SIGKILL fit-pigment at a uniformly random moment of a run (reading, fit, writing) into a folder that holds
    an earlier complete output: the folder's outputs stay valid, and a rerun gives the earlier run's numbers."""
    probe = Probe("SIGKILL fit-pigment (reading, fit, writing)", checked="earlier outputs valid; rerun = same numbers")
    rng = random.Random(seed)
    cache = work / "cache"
    cfg = fit_config(work)
    out = work / "fit_out"
    _wait(fit_pigment(cfg, out, cache), "reference run (cold)", probe)
    t0 = time.perf_counter()
    _wait(fit_pigment(cfg, out, cache), "reference run (warm)", probe)  # the kills fall within a warm run
    duration = time.perf_counter() - t0
    reference = fitted_values(out)
    probe.notes.append(f"a warm run takes {duration:.1f} s")
    for t in range(trials):
        proc = fit_pigment(cfg, out, cache)
        at = rng.uniform(0.0, duration)
        time.sleep(at)
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate()
        probe.trials += 1
        for p in check_outputs(out):
            if not p.startswith("temporary"):
                probe.fail(f"trial {t} (killed at {at:.2f} s): {p}")
        rc = _wait(fit_pigment(cfg, out, cache), f"trial {t} rerun", probe)
        if rc == 0 and fitted_values(out) != reference:
            probe.fail(f"trial {t}: the rerun's numbers differ from the reference run's")
        if rc == 0 and check_outputs(out):
            probe.fail(f"trial {t}: after the rerun: {check_outputs(out)}")
    return probe


def concurrent_fits(n: int, work: pathlib.Path) -> Probe:
    """``n`` fit-pigment runs into one folder at once, sharing one cache folder: each exits 0, the folder holds one
    valid output with the numbers of a lone run, no temporary files, and a later run finds its program cached."""
    probe = Probe(
        f"{n} fit-pigment runs into one folder at once", checked="valid outputs, = a lone run; caches hit after"
    )
    cache = work / "cache_concurrent"
    cfg = fit_config(work)
    lone = work / "lone"
    _wait(fit_pigment(cfg, lone, None), "lone run", probe)
    out = work / "together"
    procs = [fit_pigment(cfg, out, cache) for _ in range(n)]
    for k, p in enumerate(procs):
        if _wait(p, f"run {k}", probe) != 0:
            probe.fail(f"run {k} exited {p.returncode}")
    probe.trials = n
    for p in check_outputs(out):
        probe.fail(p)
    if fitted_values(out) != fitted_values(lone):
        probe.fail("the folder's numbers differ from a lone run's")
    after = work / "after"
    _wait(fit_pigment(cfg, after, cache), "run after", probe)
    timings = json.loads((after / "fit.json").read_text()).get("timings", {})
    probe.notes.append(f"run after: program cache {timings.get('program_cache', '?')}")
    return probe


def damage_caches(cache: pathlib.Path, rng: random.Random) -> int:
    """Truncate or overwrite with garbage every entry of JAX's cache and of the program cache (dated 1 hour back,
    so that the check of settled entries sees them); returns the number damaged."""
    entries = [*cache.glob("*-cache"), *cache.glob("naraehon_fit_programs/*.jaxexport")]
    for p in entries:
        data = p.read_bytes()
        p.write_bytes(data[: len(data) // 2] if rng.random() < 0.5 else os.urandom(max(1, len(data) // 3)))
        past = time.time() - 3600
        os.utime(p, (past, past))
    return len(entries)


def damaged_cache(trials: int, work: pathlib.Path, seed: int = 0) -> Probe:
    """fit-pigment on a cache whose every entry was truncated or overwritten: a warning, the numbers of a clean
    run, and the entries rebuilt (the run after damages nothing: no warning)."""
    probe = Probe("damaged caches (JAX + program)", checked="warning; = clean run; rebuilt (next run silent)")
    rng = random.Random(seed)
    cfg = fit_config(work)
    cache = work / "cache_damaged"
    clean = work / "clean"
    _wait(fit_pigment(cfg, clean, cache), "clean run", probe)
    for t in range(trials):
        n = damage_caches(cache, rng)
        out = work / f"damaged{t}"
        proc = fit_pigment(cfg, out, cache)
        _, err = proc.communicate()
        probe.trials += 1
        if proc.returncode != 0 or "Traceback" in err:
            probe.fail(f"trial {t}: exit {proc.returncode}: {err[-300:]}")
            continue
        if "CacheWarning" not in err:
            probe.fail(f"trial {t}: {n} damaged entries and no warning")
        if fitted_values(out) != fitted_values(clean):
            probe.fail(f"trial {t}: numbers differ from the clean run's")
        again = fit_pigment(cfg, work / f"again{t}", cache)
        _, err = again.communicate()
        if "CacheWarning" in err:
            probe.fail(f"trial {t}: the entries were not rebuilt (a warning again)")
    return probe


PROBES = {
    "writer": lambda n, w: kill_writer(n, w),
    "concurrent_writers": lambda n, w: concurrent_writers(3, w),
    "sampler": lambda n, w: kill_sampler(n, w),
    "fit": lambda n, w: kill_fit(n, w),
    "concurrent_fits": lambda n, w: concurrent_fits(3, w),
    "damaged_cache": lambda n, w: damaged_cache(max(1, n // 5), w),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reliability", description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials of each kill probe (default 20)")
    ap.add_argument("--only", default=None, help=f"comma-separated probes of {', '.join(PROBES)}")
    args = ap.parse_args(argv)
    names = args.only.split(",") if args.only else list(PROBES)
    print("| probe | trials | failures | what each trial must hold | notes |")
    print("|---|---|---|---|---|")
    failed = 0
    for name in names:
        work = pathlib.Path(tempfile.mkdtemp(prefix=f"reliability_{name}_"))
        t0 = time.perf_counter()
        try:
            probe = PROBES[name](args.trials, work)
        finally:
            shutil.rmtree(work, ignore_errors=True)
        failed += len(probe.failures)
        notes = "; ".join([*probe.notes[:3], f"{time.perf_counter() - t0:.0f} s"])
        fails = "; ".join(probe.failures[:3]) or "0"
        print(f"| {probe.name} | {probe.trials} | {fails} | {probe.checked} | {notes} |", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
