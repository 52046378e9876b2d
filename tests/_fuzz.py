"""What the fuzz tests share: how many examples each property gets, and the time one example may take.

``NARAEHON_FUZZ_EXAMPLES`` sets the examples per property (default :data:`DEFAULT_EXAMPLES`, sized so that the
fuzz tests add under a minute to ``make test`` on two cores; ``make stress`` runs them with 20,000).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

__all__ = ["EXAMPLE_SECONDS", "fuzz_settings"]

DEFAULT_EXAMPLES = 500
#: the most one generated input may take to be read or refused (an alias bomb took 23.5 s, then ran out of memory)
EXAMPLE_SECONDS = 5.0


def fuzz_settings(share: float = 1.0) -> settings:
    """Hypothesis settings for a fuzz property: ``share`` of NARAEHON_FUZZ_EXAMPLES examples, no per-example
    deadline (the tests assert :data:`EXAMPLE_SECONDS` themselves, which a loaded machine does not trip),
    no database (a run leaves no files behind)."""
    n = int(os.environ.get("NARAEHON_FUZZ_EXAMPLES", DEFAULT_EXAMPLES))
    return settings(
        max_examples=max(1, int(n * share)),
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )
