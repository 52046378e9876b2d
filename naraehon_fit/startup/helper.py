"""A helper process for the colour-science and matplotlib work of a command-line fit.

Why: a ``fit-pigment`` run spends much of its time importing JAX and colour-science (which imports its plotting
module, matplotlib and scipy.interpolate with it); BENCHMARKS.md, "fit", measures both and what this saves. Neither import can overlap the other inside one
process (both hold the interpreter lock), but on a machine with two cores a second process can import colour
while this one imports JAX. The ``fit-pigment`` launcher (``naraehon_fit_cli``) starts that process before it
imports this package; the command line then hands it the three jobs that need colour or matplotlib:
resampling the measured spectra onto the fit grid, CIEDE2000, and rendering ``fit.png``.

Everything else sees only :func:`run` and :func:`submit`: with no helper active (the Python API, notebooks,
tests calling ``naraehon_fit.cli.main``) they call the function here, in this process. With one active they send the
function's module and name and its arguments (pickled) to the helper, which runs the very same function (it
imports the package's numpy-only modules, not the packages' ``__init__``, which would import JAX: see
``naraehon_fit_cli.bare``). A helper that fails
to start, dies or answers with an error is dropped and the work is done here instead: the results do not
depend on where they were computed.

This module imports only the standard library: the helper process imports it before anything else.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import pickle
import selectors
import struct
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["Helper", "run", "status", "submit", "using"]

# Modules whose functions the helper may run: numpy/colour/matplotlib only, no JAX (checked by a test).
ALLOWED_MODULES = (
    "naraehon_fit.spectra.measurement",
    "naraehon_fit.outputs.colour",
    "naraehon_fit.outputs.plots",
    "naraehon_fit.startup.helper",
)
# What the helper imports while the main process imports JAX.
PRELOAD = ("numpy", "colour", "matplotlib", "matplotlib.figure")
# The longest wait for one answer (s); beyond it the helper is dropped and the work done locally.
ANSWER_TIMEOUT_S = 120.0

_HEADER = struct.Struct("!Q")
_current: Helper | None = None


def _send(fh, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    fh.write(_HEADER.pack(len(data)) + data)
    fh.flush()


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    chunks, got = [], 0
    sel = None
    if deadline is not None:
        sel = selectors.DefaultSelector()
        sel.register(fd, selectors.EVENT_READ)
    try:
        while got < n:
            if sel is not None and deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(left):
                    raise TimeoutError("the helper process did not answer in time")
            b = os.read(fd, n - got)
            if not b:
                raise EOFError("the helper process closed its pipe")
            chunks.append(b)
            got += len(b)
    finally:
        if sel is not None:
            sel.close()
    return b"".join(chunks)


def _recv(fd: int, deadline: float | None = None):
    (n,) = _HEADER.unpack(_read_exact(fd, _HEADER.size, deadline))
    return pickle.loads(_read_exact(fd, n, deadline))


class Helper:
    """The client side of a helper process started by the launcher (``naraehon_fit_cli.start_helper``).

    Requests are answered in the order they were sent; :meth:`submit` returns a ticket, :meth:`result`
    waits for its answer. After any failure (:attr:`failure` says which) the helper is closed and every later
    request is refused, so that callers compute locally.
    """

    def __init__(self, process: subprocess.Popen):
        self.process = process
        self.failure: str | None = None
        self.closed = False
        self.calls = 0
        self.wait_s = 0.0  # time spent waiting for answers
        self._next = 0
        self._answers: dict[int, Any] = {}
        self._pending: list[int] = []

    @property
    def alive(self) -> bool:
        if self.closed:
            return False
        if self.failure is None and self.process.poll() is not None:
            self.failure = f"the helper process exited (status {self.process.returncode})"
        return self.failure is None

    def _fail(self, why: str) -> None:
        if self.failure is None:
            self.failure = why
        self.close()

    def submit(self, fn: Callable, args: tuple, kwargs: dict) -> int | None:
        """Send ``fn(*args, **kwargs)``; the ticket, or None when the helper cannot take it."""
        if not self.alive or fn.__module__ not in ALLOWED_MODULES:
            return None
        ticket = self._next
        try:
            _send(self.process.stdin, (ticket, fn.__module__, fn.__qualname__, args, kwargs))
        except (OSError, ValueError, pickle.PicklingError) as e:
            self._fail(f"sending a request failed: {e}")
            return None
        self._next += 1
        self._pending.append(ticket)
        self.calls += 1
        return ticket

    def result(self, ticket: int) -> tuple[bool, Any]:
        """(True, value) for the answered ticket, or (False, reason) when the helper failed."""
        t0 = time.perf_counter()
        try:
            while ticket not in self._answers:
                if self.failure is not None:
                    return False, self.failure
                stdout = self.process.stdout
                if stdout is None:
                    raise OSError("the helper process has no output pipe")
                got, ok, value, caught = _recv(stdout.fileno(), time.monotonic() + ANSWER_TIMEOUT_S)
                self._pending.remove(got)
                self._answers[got] = (ok, value, caught)
        except (OSError, EOFError, TimeoutError, pickle.UnpicklingError, ValueError) as e:
            self._fail(f"{type(e).__name__}: {e}")
            return False, self.failure
        finally:
            self.wait_s += time.perf_counter() - t0
        ok, value, caught = self._answers.pop(ticket)
        for category, message in caught:
            warnings.warn(f"{message} ({category}, in the helper process)", RuntimeWarning, stacklevel=3)
        if not ok:
            # The function raised there: compute locally (same code), where the error is raised with its traceback.
            return False, f"the helper raised: {value}"
        return True, value

    def close(self) -> None:
        """Ask the helper to exit: the end of its input. Not waited for (its own exit takes ~0.1 s): it is
        reaped by ``subprocess`` later, or by init once this process has exited."""
        self.closed = True
        p = self.process
        for fh in (p.stdin, p.stdout):
            with contextlib.suppress(OSError, ValueError):
                if fh is not None:
                    fh.close()
        if self.failure is not None and p.poll() is None:
            p.kill()  # a helper that failed may be stuck: do not leave it running

    def summary(self) -> dict[str, Any]:
        """For fit.json's timings: whether the helper did the work, how many calls, how long we waited."""
        return {
            "used": self.calls > 0 and self.failure is None,
            "calls": self.calls,
            "wait_s": self.wait_s,
            "failure": self.failure,
        }


def loaded_modules() -> list[str]:
    """The top-level modules this process has imported (the tests ask the helper: JAX must not be among them)."""
    return sorted({name.partition(".")[0] for name in sys.modules})


@contextlib.contextmanager
def using(helper: Helper | None) -> Iterator[Helper | None]:
    """Route :func:`run` / :func:`submit` to ``helper`` (None: local) inside the block; closes it at the end."""
    global _current
    previous, _current = _current, helper
    try:
        yield helper
    finally:
        _current = previous
        if helper is not None:
            helper.close()


def status() -> dict[str, Any] | None:
    """The active helper's :meth:`Helper.summary`, or None when there is none."""
    return None if _current is None else _current.summary()


class _Done:
    def __init__(self, value):
        self._value = value

    def result(self):
        return self._value


class _Ticket:
    def __init__(self, helper: Helper, ticket: int, fn, args, kwargs):
        self._helper, self._ticket, self._call = helper, ticket, (fn, args, kwargs)
        self._done: _Done | None = None

    def result(self):
        if self._done is None:
            ok, value = self._helper.result(self._ticket)
            if not ok:
                fn, args, kwargs = self._call
                value = fn(*args, **kwargs)
            self._done = _Done(value)
        return self._done.result()


def submit(fn: Callable, *args, **kwargs):
    """Start ``fn(*args, **kwargs)`` in the helper if one is active (else run it now); ``.result()`` gives its
    value. ``fn`` must be a module-level function of :data:`ALLOWED_MODULES` with picklable arguments."""
    h = _current
    if h is not None:
        t = h.submit(fn, args, kwargs)
        if t is not None:
            return _Ticket(h, t, fn, args, kwargs)
    return _Done(fn(*args, **kwargs))


def run(fn: Callable, *args, **kwargs):
    """``fn(*args, **kwargs)``, in the helper process when one is active (see :func:`submit`)."""
    return submit(fn, *args, **kwargs).result()


# --- the helper process ------------------------------------------------------------------------------------


def serve() -> int:
    """The helper's loop: preload colour-science and matplotlib, then answer requests until the input ends.

    The protocol runs over the process's original stdin/stdout (length-prefixed pickles); anything a library
    prints goes to stderr instead, so that it cannot corrupt an answer."""
    proto_in = os.fdopen(os.dup(0), "rb", buffering=0)
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    os.environ.setdefault("MPLBACKEND", "Agg")
    for name in PRELOAD:
        with contextlib.suppress(Exception), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            importlib.import_module(name)
    while True:
        try:
            ticket, module, qualname, args, kwargs = _recv(proto_in.fileno())
        except EOFError:
            return 0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                if module not in ALLOWED_MODULES:
                    raise PermissionError(f"module {module!r} is not one the helper runs")
                fn: Any = importlib.import_module(module)
                for part in qualname.split("."):
                    fn = getattr(fn, part)
                answer = (ticket, True, fn(*args, **kwargs))
            except Exception as e:  # noqa: BLE001 - reported to the caller, who recomputes locally
                answer = (ticket, False, f"{type(e).__name__}: {e}")
        answer = answer + ([(w.category.__name__, str(w.message)) for w in caught],)
        try:
            _send(proto_out, answer)
        except (pickle.PicklingError, TypeError) as e:
            _send(proto_out, (ticket, False, f"unpicklable answer: {e}", []))
        except OSError:
            return 1
