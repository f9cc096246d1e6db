"""The closed loop across two hosts: the simulator (the hand) and the sensing nodes in one
network namespace, the detector, grasp model and controller (and the experiment's probe) in
another, joined by a veth pair, DDS over UDP between them (discovery range SUBNET: only the
veth and loopback exist in there). The trial must arrest the slip as on one host.

The namespaces and the veth pair are created by the test and removed after it; no packet
leaves them. Skipped, with the reason, where ``ip netns`` is refused (needs root)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import uuid

import pytest

HOST_A = ("sim_bridge", "pze_stream", "contact_estimator")  # the hand's computer
DRIVER = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from rsc_experiments.experiment import run_trial_graph
    work, prefix = Path(sys.argv[1]), sys.argv[2]
    nodes = sys.argv[3].split(",")
    r = run_trial_graph("tri_asym_10N", 0, "integrated", work, prefixes={n: prefix for n in nodes})
    m = r.metrics
    lat = sorted(r.timing["sensor_to_command_wall_ms"])
    print(json.dumps({"arrested": bool(m["arrested"]), "travel_mm": m["travel_mm"],
                      "reaction_latency_ms": m["reaction_latency_ms"], "exit_codes": r.exit_codes,
                      "sensor_to_command_wall_ms_p50": lat[len(lat) // 2] if lat else None,
                      "sensor_to_command_wall_ms_p95": lat[int(len(lat) * 0.95)] if lat else None,
                      "max_torque_violation_Nm": m["max_torque_violation_Nm"]}))
""")


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@pytest.fixture
def two_hosts():
    tag = uuid.uuid4().hex[:6]
    a, b = f"rsc2h_a_{tag}", f"rsc2h_b_{tag}"
    try:
        _ip("netns", "add", a)
    except (subprocess.CalledProcessError, FileNotFoundError, PermissionError) as exc:
        pytest.skip(f"ip netns refused here ({exc}); the two-host test needs root")
    try:
        _ip("netns", "add", b)
        _ip("link", "add", f"va{tag}", "netns", a, "type", "veth", "peer", "name", f"vb{tag}", "netns", b)
        for ns, dev, addr in ((a, f"va{tag}", "10.231.0.1/24"), (b, f"vb{tag}", "10.231.0.2/24")):
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", addr, "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up", "multicast", "on")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)  # DDS discovery multicast
        yield a, b
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)


def test_closed_loop_across_two_hosts(two_hosts, tmp_path):
    a, b = two_hosts
    # UDP only: Fast DDS would otherwise use shared memory between processes of one
    # machine, past the network namespaces.
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
    env.pop("ROS_STATIC_PEERS", None)
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    out = subprocess.run(["ip", "netns", "exec", b, sys.executable, str(driver), str(tmp_path / "trial"),
                          f"ip netns exec {a}", ",".join(HOST_A)],
                         env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(c == 0 for c in r["exit_codes"].values()), r
    assert r["arrested"] and r["travel_mm"] < 1.0, r
    assert r["max_torque_violation_Nm"] == 0.0
    # The loop's data crossed the link: the PzE chunks alone are ~0.5 MB per second of sim.
    stats = subprocess.run(["ip", "-n", a, "-s", "-j", "link", "show"], capture_output=True, text=True, timeout=30)
    (veth,) = [i for i in json.loads(stats.stdout) if i["ifname"].startswith("va")]
    sent, got = veth["stats64"]["tx"]["bytes"], veth["stats64"]["rx"]["bytes"]
    assert sent > 1_000_000 and got > 100_000, (sent, got)
    print("two hosts:", r, f"link: {sent / 1e6:.1f} MB from the hand, {got / 1e6:.1f} MB to it")
