"""A rich progress bar on stderr for the commands' ``progress(step, done, total)`` callbacks."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

__all__ = ["progress_bar"]


@contextlib.contextmanager
def progress_bar(prog: str, quiet: bool) -> Iterator[Callable[[str, int, int], None] | None]:
    """Yields a ``progress(step, done, total)`` callback driving a bar (None when ``quiet``); a total of 0 shows
    a spinner (work of unknown length). The bar stays on screen when the command ends."""
    if quiet:
        yield None
        return
    with Progress(
        SpinnerColumn(),
        TextColumn(prog + ": {task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
    ) as bar:
        task = bar.add_task("starting", total=None)

        def progress(step: str, done: int, total: int) -> None:
            bar.update(task, description=step, completed=done, total=total or None)

        yield progress
