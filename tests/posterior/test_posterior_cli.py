"""fit-pigment with the posterior, end to end on a tiny SYNTHETIC series written as CSV files: fit.json's
``posterior`` section, corner.png, the exit status of a run stopped at its step cap (3), and --resume growing the
stored chain from where it stopped."""

import json
import pathlib
import subprocess
import sys

import numpy as np

from naraehon_fit.posterior.cases import small_problem

REPO = pathlib.Path(__file__).resolve().parents[2]


def _write_case(tmp: pathlib.Path, max_steps: int) -> pathlib.Path:
    _, _, ms = small_problem(0.05, seed=4)
    lines = []
    for i, m in enumerate(ms):
        f = tmp / f"grain{i}.csv"
        rows = "\n".join(f"{w:g},{v:.10g},{s:.6g}" for w, v, s in zip(m.wavelength_nm, m.values, m.std))
        f.write_text(
            f"# SYNTHETIC: naraehon_fit.posterior.cases.small_problem(0.05, seed=4)\nwavelength_nm,value,std\n{rows}\n"
        )
        lines.append(f"  - {{file: {f.name}, grain_size_um: {m.grain_size_um:g}}}")
    cfg = tmp / "case.yaml"
    cfg.write_text(
        "pigment: posterior-cli-synthetic\n"
        "defaults:\n  format: csv\n  column: value\n  std_column: std\n"
        "  geometry: {incidence_deg: 45, view_deg: 0, azimuth_deg: 180, spot_radius_mm: 0.05}\n"
        "measurements:\n" + "\n".join(lines) + "\n"
        "model:\n  grain_law: scattering\n  fixed: {eta: 1.6, m_ref: 0.2, beta: 0.3, gamma: 1.0}\n"
        "fit:\n  wavelength_nm: {start: 450, stop: 600, step: 50}\n"
        f"posterior:\n  walkers: 16\n  prior_draws: 500\n  predictive_draws: 20\n"
        f"  convergence: {{check_every: 50, max_steps: {max_steps}}}\n"
        "output: out\n"
    )
    return cfg


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "naraehon_fit.cli.main", *args],
        check=False,
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )


def test_cli_posterior_cap_exit_status_and_resume(tmp_path):
    cfg = _write_case(tmp_path, 100)
    r = _run("--config", str(cfg))
    assert r.returncode == 3, r.stdout[-2000:] + r.stderr[-2000:]
    assert "did not converge" in r.stderr
    assert "travelling" in r.stderr and "steps in all" in r.stderr  # the drift's verdict and the steps it needs
    out = tmp_path / "out"
    doc = json.loads((out / "fit.json").read_text())
    post = doc["posterior"]
    assert post["converged"] is False and "step cap" in post["status"]
    assert post["sampler"] == "emcee" and post["steps"] == 100
    assert set(post["drift"]["drift_sd"]) == set(post["tau"])
    for key in ("tau", "ess", "acceptance_fraction", "identifiability", "quantities"):
        assert key in post
    q = post["quantities"]["sigma_a"]
    assert all(a <= b <= c for a, b, c in zip(q["p2.5"], q["median"], q["p97.5"]))
    assert (out / "corner.png").stat().st_size > 1000
    assert (out / "posterior_chain.h5").exists()
    # resume with a larger cap: the chain grows from step 100
    text = cfg.read_text().replace("max_steps: 100", "max_steps: 150")
    cfg.write_text(text)
    r2 = _run("--config", str(cfg), "--resume")
    assert r2.returncode in (0, 3), r2.stderr[-2000:]
    post2 = json.loads((out / "fit.json").read_text())["posterior"]
    assert post2["resumed_from_step"] == 100
    assert post2["steps"] == 150 or post2["converged"]
    import emcee

    chain = emcee.backends.HDFBackend(str(out / "posterior_chain.h5"), read_only=True).get_chain()
    assert chain.shape[0] == post2["steps"]
    assert np.all(np.isfinite(chain))
