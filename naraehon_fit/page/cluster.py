"""Dask for a page's tiles: a client of a running scheduler (``tcp://host:8786``), or of a LocalCluster of N
single-threaded worker processes (``local:N``) started for the run and shut down after it."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from typing import Any

from naraehon_fit.errors import InputError

__all__ = ["client_for"]


@contextlib.contextmanager
def client_for(scheduler: str) -> Iterator[Any]:
    """A ``distributed.Client`` for ``scheduler`` (see the module's doc); InputError for an address that is
    neither form, or a scheduler that cannot be reached."""
    from distributed import Client, LocalCluster

    m = re.fullmatch(r"local:([0-9]+)", scheduler.strip())
    if m is not None:
        n = int(m.group(1))
        if not 1 <= n <= 64:
            raise InputError(f"local:{n}: the number of workers must be 1-64", key="dask.scheduler")
        with (
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
            Client(cluster) as client,
        ):
            yield client
        return
    if not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", scheduler.strip()):
        raise InputError(
            f"scheduler {scheduler!r}: give an address such as tcp://host:8786, or local:N", key="dask.scheduler"
        )
    try:
        client = Client(scheduler.strip(), timeout="20s")
    except (OSError, TimeoutError) as e:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {e}", key="dask.scheduler") from None
    with client:
        yield client
