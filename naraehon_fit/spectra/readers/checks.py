"""The checks and clean-ups a careful lab scientist makes on a spectrum read from a file.

Each step takes the rows read (:class:`Rows`: wavelengths in nm, values, optional standard deviation, file line
numbers) and returns the rows kept, or raises :class:`~naraehon_fit.errors.InputError` naming the file and line,
or warns (:class:`~naraehon_fit.errors.InputWarning`) when it dropped something usable-without.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from naraehon_fit.errors import InputError, InputWarning
from naraehon_fit.spectra.readers.base import Table

__all__ = [
    "NEGATIVE_FLOOR",
    "NEGATIVE_FLOOR_STD",
    "NEGATIVE_SIGMAS",
    "PERCENT_THRESHOLD",
    "WAVELENGTH_FACTOR",
    "Rows",
    "check_values",
    "drop_empty",
    "in_range",
    "increasing",
    "value_unit",
    "wavelength_unit",
]

#: values above this, with no unit declared, look like percent.
PERCENT_THRESHOLD = 1.5
#: without a standard deviation, a reflectance below -NEGATIVE_FLOOR is "negative beyond the noise".
NEGATIVE_FLOOR = 0.01
#: with a standard deviation s, a reflectance below -max(NEGATIVE_SIGMAS * s, NEGATIVE_FLOOR_STD) is an error.
NEGATIVE_SIGMAS = 5.0
NEGATIVE_FLOOR_STD = 1e-3

#: nm per unit of the wavelength units a file or config may declare.
WAVELENGTH_FACTOR = {"nm": 1.0, "um": 1000.0, "µm": 1000.0, "angstrom": 0.1, "a": 0.1, "å": 0.1}


class Rows(NamedTuple):
    """The rows of a spectrum on their way to a Measurement: wavelengths (nm), values, std, 1-based file lines."""

    wavelength_nm: np.ndarray
    values: np.ndarray
    std: np.ndarray | None
    lines: np.ndarray

    def take(self, index: np.ndarray) -> Rows:
        """The rows at ``index`` (integer indices or a boolean mask)."""
        return Rows(
            self.wavelength_nm[index],
            self.values[index],
            None if self.std is None else self.std[index],
            self.lines[index],
        )


def wavelength_unit(table: Table, declared: str | None) -> str:
    """The wavelength unit: declared (config, else the file's header), else nm unless the values say otherwise."""
    unit = declared or table.header.get("wavelength_unit") or table.header.get("wavelength unit")
    if unit is not None:
        u = unit.strip().lower()
        if u not in WAVELENGTH_FACTOR:
            raise InputError(f"wavelength unit {unit!r}: valid values are nm, um, angstrom", file=table.file)
        return u
    wl = table.wavelength_nm
    if np.all(wl < 10.0):
        raise InputError(
            f"wavelengths {wl.min():g}-{wl.max():g} look like micrometres (all < 10), not nm; declare "
            f"wavelength_unit: um (config or '# wavelength_unit: um' header) or convert",
            file=table.file,
            line=int(table.lines[0]),
        )
    if np.all(wl > 3000.0):
        raise InputError(
            f"wavelengths {wl.min():g}-{wl.max():g} look like ångström (all > 3000), not nm; declare "
            f"wavelength_unit: angstrom or convert",
            file=table.file,
            line=int(table.lines[0]),
        )
    return "nm"


def increasing(file: str, wl: np.ndarray, lines: np.ndarray, overlap: str, *, stacklevel: int) -> np.ndarray:
    """Indices of the rows to keep: strictly increasing wavelengths. With ``overlap="drop"`` the rows of a later
    detector segment that fall inside the range already covered (AVIRIS-style overlapping spectrometers) are
    dropped with a warning (attributed ``stacklevel`` frames up); otherwise a non-increasing wavelength is an
    error naming its line."""
    keep = [0]
    dropped = []
    for i in range(1, wl.size):
        if wl[i] > wl[keep[-1]]:
            keep.append(i)
            continue
        what = "duplicated" if wl[i] == wl[keep[-1]] else "not increasing"
        if overlap != "drop":
            raise InputError(
                f"wavelength {wl[i]:g} nm is {what} (previous {wl[keep[-1]]:g} nm); wavelengths must increase "
                f"strictly (for overlapping detector segments set wavelength_overlap: drop)",
                file=file,
                line=int(lines[i]),
            )
        dropped.append(i)
    if dropped:
        dl = lines[dropped]
        warnings.warn(
            f"{file}: dropped {len(dropped)} rows whose wavelengths overlap an earlier detector segment "
            f"(lines {dl.min()}-{dl.max()}, {wl[dropped].min():g}-{wl[dropped].max():g} nm)",
            InputWarning,
            stacklevel=stacklevel + 1,
        )
    return np.asarray(keep)


def in_range(wl: np.ndarray, fit_range_nm: Sequence[float] | None) -> np.ndarray:
    """Mask of the wavelengths that matter for a fit over ``fit_range_nm`` (all where None): those inside, and the
    nearest one beyond each end (it matters for interpolation onto the range's ends)."""
    if fit_range_nm is None:
        return np.ones(wl.shape, bool)
    lo, hi = fit_range_nm
    lower = wl[wl <= lo].max() if np.any(wl <= lo) else -np.inf
    upper = wl[wl >= hi].min() if np.any(wl >= hi) else np.inf
    return (wl >= lower) & (wl <= upper)


def drop_empty(
    file: str, rows: Rows, column: str, fit_range_nm: tuple[float, float] | None, *, stacklevel: int
) -> np.ndarray:
    """Mask of the rows kept. Empty cells (NaN here): inside the fit range (or with no fit range given) an
    error, outside dropped with a warning (attributed ``stacklevel`` frames up)."""
    wl = rows.wavelength_nm
    bad = np.isnan(rows.values) | (np.isnan(rows.std) if rows.std is not None else False)
    if not bad.any():
        return np.ones(wl.shape, bool)
    inside = in_range(wl, fit_range_nm)
    hit = bad & inside
    if hit.any():
        i = int(np.flatnonzero(hit)[0])
        rng = "" if fit_range_nm is None else f" inside the fit range {fit_range_nm[0]:g}-{fit_range_nm[1]:g} nm"
        raise InputError(f"column '{column}': empty cell at {wl[i]:g} nm{rng}", file=file, line=int(rows.lines[i]))
    idx = np.flatnonzero(bad)
    warnings.warn(
        f"{file}: dropped {idx.size} empty cell(s) in column '{column}' outside the fit range "
        f"(line {int(rows.lines[idx[0]])}, {wl[idx[0]]:g} nm" + (", ..." if idx.size > 1 else "") + ")",
        InputWarning,
        stacklevel=stacklevel + 1,
    )
    return ~bad


def value_unit(file: str, rows: Rows, column: str, declared: str | None) -> tuple[Rows, str]:
    """The rows as fractions, and the unit they were in (``fraction`` or ``percent``).

    A declared unit is used as given; with none, a maximum above :data:`PERCENT_THRESHOLD` is an error."""
    values, std = rows.values, rows.std
    if declared is not None:
        d = declared.strip().lower()
        if d in ("%", "percent", "%r"):
            values = values / 100.0
            std = std / 100.0 if std is not None else None
            declared = "percent"
        elif d in ("fraction", "1", "reflectance factor", "ratio"):
            declared = "fraction"
        else:
            raise InputError(f"unit {declared!r}: valid values are fraction and percent", file=file, key="unit")
    else:
        mx = float(np.max(values))
        if mx > PERCENT_THRESHOLD:
            i = int(np.argmax(values))
            raise InputError(
                f"column '{column}': maximum value {mx:g} > {PERCENT_THRESHOLD:g} looks like percent; "
                f"declare unit: percent (or unit: fraction if values above 1.5 are real)",
                file=file,
                line=int(rows.lines[i]),
            )
    return rows._replace(values=values, std=std), declared or "fraction"


def check_values(
    wl: np.ndarray,
    values: np.ndarray,
    std: np.ndarray | None,
    file: str,
    lines: np.ndarray | None,
    fit_range_nm: Sequence[float] | None,
    column: str,
) -> None:
    """Finite values, strictly increasing wavelengths, no reflectance negative beyond the noise in the range."""
    inside = in_range(wl, fit_range_nm)
    if not np.all(np.isfinite(values)):
        i = int(np.flatnonzero(~np.isfinite(values))[0])
        raise InputError(
            f"value at {wl[i]:g} nm is not finite", file=file, line=None if lines is None else int(lines[i])
        )
    if np.any(np.diff(wl) <= 0):
        i = int(np.flatnonzero(np.diff(wl) <= 0)[0]) + 1
        raise InputError(
            f"wavelength {wl[i]:g} nm is not increasing", file=file, line=None if lines is None else int(lines[i])
        )
    tol = NEGATIVE_FLOOR if std is None else np.maximum(NEGATIVE_SIGMAS * std, NEGATIVE_FLOOR_STD)
    tol = np.broadcast_to(tol, values.shape)
    bad = (values < -tol) & inside
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"column '{column}': reflectance {values[i]:g} at {wl[i]:g} nm is negative beyond the noise level "
            f"(-{float(tol[i]):g})",
            file=file,
            line=None if lines is None else int(lines[i]),
        )
