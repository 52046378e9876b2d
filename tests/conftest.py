"""Test configuration: float64 on (the package's default), and the location of the shared real data."""

import os
import pathlib

import jax
import pytest

jax.config.update("jax_enable_x64", True)

REPO = pathlib.Path(__file__).resolve().parents[1]
SHARED = pathlib.Path(os.environ.get("NARAEHON_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def shared_data() -> pathlib.Path:
    """The folder of real measured spectra (../shared/data), which CI provides beside the clone."""
    path = SHARED / "data"
    if not path.is_dir():
        pytest.fail(f"shared data folder not found at {path}; set NARAEHON_SHARED to the folder holding data/")
    return path
