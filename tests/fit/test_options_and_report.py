"""The fit's typed boundaries: the grain law option against the registry, the solver report against the fit.json
written before the redesign, and the optimistix status table against optimistix's public RESULTS.

The truths are independent of the code under test: the registry's own law names, a fit.json file shipped from
the previous version (tests/outputs/data), and optimistix's enumeration itself."""

from __future__ import annotations

import json
import pathlib

import optimistix as optx
import pytest
from pydantic import ValidationError

from naraehon_fit.fit import ModelOptions, RunReport, SolverReport
from naraehon_fit.fit.solvers import MAX_STEPS_REACHED, SOLVERS, STATUSES, SUCCESSFUL, status_message
from naraehon_fit.physics.grains import law_names

OLD_FIT_JSON = pathlib.Path(__file__).parents[1] / "outputs" / "data" / "fit_v1_pre_redesign.json"


def test_grain_law_is_validated_against_the_registry():
    for name in law_names():
        assert ModelOptions(grain_law=name).grain_law == name
    with pytest.raises(ValidationError) as e:
        ModelOptions(grain_law="cubic")
    msg = str(e.value)
    assert "cubic" in msg and all(repr(name) in msg for name in law_names())
    assert ModelOptions.model_json_schema()["properties"]["grain_law"]["enum"] == list(law_names())


def test_status_table_is_optimistix_public_results():
    for name in STATUSES:
        assert isinstance(getattr(optx.RESULTS, name), optx.RESULTS)
    assert status_message(SUCCESSFUL) == "successful"
    assert status_message(MAX_STEPS_REACHED) == optx.RESULTS[optx.RESULTS.nonlinear_max_steps_reached].split("\n")[0]
    assert status_message(len(STATUSES)) == f"result code {len(STATUSES)}"


def test_solver_report_writes_the_fit_json_layout_of_the_previous_version():
    old = json.loads(OLD_FIT_JSON.read_text())["solver"]

    def status(message: str):
        return (
            "successful" if message == "successful" else "stationary" if message.startswith("stationary") else "failed"
        )

    runs = tuple(
        RunReport(
            r["solver"], r["start"], r["steps"], r["cost"], r["predicted_decrease"], status(r["status"]), r["status"]
        )
        for r in old["per_start"]
    )
    best = next(
        i for i, r in enumerate(old["per_start"]) if r["solver"] == old["solver"] and r["start"] == old["best_start"]
    )
    report = SolverReport(
        runs=runs,
        best=best,
        solvers_run=tuple(old["solvers_run"]),
        starts=old["starts"],
        jacobian=old["jacobian"],
        rho_dt=old["rho_dt"],
        rtol=old["rtol"],
        atol=old["atol"],
        max_steps=old["max_steps"],
        stationary_tol=old["stationary_tol"],
        program_cache=old["program_cache"],
        rank=old["rank"],
        rcond=old["rcond"],
        n_parameters=old["n_parameters"],
        n_data=old["n_data"],
    )
    doc = report.to_json()
    assert list(doc) == list(old)
    assert doc == old
    assert set(old["solvers_run"]) <= {s.name for s in SOLVERS.values()}
