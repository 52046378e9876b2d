"""The analysis notebooks (notebooks/0*.ipynb): stripped of outputs in git, in step with their generator, and
each one runs from a clean kernel (nbclient) in a temporary working folder, so that nothing is written into the
repository.

The kernel gets MPLBACKEND=Agg, NARAEHON_REPO (this checkout), NARAEHON_DATA (the shared real data, as in
conftest.py) and NARAEHON_NOTEBOOK_OUT (a temporary folder). JAX's persistent compilation cache is the one
``fit-pigment`` uses (``$NARAEHON_FIT_CACHE_DIR``, default ``~/.cache/naraehon_fit/jax``; ``off`` disables it).
Each cell has a timeout of ``$NARAEHON_NOTEBOOK_TIMEOUT_S`` seconds (default 300: a guard against a hang, not a
timing; the runtimes are measured outside the tests, the budget being 3 minutes for all three). The execution
tests are part of ``make test`` (not marked slow).

The notebooks use only the public API: no cell, code or text, names a private ``naraehon_fit._*`` module.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from naraehon_fit.startup.jax_cache import compilation_cache_dir
from tests.conftest import REPO, SHARED

NB_DIR = REPO / "notebooks"
NAMES = ("01_spectra.ipynb", "02_fit_and_posterior.ipynb", "03_grain_mapping_and_export.ipynb")

nbformat = pytest.importorskip(
    "nbformat", reason="the 'notebooks' extra is not installed (pip install -e '.[notebooks]')"
)


def _generator():
    """notebooks/make_notebooks.py as a module (no bytecode written next to it)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_naraehon_make_notebooks", NB_DIR / "make_notebooks.py")
    module = importlib.util.module_from_spec(spec)
    saved, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(module)
    finally:
        sys.dont_write_bytecode = saved
    return module


def _unstripped(nb) -> list[str]:
    """Cells that carry outputs or an execution count, and notebook-level output metadata."""
    bad = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        if cell.get("outputs"):
            bad.append(f"cell {i}: {len(cell.outputs)} output(s)")
        if cell.get("execution_count") is not None:
            bad.append(f"cell {i}: execution_count {cell.execution_count}")
        if cell.get("metadata", {}).get("execution"):
            bad.append(f"cell {i}: execution timing metadata")
    if "widgets" in nb.metadata:
        bad.append("notebook metadata: widget state")
    return bad


def test_the_three_notebooks_exist():
    assert sorted(p.name for p in NB_DIR.glob("*.ipynb")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_outputs_are_stripped(name):
    """The file on disk, and the version committed to git where the file is tracked, hold no outputs."""
    nb = nbformat.read(NB_DIR / name, as_version=4)
    nbformat.validate(nb)
    assert _unstripped(nb) == [], f"{name} is not stripped (run python notebooks/make_notebooks.py)"
    git = shutil.which("git")
    if git is None or not (REPO / ".git").exists():
        return
    rel = f"notebooks/{name}"
    tracked = (
        subprocess.run([git, "ls-files", "--error-unmatch", rel], cwd=REPO, capture_output=True, check=False).returncode
        == 0
    )
    if not tracked:
        return
    blob = subprocess.run([git, "show", f"HEAD:{rel}"], cwd=REPO, capture_output=True, check=False)
    if blob.returncode != 0:  # tracked (staged) but not yet in HEAD
        blob = subprocess.run([git, "show", f":{rel}"], cwd=REPO, capture_output=True, check=False)
    assert blob.returncode == 0, blob.stderr.decode()
    committed = nbformat.reads(blob.stdout.decode("utf-8"), as_version=4)
    assert _unstripped(committed) == [], f"the version of {name} in git carries outputs"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_matches_its_generator(name):
    """The .ipynb is what notebooks/make_notebooks.py writes (edit the generator, not the notebook)."""
    gen = _generator()
    assert (NB_DIR / name).read_text(encoding="utf-8") == gen.render(name), (
        f"{name} differs from notebooks/make_notebooks.py: run python notebooks/make_notebooks.py"
    )


# a private module or name of the package: naraehon_fit._x / nf._x / `from naraehon_fit import _x` (dunders such as
# nf.__file__ are fine), or an internal module of a subpackage (naraehon_fit.outputs.report, nf.fit.core: the
# public API is what the package and its public modules optics, library and synth export)
_INTERNAL = r"(?:physics|spectra|fit|posterior|outputs|startup|cli)\.[A-Za-z]"
_PRIVATE = re.compile(
    r"naraehon_fit\._[A-Za-z]|\bnf\._[A-Za-z]|from\s+naraehon_fit\S*\s+import\s+\(?\s*_[A-Za-z]"
    rf"|naraehon_fit\.{_INTERNAL}|\bnf\.{_INTERNAL}"
)


@pytest.mark.parametrize("name", NAMES)
def test_notebook_uses_only_the_public_api(name):
    nb = nbformat.read(NB_DIR / name, as_version=4)
    hits = [f"cell {i}: {m.group(0)!r}" for i, cell in enumerate(nb.cells) for m in _PRIVATE.finditer(cell.source)]
    assert hits == [], f"{name} names private modules: {hits}"


def test_the_private_api_check_can_fail():
    for src in (
        "from naraehon_fit._report import delta_e2000",
        "import naraehon_fit._cli",
        "nf._report.x",
        "from naraehon_fit import _export",
        "`naraehon_fit._cli.main`",
        "from naraehon_fit.outputs.report import delta_e2000",
        "import naraehon_fit.cli.main",
        "nf.fit.core.prepare",
    ):
        assert _PRIVATE.search(src), src
    for src in ("nf.__file__", "from naraehon_fit import synth", "nf.save_fit(result, OUT)", "naraehon_fit.library"):
        assert not _PRIVATE.search(src), src


def _errors(nb) -> list[str]:
    out = []
    for i, cell in enumerate(nb.cells):
        for o in cell.get("outputs", []):
            if o.get("output_type") == "error":
                out.append(f"cell {i}: {o.get('ename')}: {o.get('evalue')}")
    return out


@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs_from_a_clean_kernel(name, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    work = tmp_path / "work"
    out = tmp_path / "out"
    work.mkdir()
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("NARAEHON_REPO", str(REPO))
    monkeypatch.setenv("NARAEHON_DATA", str(SHARED / "data"))
    monkeypatch.setenv("NARAEHON_NOTEBOOK_OUT", str(out))
    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    cache = compilation_cache_dir()
    if cache is not None:
        os.makedirs(cache, exist_ok=True)
        monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", cache)
        monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
        monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
    before = (
        subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=all"],
            cwd=REPO,
            capture_output=True,
            check=False,
            text=True,
        )
        if shutil.which("git")
        else None
    )
    nb = nbformat.read(NB_DIR / name, as_version=4)
    timeout = int(os.environ.get("NARAEHON_NOTEBOOK_TIMEOUT_S", "300"))
    client = nbclient.NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(work)}}
    )
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as e:
        pytest.fail(f"{name} failed:\n{str(e)[-4000:]}")
    assert _errors(nb) == []
    # every code cell ran, in order
    counts = [c.execution_count for c in nb.cells if c.cell_type == "code"]
    assert counts == list(range(1, len(counts) + 1))
    # nothing was written into the working folder or the repository; the outputs went to NARAEHON_NOTEBOOK_OUT
    assert list(work.iterdir()) == []
    if before is not None and before.returncode == 0:
        after = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=all"],
            cwd=REPO,
            capture_output=True,
            check=False,
            text=True,
        )
        new = sorted(set(after.stdout.splitlines()) - set(before.stdout.splitlines()))
        new = [line for line in new if "notebooks/" in line or "/out/" in line or line.endswith("/out")]
        assert new == [], f"the notebook wrote into the repository: {new}"
    # the notebook's own products, where it makes any
    if name.startswith("02"):
        assert (out / "corner.png").stat().st_size > 0
    if name.startswith("03"):
        lib = json.loads((out / "export" / "library.json").read_text())
        assert lib["schema"] == "naraehon_fit.library"
        assert (out / "export" / "swatches.exr").stat().st_size > 0
