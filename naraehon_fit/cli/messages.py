"""How the command line reports errors: always on stderr, whatever the verbosity (``--quiet`` silences progress
and summaries only)."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.markup import escape

__all__ = ["print_error"]


def print_error(prog: str, what: str, error: BaseException | str, *, rich: bool = True) -> None:
    """Print ``{prog}: {what}: {error}`` on stderr (bold red prefix on a terminal when ``rich``)."""
    if not rich:
        print(f"{prog}: {what}: {error}", file=sys.stderr)
        return
    Console(stderr=True).print(f"[bold red]{prog}: {what}:[/] {escape(str(error))}", highlight=False)
