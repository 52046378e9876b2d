"""Readers of measured spectra into :class:`~naraehon_fit.Measurement`, with the checks a careful lab scientist makes.

Formats:

* ``csv`` / ``tsv``: a header row of column names, a wavelength column and value columns chosen by name, an
  optional standard-deviation column, optional ``# key: value`` header lines before the header row
  (recognised keys: ``unit`` (``fraction`` | ``percent``), ``wavelength_unit`` (``nm`` | ``um`` | ``angstrom``);
  all others become sample metadata).
* ``oceanview`` / ``spectrasuite``: Ocean Optics text exports: ``Key: Value`` header lines, then
  ``>>>>>Begin Spectral Data<<<<<`` (OceanView) or ``>>>>>Begin Processed Spectral Data<<<<<`` (SpectraSuite),
  then tab-separated wavelength (nm) and value rows, optionally ``>>>>>End ... Data<<<<<``. Raw counts become a
  reflectance factor with a dark and a white reference of the same spectrometer,
  R = (S - D) / (W - D) * R_white(lambda), R_white a constant or a spectrum file.
* ``json``: the project's own form (:meth:`Measurement.to_json`).

Every user-fixable problem raises :class:`~naraehon_fit.errors.InputError` naming the file, line and column.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import math
import os
import pathlib
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from naraehon_fit.errors import InputError
from naraehon_fit.physics.geometry import Geometry
from naraehon_fit.spectra.measurement import Measurement, Provenance

__all__ = [
    "CountsNoise",
    "InputWarning",
    "Table",
    "read_table",
    "read_oceanoptics",
    "read_measurement",
    "reduce_counts",
    "sha256_file",
    "FORMATS",
]

FORMATS = ("csv", "tsv", "oceanview", "spectrasuite", "json")
Format = Literal["csv", "tsv", "oceanview", "spectrasuite", "json"]

#: values above this, with no unit declared, look like percent.
PERCENT_THRESHOLD = 1.5
#: without a standard deviation, a reflectance below -NEGATIVE_FLOOR is "negative beyond the noise".
NEGATIVE_FLOOR = 0.01
#: with a standard deviation s, a reflectance below -max(NEGATIVE_SIGMAS * s, NEGATIVE_FLOOR_STD) is an error.
NEGATIVE_SIGMAS = 5.0
NEGATIVE_FLOOR_STD = 1e-3

_WL_FACTOR = {"nm": 1.0, "um": 1000.0, "µm": 1000.0, "angstrom": 0.1, "a": 0.1, "å": 0.1}


class InputWarning(UserWarning):
    """Input was usable after dropping something (empty cells outside the fit range, overlapping bands)."""


@dataclasses.dataclass(frozen=True)
class CountsNoise:
    """Noise model of a CCD spectrometer's counts, for the standard deviation of a reduced reflectance.

    The variance of one recorded value X (counts, average of N scans) is
    ``(max(X - bias_counts, 0) / gain_e_per_count + read_noise_counts**2) / N``
    (shot noise of the photo-electrons above the electronic bias, plus read noise). N comes from the file's
    ``Scans to average`` (OceanView) or ``Spectra Averaged`` (SpectraSuite) header, 1 if absent.
    """

    gain_e_per_count: float
    read_noise_counts: float
    bias_counts: float = 0.0

    def variance(self, counts: np.ndarray, scans: int) -> np.ndarray:
        above = np.maximum(np.asarray(counts, dtype=np.float64) - self.bias_counts, 0.0)
        return (above / self.gain_e_per_count + self.read_noise_counts**2) / max(int(scans), 1)


@dataclasses.dataclass(frozen=True)
class Table:
    """Columns read from a file before they become a Measurement (internal).

    ``lines[i]`` is the 1-based line number of row i in the file."""

    file: str
    wavelength_nm: np.ndarray
    values: np.ndarray
    std: np.ndarray | None
    header: dict[str, str]
    lines: np.ndarray
    column: str
    scans: int = 1


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _read_lines(path: str | os.PathLike) -> list[str]:
    p = pathlib.Path(path)
    if not p.exists():
        raise InputError("file not found", file=str(path))
    if p.is_dir():
        raise InputError("is a folder, not a file", file=str(path))
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        text = p.read_text(encoding="latin-1")
    if not text.strip():
        raise InputError("file is empty", file=str(path))
    return text.splitlines()


def _number(cell: str, file: str, line: int, column: str) -> float:
    """A float from a cell; empty cells are NaN here (decided by the caller), words are errors."""
    c = cell.strip()
    if c == "":
        return math.nan
    try:
        x = float(c)
    except ValueError:
        raise InputError(f"column '{column}': {c!r} is not a number", file=file, line=line) from None
    if not math.isfinite(x):
        raise InputError(f"column '{column}': {c!r} is not a finite number (NaN/Inf are not allowed)", file=file, line=line)
    return x


# --------------------------------------------------------------------------------------------------------------
# CSV / TSV
def read_table(
    path: str | os.PathLike,
    *,
    column: str | None = None,
    wavelength_column: str | None = None,
    std_column: str | None = None,
    delimiter: str | None = None,
) -> Table:
    """Read a delimited text table (CSV, TSV, semicolon) with a header row naming its columns.

    Empty cells are returned as NaN (the caller drops them outside the fit range or rejects them inside);
    non-numeric or NaN/Inf cells are errors naming line and column. The wavelength column defaults to the
    first column whose name starts with ``wavelength`` (or ``wl``/``lambda``), else the first column.
    """
    file = str(path)
    raw = _read_lines(path)
    header: dict[str, str] = {}
    i = 0
    while i < len(raw) and (raw[i].lstrip().startswith("#") or not raw[i].strip()):
        body = raw[i].lstrip().lstrip("#").strip()
        if ":" in body:
            k, v = body.split(":", 1)
            header[k.strip().lower()] = v.strip()
        i += 1
    if i >= len(raw):
        raise InputError("no header row with column names and no data (only comments)", file=file)
    head_line = raw[i]
    if delimiter is None:
        delimiter = "\t" if "\t" in head_line else (";" if head_line.count(";") > head_line.count(",") else ",")
    names = [n.strip() for n in next(csv.reader([head_line], delimiter=delimiter))]
    if len(names) < 2:
        raise InputError(
            f"header row {head_line!r} has fewer than two columns (delimiter {delimiter!r})", file=file, line=i + 1
        )

    def col_index(name: str, role: str) -> int:
        if name in names:
            return names.index(name)
        raise InputError(f"{role} column {name!r} not found; columns are {names}", file=file, line=i + 1)

    if wavelength_column is None:
        cand = [k for k, n in enumerate(names) if n.lower().startswith(("wavelength", "wl", "lambda"))]
        iw = cand[0] if cand else 0
    else:
        iw = col_index(wavelength_column, "wavelength")
    istd = col_index(std_column, "std") if std_column is not None else None
    if column is None:
        others = [k for k in range(len(names)) if k not in (iw, istd)]
        if len(others) != 1:
            raise InputError(
                f"several value columns: choose one with 'column' (columns are {names})", file=file, line=i + 1
            )
        iv = others[0]
    else:
        iv = col_index(column, "value")

    wl, val, sd, lines = [], [], [], []
    for j in range(i + 1, len(raw)):
        text = raw[j]
        if not text.strip() or text.lstrip().startswith("#"):
            continue
        cells = next(csv.reader([text], delimiter=delimiter))
        if len(cells) < len(names):
            cells = cells + [""] * (len(names) - len(cells))
        w = _number(cells[iw], file, j + 1, names[iw])
        if math.isnan(w):
            raise InputError(f"column '{names[iw]}': empty wavelength cell", file=file, line=j + 1)
        wl.append(w)
        val.append(_number(cells[iv], file, j + 1, names[iv]))
        if istd is not None:
            sd.append(_number(cells[istd], file, j + 1, names[istd]))
        lines.append(j + 1)
    if not wl:
        raise InputError("no data rows after the header row", file=file, line=i + 1)
    return Table(
        file=file,
        wavelength_nm=np.asarray(wl),
        values=np.asarray(val),
        std=np.asarray(sd) if istd is not None else None,
        header=header,
        lines=np.asarray(lines),
        column=names[iv],
    )


# --------------------------------------------------------------------------------------------------------------
# Ocean Optics
_BEGIN = (">>>>>begin spectral data<<<<<", ">>>>>begin processed spectral data<<<<<")


def read_oceanoptics(path: str | os.PathLike) -> Table:
    """Read an Ocean Optics OceanView or SpectraSuite text export (wavelength, value), header as a dict.

    Header keys are lower-cased. ``Number of Pixels in Spectrum`` / ``Number of Pixels in Processed Spectrum``,
    when present, must match the rows read (a truncated export is an error). ``XAxis mode: Pixels`` is an
    error (wavelengths are needed)."""
    file = str(path)
    raw = _read_lines(path)
    header: dict[str, str] = {}
    start = None
    for j, text in enumerate(raw):
        s = text.strip()
        if s.lower() in _BEGIN:
            start = j + 1
            break
        if s.startswith("#"):
            header["comment"] = (header.get("comment", "") + " " + s.lstrip("# ")).strip()
            continue
        if ":" in s:
            k, v = s.split(":", 1)
            header[k.strip().lower()] = v.strip()
    if start is None:
        raise InputError(
            "no '>>>>>Begin Spectral Data<<<<<' (OceanView) or '>>>>>Begin Processed Spectral Data<<<<<' "
            "(SpectraSuite) line: not an Ocean Optics text export",
            file=file,
        )
    if header.get("xaxis mode", "wavelengths").lower().startswith("pixel"):
        raise InputError("x axis is in pixels; export with 'XAxis mode: Wavelengths'", file=file, key="XAxis mode")
    wl, val, lines = [], [], []
    for j in range(start, len(raw)):
        s = raw[j].strip()
        if not s:
            continue
        if s.startswith(">>>>>"):
            break
        cells = s.split("\t") if "\t" in s else s.split()
        if len(cells) != 2:
            raise InputError(
                f"expected two tab-separated columns (wavelength, value), found {len(cells)}", file=file, line=j + 1
            )
        w = _number(cells[0], file, j + 1, "wavelength")
        if math.isnan(w):
            raise InputError("column 'wavelength': empty cell", file=file, line=j + 1)
        wl.append(w)
        val.append(_number(cells[1], file, j + 1, "value"))
        lines.append(j + 1)
    if not wl:
        raise InputError("no data rows after the Begin Spectral Data line", file=file, line=start)
    for key in ("number of pixels in spectrum", "number of pixels in processed spectrum"):
        if key in header:
            try:
                n = int(header[key])
            except ValueError:
                raise InputError(f"header '{key}' is not an integer: {header[key]!r}", file=file) from None
            if n != len(wl):
                raise InputError(
                    f"header says {n} pixels but {len(wl)} data rows were read (truncated export?)", file=file
                )
    scans = 1
    for key in ("scans to average", "spectra averaged"):
        if key in header:
            try:
                scans = int(header[key].split()[0])
            except (ValueError, IndexError):
                raise InputError(f"header '{key}' is not an integer: {header[key]!r}", file=file) from None
    return Table(
        file=file,
        wavelength_nm=np.asarray(wl),
        values=np.asarray(val),
        std=None,
        header=header,
        lines=np.asarray(lines),
        column="value",
        scans=scans,
    )


def reduce_counts(
    sample: np.ndarray,
    dark: np.ndarray,
    white: np.ndarray,
    r_white: np.ndarray | float,
    *,
    noise: CountsNoise | None = None,
    scans: tuple[int, int, int] = (1, 1, 1),
) -> tuple[np.ndarray, np.ndarray | None]:
    r"""Reflectance factor from raw counts, :math:`R = (S - D)/(W - D)\,R_{white}(\lambda)`, and its standard
    deviation by first-order propagation of the counts noise of S, D and W (independent) when ``noise`` is given:
    :math:`\partial R/\partial S = R_w/(W-D)`, :math:`\partial R/\partial W = -R/(W-D)`,
    :math:`\partial R/\partial D = R_w (S-W)/(W-D)^2`. ``scans`` = scans averaged in (sample, dark, white).

    The caller has checked W > D."""
    S, D, W = (np.asarray(a, dtype=np.float64) for a in (sample, dark, white))
    rw = np.asarray(r_white, dtype=np.float64)
    den = W - D
    R = (S - D) / den * rw
    if noise is None:
        return R, None
    vs, vd, vw = (noise.variance(a, n) for a, n in zip((S, D, W), scans))
    var = (rw / den) ** 2 * vs + (R / den) ** 2 * vw + (rw * (S - W) / den**2) ** 2 * vd
    return R, np.sqrt(var)


# --------------------------------------------------------------------------------------------------------------
def _infer_format(path: str | os.PathLike) -> str:
    ext = pathlib.Path(path).suffix.lower()
    if ext in (".csv",):
        return "csv"
    if ext in (".tsv", ".tab"):
        return "tsv"
    if ext == ".json":
        return "json"
    if ext in (".txt", ".dat"):
        return "oceanview"
    raise InputError(f"cannot tell the format from the extension {ext!r}; give format: one of {FORMATS}", file=str(path))


def _read_any(path, fmt: str, column, wavelength_column, std_column) -> Table:
    if fmt in ("csv", "tsv"):
        return read_table(
            path,
            column=column,
            wavelength_column=wavelength_column,
            std_column=std_column,
            delimiter="\t" if fmt == "tsv" else None,
        )
    if fmt in ("oceanview", "spectrasuite"):
        if column is not None or std_column is not None:
            raise InputError("'column'/'std_column' do not apply to Ocean Optics exports", file=str(path))
        return read_oceanoptics(path)
    raise InputError(f"format {fmt!r}: valid values are {FORMATS}", file=str(path))


def _wavelength_unit(table: Table, declared: str | None) -> str:
    unit = declared or table.header.get("wavelength_unit") or table.header.get("wavelength unit")
    if unit is not None:
        u = unit.strip().lower()
        if u not in _WL_FACTOR:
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


def _order(table: Table, wl: np.ndarray, overlap: str) -> np.ndarray:
    """Indices of the rows to keep: strictly increasing wavelengths. With ``overlap="drop"`` the rows of a later
    detector segment that fall inside the range already covered (AVIRIS-style overlapping spectrometers) are
    dropped with a warning; otherwise a non-increasing wavelength is an error naming its line."""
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
                file=table.file,
                line=int(table.lines[i]),
            )
        dropped.append(i)
    if dropped:
        lines = table.lines[dropped]
        warnings.warn(
            f"{table.file}: dropped {len(dropped)} rows whose wavelengths overlap an earlier detector segment "
            f"(lines {lines.min()}-{lines.max()}, {wl[dropped].min():g}-{wl[dropped].max():g} nm)",
            InputWarning,
            stacklevel=3,
        )
    return np.asarray(keep)


def _in_range(wl: np.ndarray, fit_range_nm) -> np.ndarray:
    if fit_range_nm is None:
        return np.ones(wl.shape, bool)
    lo, hi = fit_range_nm
    # a data point just outside the range still matters for interpolation onto the range's ends
    lower = wl[wl <= lo].max() if np.any(wl <= lo) else -np.inf
    upper = wl[wl >= hi].min() if np.any(wl >= hi) else np.inf
    return (wl >= lower) & (wl <= upper)


def _drop_empty(table: Table, wl, values, std, keep_mask_name: str, fit_range_nm):
    """Empty cells (NaN here): inside the fit range (or with no fit range given) an error, outside dropped."""
    bad = np.isnan(values) | (np.isnan(std) if std is not None else False)
    if not bad.any():
        return np.ones(wl.shape, bool)
    inside = _in_range(wl, fit_range_nm) if fit_range_nm is not None else np.ones(wl.shape, bool)
    hit = bad & inside
    if hit.any():
        i = int(np.flatnonzero(hit)[0])
        rng = "" if fit_range_nm is None else f" inside the fit range {fit_range_nm[0]:g}-{fit_range_nm[1]:g} nm"
        raise InputError(
            f"column '{keep_mask_name}': empty cell at {wl[i]:g} nm{rng}", file=table.file, line=int(table.lines[i])
        )
    idx = np.flatnonzero(bad)
    warnings.warn(
        f"{table.file}: dropped {idx.size} empty cell(s) in column '{keep_mask_name}' outside the fit range "
        f"(line {int(table.lines[idx[0]])}, {wl[idx[0]]:g} nm" + (", ..." if idx.size > 1 else "") + ")",
        InputWarning,
        stacklevel=3,
    )
    return ~bad


def _white_reflectance(r_white, column: str | None, wl: np.ndarray, file: str) -> tuple[np.ndarray, dict]:
    """R_white on the sample's wavelengths: a constant, or a spectrum file interpolated (never extrapolated)."""
    if r_white is None:
        r_white = 1.0
    if isinstance(r_white, (int, float)) and not isinstance(r_white, bool):
        r = float(r_white)
        if not (0.0 < r <= 1.5):
            raise InputError(f"white_reflectance={r:g} is outside its valid range (0, 1.5]", file=file, key="white_reflectance")
        return np.full(wl.shape, r), {"white_reflectance": r}
    m = read_measurement(r_white, column=column, fit_range_nm=(float(wl[0]), float(wl[-1])))
    lo, hi = m.range_nm
    if wl[0] < lo or wl[-1] > hi:
        raise InputError(
            f"white reflectance spectrum covers {lo:g}-{hi:g} nm but the sample covers {wl[0]:g}-{wl[-1]:g} nm",
            file=str(r_white),
        )
    if np.any(m.values <= 0):
        raise InputError("white reflectance must be positive", file=str(r_white))
    return np.interp(wl, m.wavelength_nm, m.values), {
        "white_reflectance": {"path": str(r_white), "sha256": m.provenance.sha256}
    }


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
    """Read one spectrum and validate it (see the module docstring for the formats).

    ``fit_range_nm`` = (start, stop) of the fit grid, nm: empty cells outside it are dropped with a warning,
    inside it are an error, and the negative-value and dark >= white checks apply inside it. With raw counts
    (``dark`` and ``white`` given) the reflectance factor is (S - D)/(W - D) * R_white. Values with a maximum
    above 1.5 and no declared unit look like percent and are an error; ``unit: percent`` divides by 100.
    """
    file = str(path)
    fmt = format or _infer_format(path)
    if fmt == "json":
        m = Measurement.from_json(path)
        prov = Provenance(path=file, sha256=sha256_file(path), format="json", extra=dict(m.sample))
        updates: dict[str, Any] = {"provenance": prov}
        if geometry is not None:
            updates["geometry"] = geometry
        if grain is not None:
            updates["grain"] = grain
        if grain_size_um is not None:
            updates["grain_size_um"] = grain_size_um
        if sample:
            updates["sample"] = {**m.sample, **sample}
        m = dataclasses.replace(m, **updates)
        _check_values(m.wavelength_nm, m.values, m.std, file, None, fit_range_nm, "values")
        return m

    if (dark is None) != (white is None):
        raise InputError("raw counts need both a dark and a white reference (give both 'dark' and 'white')", file=file)
    table = _read_any(path, fmt, column, wavelength_column, std_column)
    wu = _wavelength_unit(table, wavelength_unit)
    wl = table.wavelength_nm * _WL_FACTOR[wu]
    keep = _order(table, wl, wavelength_overlap)
    wl = wl[keep]
    values = table.values[keep]
    std = table.std[keep] if table.std is not None else None
    lines = table.lines[keep]
    table = dataclasses.replace(table, lines=lines)
    fr = None if fit_range_nm is None else (float(fit_range_nm[0]), float(fit_range_nm[1]))
    ok = _drop_empty(table, wl, values, std, table.column, fr)
    wl, values, lines = wl[ok], values[ok], lines[ok]
    std = std[ok] if std is not None else None
    table = dataclasses.replace(table, lines=lines)
    if wl.size < 2:
        raise InputError("fewer than two usable data rows", file=file)

    extra: dict[str, Any] = {"header": dict(table.header), "column": table.column, "wavelength_unit": wu}
    if dark is not None:
        if unit == "percent":
            raise InputError("unit: percent does not apply to raw counts (dark/white given)", file=file, key="unit")
        d_t = read_oceanoptics(dark) if fmt in ("oceanview", "spectrasuite") else _read_any(dark, fmt, column, wavelength_column, None)
        w_t = read_oceanoptics(white) if fmt in ("oceanview", "spectrasuite") else _read_any(white, fmt, column, wavelength_column, None)
        refs = []
        for ref in (d_t, w_t):
            rw_ = ref.wavelength_nm * _WL_FACTOR[wu]
            k = _order(ref, rw_, wavelength_overlap)
            rw_, rv = rw_[k], ref.values[k]
            idx = np.searchsorted(rw_, wl)
            idx = np.minimum(idx, rw_.size - 1)
            if rw_.size < wl.size or not np.allclose(rw_[idx], wl, rtol=0, atol=1e-6):
                raise InputError(
                    f"wavelengths differ from the sample's {file} ({rw_.size} vs {wl.size} pixels, "
                    f"{rw_[0]:g}-{rw_[-1]:g} vs {wl[0]:g}-{wl[-1]:g} nm): dark, white and sample must come from "
                    f"the same spectrometer",
                    file=ref.file,
                )
            v = rv[idx]
            if np.isnan(v).any():
                i = int(np.flatnonzero(np.isnan(v))[0])
                raise InputError(f"empty cell at {wl[i]:g} nm", file=ref.file, line=int(ref.lines[k][idx][i]))
            refs.append((v, ref.lines[k][idx], ref))
        (D, d_lines, _), (W, w_lines, _) = refs
        inside = _in_range(wl, fr)
        bad = (D >= W) & inside
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"dark ({D[i]:g} counts, {dark}:{int(d_lines[i])}) >= white ({W[i]:g} counts) at {wl[i]:g} nm, "
                f"inside the fit range: the white reference is saturated-low or the files are swapped",
                file=str(white),
                line=int(w_lines[i]),
            )
        rw, rw_info = _white_reflectance(white_reflectance, white_reflectance_column, wl, file)
        # outside the fit range dark >= white makes no value: keep only where the reduction is defined
        defined = W > D
        R, Rstd = reduce_counts(values, D, W, rw, noise=noise, scans=(table.scans, d_t.scans, w_t.scans))
        wl, R, lines = wl[defined], R[defined], lines[defined]
        Rstd = Rstd[defined] if Rstd is not None else None
        values, std = R, Rstd
        extra.update(
            {
                "quantity": "reflectance factor from raw counts",
                "dark": {"path": str(dark), "sha256": sha256_file(dark)},
                "white": {"path": str(white), "sha256": sha256_file(white)},
                **rw_info,
            }
        )
        table = dataclasses.replace(table, lines=lines)
    else:
        declared = unit or table.header.get("unit") or table.header.get("value_unit")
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
                    f"column '{table.column}': maximum value {mx:g} > {PERCENT_THRESHOLD:g} looks like percent; "
                    f"declare unit: percent (or unit: fraction if values above 1.5 are real)",
                    file=file,
                    line=int(table.lines[i]),
                )
        extra["unit"] = declared or "fraction"
    if std is not None and np.any(std < 0):
        i = int(np.flatnonzero(std < 0)[0])
        raise InputError(f"negative standard deviation {std[i]:g}", file=file, line=int(lines[i]))
    _check_values(wl, values, std, file, lines, fr, table.column)

    meta = {k: v for k, v in table.header.items() if k not in ("unit", "value_unit", "wavelength_unit")}
    meta.update(sample or {})
    return Measurement(
        wavelength_nm=wl,
        values=values,
        std=std,
        geometry=geometry if geometry is not None else Geometry(),
        grain=grain,
        grain_size_um=grain_size_um,
        sample=meta,
        provenance=Provenance(path=file, sha256=sha256_file(path), format=fmt, extra=extra),
    )


def _check_values(wl, values, std, file, lines, fit_range_nm, column):
    inside = _in_range(wl, fit_range_nm)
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
    bad = (values < -tol) & inside
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        t = tol if np.ndim(tol) == 0 else tol[i]
        raise InputError(
            f"column '{column}': reflectance {values[i]:g} at {wl[i]:g} nm is negative beyond the noise level "
            f"(-{float(t):g})",
            file=file,
            line=None if lines is None else int(lines[i]),
        )
