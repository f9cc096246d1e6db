"""rsc bench nodes: the bag's messages reach all five nodes and what they publish reaches
the next one (the figures themselves are the benchmark's, not asserted here)."""

import json


def test_bench_nodes_runs_the_whole_chain_on_a_bag_slice(tmp_path, capsys):
    from rsc_bringup.bench_nodes import main

    out = tmp_path / "nodes.json"
    assert main(["--duration", "0.4", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == report
    nodes = report["nodes"]
    assert set(nodes) == {"pze_stream", "slip_detector", "contact_estimator", "grasp_model",
                          "internal_force_controller"}
    # Inputs from the bag, and the hops between nodes: features -> detector -> controller,
    # PzR -> contacts -> grasp model -> controller.
    assert nodes["pze_stream"]["inputs"]["/tactile/pze/raw"]["messages"] == report["inputs"]["/tactile/pze/raw"]
    assert nodes["slip_detector"]["inputs"]["/tactile/pze/features"]["messages"] > 0
    assert nodes["internal_force_controller"]["inputs"]["/slip/state"]["messages"] == \
        nodes["slip_detector"]["inputs"]["/tactile/pze/features"]["messages"]
    assert nodes["grasp_model"]["inputs"]["/contacts"]["messages"] == report["inputs"]["/tactile/pzr/frames"]
    assert nodes["internal_force_controller"]["inputs"]["/grasp/model"]["messages"] > 0
    for entry in nodes.values():
        assert entry["cpu_s_per_bag_s"] > 0
        assert all(v["us_per_message"] > 0 for v in entry["inputs"].values())
    assert report["machine_speed_ms"] > 0
