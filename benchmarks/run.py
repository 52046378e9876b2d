"""``make bench``: run the benchmark modules and regenerate their sections of BENCHMARKS.md.

    python -m benchmarks.run                     # every default module, full size (>= 5 runs per figure)
    python -m benchmarks.run --only forward,fit  # some modules (their sections only are regenerated)
    python -m benchmarks.run --only stress       # make stress
    python -m benchmarks.run --quick             # each module's smoke size: proves the pipeline, NOT figures
    python -m benchmarks.run --list              # the registry

How BENCHMARKS.md is kept: each module runs as its own process (``python -m benchmarks.X ...``: a cold, separate
interpreter, so one module's compilation cache or memory cannot bias another's timings). Its standard output
(markdown; JSON is shown as a fenced block) becomes the body of its section, between the markers
``<!-- begin generated: NAME -->`` and ``<!-- end generated: NAME -->``, under a line that names the command,
the date, the commit, the load average before and after, its wall time and exit status. Nothing between a pair of
markers is ever hand-edited: text outside the markers (notes, discussion) is kept as it is. A section missing
from the file is appended; a heading ``## NAME`` without markers gets the generated block inserted under it.
The machine description at the top (CPU model, cores, memory, OS, Python/jax/jaxlib/numpy/scipy versions) is
regenerated on every run. The file is written atomically.

Figures: each module reports medians of its repeated runs with their spread; ``--runs`` (default 5) is passed
to every module that takes a repeat count, and values below 5 are refused unless ``--quick``, whose sections
are marked as not valid figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import json
import os
import pathlib
import platform
import re
import subprocess
import sys
import tempfile
import threading
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "BENCHMARKS.md"
MIN_RUNS = 5


@dataclasses.dataclass(frozen=True)
class Module:
    """A benchmark of the registry: ``python -m <module> <args> [<runs_flag> N]``.

    ``quick`` replaces ``args`` under --quick (the module's smoke size); ``default`` False means the module runs
    only when named with --only (slow, or not a timing: the stress test, the Mitsuba table, SBC)."""

    name: str
    title: str
    module: str
    args: tuple[str, ...] = ()
    quick: tuple[str, ...] = ("--smoke",)
    runs_flag: str | None = "--runs"
    timeout_s: float = 3600.0
    default: bool = True


REGISTRY: tuple[Module, ...] = (
    Module("rho_dt", "rho_dt: time per point against error (issue 2 §6, issue 7 §2.1)", "benchmarks.bench_rho_dt"),
    Module(
        "forward", "Forward model: throughput and what skipping saves (issue 7 §2.2, §2.5)", "benchmarks.bench_forward"
    ),
    Module(
        "fit",
        "fit-pigment: cold and warm against the start-up floor (issue 4 §6, issue 7 §2.3)",
        "benchmarks.bench_fit",
        runs_flag="--repeats",
    ),
    Module(
        "scipy_baseline",
        "fit-pigment against the SciPy baseline (issue 4 §6, issue 7 §2.3)",
        "benchmarks.scipy_baseline",
        runs_flag="--repeats",
    ),
    Module(
        "scaling",
        "Fit time against the number of spectra and of wavelengths (issue 7 §2.6)",
        "benchmarks.bench_scaling",
    ),
    Module(
        "posterior",
        "Posterior: ESS per second, emcee vectorized vs not, NUTS (issue 5, issue 7 §2.4)",
        "benchmarks.bench_posterior",
        args=("--compact",),
        quick=("--smoke", "--compact"),
        runs_flag="--repeats",
    ),
    Module("export", "export", "benchmarks.bench_export"),
    Module(
        "batch",
        "batched fits (issue 19 §3)",
        "benchmarks.bench_batch",
        timeout_s=3600.0,
        default=False,
    ),
    Module(
        "page",
        "whole pages: throughput, memory, viewer (issue 17 §4)",
        "benchmarks.bench_page",
        args=("--parts", "throughput,viewer"),
        quick=("--smoke",),
        timeout_s=3600.0,
        default=False,
    ),
    Module(
        "page_memory",
        "whole pages: peak memory at 1 and 16 megapixels (issue 17 §4)",
        "benchmarks.bench_page",
        args=("--parts", "memory"),
        quick=("--smoke",),
        runs_flag=None,
        timeout_s=3 * 3600.0,
        default=False,
    ),
    Module(
        "recovery",
        "recovery",
        "benchmarks.recovery",
        args=("--n", "200"),
        quick=("--quick",),
        runs_flag=None,
        timeout_s=3600.0,
    ),
    Module(
        "adding_doubling",
        "adding-doubling",
        "benchmarks.bench_adding_doubling",
        args=("--pareto", "--iad"),
        quick=("--pareto",),
        timeout_s=3600.0,
        default=False,
    ),
    Module(
        "transport",
        "transport",
        "benchmarks.bench_transport",
        quick=("--repeats", "1"),
        runs_flag="--repeats",
        default=False,
    ),
    Module(
        "global_fit",
        "global fit",
        "benchmarks.global_fit",
        args=("--off", "--configs"),
        quick=("--repeats", "1"),
        runs_flag="--repeats",
        default=False,
    ),
    Module(
        "real_series",
        "real grain series",
        "benchmarks.real_series",
        quick=("--only", "cuprite", "--no-timing"),
        runs_flag="--runs",
        timeout_s=4 * 3600.0,
        default=False,
    ),
    Module(
        "shipped_posteriors",
        "posteriors of the shipped configs (issue 19 §5)",
        "benchmarks.shipped_posteriors",
        quick=("--only", "gunjo"),
        runs_flag=None,
        timeout_s=4 * 3600.0,
        default=False,
    ),
    Module(
        "reliability",
        "reliability",
        "benchmarks.reliability",
        quick=("--trials", "2"),
        runs_flag=None,
        timeout_s=4 * 3600.0,
        default=False,
    ),
    Module(
        "stress",
        "stress",
        "benchmarks.stress",
        quick=("--scale", "0.002"),
        runs_flag=None,
        timeout_s=4 * 3600.0,
        default=False,
    ),
    Module(
        "mitsuba",
        "Mitsuba 3 path tracing against the dipole (accuracy, not timing)",
        "benchmarks.bench_export",
        args=("--mitsuba-table", "--spp", "512", "--size", "16"),
        quick=("--mitsuba-table", "--spp", "4", "--size", "4"),
        runs_flag=None,
        default=False,
    ),
    Module(
        "sbc",
        "Simulation-based calibration of the posterior (accuracy, not timing)",
        "benchmarks.sbc",
        quick=("--datasets", "2", "--max-steps", "400"),
        runs_flag=None,
        default=False,
    ),
)


# ------------------------------------------------------------------------------------------------- the machine
def _sh(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=30, cwd=REPO, check=False).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _cpu_model() -> str:
    for line in _sh(["lscpu"]).splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _memory_gib() -> str:
    try:
        for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return f"{int(line.split()[1]) / 2**20:.1f} GiB"
    except OSError:
        pass
    return "unknown"


def _os_name() -> str:
    try:
        for line in pathlib.Path("/etc/os-release").read_text().splitlines():
            if line.startswith("PRETTY_NAME="):
                return line.split("=", 1)[1].strip().strip('"') + f" (Linux {platform.release()})"
    except OSError:
        pass
    return platform.platform()


def _versions(python: str) -> str:
    code = (
        "import importlib.metadata as m\n"
        "out=[]\n"
        "for p in ('jax','jaxlib','numpy','scipy','optimistix','equinox'):\n"
        "    try: out.append(f'{p} {m.version(p)}')\n"
        "    except Exception: pass\n"
        "print(', '.join(out))"
    )
    v = _sh([python, "-c", code])
    py = _sh([python, "-c", "import platform; print(platform.python_version())"]) or platform.python_version()
    return f"Python {py}, {v}"


def commit() -> str:
    rev = _sh(["git", "rev-parse", "HEAD"]) or "unknown"
    dirty = bool(_sh(["git", "status", "--porcelain", "--untracked-files=no"]))
    return rev[:12] + (" + uncommitted changes" if dirty else "")


def machine_block(python: str) -> str:
    cores = os.cpu_count()
    return "\n".join(
        [
            f"- CPU: {_cpu_model()}, {cores} logical core{'s' if cores != 1 else ''} (`lscpu`)",
            f"- memory: {_memory_gib()}; OS: {_os_name()}",
            f"- software: {_versions(python)}",
            f"- last written by `benchmarks.run`: {_now()}, commit {commit()}, load average {_load()} then",
            "",
            (
                "Each section below names its own command, date, commit and load: sections are regenerated one module at "
                "a time (`python -m benchmarks.run --only NAME`), so they may come from different runs."
            ),
        ]
    )


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def _load() -> str:
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


# ------------------------------------------------------------------------------------------------- one module
@dataclasses.dataclass
class Outcome:
    module: Module
    argv: list[str]
    rc: int | None
    stdout: str
    stderr: str
    seconds: float
    load_before: str
    load_after: str
    quick: bool


def command(mod: Module, runs: int, quick: bool) -> list[str]:
    args = list(mod.quick if quick else mod.args)
    if mod.runs_flag and not quick:
        args += [mod.runs_flag, str(runs)]
    return ["-m", mod.module, *args]


def run_module(
    mod: Module, python: str, runs: int, quick: bool, timeout: float | None = None, *, echo: bool = True
) -> Outcome:
    argv = command(mod, runs, quick)
    before = _load()
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # stdout is the section (captured); stderr is the module's progress: shown live and kept for the report.
    p = subprocess.Popen([python, *argv], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err_lines: list[str] = []

    def pump():
        for line in p.stderr:
            err_lines.append(line)
            if echo:
                sys.stderr.write(f"  [{mod.name}] {line}")
                sys.stderr.flush()

    out_chunks: list[str] = []
    readers = [
        threading.Thread(target=pump, daemon=True),
        threading.Thread(target=lambda: out_chunks.append(p.stdout.read()), daemon=True),
    ]
    for r in readers:
        r.start()
    try:
        rc = p.wait(timeout=timeout or mod.timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        rc = None
        err_lines.append("\n(timed out)")
    for r in readers:
        r.join(timeout=10)
    for pipe in (p.stdout, p.stderr):
        if pipe is not None:
            pipe.close()
    return Outcome(
        mod, argv, rc, "".join(out_chunks), "".join(err_lines), time.perf_counter() - t0, before, _load(), quick
    )


def _render_stdout(text: str) -> str:
    """A module's standard output as markdown: JSON in a fenced block; a line starting with '# ' (a comment in
    a plain-text report) becomes a plain line rather than a top-level heading."""
    s = text.strip()
    if not s:
        return ""
    try:
        json.loads(s)
        return "```json\n" + s + "\n```"
    except ValueError:
        pass
    lines = []
    for line in s.splitlines():
        if line.startswith("# ") or line == "#":
            line = line[2:] + "  "
        lines.append(line)
    return "\n".join(lines)


def section_body(o: Outcome, commit_id: str) -> str:
    status = "exit 0" if o.rc == 0 else ("TIMED OUT" if o.rc is None else f"exit {o.rc}")
    head = (
        f"_Generated by `python {' '.join(o.argv)}` (`python -m benchmarks.run --only {o.module.name}`) on "
        f"{_now()}, commit {commit_id}, load average {o.load_before} before and {o.load_after} after, "
        f"{o.seconds:.0f} s wall, {status}._"
    )
    parts = [head]
    if o.quick:
        parts.append(
            "**QUICK RUN (smoke sizes, `--quick`): these numbers only prove that the benchmark runs; they "
            "are not figures of the project.**"
        )
    body = _render_stdout(o.stdout)
    if body:
        parts.append(body)
    if o.rc != 0:
        tail = "\n".join(o.stderr.strip().splitlines()[-15:])
        msg = f"**The module ended with {status}.**"
        if o.module.name == "stress" and o.rc == 1:
            msg += " (The stress test exits 1 when it finds non-finite values or gradients, or a fit without a clear status.)"
        parts.append(msg + (f" Last lines of its standard error:\n\n```\n{tail}\n```" if tail else ""))
    return "\n\n".join(parts)


# --------------------------------------------------------------------------------------- rewriting the file
def _markers(name: str) -> tuple[str, str]:
    return f"<!-- begin generated: {name} -->", f"<!-- end generated: {name} -->"


def replace_block(text: str, name: str, title: str, body: str) -> str:
    """Put ``body`` between the markers of ``name``: replaced where they exist, else inserted under a heading
    ``## name`` (or ``## title``), else appended as a new section."""
    begin, end = _markers(name)
    block = f"{begin}\n{body.strip()}\n{end}"
    pat = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
    if pat.search(text):
        return pat.sub(lambda _: block, text, count=1)
    heads = [re.escape(name), re.escape(title)]
    m = re.search(r"^## (?:" + "|".join(heads) + r")[ \t]*$", text, re.MULTILINE | re.IGNORECASE)
    if m:
        return text[: m.end()] + "\n\n" + block + "\n" + text[m.end() :]
    return text.rstrip() + f"\n\n## {title}\n\n{block}\n"


HEADER = """# Benchmarks

Generated by `make bench` (`python -m benchmarks.run`; `make stress` for the stress section). Every timing is the
median of at least 5 runs with its spread, measured on the machine below; comparisons are measured side by side
in one run of their module.
"""


def update_file(path: pathlib.Path, outcomes: list[Outcome], python: str) -> None:
    text = path.read_text() if path.exists() else HEADER
    if not text.lstrip().startswith("# "):
        text = HEADER + "\n" + text
    begin, _ = _markers("machine")
    if begin not in text:
        # the machine block goes right after the title paragraph
        first_section = re.search(r"^## ", text, re.MULTILINE)
        cut = first_section.start() if first_section else len(text)
        text = text[:cut].rstrip() + f"\n\n## Machine\n\n{begin}\n<!-- end generated: machine -->\n\n" + text[cut:]
    text = replace_block(text, "machine", "Machine", machine_block(python))
    cid = commit()
    for o in outcomes:
        text = replace_block(text, o.module.name, o.module.title, section_body(o, cid))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text.rstrip() + "\n")
    os.replace(tmp, path)


# ------------------------------------------------------------------------------------------------------ main
def select(only: str | None, skip: str | None, include_all: bool) -> list[Module]:
    by_name = {m.name: m for m in REGISTRY}
    if only:
        names = [n.strip() for n in only.split(",") if n.strip()]
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise SystemExit(f"unknown benchmark(s) {unknown}: valid names are {sorted(by_name)}")
        mods = [by_name[n] for n in names]
    else:
        mods = [m for m in REGISTRY if m.default or include_all]
    skipped = {n.strip() for n in (skip or "").split(",") if n.strip()}
    return [m for m in mods if m.name not in skipped]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated module names (see --list)")
    ap.add_argument("--skip", help="comma-separated module names to leave out")
    ap.add_argument("--all", action="store_true", help="also the modules that run only when named")
    ap.add_argument("--runs", type=int, default=MIN_RUNS, help=f"repeats per figure (>= {MIN_RUNS})")
    ap.add_argument("--quick", action="store_true", help="each module's smoke size (proves the pipeline only)")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="the markdown file to update (default BENCHMARKS.md)")
    ap.add_argument("--python", default=sys.executable, help="interpreter that runs the modules")
    ap.add_argument("--timeout", type=float, default=None, help="seconds per module (default: the registry's)")
    ap.add_argument("--list", action="store_true", help="print the registry and exit")
    a = ap.parse_args(argv)
    if a.list:
        for m in REGISTRY:
            print(f"{m.name:15s} {'default' if m.default else 'named  '} python {' '.join(command(m, a.runs, False))}")
        return 0
    if a.runs < MIN_RUNS and not a.quick:
        ap.error(f"--runs {a.runs}: every figure is a median of at least {MIN_RUNS} runs (use --quick for a smoke run)")
    mods = select(a.only, a.skip, a.all)
    out_path = pathlib.Path(a.out)
    failed = []
    for mod in mods:
        print(f"[benchmarks.run] {mod.name}: python {' '.join(command(mod, a.runs, a.quick))}", flush=True)
        o = run_module(mod, a.python, a.runs, a.quick, a.timeout)
        print(
            f"[benchmarks.run] {mod.name}: {'ok' if o.rc == 0 else f'FAILED ({o.rc})'} in {o.seconds:.0f} s", flush=True
        )
        if o.rc != 0:
            failed.append(mod.name)
        # written after every module, so that an interrupted run keeps what it measured
        update_file(out_path, [o], a.python)
    print(f"[benchmarks.run] wrote {out_path}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
