"""./rsc eval contacts: event timing logic, and one short simulated trial end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rsc_sensing.contact_eval import _transitions, main


def test_transition_delays_and_misses():
    truth = np.array([0, 1, 1, 1, 1, 0, 0, 0, 1, 0, 0], dtype=bool)
    det = np.array([0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 0], dtype=bool)
    # Making at 1 seen at 2 (1 frame); making at 8 never seen while in contact: missed.
    assert _transitions(truth, det, rising=True) == ([1], 1)
    # Breaking at 5 seen at 7 (2 frames); breaking at 9 seen at once (0).
    assert _transitions(truth, det, rising=False) == ([2, 0], 0)


@pytest.mark.simulator  # the simulator's ground truth
def test_eval_contacts_on_a_short_trial(tmp_path):
    out = tmp_path / "eval.json"
    args = ["--scenarios", "tri_asym_10N", "--seeds", "0", "--duration", "0.2", "--no-make-break", "--json", str(out)]
    assert main(args) == 0
    r = json.loads(out.read_text())
    assert r["frames"] == 20 and r["position_error_mm"]["n"] == 60  # three pads in contact
    assert r["tangential_error_mm"]["median"] < 0.5
    assert r["normal_error_deg"]["median"] < 5.0
    assert r["missed_contact_frames"] == 0 and r["false_contact_frames"] == 0
    assert r["compute_ms_per_frame"]["n"] == 20
    assert set(r["per_scenario"]) == {"tri_asym_10N"}
