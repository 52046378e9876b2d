"""What a fit prints on the screen after writing its files: tables of the fit, the parameters, the laws, and a
short posterior summary."""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from rich.table import Table

from naraehon_fit.fit import CrossValidation, FitResult, ModelChoice

__all__ = ["posterior_lines", "posterior_verdict", "summary_tables"]


def summary_tables(
    result: FitResult,
    delta_e: np.ndarray,
    comparison: Sequence[dict[str, Any]] | None,
    cv: CrossValidation | None = None,
    choice: ModelChoice | None = None,
) -> list[Table]:
    """The fit per measurement (grain, size, rms, ΔE2000), the scalar parameters with their 1σ and, with
    ``comparison`` (fit.json's ``law_comparison`` rows), the models best first; with ``cv`` each left-out
    prediction; with ``choice`` the automatic model choice's candidates."""
    tables = [_measurements_table(result, delta_e), _parameters_table(result)]
    if choice is not None:
        tables.append(_laws_table(choice.to_json()["candidates"], _choice_title(choice)))
    if comparison and choice is None:
        tables.append(_laws_table(comparison))
    if cv is not None:
        tables.append(_cv_table(cv))
    return tables


def _choice_title(choice: ModelChoice) -> str:
    g = choice.selection_wavelength_nm
    m = choice.model
    return (
        f"automatic model choice (no model: block): {m.grain_law}, eta {m.eta_model}, d_ref {m.d_ref_um:.3g} µm; "
        f"candidates on a {g['step']:g} nm grid, best first ({choice.rule.split(';')[0]})"
    )


def _cv_table(cv: CrossValidation) -> Table:
    t = Table(
        title=f"cross-validation ({cv.scheme}, {cv.n_folds} folds, d_ref {cv.d_ref_um:g} µm): "
        f"median left-out ΔE2000 {cv.median_delta_e2000:.3f}"
    )
    for col in ("left out", "fold", "size (µm)", "rms", "relative rms", "ΔE2000", "status"):
        t.add_column(col, justify="left" if col in ("left out", "status") else "right")
    for p in cv.predictions:
        t.add_row(
            pathlib.Path(p.label).name,
            str(p.fold + 1),
            f"{p.grain_size_um:g}",
            "" if p.rms is None else f"{p.rms:.2e}",
            "" if p.relative_rms is None else f"{p.relative_rms:.2%}",
            "" if p.delta_e2000 is None else f"{p.delta_e2000:.3f}",
            p.status[:60],
        )
    return t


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


def _laws_table(comparison: Sequence[dict[str, Any]], title: str | None = None) -> Table:
    by_cv = any("cv_median_delta_e2000" in row for row in comparison)
    rank = "lowest left-out ΔE2000, BIC beside it" if by_cv else "lowest BIC"
    c = Table(title=title or f"grain laws, best ({rank}) first")
    cols = ("law", "eta", "converged", "left-out ΔE2000 (median)", "BIC", "cost", "fit ΔE2000 (median)", "max")
    for col in cols:
        c.add_column(col)

    def num(row: dict[str, Any], key: str, fmt: str) -> str:
        return "" if row.get(key) is None else format(row[key], fmt)

    for row in comparison:
        c.add_row(
            row["law"],
            str(row.get("eta_model", "")),
            str(row["converged"]),
            num(row, "cv_median_delta_e2000", ".3f"),
            num(row, "bic", ".6g"),
            num(row, "cost", ".6g"),
            num(row, "median_delta_e2000", ".3f"),
            num(row, "max_delta_e2000", ".3f"),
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
    lines += _drift_lines(j.get("drift"))
    return lines


def _drift_lines(drift: dict | None) -> list[str]:
    """The screen lines for fit.json's ``posterior.drift`` (none when nothing drifted)."""
    if not drift or not drift["drifting"]:
        return []
    d = drift["drift_sd"]
    names = drift["drifting"]
    shown = ", ".join(f"{n} ({d[n]:+.2f} sd)" if d[n] is not None else n for n in names[:5])
    more = f" and {len(names) - 5} more" if len(names) > 5 else ""
    lp = drift["log_prob_change"]
    climb = "" if lp is None else f"; median ln p {lp:+.2f} from the first third to the last"
    head = (
        f"  still moving: {len(names)} parameter(s) drifted by > {drift['threshold_sd']:g} sd between the first and "
        f"last third of the kept steps: {shown}{more}{climb}"
    )
    advice = (
        "  their percentiles describe where the chain has been, not the posterior: raise "
        "posterior.convergence.max_steps and continue the chain (--resume keeps the steps sampled so far), or "
        "constrain these parameters (more grain sizes or geometries, a prior, or model.fixed)"
    )
    return [head, advice]


def posterior_verdict(post: Any, min_tau_multiple: float = 50.0) -> str:
    """What an unconverged posterior (a :class:`~naraehon_fit.PosteriorResult`) needs, in words, from its drift
    (:mod:`naraehon_fit.posterior.drift`) and its largest tau: the line after the stopping rule's verdict.
    ``min_tau_multiple``: the stopping rule's N > multiple x tau (``posterior.convergence.min_tau_multiple``)."""
    j = post.to_json()
    drift = j.get("drift")
    taus = [v for v in j["tau"].values() if v is not None]
    need = f"about {min_tau_multiple * max(taus) + j['discard']:,.0f} steps in all" if taus else "more steps"
    advice = f"At the present tau it needs {need}: raise posterior.convergence.max_steps and rerun with --resume"
    if not drift:
        return advice
    if drift["drifting"]:
        return (
            f"the chain was still travelling ({len(drift['drifting'])} parameter(s) drifted by more than "
            f"{drift['threshold_sd']:g} sd, listed above): its percentiles are not the posterior's. {advice}, or "
            "constrain the drifting parameters"
        )
    return (
        f"the chain was not travelling (no parameter drifted by more than {drift['threshold_sd']:g} sd): it mixes "
        f"slowly where it is. {advice}"
    )
