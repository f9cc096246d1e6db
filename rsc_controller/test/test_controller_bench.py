"""``./rsc bench grasp`` produces the report the issue asks for (small run; no timing asserted)."""

from __future__ import annotations

import json

from rsc_controller import bench


def test_bench_report_keys(tmp_path) -> None:
    report = bench.run(solves=30, seed=1, cvxpy_solves=5, eps_osqp=1e-6, progress=False, stage_reps=5)
    json.loads(json.dumps(report))  # serializable
    assert set(report["results"]) == {"2", "3", "4", "8", "12"}
    for n, r in report["results"].items():
        assert r["n_contacts"] == int(n)
        assert r["update_ms_median"] > 0.0
        assert set(r["qp_ms_median"]) == {"proxsuite_warm", "proxsuite_cold", "osqp", "cvxpy_osqp"}
        assert r["speedup_vs_cvxpy_osqp"] > 0.0
        assert r["solves"]["cvxpy_osqp"] == 5 and r["solves"]["proxsuite_warm"] == 30
        # Every stack found the same profile.
        assert max(r["max_profile_difference_to_proxsuite_warm"].values()) < 1e-4
    assert "update_total" in report["stages_us_12_contacts"]
    text = bench.table(report)
    assert "targets (12 contacts)" in text and text.count("\n") >= 7


def test_bench_cli_refuses_too_few_solves(capsys) -> None:
    assert bench.main(["--solves", "10"]) == 2
    assert ">= 1000" in capsys.readouterr().err
