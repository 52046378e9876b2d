"""Fuzzing the emcee chain file that ``--resume`` reads (hypothesis): a real chain file, then truncated, overwritten
with garbage bytes, its datasets removed, reshaped, retyped (integers, strings, complex, booleans) or given NaN/Inf,
its attributes (iteration, walkers, dimensions, fingerprint, random state) removed or set to wrong values.

The property, the independent truth here: resuming from it either raises an InputError that names the file (never
another exception), or continues a chain whose every stored step is finite, of the run's walkers and dimensions, and
whose first ``resumed_from`` steps are the file's own as HDF5 wrote them, bit for bit, even where the bytes were
then damaged behind HDF5's back (garbage, truncation: the file's checksums must catch any change that matters).
"""

from __future__ import annotations

import itertools
import math
import pathlib
import shutil

import h5py
import numpy as np
import pytest
from hypothesis import example, given, strategies as st

from naraehon_fit.errors import InputError
from naraehon_fit.posterior.emcee import run_emcee
from naraehon_fit.posterior.options import PosteriorOptions
from tests._fuzz import fuzz_settings
from tests.posterior.test_posterior import gauss_lp

OPTS = PosteriorOptions(walkers=8, seed=3, convergence={"check_every": 20, "max_steps": 60, "min_tau_multiple": 1e9})
STEPS, WALKERS, NDIM = 60, 8, 3
_COUNTER = itertools.count()


@pytest.fixture(scope="module")
def chain_file(tmp_path_factory) -> pathlib.Path:
    """A chain of 60 steps (8 walkers, 3 dimensions) as run_emcee writes it."""
    lp, mu, _ = gauss_lp(NDIM)
    path = tmp_path_factory.mktemp("chain") / "posterior_chain.h5"
    run_emcee(lp, mu, OPTS, chain_path=path)
    return path


_BAD_VALUES = st.sampled_from(
    [-1, 0, 1, STEPS + 1, 10**18, 2.5, math.nan, math.inf, "abc", b"\xff", True, np.array([1, 2]), np.int8(-3)]
)
_DATASETS = st.sampled_from(["chain", "log_prob", "accepted"])
_ATTRS = st.sampled_from(["iteration", "nwalkers", "ndim", "fingerprint", "random_state_0", "random_state_1"])


@st.composite
def mutations(draw) -> tuple:
    """One change to the file: ("bytes", offset, data), ("truncate", size), ("attr", name, value|None),
    ("dataset", name, replacement|None), ("poke", name, index, value), ("group",)."""
    kind = draw(st.sampled_from(["bytes", "truncate", "attr", "dataset", "poke", "group"]))
    if kind == "bytes":
        return kind, draw(st.integers(0, 40_000)), draw(st.binary(min_size=1, max_size=512))
    if kind == "truncate":
        return kind, draw(st.integers(0, 40_000))
    if kind == "attr":
        return kind, draw(_ATTRS), draw(st.one_of(st.none(), _BAD_VALUES))
    if kind == "dataset":
        shape = draw(st.sampled_from([(), (STEPS,), (STEPS, WALKERS), (STEPS, WALKERS + 1, NDIM), (2, WALKERS, NDIM)]))
        shape = draw(st.sampled_from([shape, (STEPS, WALKERS, NDIM), (STEPS, WALKERS), (WALKERS,)]))
        dtype = draw(st.sampled_from(["f8", "f4", "i4", "c16", "?", "S4"]))
        return kind, draw(_DATASETS), None if draw(st.integers(0, 4)) == 0 else (shape, dtype)
    if kind == "poke":
        value = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1.0]))
        return kind, draw(_DATASETS), draw(st.integers(0, STEPS * WALKERS * NDIM - 1)), value
    return (kind,)


def _mutate(path: pathlib.Path, m: tuple) -> None:
    kind = m[0]
    if kind in ("bytes", "truncate"):
        data = bytearray(path.read_bytes())
        if kind == "bytes":
            data[m[1] : m[1] + len(m[2])] = m[2]
        else:
            del data[m[1] :]
        path.write_bytes(bytes(data))
        return
    with h5py.File(path, "a") as f:
        g = f["mcmc"]
        assert isinstance(g, h5py.Group)
        if kind == "group":
            del f["mcmc"]
            f.create_dataset("mcmc", data=np.zeros(3))
        elif kind == "attr":
            if m[2] is None:
                del g.attrs[m[1]]
            else:
                g.attrs[m[1]] = m[2]
        elif kind == "dataset":
            del g[m[1]]
            if m[2] is not None:
                shape, dtype = m[2]
                g.create_dataset(m[1], data=np.ones(shape, dtype=dtype))
        else:
            d = g[m[1]]
            assert isinstance(d, h5py.Dataset)
            a = d[()]
            a.flat[m[2] % a.size] = m[3]
            d[()] = a


def _chain_or_none(path: pathlib.Path) -> np.ndarray | None:
    """The file's chain dataset as floats, None where h5py cannot read it as such."""
    try:
        with h5py.File(path, "r") as f:
            return np.asarray(f["mcmc/chain"], dtype=np.float64)
    except (OSError, KeyError, TypeError, ValueError, RuntimeError):
        return None


# HDF5 cannot release the ids of objects whose metadata failed its checksum: h5py reports that as an ignored
# exception when the object is garbage-collected (printed, never raised)
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
@fuzz_settings()
@given(changes=st.lists(mutations(), min_size=1, max_size=3))
# found by this test: the superblock's end-of-file address zeroed reads fine and fails only on the first write
@example(changes=[("bytes", 55, b"\x00")])
def test_resume_from_a_damaged_chain_names_the_file_or_continues_it(chain_file, tmp_path_factory, changes):
    path = tmp_path_factory.getbasetemp() / f"fuzz_chain_{next(_COUNTER)}.h5"
    shutil.copy(chain_file, path)
    # HDF5's own changes first, the raw damage last: HDF5 is never asked to write into a file it cannot parse
    # (which may crash the library itself, a case no reader can defend against in process)
    library = [m for m in changes if m[0] not in ("bytes", "truncate")]
    raw = [m for m in changes if m[0] in ("bytes", "truncate")]
    for m in library:
        try:
            _mutate(path, m)
        except (OSError, KeyError, TypeError, ValueError, RuntimeError, AssertionError):  # too damaged to change
            break
    # what a resumed chain must begin with: the file's own steps as h5py reads them before the raw damage (a
    # checksum must catch any raw change that matters)
    expected = _chain_or_none(path)
    for m in raw:
        _mutate(path, m)
    lp, mu, _ = gauss_lp(NDIM)
    try:
        chain = run_emcee(lp, mu, OPTS, chain_path=path, resume=True, max_steps=STEPS + 20)
    except InputError as e:
        assert str(path) in str(e)
        return
    finally:
        path.unlink(missing_ok=True)
    assert chain.samples.shape == (STEPS + 20, WALKERS, NDIM)
    assert np.all(np.isfinite(chain.samples)) and np.all(np.isfinite(chain.log_prob))
    assert 0 <= chain.resumed_from <= STEPS
    if chain.resumed_from:
        assert expected is not None
        np.testing.assert_array_equal(chain.samples[: chain.resumed_from], expected[: chain.resumed_from])


def test_resume_of_an_intact_chain_loses_no_step(chain_file, tmp_path):
    """The control: the undamaged file resumes from its last step, and its steps are kept bit for bit."""
    path = tmp_path / "c.h5"
    shutil.copy(chain_file, path)
    lp, mu, _ = gauss_lp(NDIM)
    chain = run_emcee(lp, mu, OPTS, chain_path=path, resume=True, max_steps=STEPS + 20)
    assert chain.resumed_from == STEPS
    with h5py.File(chain_file, "r") as f:
        np.testing.assert_array_equal(chain.samples[:STEPS], np.asarray(f["mcmc/chain"]))


#: the chain benchmarks/reliability.py kills and resumes: never converges (N > 1e9 tau), so a run goes to the cap
OPTS_KILL = PosteriorOptions(
    walkers=16, seed=7, convergence={"check_every": 50, "max_steps": 3000, "min_tau_multiple": 1e9}
)
