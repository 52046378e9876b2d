"""The emcee chain on disk: an HDF5 file in emcee's own layout, written while sampling, and read back to resume.

The file is that of :class:`emcee.backends.HDFBackend` (group ``mcmc``: ``chain``, ``log_prob``, ``accepted`` and
the attributes ``iteration``, ``nwalkers``, ``ndim``), so emcee reads it; it also holds the sampler's random state
(attributes ``random_state_0`` ...) and a fingerprint of the problem and options (:func:`options_fingerprint`).
A resumed run restores the chain and the random state and continues exactly as if it had not stopped; a file
from another problem, prior, seed or walker count is refused.

This module imports emcee and h5py; the package imports it only when a chain is sampled.
"""

from __future__ import annotations

import json
import pathlib
import time
from typing import Any, cast

import emcee
import h5py
import numpy as np
from emcee.ensemble import walkers_independent

from naraehon_fit.errors import InputError
from naraehon_fit.files import sha256_bytes, write_atomic
from naraehon_fit.posterior.density import LogPosterior
from naraehon_fit.posterior.options import PosteriorOptions

__all__ = ["CheckpointBackend", "DamagedChain", "options_fingerprint", "read_stored"]

_GROUP = "mcmc"
# checkpoint_every: auto: the chain is written to its file at least this often (s), and at every convergence check
_CHECKPOINT_S = 1.0


def options_fingerprint(lp: LogPosterior, opts: PosteriorOptions, nwalkers: int) -> str:
    """The SHA-256 of what decides a chain's realisation: the parameter names, walkers, priors, start scale, seed,
    moves, the data and the noise scale. A chain file is resumed only under the same fingerprint."""
    key = {
        "names": list(lp.prior.names),
        "nwalkers": nwalkers,
        "priors": opts.priors.model_dump(),
        "init_scale": opts.init_scale,
        "seed": opts.seed,
        "moves": [m.model_dump() for m in opts.moves],
        "y_sha256": sha256_bytes(np.ascontiguousarray(lp.problem.y, dtype=np.float64).tobytes()),
        "noise_scale": lp.noise_scale,
    }
    return sha256_bytes(json.dumps(key, sort_keys=True).encode())


def _group(f: h5py.File) -> h5py.Group:
    """The chain's group of the file."""
    return cast(h5py.Group, f[_GROUP])


def _dataset(f: h5py.File, name: str) -> h5py.Dataset:
    """A dataset of the chain's group."""
    return cast(h5py.Dataset, _group(f)[name])


#: no stored coordinate or log-density is larger in magnitude (the sigmoids and exponentials of the unconstrained
#: coordinates saturate long before; beyond it the autocorrelation's sums would overflow)
_MAX_ABS = 1e100


class DamagedChain(Exception):
    """What is wrong with a chain file's contents, in words (:func:`read_stored`)."""


def _count(attrs: dict[str, Any], key: str, minimum: int) -> int:
    """The integer attribute ``key`` (at least ``minimum``)."""
    v = attrs.get(key)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < minimum:
        raise DamagedChain(f"attribute {key!r} is {v!r}, not an integer >= {minimum}")
    return int(v)


def _floats(g: h5py.Group, name: str, shape: tuple[int, ...], rows: int | None) -> np.ndarray:
    """The float dataset ``name`` of ``shape`` (its first axis at least ``rows`` long, of which ``rows`` are read;
    None: the whole of exactly ``shape``), finite."""
    d = g.get(name)
    if not isinstance(d, h5py.Dataset):
        raise DamagedChain(f"no dataset {name!r}")
    want = shape if rows is None else ("n >= " + str(rows), *shape)
    ok = d.dtype.kind == "f" and d.ndim == len(want)
    ok = ok and (d.shape == shape if rows is None else d.shape[1:] == shape and d.shape[0] >= rows)
    if not ok:
        raise DamagedChain(f"dataset {name!r} is {d.dtype} of shape {d.shape}, expected floats of shape {want}")
    if rows is not None and (d.chunks is None or d.maxshape is None or d.maxshape[0] is not None):
        raise DamagedChain(f"dataset {name!r} cannot grow (not chunked with an unlimited first axis)")
    a = np.asarray(d[()] if rows is None else d[:rows], dtype=np.float64)
    if not np.all(np.abs(a) <= _MAX_ABS):
        raise DamagedChain(f"dataset {name!r} holds values that are not finite or beyond +-{_MAX_ABS:g}")
    return a


def _random_state(attrs: dict[str, Any]) -> tuple | None:
    """The sampler's stored random state (``random_state_0`` ...), checked by NumPy; None where none is stored."""
    keys = [k for k in attrs if k.startswith("random_state_")]
    if not keys:
        return None
    if sorted(keys) != sorted(f"random_state_{i}" for i in range(len(keys))):
        raise DamagedChain(f"random state attributes {sorted(keys)} are not random_state_0 ... _{len(keys) - 1}")
    state = tuple(attrs[f"random_state_{i}"] for i in range(len(keys)))
    try:
        np.random.RandomState().set_state(state)
    except (ValueError, TypeError, IndexError) as e:
        raise DamagedChain(f"the stored random state is invalid ({e})") from None
    return state


def read_stored(
    f: h5py.File, shape: tuple[int, int] | None = None
) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, tuple | None]:
    """A chain file's contents, checked: (attributes, chain (n, walkers, ndim), log_prob (n, walkers), accepted
    (walkers,), random state), n the ``iteration`` attribute. ``shape``: the run's (walkers, ndim), which the
    file must have. Raises :class:`DamagedChain` saying what is wrong (h5py's own errors pass through)."""
    g = f.get(_GROUP)
    if not isinstance(g, h5py.Group):
        raise DamagedChain(f"no group {_GROUP!r}")
    attrs: dict[str, Any] = dict(g.attrs)
    n = _count(attrs, "iteration", 0)
    nw, nd = _count(attrs, "nwalkers", 1), _count(attrs, "ndim", 1)
    if shape is not None and (nw, nd) != tuple(shape):
        raise DamagedChain(f"{nw} walkers x {nd} dimensions; this run has {shape[0]} x {shape[1]}")
    chain = _floats(g, "chain", (nw, nd), n)
    logp = _floats(g, "log_prob", (nw,), n)
    acc = _floats(g, "accepted", (nw,), None)
    if np.any(acc < 0) or np.any(acc > n):
        raise DamagedChain(f"acceptance counts outside [0, {n}] (the steps stored)")
    if n > 0 and not walkers_independent(chain[-1]):
        raise DamagedChain("the walkers of the last step are not linearly independent")
    return attrs, chain, logp, acc, _random_state(attrs)


class CheckpointBackend(emcee.backends.Backend):
    """emcee's in-memory backend (amortised growth) mirrored into an HDF5 file in the layout of
    :class:`emcee.backends.HDFBackend`, flushed every ``every`` steps (``"auto"``: every second).

    **Arguments:** ``path``: the file (None: in memory only); ``every``: steps between writes, or ``"auto"``.
    """

    def __init__(self, path: str | pathlib.Path | None, every: int | str = 1):
        super().__init__(dtype=np.float64)
        self.path = None if path is None else pathlib.Path(path)
        self.every = None if every == "auto" else int(every)  # None: by time, _CHECKPOINT_S
        self._last_flush = time.perf_counter()
        self._pending = 0
        self._stored = 0  # steps in the file
        self._file: h5py.File | None = None

    def reset(self, nwalkers, ndim):
        super().reset(nwalkers, ndim)
        self._cap = 0

    def grow(self, ngrow, blobs):
        need = self.iteration + ngrow
        if need > self.chain.shape[0]:
            cap = max(need, 2 * self.chain.shape[0])
            c = np.empty((cap, self.nwalkers, self.ndim))
            c[: self.iteration] = self.chain[: self.iteration]
            lpr = np.empty((cap, self.nwalkers))
            lpr[: self.iteration] = self.log_prob[: self.iteration]
            self.chain, self.log_prob = c, lpr

    def save_step(self, state, accepted):
        super().save_step(state, accepted)
        self._pending += 1
        due = (
            self._pending >= self.every
            if self.every is not None
            else time.perf_counter() - self._last_flush >= _CHECKPOINT_S
        )
        if due:
            self.flush()

    def create_file(self, fingerprint: str) -> None:
        """Start the file (atomically replacing any old one) with no steps, stamped with ``fingerprint``."""
        assert self.path is not None

        def fill(tmp: str) -> None:
            with h5py.File(tmp, "w") as f:  # (not libver="latest": its open-for-write flag outlives a SIGKILL)
                g = f.create_group(_GROUP)
                g.attrs["version"] = emcee.__version__
                g.attrs["nwalkers"] = self.nwalkers
                g.attrs["ndim"] = self.ndim
                g.attrs["has_blobs"] = False
                g.attrs["iteration"] = 0
                g.attrs["fingerprint"] = fingerprint
                g.create_dataset("accepted", data=np.zeros(self.nwalkers), fletcher32=True)  # checksummed data
                shape, maxshape = (0, self.nwalkers, self.ndim), (None, self.nwalkers, self.ndim)
                chunks = (64, *shape[1:])
                g.create_dataset("chain", shape, np.float64, maxshape=maxshape, chunks=chunks, fletcher32=True)
                shape, maxshape = (0, self.nwalkers), (None, self.nwalkers)
                chunks = (64, *shape[1:])
                g.create_dataset("log_prob", shape, np.float64, maxshape=maxshape, chunks=chunks, fletcher32=True)

        write_atomic(self.path, fill)
        self._stored = 0

    def flush(self) -> None:
        """Write the steps not yet in the file; the file is kept open and flushed (HDF5 H5Fflush), so that after
        a flush it is complete on disk. ``iteration`` is written last."""
        self._pending = 0
        self._last_flush = time.perf_counter()
        if self.path is None or self._stored == self.iteration:
            return
        try:
            self._write(self._stored, self.iteration)
        except (OSError, RuntimeError, KeyError, TypeError, ValueError) as e:
            # HDF5 reads some damage (an end-of-file address overwritten) and only fails when asked to write
            path = self.path
            self._discard_file()
            raise InputError(
                f"the chain checkpoint could not be written ({type(e).__name__}: {e}); the file is damaged: remove "
                "it, or run without --resume to start a new chain",
                file=str(path),
            ) from None
        self._stored = self.iteration

    def _write(self, a: int, b: int) -> None:
        """Steps a..b (and the acceptance counts, random state, iteration) into the open file, then H5Fflush."""
        if self._file is None:
            self._file = h5py.File(self.path, "a")
        g, chain, log_prob = _group(self._file), _dataset(self._file, "chain"), _dataset(self._file, "log_prob")
        chain.resize(b, axis=0)
        log_prob.resize(b, axis=0)
        chain[a:b] = self.chain[a:b]
        log_prob[a:b] = self.log_prob[a:b]
        _dataset(self._file, "accepted")[:] = self.accepted
        for i, v in enumerate(self.random_state or ()):
            g.attrs[f"random_state_{i}"] = v
        g.attrs["iteration"] = b
        self._file.flush()

    def _discard_file(self) -> None:
        """Close the file after a failed write, whatever HDF5 says of it (nothing more is written to it)."""
        f, self._file = self._file, None
        self.path = None  # later flushes (close) write nothing
        if f is not None:
            try:
                f.close()
            except (OSError, RuntimeError):  # pragma: no cover - HDF5 may refuse to close a file it cannot flush
                pass

    def close(self) -> None:
        """Flush and close the file."""
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None

    def load_file(self) -> dict[str, Any]:
        """Restore the chain, acceptance counts and random state from the file; returns its attributes.

        Everything is checked before use (:func:`read_stored`): a file that cannot be read, a chunk whose
        checksum fails, a missing or mistyped dataset or attribute, shapes that disagree with each other or with
        this run's walkers and dimensions, non-finite values, an invalid random state or a last step whose walkers
        are not linearly independent raise :class:`~naraehon_fit.errors.InputError` naming the file."""
        assert self.path is not None
        shape = (self.nwalkers, self.ndim) if self.initialized else None
        try:
            with h5py.File(self.path, "r") as f:
                stored = read_stored(f, shape)
        except (OSError, KeyError, ValueError, TypeError, RuntimeError) as e:  # h5py: unreadable, a failed checksum
            raise InputError(
                f"cannot resume: the chain file is unreadable ({e}); delete it or run without --resume",
                file=str(self.path),
            ) from None
        except DamagedChain as e:
            raise InputError(
                f"cannot resume: the chain file is damaged ({e}); delete it or run without --resume",
                file=str(self.path),
            ) from None
        attrs, chain, logp, acc, random_state = stored
        n = chain.shape[0]
        self.reset(chain.shape[1], chain.shape[2])
        self.grow(n, None)
        self.chain[:n] = chain
        self.log_prob[:n] = logp
        self.accepted = acc
        self.iteration = n
        self._stored = n
        self.random_state = random_state
        return attrs

    def resume(self, fingerprint: str) -> int:
        """Load the file (:meth:`load_file`) and return its number of steps; raises
        :class:`~naraehon_fit.errors.InputError` when it was written under another ``fingerprint``."""
        attrs = self.load_file()
        stored = attrs.get("fingerprint")
        if not isinstance(stored, str) or stored != fingerprint:
            raise InputError(
                "cannot resume: the stored chain comes from another problem, prior, seed or walker count; "
                "delete it or run without --resume",
                file=str(self.path),
            )
        return self.iteration
