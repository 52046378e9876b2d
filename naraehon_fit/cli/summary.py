"""What a fit prints on the screen after writing its files: tables of the fit, the parameters, the laws, and a
short posterior summary."""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from rich.table import Table

from naraehon_fit.fit import FitResult

__all__ = ["posterior_lines", "summary_tables"]


def summary_tables(result: FitResult, delta_e: np.ndarray, comparison: Sequence[dict[str, Any]] | None) -> list[Table]:
    """The fit per measurement (grain, size, rms, ΔE2000), the scalar parameters with their 1σ and, with
    ``comparison`` (fit.json's ``law_comparison`` rows), the grain laws best first."""
    tables = [_measurements_table(result, delta_e), _parameters_table(result)]
    if comparison:
        tables.append(_laws_table(comparison))
    return tables


def _measurements_table(result: FitResult, delta_e: np.ndarray) -> Table:
    t = Table(title=f"fit: grain law {result.grain_law}, {result.solver['steps']} steps, {result.solver['status']}")
    t.add_column("measurement")
    t.add_column("grain", justify="right")
    t.add_column("size (µm)", justify="right")
    t.add_column("rms", justify="right")
    t.add_column("ΔE2000", justify="right")
    prob = result.problem
    for i, m in enumerate(prob.measurements):
        resid = result.model_spectra[i] - prob.y[i]
        t.add_row(
            str((m.sample or {}).get("label") or pathlib.Path(prob.labels[i]).name),
            "" if m.grain is None else f"#{m.grain}",
            f"{prob.d_um[i]:g}",
            f"{np.sqrt(np.mean(resid**2)):.2e}",
            f"{delta_e[i]:.3f}",
        )
    return t


def _parameters_table(result: FitResult) -> Table:
    p = Table(title="parameters (1σ; 'undetermined' = not fixed by the data)")
    p.add_column("name")
    p.add_column("value")
    p.add_column("1σ")
    p.add_column("unit")
    for name, q in result.quantities.items():
        v = np.atleast_1d(q.value)
        if v.size > 1:
            continue
        s = float(np.atleast_1d(q.sigma)[0])
        sig = "fixed" if q.fixed else ("undetermined" if not bool(np.atleast_1d(q.determined)[0]) else f"{s:.3g}")
        p.add_row(name, f"{float(v[0]):.6g}", sig, q.unit)
    return p


def _laws_table(comparison: Sequence[dict[str, Any]]) -> Table:
    c = Table(title="grain laws, best (lowest BIC) first")
    for col in ("law", "converged", "cost", "BIC", "median ΔE2000", "max ΔE2000"):
        c.add_column(col)
    for row in comparison:
        c.add_row(
            row["law"],
            str(row["converged"]),
            "" if row.get("cost") is None else f"{row['cost']:.6g}",
            "" if row.get("bic") is None else f"{row['bic']:.6g}",
            "" if row.get("median_delta_e2000") is None else f"{row['median_delta_e2000']:.3f}",
            "" if row.get("max_delta_e2000") is None else f"{row['max_delta_e2000']:.3f}",
        )
    return c


def posterior_lines(post: Any) -> list[str]:
    """A short summary of the posterior (a :class:`~naraehon_fit.PosteriorResult`) for the screen."""
    j = post.to_json()
    ident = j["identifiability"]
    lines = [
        f"posterior ({j['sampler']}): {'converged' if j['converged'] else 'NOT CONVERGED'}; {j['status']}",
        (
            f"  {j['steps']} steps x {j['chains']} chains, acceptance {j['acceptance_fraction']:.2f}, "
            f"min ESS {j['min_ess']:.0f}, max tau {max(v for v in j['tau'].values() if v is not None):.1f}"
        ),
    ]
    for name, q in j["quantities"].items():
        if isinstance(q["median"], (int, float)):
            lines.append(f"  {name}: {q['median']:.4g} [{q['p16']:.4g}, {q['p84']:.4g}] (68%) {q['unit']}")
    if ident["set_by_prior"]:
        lines.append("  set by the prior, not the data: " + "; ".join(ident["set_by_prior"]))
    if ident["correlated_pairs"]:
        lines.append(f"  {ident['n_correlated_pairs']} parameter pair(s) with |corr| > {ident['corr_threshold']}")
    if ident["fisher"]["singular_directions"]:
        lines.append(f"  {len(ident['fisher']['singular_directions'])} singular direction(s) of the Fisher information")
    if ident["at_bound"]:
        lines.append("  at a bound: " + ", ".join(f"{b['parameter']} ({b['bound']})" for b in ident["at_bound"]))
    return lines
