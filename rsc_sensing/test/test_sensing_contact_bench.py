"""./rsc bench contacts: runs, and its report has the documented keys and sane numbers."""

from __future__ import annotations

import json

from rsc_sensing.contact_bench import main


def test_bench_contacts_writes_json_report(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["--samples", "8", "--frames", "3", "--repeats", "1", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == report
    row = report["position_error_mm"]["gaussian_1.5mm_interior"]["corrected"]
    assert row["n"] == 8 and row["not_one_contact"] == 0 and row["median"] < 0.2
    for case in ("0_pads_in_contact", "4_pads_in_contact", "12_pads_in_contact"):
        assert report["compute_ms_per_frame"][case]["n"] == 3 and report["compute_ms_per_frame"][case]["median"] > 0
