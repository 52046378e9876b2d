"""The posterior benchmark script runs (``--smoke``: tiny chains on the small SYNTHETIC problem) and reports
what BENCHMARKS.md records. Its numbers are not asserted (performance lives in benchmarks, not tests)."""

import json
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_bench_posterior_smoke():
    out = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "bench_posterior.py"), "--smoke"],
        check=False,
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout)
    assert res["smoke"] is True
    v = res["vectorize"]
    assert v["vectorized"]["s_per_step"]["median"] > 0 and v["one_walker_at_a_time"]["s_per_step"]["median"] > 0
    assert v["speedup"] > 0
    assert res["nuts"]["runs"][0]["ess_per_s"] > 0 and res["emcee_smoke"]["runs"][0]["ess_per_s"] > 0
    assert res["machine"]["cpus"] >= 1 and len(res["machine"]["load_average_start"]) == 3
