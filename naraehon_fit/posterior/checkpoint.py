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

from naraehon_fit.errors import InputError
from naraehon_fit.files import sha256_bytes, write_atomic
from naraehon_fit.posterior.density import LogPosterior
from naraehon_fit.posterior.options import PosteriorOptions

__all__ = ["CheckpointBackend", "options_fingerprint"]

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
            with h5py.File(tmp, "w") as f:
                g = f.create_group(_GROUP)
                g.attrs["version"] = emcee.__version__
                g.attrs["nwalkers"] = self.nwalkers
                g.attrs["ndim"] = self.ndim
                g.attrs["has_blobs"] = False
                g.attrs["iteration"] = 0
                g.attrs["fingerprint"] = fingerprint
                g.create_dataset("accepted", data=np.zeros(self.nwalkers))
                shape, maxshape = (0, self.nwalkers, self.ndim), (None, self.nwalkers, self.ndim)
                g.create_dataset("chain", shape, maxshape=maxshape, dtype=np.float64, chunks=(64, *shape[1:]))
                shape, maxshape = (0, self.nwalkers), (None, self.nwalkers)
                g.create_dataset("log_prob", shape, maxshape=maxshape, dtype=np.float64, chunks=(64, *shape[1:]))

        write_atomic(self.path, fill)
        self._stored = 0

    def flush(self) -> None:
        """Write the steps not yet in the file; the file is kept open and flushed (HDF5 H5Fflush), so that after
        a flush it is complete on disk. ``iteration`` is written last."""
        self._pending = 0
        self._last_flush = time.perf_counter()
        if self.path is None or self._stored == self.iteration:
            return
        if self._file is None:
            self._file = h5py.File(self.path, "a")
        a, b = self._stored, self.iteration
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
        self._stored = b

    def close(self) -> None:
        """Flush and close the file."""
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None

    def load_file(self) -> dict[str, Any]:
        """Restore the chain, acceptance counts and random state from the file; returns its attributes.
        Raises :class:`~naraehon_fit.errors.InputError` when the file cannot be read."""
        assert self.path is not None
        try:
            with h5py.File(self.path, "r") as f:
                attrs: dict[str, Any] = dict(_group(f).attrs)
                n = int(attrs["iteration"])
                chain = np.asarray(_dataset(f, "chain")[:n])
                logp = np.asarray(_dataset(f, "log_prob")[:n])
                acc = np.asarray(_dataset(f, "accepted")[:])
        except (OSError, KeyError) as e:
            raise InputError(
                f"cannot resume: the chain file is unreadable ({e}); delete it or run without --resume",
                file=str(self.path),
            ) from None
        self.reset(int(attrs["nwalkers"]), int(attrs["ndim"]))
        self.grow(n, None)
        self.chain[:n] = chain
        self.log_prob[:n] = logp
        self.accepted = acc
        self.iteration = n
        self._stored = n
        keys = sorted((k for k in attrs if k.startswith("random_state_")), key=lambda s: int(s.rsplit("_", 1)[1]))
        self.random_state = tuple(attrs[k] for k in keys) if keys else None
        return attrs

    def resume(self, fingerprint: str) -> int:
        """Load the file (:meth:`load_file`) and return its number of steps; raises
        :class:`~naraehon_fit.errors.InputError` when it was written under another ``fingerprint``."""
        attrs = self.load_file()
        if attrs.get("fingerprint") != fingerprint:
            raise InputError(
                "cannot resume: the stored chain comes from another problem, prior, seed or walker count; "
                "delete it or run without --resume",
                file=str(self.path),
            )
        return self.iteration
