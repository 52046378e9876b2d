"""The recovery battery's summary: figures against the targets of issue 18 §2, the misses with their cause, a
rich table, the Markdown section of BENCHMARKS.md and a plot (matplotlib, Agg)."""

from __future__ import annotations

import collections
import math
import os
import pathlib
from typing import Any

import numpy as np

from benchmarks import recovery_box as box, recovery_metrics as rm

__all__ = ["chi2_window_probability", "console_table", "coverage", "markdown", "plot", "summarise"]


def chi2_window_probability(dof: int, window: tuple[float, float] = rm.CHI2_WINDOW) -> float:
    """P(window[0] <= chi^2/dof <= window[1]) for chi^2 with ``dof`` degrees of freedom (the share of a perfect
    fit's chi^2/dof that falls in the window: the reference for the noisy target)."""
    a = dof / 2.0
    lo, hi = (_gamma_p(a, w * dof / 2.0) for w in window)
    return hi - lo


def _gamma_p(a: float, x: float) -> float:
    """The regularised lower incomplete gamma function P(a, x), by its series
    P = x^a e^-x / Gamma(a + 1) sum_n x^n / ((a + 1) ... (a + n)) (converges for every x >= 0)."""
    if x <= 0.0:
        return 0.0
    term, total, n = 1.0, 1.0, 0
    while term > 1e-17 * total and n < 100_000:
        n += 1
        term *= x / (a + n)
        total += term
    return float(math.exp(a * math.log(x) - x - math.lgamma(a + 1.0) + math.log(total)))


def coverage(zs: list[float]) -> dict[str, float]:
    """Share of the pulls within the 68 % and 95 % intervals, and their count."""
    z = np.abs(np.asarray(zs, dtype=float))
    if z.size == 0:
        return {"n": 0, "cov68": float("nan"), "cov95": float("nan")}
    return {"n": int(z.size), "cov68": float(np.mean(z <= rm.Z68)), "cov95": float(np.mean(z <= rm.Z95))}


def _coverage_by_quantity(noisy: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    pooled: dict[str, list[float]] = collections.defaultdict(list)
    for r in noisy:
        for name, z in r.get("pulls", {}).items():
            pooled[name] += z
            pooled["scalars" if name not in rm.SPECTRAL else "spectral"] += z
            pooled["all"] += z
    return {name: coverage(z) for name, z in sorted(pooled.items())}


def _fraction(rows: list[dict[str, Any]], pred) -> float:
    return float(np.mean([bool(pred(r)) for r in rows])) if rows else float("nan")


def _groups(rows: list[dict[str, Any]], key: str) -> dict[str, dict[str, Any]]:
    out = {}
    for value in sorted({r[key] for r in rows}):
        sel = [r for r in rows if r[key] == value]
        clean = [r for r in sel if not r["noisy"]]
        noisy = [r for r in sel if r["noisy"]]
        out[value] = {
            "noise_free": len(clean),
            "noise_free_pass": _fraction(clean, lambda r: not r["miss"]),
            "noisy": len(noisy),
            "noisy_pass": _fraction(noisy, lambda r: not r["miss"]),
        }
    return out


def _timing(rows: list[dict[str, Any]], wall: float) -> dict[str, Any]:
    t = np.asarray([r["time_s"] for r in rows])
    stored = [r["time_s"] for r in rows if r.get("program_cache") == "stored"]
    hit = [r["time_s"] for r in rows if r.get("program_cache") == "hit"]

    def q(x):
        return [float(v) for v in np.percentile(x, [50, 10, 90])] if len(x) else None

    return {
        "wall_s": wall,
        "fits": len(rows),
        "fit_s_median_p10_p90": q(t),
        "traced_fit_s_median_p10_p90": q(stored),
        "cached_fit_s_median_p10_p90": q(hit),
        "n_traced": len(stored),
        "n_cached": len(hit),
        "cpus": os.cpu_count(),
        "load_average_end": list(os.getloadavg()),
    }


def summarise(rows: list[dict[str, Any]], wall: float, settings: dict[str, Any]) -> dict[str, Any]:
    """The battery's figures (see the module docstring of :mod:`benchmarks.recovery_metrics`)."""
    clean = [r for r in rows if not r["noisy"]]
    noisy = [r for r in rows if r["noisy"]]
    fitted_clean = [r for r in clean if r["error"] is None]
    fitted_noisy = [r for r in noisy if r["error"] is None]
    rms = np.asarray([max(r["rel_rms"]) for r in fitted_clean]) if fitted_clean else np.zeros(0)
    return {
        "settings": settings,
        "noise_free": {
            "cases": len(clean),
            "within_1e-5": _fraction(clean, lambda r: not r["miss"]),
            "failed": sum(r["error"] is not None for r in clean),
            "converged_above_1e-3": sum(bool(r["false_converged"]) for r in clean),
            "max_rel_rms_percentiles_50_90_99": [float(v) for v in np.percentile(rms, [50, 90, 99])]
            if rms.size
            else None,
        },
        "noisy": {
            "cases": len(noisy),
            "chi2_in_window": _fraction(noisy, lambda r: not r["miss"]),
            "failed": sum(r["error"] is not None for r in noisy),
            "chi2_in_window_if_perfect": float(np.mean([chi2_window_probability(r["dof"]) for r in fitted_noisy]))
            if fitted_noisy
            else float("nan"),
            "coverage": _coverage_by_quantity(fitted_noisy),
        },
        "causes": {
            kind: dict(collections.Counter(r["cause"] for r in sel if r["miss"]))
            for kind, sel in (("noise_free", clean), ("noisy", noisy))
        },
        "by_law": _groups(rows, "law"),
        "by_geometry": _groups(rows, "geometry_kind"),
        "timing": _timing(rows, wall),
    }


def _pct(x: float) -> str:
    return "n/a" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _target_rows(s: dict[str, Any]) -> list[tuple[str, str, str]]:
    nf, nz = s["noise_free"], s["noisy"]
    cov = nz["coverage"].get("all", {"n": 0, "cov68": float("nan"), "cov95": float("nan")})
    return [
        ("noise-free: every spectrum <= 1e-5 relative RMS", ">= 99 %", f"{_pct(nf['within_1e-5'])} of {nf['cases']}"),
        ("noise-free: reported converged above 1e-3", "0", str(nf["converged_above_1e-3"])),
        ("noise-free: FitFailed or error", "-", str(nf["failed"])),
        (
            "noisy: chi2/dof in [0.8, 1.25]",
            ">= 95 %",
            f"{_pct(nz['chi2_in_window'])} of {nz['cases']} (a perfect fit: {_pct(nz['chi2_in_window_if_perfect'])})",
        ),
        ("noisy: 68 % interval coverage (identifiable)", "63-73 %", f"{_pct(cov['cov68'])} of {cov['n']} values"),
        ("noisy: 95 % interval coverage (identifiable)", "90-100 %", f"{_pct(cov['cov95'])}"),
    ]


def console_table(s: dict[str, Any]) -> None:
    """The targets against the figures, as a rich table on standard error."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title="recovery battery (issue 18 §2)")
    for col in ("target", "wanted", "measured"):
        t.add_column(col)
    for row in _target_rows(s):
        t.add_row(*row)
    Console(stderr=True).print(t)


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def _miss_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    out = []
    for r in rows:
        if not r["miss"]:
            continue
        figure = (
            f"chi2/dof {r['chi2_dof']:.3f}"
            if r["noisy"] and "chi2_dof" in r
            else (f"RMS {max(r['rel_rms']):.2e}" if "rel_rms" in r else "-")
        )
        detail = []
        if r.get("at_bounds"):
            detail.append("at bound: " + ", ".join(r["at_bounds"]))
        if "rank" in r and r["rank"] < r["n_parameters"]:
            detail.append(f"rank {r['rank']}/{r['n_parameters']}")
        if r["cost_truth"] is not None and "cost" in r:
            detail.append(f"cost {r['cost']:.4g} vs truth {r['cost_truth']:.4g}")
        if r["error"] is not None:
            detail.append(r["message"][:120].replace("|", "/"))
        out.append([r["case"], r["law"], r["geometry_kind"], str(r["n_sizes"]), figure, r["cause"], "; ".join(detail)])
    return out


def _settings_lines(s: dict[str, Any]) -> list[str]:
    st, tm = s["settings"], s["timing"]
    fit_t = tm["fit_s_median_p10_p90"]
    traced, cached = tm["traced_fit_s_median_p10_p90"], tm["cached_fit_s_median_p10_p90"]

    def fmt(q):
        return "n/a" if q is None else f"{q[0]:.2f} s (p10 {q[1]:.2f}, p90 {q[2]:.2f})"

    load = "/".join(f"{x:.1f}" for x in tm["load_average_end"])
    first = (
        f"{st['n']} truths (seed {st['seed']}) in shapes of {st['truths_per_shape']}, each fitted noise-free and with "
        f"{100 * box.NOISE_REL:g} % noise: {tm['fits']} fits of `fit_pigment` with default settings on a 400-700 nm "
        f"grid in {st['step']:g} nm steps, {st['workers']} worker process(es), on {tm['cpus']} logical cores "
        f"shared with other work (load average at the end {load})."
    )
    second = (
        f"Wall time {tm['wall_s']:.0f} s ({tm['wall_s'] / 60:.1f} min). Per fit: {fmt(fit_t)}; the first fit of a "
        f"shape (traced and compiled, {tm['n_traced']} fits) {fmt(traced)}; the others (program from the cache, "
        f"{tm['n_cached']}) {fmt(cached)}."
    )
    if st.get("partial"):
        second = (
            f"**An interrupted battery** (the rows of `{st['partial']}`): the truths finished, whole shapes or not; "
            "the time is the sum of the fit times, not a wall time. " + second
        )
    return [first, "", second]


def markdown(s: dict[str, Any], rows: list[dict[str, Any]], out: pathlib.Path, png: pathlib.Path | None) -> str:
    """The section of BENCHMARKS.md: settings, targets, coverage per quantity, per law / geometry, misses."""
    lines = _settings_lines(s) + [""]
    lines += _md_table(["target", "wanted", "measured"], [list(r) for r in _target_rows(s)]) + [""]
    cov = s["noisy"]["coverage"]
    lines += ["Interval coverage of the noisy fits, per quantity (pulls of its identifiable values):", ""]
    lines += _md_table(
        ["quantity", "values", "68 %", "95 %"],
        [[k, str(v["n"]), _pct(v["cov68"]), _pct(v["cov95"])] for k, v in cov.items()],
    )
    for key, title in (("by_law", "grain law"), ("by_geometry", "geometry")):
        lines += ["", f"Per {title}:", ""]
        lines += _md_table(
            [title, "noise-free fits", "<= 1e-5", "noisy fits", "chi2/dof in window"],
            [
                [k, str(v["noise_free"]), _pct(v["noise_free_pass"]), str(v["noisy"]), _pct(v["noisy_pass"])]
                for k, v in s[key].items()
            ],
        )
    causes = "; ".join(
        f"{k}: " + (", ".join(f"{c} {n}" for c, n in v.items()) or "none") for k, v in s["causes"].items()
    )
    lines += ["", f"Misses by cause: {causes}.", ""]
    misses = _miss_rows(rows)
    if misses:
        lines += _md_table(["case", "law", "geometry", "sizes", "figure", "cause", "detail"], misses)
    lines += ["", f"Every case (truth, fit, metrics, status, time): `{out / 'recovery.json'}`."]
    if png is not None:
        lines.append(f"Plot of the relative RMS, chi2/dof and pulls: `{png}`.")
    return "\n".join(lines)


def plot(rows: list[dict[str, Any]], path: pathlib.Path) -> pathlib.Path | None:
    """Histograms of log10 relative RMS (noise-free), chi^2/dof (noisy) and the pulls, written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rms = [max(r["rel_rms"]) for r in rows if not r["noisy"] and "rel_rms" in r]
    chi = [r["chi2_dof"] for r in rows if r["noisy"] and "chi2_dof" in r]
    z = [v for r in rows if r["noisy"] for zs in r.get("pulls", {}).values() for v in zs]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].hist(np.log10(np.maximum(rms, 1e-16)), bins=30)
    ax[0].axvline(np.log10(rm.RMS_TARGET), color="k", ls="--")
    ax[0].set(xlabel="log10 largest relative RMS (noise-free)", ylabel="fits")
    ax[1].hist(np.clip(chi, 0, 5), bins=40)
    for w in rm.CHI2_WINDOW:
        ax[1].axvline(w, color="k", ls="--")
    ax[1].set(xlabel="chi2/dof (noisy, clipped at 5)")
    zc = np.clip(z, -6, 6)
    ax[2].hist(zc, bins=60, density=True)
    x = np.linspace(-6, 6, 200)
    ax[2].plot(x, np.exp(-0.5 * x * x) / np.sqrt(2 * np.pi), "k")
    ax[2].set(xlabel="pull (fitted - true)/sigma, identifiable values", ylabel="density")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
