"""``fit-pigment``: fit a pigment's grain series from a config, or predict a grain size from a fit.

    fit-pigment --config X.yaml [--out DIR] [--data-root DIR] [--no-posterior] [--resume] [--compare-laws] [--seed N] [--quiet]
    fit-pigment predict --fit DIR/fit.json --grain-size-um D [--geometry JSON] [--wavelengths ...] [--format json|csv]

Exit status: 0 success, 3 when the posterior stopped at its step cap before converging (everything written,
flagged in fit.json), 2 usage or input errors (nothing written), 1 when the fit fails (the solver's status is
printed; nothing is written).

JAX's persistent compilation cache is on, under ``$NARAEHON_FIT_CACHE_DIR`` (default
``~/.cache/naraehon_fit/jax``; set it to ``off`` to disable), so a second run skips compilation.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time
from collections.abc import Sequence

__all__ = ["main"]

_T_START = time.perf_counter()


def compilation_cache_dir() -> str | None:
    """The folder of JAX's persistent compilation cache: ``$NARAEHON_FIT_CACHE_DIR`` (``off``, ``none``, ``0`` or
    empty: none), else ``$XDG_CACHE_HOME/naraehon_fit/jax`` (default ``~/.cache/naraehon_fit/jax``)."""
    d = os.environ.get("NARAEHON_FIT_CACHE_DIR")
    if d is not None and d.strip().lower() in ("", "off", "none", "0"):
        return None
    if d is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = os.path.join(base, "naraehon_fit", "jax")
    return d


def _enable_compilation_cache() -> str | None:
    import jax

    d = compilation_cache_dir()
    if d is None:
        return None
    try:
        os.makedirs(d, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", d)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except Exception:  # pragma: no cover - a read-only home must not stop a fit
        return None
    return d


def _fit_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fit-pigment",
        description="Fit one shared parameter set to a pigment's grain series (see also: fit-pigment predict -h).",
    )
    p.add_argument("--config", required=True, help="the pigment's YAML config")
    p.add_argument("--out", help="output folder (default: the config's output)")
    p.add_argument("--data-root", help="folder the measurement files are relative to (or $NARAEHON_DATA)")
    p.add_argument("--no-posterior", action="store_true", help="least squares only, no posterior sampling")
    p.add_argument("--resume", action="store_true",
                   help="continue the posterior chain stored in the output directory (posterior_chain.h5)")
    p.add_argument("--compare-laws", action="store_true", help="fit the paper, power and scattering laws too")
    p.add_argument("--seed", type=int, help="seed of the extra starts (and of the sampler)")
    p.add_argument("--quiet", action="store_true", help="no progress and no summary table")
    return p


def _predict_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fit-pigment predict",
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


def _parse_wavelengths(text: str):
    import numpy as np

    from naraehon_fit.errors import InputError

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


def _predict_main(argv: Sequence[str]) -> int:
    args = _predict_parser().parse_args(argv)
    from naraehon_fit.errors import InputError

    try:
        import numpy as np

        from naraehon_fit.physics.geometry import Geometry
        from naraehon_fit.fit.predict import load_fit

        fm = load_fit(args.fit)
        geometry = None
        if args.geometry:
            try:
                g = json.loads(args.geometry)
                if not isinstance(g, dict):
                    raise ValueError("not a JSON object")
                geometry = Geometry(**g)
            except (ValueError, TypeError) as e:
                raise InputError(f"--geometry: {e}", key="--geometry") from None
        wl = None if args.wavelengths is None else _parse_wavelengths(args.wavelengths)
        values = np.asarray(fm.predict(args.grain_size_um, geometry, wl))
        wl_out = fm.wavelengths(wl)
    except InputError as e:
        print(f"fit-pigment predict: error: {e}", file=sys.stderr)
        return 2
    if args.format == "json":
        print(json.dumps({"wavelength_nm": wl_out.tolist(), "values": values.tolist()}))
    else:
        print("wavelength_nm,value")
        for w, v in zip(wl_out, values):
            print(f"{w:.10g},{v:.17g}")
    return 0


def _summary_table(result, delta_e, comparison):
    import numpy as np
    from rich.table import Table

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
            f"{np.sqrt(np.mean(resid ** 2)):.2e}",
            f"{delta_e[i]:.3f}",
        )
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
    tables = [t, p]
    if comparison:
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
        tables.append(c)
    return tables


def _helper_status() -> dict | str:
    from naraehon_fit.startup.helper import status

    st = status()
    return "none (colour work done in this process)" if st is None else st


def _fit_main(argv: Sequence[str]) -> int:
    args = _fit_parser().parse_args(argv)
    from rich.console import Console

    console = Console(stderr=True, quiet=args.quiet)
    out_console = Console(quiet=args.quiet)
    cache = _enable_compilation_cache()
    timings = {}
    from naraehon_fit.errors import InputError
    from naraehon_fit.fit.core import FitFailed, FitResult, compare_laws, fit_pigment

    t0 = time.perf_counter()
    try:
        from naraehon_fit.config import load_config

        cfg = load_config(args.config, data_root=args.data_root)
        fit_opts = cfg.fit
        if args.seed is not None:
            fit_opts = fit_opts.model_copy(update={"seed": int(args.seed)})
        out_dir = pathlib.Path(args.out) if args.out else cfg.output_dir
        with console.status("reading measurements"):
            measurements = cfg.load_measurements(include_held_out=False)
    except InputError as e:
        console.print(f"[bold red]fit-pigment: input error:[/] {e}", highlight=False)
        return 2
    except (OSError, ValueError) as e:
        console.print(f"[bold red]fit-pigment: input error:[/] {e}", highlight=False)
        return 2
    timings["read_s"] = time.perf_counter() - t0
    posterior_requested = not args.no_posterior and cfg.posterior.enabled
    post = None
    try:
        with console.status("fitting") as status:
            progress = lambda msg: status.update(msg)  # noqa: E731
            t1 = time.perf_counter()
            result = fit_pigment(measurements, cfg.model, fit_opts, progress=progress)
            timings["fit_s"] = time.perf_counter() - t1
            comparison = None
            if args.compare_laws:
                from naraehon_fit.outputs.save import law_row

                status.update("comparing grain laws")
                comparison = []
                for law, r in compare_laws(measurements, cfg.model, fit_opts, progress=progress):
                    comparison.append(law_row(law, r))
            status.update("colour differences and plot")
            from naraehon_fit.outputs.save import write_fit
            from naraehon_fit.outputs.report import delta_e2000

            t2 = time.perf_counter()
            de = delta_e2000(result.wavelength_nm, result.model_spectra, result.problem.y)
            if posterior_requested:
                from naraehon_fit.posterior.sampler import sample_posterior

                t3 = time.perf_counter()
                popts = cfg.posterior
                if args.seed is not None:
                    popts = popts.model_copy(update={"seed": int(args.seed)})
                status.update(f"sampling the posterior ({popts.sampler})")
                post = sample_posterior(result, popts, out_dir=out_dir, resume=args.resume, progress=progress,
                                        fit_options=fit_opts)
                timings["posterior_s"] = time.perf_counter() - t3
            written = write_fit(
                result,
                out_dir,
                posterior=post,
                comparison=comparison,
                config_path=str(cfg.path) if cfg.path else None,
                config_sha256=cfg.sha256,
                delta_e=de,
                timings={
                    **timings,
                    "compilation_cache": cache,
                    "colour_helper": _helper_status(),
                    "process_s": time.perf_counter() - _T_START,
                },
            )
            timings["report_s"] = time.perf_counter() - t2
    except InputError as e:
        console.print(f"[bold red]fit-pigment: input error:[/] {e}", highlight=False)
        return 2
    except FitFailed as e:
        console.print(f"[bold red]fit-pigment: the fit failed:[/] {e}", highlight=False)
        console.print("nothing was written.")
        return 1
    for tbl in _summary_table(result, de, comparison):
        out_console.print(tbl)
    pinned = result.at_bounds()
    if pinned:
        out_console.print("[yellow]at a bound of its range (the data push it there; no 1σ):[/] " + "; ".join(pinned))
    und = result.undetermined()
    if und:
        out_console.print("[yellow]not determined by the data:[/] " + "; ".join(und))
    poor = result.poorly_determined()
    if poor:
        out_console.print("[yellow]poorly determined (1σ > 50%):[/] " + "; ".join(poor))
    if post is not None:
        for line in _posterior_lines(post):
            out_console.print(line, highlight=False, markup=False)
    out_console.print(f"wrote {', '.join(str(p) for p in written)} in {time.perf_counter() - _T_START:.2f} s")
    if post is not None and not post.converged:
        from rich.markup import escape

        console.print(f"[bold red]fit-pigment: the posterior did not converge:[/] {escape(post.chain.reason)}",
                      highlight=False)
        return 3
    return 0


def _posterior_lines(post) -> list[str]:
    """A short summary of the posterior for the screen."""
    j = post.to_json()
    ident = j["identifiability"]
    lines = [
        f"posterior ({j['sampler']}): {'converged' if j['converged'] else 'NOT CONVERGED'}; {j['status']}",
        f"  {j['steps']} steps x {j['chains']} chains, acceptance {j['acceptance_fraction']:.2f}, "
        f"min ESS {j['min_ess']:.0f}, max tau {max(v for v in j['tau'].values() if v is not None):.1f}",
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


def main(argv: Sequence[str] | None = None, *, helper=None, t_start: float | None = None) -> int:
    """Entry point of ``fit-pigment``; returns the exit status.

    ``helper``: an :class:`naraehon_fit.startup.helper.Helper` (started by the ``naraehon_fit_cli`` launcher) to do
    the colour work of a fit in a second process; None does it here. ``t_start``: when the process started
    (``time.perf_counter``), for fit.json's ``process_s``; default: when this module was imported."""
    global _T_START
    if t_start is not None:
        _T_START = t_start
    argv = list(sys.argv[1:] if argv is None else argv)
    if helper is not None and argv and argv[0] in ("predict", "export"):
        helper.close()
        helper = None
    if argv and argv[0] == "predict":
        return _predict_main(argv[1:])
    if argv and argv[0] == "export":
        from naraehon_fit.outputs.export import export_main

        return export_main(argv[1:])
    from naraehon_fit.startup.helper import using

    with using(helper):
        return _fit_main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
