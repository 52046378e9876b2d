"""Grain number to grain size: Table 1 of the paper, read from package data (``naraehon_fit/data/grain_sizes.json``)."""

from __future__ import annotations

import functools
import json
from importlib import resources
from types import MappingProxyType

from naraehon_fit.physics.domain import check_range

__all__ = ["grain_size_table", "grain_size_um"]


@functools.lru_cache(maxsize=1)
def grain_size_table() -> MappingProxyType[int, float]:
    """Table 1: grain number -> mean particle size in µm (read-only mapping)."""
    raw: dict[str, dict[str, float]] = json.loads(
        resources.files("naraehon_fit").joinpath("data/grain_sizes.json").read_text()
    )
    return MappingProxyType({int(k): float(v) for k, v in raw["mean_size_um"].items()})


def grain_size_um(grain: int | None = None, grain_size_um: float | None = None) -> float:
    """The mean grain size in µm for a grain number, or the explicitly given size.

    An explicit ``grain_size_um`` always wins (a measured size beats the table). A grain number that Table 1
    does not list (e.g. #5 and #6, measured in the paper without a size) is an error asking for
    ``grain_size_um``.
    """
    if grain_size_um is not None:
        check_range("grain_size_um", grain_size_um, 0.0, float("inf"), lo_open=True, hi_open=True, unit="um")
        return float(grain_size_um)
    if grain is None:
        raise ValueError("give a grain number or grain_size_um (µm)")
    table = grain_size_table()
    if int(grain) not in table:
        known = ", ".join(f"#{g}" for g in sorted(table))
        raise ValueError(
            f"grain #{grain} has no mean size in Table 1 of the paper (known: {known}); "
            f"give grain_size_um for it explicitly"
        )
    return table[int(grain)]
