"""Cost of one log call in a node: rclpy's logger against the lean one (JSON).

In a fresh process that has imported what the slip detector imports (torch, scipy.signal:
~2000 modules, which rclpy's caller inspection walks), one node logs ``--calls`` warnings
through rclpy's own ``RcutilsLogger`` and then as many through
:class:`rsc_common.lean_log.LeanLogger`, each from one call site, its text going to the
console (discarded) and ``/rosout`` as in a running node. The figures are wall time per
call on one thread: the first call of each (rclpy's first call also fills inspect's
module cache, once per process), the median and the p99 of the others, and the ratio
rclpy / lean of the medians, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_MEASURE = """
import json, sys, time
import torch, scipy.signal  # what the detector's process holds
import rclpy
from rclpy.node import Node
from rsc_common.lean_log import lean_logging

calls = int(sys.argv[1])
rclpy.init()
node = Node("rsc_bench_log")
logger = node.get_logger()


def run():
    out = []
    for i in range(calls):
        t0 = time.perf_counter()
        logger.warning(f"bench log call {i}")
        out.append((time.perf_counter() - t0) * 1e6)
    return out


first = {"rclpy": run()}
lean_logging(node)
first["lean"] = run()
print(json.dumps({"modules": len(sys.modules), **first}), flush=True)
node.destroy_node()
rclpy.shutdown()
"""


def _summary(us: list[float]) -> dict[str, float]:
    import numpy as np

    rest = np.asarray(us[1:], dtype=float)
    return {"first_call_us": round(us[0], 1), "median_us": round(float(np.median(rest)), 2),
            "p99_us": round(float(np.percentile(rest, 99)), 2), "calls": len(us)}


def measure(calls: int) -> dict[str, object]:
    import domain_coordinator

    # The call site is in a file, as a node's is: rclpy's inspection of a ``-c`` frame finds no
    # source and costs ~25x more per call, which no node pays.
    with domain_coordinator.domain_id() as domain, tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "rsc_bench_log_node.py"
        script.write_text(_MEASURE)
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        proc = subprocess.run([sys.executable, str(script), str(calls)], capture_output=True, text=True,
                              env=env, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"the measuring process failed ({proc.returncode}): {proc.stderr[-2000:]}")
    raw = json.loads(proc.stdout.strip().splitlines()[-1])
    out: dict[str, object] = {"calls": calls, "modules_loaded": raw["modules"], "clock": "wall (perf_counter), one thread"}
    out["rclpy"], out["lean"] = _summary(raw["rclpy"]), _summary(raw["lean"])
    out["ratio_median_rclpy_to_lean"] = round(out["rclpy"]["median_us"] / out["lean"]["median_us"], 1)  # type: ignore[index]
    return out


def main(argv: list[str]) -> int:
    """Cost of one log call in a node: rclpy's logger against the lean one (JSON)."""
    ap = argparse.ArgumentParser(prog="rsc bench log", description=main.__doc__)
    ap.add_argument("--calls", type=int, default=200, help="log calls per logger (>= 2)")
    ap.add_argument("--json", type=Path, help="write the report here too")
    a = ap.parse_args(argv)
    if a.calls < 2:
        ap.error("--calls must be >= 2")
    try:
        report = measure(a.calls)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"rsc bench log: {exc}", file=sys.stderr)
        return 1
    text = json.dumps(report, indent=2)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
