"""rsc bench spin: both spin modes receive the stream and report a per-message cost (the
figure itself is the benchmark's, not asserted here)."""

import json


def test_bench_spin_reports_both_modes_on_every_message(tmp_path, capsys):
    from rsc_bringup.bench_spin import main

    out = tmp_path / "spin.json"
    assert main(["--rate", "400", "--seconds", "0.5", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == report
    for mode in ("executor", "fast"):
        r = report[mode]
        assert r["sent"] > 0
        # Best effort (the hand's stream QoS): a stall of a loaded machine may drop some.
        assert 0 < r["received"] <= r["sent"], f"{mode} received {r['received']} of {r['sent']}"
        assert r["cpu_us_per_message"] > 0
    assert report["ratio_executor_to_fast"] > 0
