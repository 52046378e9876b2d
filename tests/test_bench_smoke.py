"""Smoke runs of the benchmark modules (issue 7 section 4: none may rot), with tiny sizes, and the machinery of
``make bench`` (benchmarks/run.py). Modules with a smoke test of their own elsewhere are not repeated here:
bench_rho_dt (test_rho_dt.py), bench_fit and scipy_baseline (test_fit_benchmarks.py), bench_posterior
(test_posterior_bench.py), bench_export (test_export.py). The numbers printed here are not checked as figures
(tests are never timed); what is checked is that each module runs to the end and that the relations it reports
that do not depend on the machine hold."""

import re
import subprocess
import sys

import pytest

import naraehon_fit  # noqa: F401  (float64)
from benchmarks import bench_forward, bench_rho_dt, bench_scaling, run, stress
from benchmarks._timing import measure


def test_bench_forward_smoke(capsys):
    assert bench_forward.main(["--smoke"]) == 0
    out = capsys.readouterr().out
    for what in (
        "reflectance_factor",
        "Jacobian, 4 JVPs",
        "Jacobian, dense",
        "closed form",
        "radial Gauss-Legendre",
        "full table",
        "shipped Chebyshev table, full 3-D",
        "shipped Chebyshev table, per geometry",
        "hoisted",
        "recomputed",
    ):
        assert what in out, what
    # The table method gives the quadrature's spectra and Jacobians (the table is within ~1e-8 of the quadrature
    # in rho_dt): float64 rows with rho_dt by the table, relative to float64 with the quadrature.
    tab = [float(x) for x in re.findall(r"\| table \| float64 \| [^|]+\| [^|]+\| [^|]+\| ([0-9][0-9.e+-]*) \|", out)]
    assert len(tab) == 2 and max(tab) < 1e-6, tab
    geo = [float(x) for x in re.findall(r"\| shipped Chebyshev table[^|]*\| [^|]+\| ([0-9][0-9.e+-]*) \|", out)]
    assert len(geo) == 2 and max(geo) < 1e-7, geo
    # Hoisting the wavelength-independent terms must not change the values (a property, not a timing).
    diff = float(re.search(r"largest relative difference ([0-9.e+-]+)\)", out).group(1))
    assert diff < 1e-13
    # float32 within 1e-4 relative of float64 on these ordinary inputs (issue 2 §4).
    f32 = [float(x) for x in re.findall(r"\| float32 \| [^|]+\| [^|]+\| [^|]+\| ([0-9][0-9.e+-]*) \|", out)]
    assert f32 and max(f32) < 1e-4, f32


def test_bench_forward_structured_jacobian_matches_dense():
    """The structured Jacobian (4 JVPs) and jax.jacfwd agree: the throughput rows time the same derivatives."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    sa, ss, eta, m = bench_forward.inputs(1, 5, jnp.float64)
    # rho_dt by the table (quick to compile); the structure of the Jacobian does not depend on the method
    f = lambda a, s, e, r: bench_forward.spectrum(a, s, e, r, "table")
    ja, js, _je, _jm = jax.jacfwd(f, argnums=(0, 1, 2, 3))(sa[0], ss[0], eta, m[0])
    one = jnp.ones_like(sa[0])
    _, da = jax.jvp(f, (sa[0], ss[0], eta, m[0]), (one, 0 * one, 0.0 * eta, 0.0 * m[0]))
    np.testing.assert_allclose(da, np.diag(ja), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(ja) - np.diag(np.diag(ja)), 0.0, atol=0)  # diagonal in wavelength
    np.testing.assert_allclose(np.asarray(js) - np.diag(np.diag(js)), 0.0, atol=0)


@pytest.mark.slow
def test_bench_scaling_smoke(capsys):
    assert bench_scaling.main(["--smoke"]) == 0
    out = capsys.readouterr().out
    assert "growth with the number of spectra" in out and "growth with the number of wavelengths" in out
    assert "| NO |" not in out, out  # every fit of the sweep converged


def test_rho_dt_pareto_front_is_the_non_dominated_set():
    """bench_rho_dt's front: a point is on it iff no other point is at least as fast and as accurate (and better
    in one); checked by brute force on made-up rows (no timing)."""
    rows = [
        {
            "method": "quadrature",
            "setting": "a",
            "f64": (100.0,),
            "f32": (50.0,),
            "err_tref_f64": 1e-10,
            "err_tref_f32": 1e-7,
        },
        {
            "method": "quadrature",
            "setting": "b",
            "f64": (200.0,),
            "f32": (80.0,),
            "err_tref_f64": 1e-9,
            "err_tref_f32": 1e-7,
        },
        {
            "method": "table, cos traced",
            "setting": "t",
            "f64": (5.0,),
            "f32": (5.0,),
            "err_tref_f64": 1e-10,
            "err_tref_f32": 2e-7,
        },
    ]
    pts, front = bench_rho_dt.pareto(rows)
    assert len(pts) == 6
    got = {(p["setting"], p["dtype"]) for p in front}
    assert got == {("t", "f64")}
    rows[0]["err_tref_f64"] = 1e-11  # now more accurate than the table: on the front
    _, front = bench_rho_dt.pareto(rows)
    assert {(p["setting"], p["dtype"]) for p in front} == {("t", "f64"), ("a", "f64")}


def test_scaling_exponent_recovers_a_power_law():
    xs = [1, 2, 4, 8, 16]
    assert bench_scaling.exponent(xs, [3.0 * x**1.5 for x in xs]) == pytest.approx(1.5, abs=1e-12)


def test_stress_cli_smoke(capsys):
    rc = stress.main(["--scale", "0", "--no-fits", "--no-reflectance", "--only", "dipole_total", "--quiet"])
    out = capsys.readouterr().out
    assert "**Non-finite values or gradients: 0**" in out, out
    assert rc == 0


def test_measure_reports_median_and_spread():
    t = measure(lambda: sum(range(1000)), runs=5, min_s=0.001)
    assert t.runs == 5 and 0 < t.lo <= t.median <= t.hi


# ------------------------------------------------------------------------------------------- benchmarks/run.py
def test_replace_block_regenerates_only_between_markers():
    text = "# Benchmarks\n\n## export\n\nhand notes\n"
    once = run.replace_block(text, "export", "export", "table v1")
    assert "<!-- begin generated: export -->\ntable v1\n<!-- end generated: export -->" in once
    assert once.index("table v1") < once.index("hand notes")  # inserted under the heading, notes kept
    twice = run.replace_block(once, "export", "export", "table v2")
    assert "table v1" not in twice and twice.count("table v2") == 1 and "hand notes" in twice
    appended = run.replace_block(twice, "forward", "Forward model", "rows")
    assert appended.rstrip().endswith("<!-- end generated: forward -->") and "## Forward model" in appended


def test_render_stdout_fences_json_and_demotes_comments():
    assert run._render_stdout('{"a": 1}').startswith("```json")
    assert not run._render_stdout("# a comment\n| x |").startswith("#")


def test_runs_below_five_are_refused():
    with pytest.raises(SystemExit):
        run.main(["--runs", "3", "--only", "forward"])


def test_registry_names_every_benchmark_module():
    import pathlib

    here = pathlib.Path(run.__file__).parent
    prefixes = (
        "bench_",
        "sbc",
        "stress",
        "scipy_",
        "recovery.",
        "global_fit",
        "real_series",
        "reliability",
        "shipped_",
    )
    modules = {p.stem for p in here.glob("*.py") if (p.stem + ".").startswith(prefixes)}
    registered = {m.module.split(".")[1] for m in run.REGISTRY}
    assert modules <= registered, modules - registered


def test_run_end_to_end_writes_machine_and_section(tmp_path):
    """One tiny module through the real pipeline: a subprocess, its section and the machine block written, and a
    second run replacing (not duplicating) them."""
    mod = run.Module(
        "tiny",
        "tiny stress",
        "benchmarks.stress",
        args=("--scale", "0", "--no-fits", "--no-reflectance", "--only", "diffuse_fresnel", "--quiet"),
        runs_flag=None,
    )
    out = tmp_path / "B.md"
    out.write_text("# Benchmarks\n\nintro\n\n## tiny\n\nnotes kept\n")
    for _ in range(2):
        o = run.run_module(mod, sys.executable, 5, quick=False)
        assert o.rc == 0, o.stderr[-2000:]
        run.update_file(out, [o], sys.executable)
    text = out.read_text()
    assert text.count("<!-- begin generated: tiny -->") == 1 and text.count("<!-- begin generated: machine -->") == 1
    assert "notes kept" in text and "intro" in text
    assert "Non-finite values or gradients: 0" in text
    assert re.search(r"commit [0-9a-f]{7,}|commit unknown", text)
    assert "CPU:" in text and "memory:" in text and "jax " in text


@pytest.mark.slow
def test_sbc_smoke():
    """benchmarks/sbc.py (no smoke mode of its own): one data set, a short chain."""
    r = subprocess.run(
        [sys.executable, "-m", "benchmarks.sbc", "--datasets", "1", "--max-steps", "200"],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=run.REPO,
        check=False,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert '"coverage68"' in r.stdout


def test_bench_batch_smoke(capsys):
    """Every way fits every series alike (the relation that does not depend on the machine)."""
    from benchmarks import bench_batch

    assert bench_batch.main(["--smoke"]) == 0
    out = capsys.readouterr().out
    for way in bench_batch.WAYS:
        assert f"| {way} |" in out
    agree = float(re.search(r"own fit's: ([0-9.e+-]+)", out).group(1))
    assert agree < 1e-6
