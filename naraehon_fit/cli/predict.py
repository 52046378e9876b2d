"""``fit-pigment predict``: the reflectance factor of a grain size (measured or not) from a fit.json.

    fit-pigment predict --fit DIR/fit.json --grain-size-um D [--geometry JSON] [--wavelengths ...] [--format json|csv]

Exit status 0, or 2 for usage and input errors (printed on stderr).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence

import numpy as np

from naraehon_fit.cli.messages import print_error
from naraehon_fit.errors import InputError
from naraehon_fit.fit import load_fit
from naraehon_fit.physics.geometry import Geometry

__all__ = ["main", "parse_wavelengths"]

PROG = "fit-pigment predict"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Predict the reflectance factor of a grain size (measured or not) from a fit.json.",
    )
    p.add_argument("--fit", required=True, help="a fit.json written by fit-pigment")
    p.add_argument("--grain-size-um", required=True, type=float, help="grain size, µm (> 0)")
    p.add_argument(
        "--geometry",
        help="JSON object of Geometry fields (incidence_deg, view_deg, azimuth_deg, spot_radius_mm, kind); "
        "default the fit's first measurement's",
    )
    p.add_argument(
        "--wavelengths",
        help="wavelengths, nm: a comma-separated list or start:stop:step (stop inclusive); default the fit grid",
    )
    p.add_argument("--format", choices=("json", "csv"), default="json")
    return p


def parse_wavelengths(text: str) -> np.ndarray:
    """``--wavelengths``: a comma-separated list of nm, or ``start:stop:step`` (stop inclusive), increasing."""
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3 or parts[2] <= 0 or parts[1] < parts[0]:
                raise ValueError
            n = int(np.floor((parts[1] - parts[0]) / parts[2] + 1e-9)) + 1
            return parts[0] + parts[2] * np.arange(n)
        wl = np.array([float(x) for x in text.split(",") if x.strip()])
    except ValueError:
        raise InputError(
            f"--wavelengths {text!r}: give a comma-separated list of nm or start:stop:step", key="--wavelengths"
        ) from None
    if wl.size == 0 or np.any(np.diff(wl) <= 0):
        raise InputError("--wavelengths must be strictly increasing", key="--wavelengths")
    return wl


def _geometry(text: str | None) -> Geometry | None:
    if not text:
        return None
    try:
        g = json.loads(text)
        if not isinstance(g, dict):
            raise TypeError("not a JSON object")
        return Geometry(**g)
    except (ValueError, TypeError) as e:
        raise InputError(f"--geometry: {e}", key="--geometry") from None


def main(argv: Sequence[str]) -> int:
    """Run ``fit-pigment predict`` with ``argv``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        fm = load_fit(args.fit)
        geometry = _geometry(args.geometry)
        wl = None if args.wavelengths is None else parse_wavelengths(args.wavelengths)
        values = np.asarray(fm.predict(args.grain_size_um, geometry, wl))
        wl_out = fm.wavelengths(wl)
    except InputError as e:
        print_error(PROG, "error", e, rich=False)
        return 2
    if args.format == "json":
        print(json.dumps({"wavelength_nm": wl_out.tolist(), "values": values.tolist()}))
    else:
        print("wavelength_nm,value")
        for w, v in zip(wl_out, values):
            print(f"{w:.10g},{v:.17g}")
    return 0
