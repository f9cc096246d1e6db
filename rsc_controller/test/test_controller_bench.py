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
        # Times are not asserted; what they are derived from is.
        assert 0.0 < r["update_ms_median"] <= r["update_ms_p99"]
        med = r["qp_ms_median"]
        assert set(med) == {"proxsuite_warm", "proxsuite_cold", "osqp", "cvxpy_osqp"}
        assert all(0.0 < med[s] <= r["qp_ms_p99"][s] for s in med)
        assert r["speedup_vs_cvxpy_osqp"] == med["cvxpy_osqp"] / med["proxsuite_warm"]
        assert r["speedup_vs_osqp"] == med["osqp"] / med["proxsuite_warm"]
        rank_g = 5 if n == "2" else 6  # two contacts: no moment about their line
        assert 1 <= r["controllable_dim"] <= r["null_space_dim"] == 3 * int(n) - rank_g
        assert r["solves"]["cvxpy_osqp"] == 5 and r["solves"]["proxsuite_warm"] == 30
        # Every stack found the same profile.
        assert max(r["max_profile_difference_to_proxsuite_warm"].values()) < 1e-4
    assert "update_total" in report["stages_us_12_contacts"]
    text = bench.table(report)
    assert "targets (12 contacts)" in text and text.count("\n") >= 7


def test_bench_cli_refuses_too_few_solves(capsys) -> None:
    assert bench.main(["--solves", "10"]) == 2
    assert ">= 1000" in capsys.readouterr().err
