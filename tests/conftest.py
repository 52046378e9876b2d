"""Test configuration: float64 on (the package's default), and the location of the shared real data."""

import os
import pathlib

import jax
import pytest

jax.config.update("jax_enable_x64", True)

REPO = pathlib.Path(__file__).resolve().parents[1]

# One persistent XLA compilation cache for the whole run, shared by the xdist workers and by the fit-pigment
# subprocesses the CLI tests start (they read NARAEHON_FIT_CACHE_DIR): the same programs (a fit of the gunjo
# series, rho_dt under grad) are compiled once per run instead of once per test. It only saves compile time;
# every test still computes its values. A fresh clone starts with an empty cache.
_CACHE = os.environ.setdefault("NARAEHON_FIT_CACHE_DIR", str(REPO / ".jax_cache"))
if _CACHE.strip().lower() not in ("", "off", "none", "0"):
    os.makedirs(_CACHE, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", _CACHE)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
SHARED = pathlib.Path(os.environ.get("NARAEHON_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def shared_data() -> pathlib.Path:
    """The folder of real measured spectra (../shared/data), which CI provides beside the clone."""
    path = SHARED / "data"
    if not path.is_dir():
        pytest.fail(f"shared data folder not found at {path}; set NARAEHON_SHARED to the folder holding data/")
    return path


@pytest.fixture(scope="session")
def real_export(tmp_path_factory) -> dict:
    """A real (small) fit of SYNTHETIC spectra written as fit-pigment writes it, exported in every format and
    from a scene (tests/_export_fixtures.py: run_real_export); shared by the export tests, and computed once per
    run also under xdist (the workers share pytest's base temporary folder)."""
    from tests.outputs import _export_fixtures

    if os.environ.get("PYTEST_XDIST_WORKER"):
        return _export_fixtures.shared_real_export(tmp_path_factory.getbasetemp().parent)
    return _export_fixtures.run_real_export(tmp_path_factory.mktemp("real_export"))
