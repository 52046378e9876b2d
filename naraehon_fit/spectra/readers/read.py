"""Reading one spectrum into a :class:`~naraehon_fit.Measurement`: the format's reader, then the named steps.

For a table format (:mod:`~naraehon_fit.spectra.readers.delimited`, :mod:`~naraehon_fit.spectra.readers.oceanoptics`):
read the columns, convert the wavelengths to nm, keep strictly increasing rows (or drop overlapping detector
segments), drop empty cells outside the fit range, reduce raw counts with their dark and white references or
convert the values' unit, check the values. A JSON measurement (:mod:`~naraehon_fit.spectra.readers.json_measurement`)
is checked as read. Every user-fixable problem raises :class:`~naraehon_fit.errors.InputError` naming the file,
line and column.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from typing import Any, Literal, cast

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.files import sha256_file
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.spectra.counts import CountsNoise, reduce_counts
from naraehon_fit.spectra.measurement import Measurement, Provenance
from naraehon_fit.spectra.readers.base import Columns, MeasurementFormat, Table, TableFormat
from naraehon_fit.spectra.readers.checks import (
    WAVELENGTH_FACTOR,
    Rows,
    check_values,
    drop_empty,
    in_range,
    increasing,
    value_unit,
    wavelength_unit,
)
from naraehon_fit.spectra.readers.registry import get_format, infer_format

__all__ = ["Format", "ReadRequest", "read_measurement"]

Format = Literal["csv", "tsv", "oceanview", "spectrasuite", "json"]

# The steps' warnings name read_measurement's caller: it is this many frames above a function that
# _from_table calls (caller -> read_measurement -> _from_table -> the function).
_STEP_STACKLEVEL = 3


@dataclasses.dataclass(frozen=True)
class ReadRequest:
    """The options of :func:`read_measurement` (see its docstring), as one object for the steps."""

    columns: Columns = dataclasses.field(default_factory=Columns)
    unit: str | None = None
    wavelength_unit: str | None = None
    wavelength_overlap: str = "error"
    dark: str | os.PathLike | None = None
    white: str | os.PathLike | None = None
    white_reflectance: float | str | os.PathLike | None = None
    white_reflectance_column: str | None = None
    noise: CountsNoise | None = None
    geometry: Geometry | None = None
    grain: int | None = None
    grain_size_um: float | None = None
    sample: Mapping[str, Any] | None = None
    fit_range_nm: tuple[float, float] | None = None


# long: the public signature (every reader option as a keyword) and its documentation; the body is a dozen lines
def read_measurement(
    path: str | os.PathLike,
    format: Format | None = None,
    *,
    column: str | None = None,
    wavelength_column: str | None = None,
    std_column: str | None = None,
    unit: Literal["fraction", "percent"] | None = None,
    wavelength_unit: Literal["nm", "um", "angstrom"] | None = None,
    wavelength_overlap: Literal["error", "drop"] = "error",
    dark: str | os.PathLike | None = None,
    white: str | os.PathLike | None = None,
    white_reflectance: float | str | os.PathLike | None = None,
    white_reflectance_column: str | None = None,
    noise: CountsNoise | None = None,
    geometry: Geometry | None = None,
    grain: int | None = None,
    grain_size_um: float | None = None,
    sample: Mapping[str, Any] | None = None,
    fit_range_nm: Sequence[float] | None = None,
) -> Measurement:
    """Read one spectrum and validate it.

    Formats: ``csv`` / ``tsv`` (a header row naming the columns; optional ``# unit:`` and ``# wavelength_unit:``
    lines), ``oceanview`` / ``spectrasuite`` (Ocean Optics text exports), ``json`` (:meth:`Measurement.to_json`);
    by default the format the extension implies (``.csv``, ``.tsv``/``.tab``, ``.txt``/``.dat``, ``.json``).

    **Arguments:**

    - ``path``: the file; ``format``: its format (default from the extension).
    - ``column``, ``wavelength_column``, ``std_column``: the columns of a table, by name.
    - ``unit``: the values' unit; values with a maximum above 1.5 and no declared unit look like percent and
      are an error; ``percent`` divides by 100. ``wavelength_unit``: nm (default), um or angstrom.
    - ``wavelength_overlap``: ``drop`` the rows of a later detector segment inside the range already covered
      (with a warning); ``error`` (default) for a non-increasing wavelength.
    - ``dark``, ``white``: raw-counts references of the same spectrometer: the reflectance factor is
      (S - D)/(W - D) * R_white, R_white = ``white_reflectance`` (a constant in (0, 1.5], default 1, or a
      spectrum file, its ``white_reflectance_column``); ``noise`` propagates the counts noise into ``std``.
    - ``geometry``, ``grain``, ``grain_size_um``, ``sample``: what the Measurement records.
    - ``fit_range_nm``: (start, stop) of the fit grid, nm: empty cells outside it are dropped with a warning,
      inside it are an error, and the negative-value and dark >= white checks apply inside it.

    **Returns:** the :class:`~naraehon_fit.Measurement`, with its provenance (path, sha256, format, header).
    """
    request = ReadRequest(
        columns=Columns(column, wavelength_column, std_column),
        unit=unit,
        wavelength_unit=wavelength_unit,
        wavelength_overlap=wavelength_overlap,
        dark=dark,
        white=white,
        white_reflectance=white_reflectance,
        white_reflectance_column=white_reflectance_column,
        noise=noise,
        geometry=geometry,
        grain=grain,
        grain_size_um=grain_size_um,
        sample=sample,
        fit_range_nm=None if fit_range_nm is None else (float(fit_range_nm[0]), float(fit_range_nm[1])),
    )
    fmt = get_format(format or infer_format(path), path)
    if isinstance(fmt, MeasurementFormat):
        return _from_measurement_file(path, fmt, request)
    return _from_table(path, fmt, request)


# --- a file that holds a whole measurement -------------------------------------------------------------------


def _from_measurement_file(path: str | os.PathLike, fmt: MeasurementFormat, request: ReadRequest) -> Measurement:
    """The file's measurement with the request's geometry, grain, size and sample over its own, checked."""
    file = str(path)
    m = fmt.load(path)
    prov = Provenance(path=file, sha256=sha256_file(path), format=fmt.name, extra=dict(m.sample))
    updates: dict[str, Any] = {"provenance": prov}
    if request.geometry is not None:
        updates["geometry"] = request.geometry
    if request.grain is not None:
        updates["grain"] = request.grain
    if request.grain_size_um is not None:
        updates["grain_size_um"] = request.grain_size_um
    if request.sample:
        updates["sample"] = {**m.sample, **request.sample}
    m = dataclasses.replace(m, **updates)
    check_values(m.wavelength_nm, m.values, m.std, file, None, request.fit_range_nm, "values")
    return m


# --- a table: the steps -------------------------------------------------------------------------------------


def _from_table(path: str | os.PathLike, fmt: TableFormat, request: ReadRequest) -> Measurement:
    file = str(path)
    if (request.dark is None) != (request.white is None):
        raise InputError("raw counts need both a dark and a white reference (give both 'dark' and 'white')", file=file)
    table = fmt.read(path, request.columns)
    wu = wavelength_unit(table, request.wavelength_unit)
    rows = _usable_rows(table, wu, request)
    extra: dict[str, Any] = {"header": dict(table.header), "column": table.column, "wavelength_unit": wu}
    if request.dark is not None:
        rows, reduction = _reduce_with_references(file, fmt, table, rows, wu, request)
        extra.update(reduction)
    else:
        declared = request.unit or table.header.get("unit") or table.header.get("value_unit")
        rows, extra["unit"] = value_unit(file, rows, table.column, declared)
    if rows.std is not None and np.any(rows.std < 0):
        i = int(np.flatnonzero(rows.std < 0)[0])
        raise InputError(f"negative standard deviation {rows.std[i]:g}", file=file, line=int(rows.lines[i]))
    check_values(rows.wavelength_nm, rows.values, rows.std, file, rows.lines, request.fit_range_nm, table.column)
    meta = {k: v for k, v in table.header.items() if k not in ("unit", "value_unit", "wavelength_unit")}
    meta.update(request.sample or {})
    return Measurement(
        wavelength_nm=rows.wavelength_nm,
        values=rows.values,
        std=rows.std,
        geometry=request.geometry if request.geometry is not None else Geometry(),
        grain=request.grain,
        grain_size_um=request.grain_size_um,
        sample=meta,
        provenance=Provenance(path=file, sha256=sha256_file(path), format=fmt.name, extra=extra),
    )


def _usable_rows(table: Table, wu: str, request: ReadRequest) -> Rows:
    """The table's rows in nm, strictly increasing, without empty cells outside the fit range (at least two)."""
    wl = _in_nm(table, wu)
    rows = Rows(wl, table.values, table.std, table.lines)
    keep = increasing(table.file, wl, table.lines, request.wavelength_overlap, stacklevel=_STEP_STACKLEVEL + 1)
    rows = rows.take(keep)
    ok = drop_empty(table.file, rows, table.column, request.fit_range_nm, stacklevel=_STEP_STACKLEVEL + 1)
    rows = rows.take(ok)
    if rows.wavelength_nm.size < 2:
        raise InputError("fewer than two usable data rows", file=table.file)
    return rows


def _in_nm(table: Table, wu: str) -> np.ndarray:
    """The table's wavelengths converted from unit ``wu`` to nm; one that overflows is an InputError."""
    with np.errstate(over="ignore"):
        wl = table.wavelength_nm * WAVELENGTH_FACTOR[wu]
    if not np.all(np.isfinite(wl)):
        i = int(np.flatnonzero(~np.isfinite(wl))[0])
        raise InputError(
            f"wavelength {table.wavelength_nm[i]:g} {wu} is out of range in nm",
            file=table.file,
            line=int(table.lines[i]),
        )
    return wl


# --- raw counts ---------------------------------------------------------------------------------------------


def _reduce_with_references(
    file: str, fmt: TableFormat, table: Table, rows: Rows, wu: str, request: ReadRequest
) -> tuple[Rows, dict[str, Any]]:
    """The reflectance factor (S - D)/(W - D) R_white where W > D, and the provenance of D, W and R_white."""
    dark, white = request.dark, request.white
    assert dark is not None and white is not None  # both, or neither: checked by _from_table
    if request.unit == "percent":
        raise InputError("unit: percent does not apply to raw counts (dark/white given)", file=file, key="unit")
    columns = request.columns._replace(std=None)
    d_table = fmt.read(dark, columns)
    w_table = fmt.read(white, columns)
    wl = rows.wavelength_nm
    D, d_lines = _reference(d_table, wl, wu, file, request.wavelength_overlap)
    W, w_lines = _reference(w_table, wl, wu, file, request.wavelength_overlap)
    bad = (D >= W) & in_range(wl, request.fit_range_nm)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"dark ({D[i]:g} counts, {dark}:{int(d_lines[i])}) >= white ({W[i]:g} counts) at {wl[i]:g} nm, "
            f"inside the fit range: the white reference is saturated-low or the files are swapped",
            file=str(white),
            line=int(w_lines[i]),
        )
    rw, rw_info = _white_reflectance(request.white_reflectance, request.white_reflectance_column, wl, file)
    scans = (table.scans, d_table.scans, w_table.scans)
    R, R_std = reduce_counts(rows.values, D, W, rw, noise=request.noise, scans=scans)
    # outside the fit range dark >= white makes no value: keep only where the reduction is defined
    reduced = rows._replace(values=R, std=R_std).take(W > D)
    info = {
        "quantity": "reflectance factor from raw counts",
        "dark": {"path": str(dark), "sha256": sha256_file(dark)},
        "white": {"path": str(white), "sha256": sha256_file(white)},
        **rw_info,
    }
    return reduced, info


def _reference(ref: Table, wl: np.ndarray, wu: str, file: str, overlap: str) -> tuple[np.ndarray, np.ndarray]:
    """A dark or white reference's counts and file lines at the sample's wavelengths ``wl`` (nm), which it must
    share (same spectrometer)."""
    ref_wl = _in_nm(ref, wu)
    k = increasing(ref.file, ref_wl, ref.lines, overlap, stacklevel=_STEP_STACKLEVEL + 2)
    ref_wl, ref_values, ref_lines = ref_wl[k], ref.values[k], ref.lines[k]
    idx = np.minimum(np.searchsorted(ref_wl, wl), ref_wl.size - 1)
    if ref_wl.size < wl.size or not np.allclose(ref_wl[idx], wl, rtol=0, atol=1e-6):
        raise InputError(
            f"wavelengths differ from the sample's {file} ({ref_wl.size} vs {wl.size} pixels, "
            f"{ref_wl[0]:g}-{ref_wl[-1]:g} vs {wl[0]:g}-{wl[-1]:g} nm): dark, white and sample must come from "
            f"the same spectrometer",
            file=ref.file,
        )
    v = ref_values[idx]
    if np.isnan(v).any():
        i = int(np.flatnonzero(np.isnan(v))[0])
        raise InputError(f"empty cell at {wl[i]:g} nm", file=ref.file, line=int(ref_lines[idx][i]))
    return v, ref_lines[idx]


def _white_reflectance(
    r_white: float | str | os.PathLike | None, column: str | None, wl: np.ndarray, file: str
) -> tuple[np.ndarray, dict]:
    """R_white on the sample's wavelengths: a constant, or a spectrum file interpolated (never extrapolated)."""
    if r_white is None:
        r_white = 1.0
    if isinstance(r_white, (int, float)) and not isinstance(r_white, bool):
        r = float(r_white)
        if not (0.0 < r <= 1.5):
            raise InputError(
                f"white_reflectance={r:g} is outside its valid range (0, 1.5]", file=file, key="white_reflectance"
            )
        return np.full(wl.shape, r), {"white_reflectance": r}
    m = read_measurement(cast("str | os.PathLike", r_white), column=column, fit_range_nm=(float(wl[0]), float(wl[-1])))
    lo, hi = m.range_nm
    if wl[0] < lo or wl[-1] > hi:
        raise InputError(
            f"white reflectance spectrum covers {lo:g}-{hi:g} nm but the sample covers {wl[0]:g}-{wl[-1]:g} nm",
            file=str(r_white),
        )
    if np.any(m.values <= 0):
        raise InputError("white reflectance must be positive", file=str(r_white))
    assert m.provenance is not None  # read_measurement always records it
    return np.interp(wl, m.wavelength_nm, m.values), {
        "white_reflectance": {"path": str(r_white), "sha256": m.provenance.sha256}
    }
