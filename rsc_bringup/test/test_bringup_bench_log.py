"""``rsc bench log`` runs and prints its documented keys (no figure is asserted: a benchmark prints numbers)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path


def test_bench_log_prints_both_loggers_and_their_ratio(tmp_path: Path) -> None:
    out = tmp_path / "log.json"
    proc = subprocess.run([sys.executable, "-m", "rsc_bringup.cli", "bench", "log", "--calls", "20", "--json", str(out)],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    assert report == json.loads(out.read_text())
    assert report["calls"] == 20 and report["modules_loaded"] > 1000  # torch and scipy imported, as in the detector
    for key in ("rclpy", "lean"):
        assert set(report[key]) == {"first_call_us", "median_us", "p99_us", "calls"}
        assert report[key]["calls"] == 20 and report[key]["median_us"] > 0
    assert report["ratio_median_rclpy_to_lean"] > 0


def test_bench_log_refuses_too_few_calls() -> None:
    proc = subprocess.run([sys.executable, "-m", "rsc_bringup.cli", "bench", "log", "--calls", "1"],
                          capture_output=True, text=True, env=os.environ.copy(), timeout=120)
    assert proc.returncode == 2 and "--calls must be >= 2" in proc.stderr
