"""``./rsc eval contacts``: contact estimation against the simulator's ground truth (JSON).

ROS-free. Runs the simulator scenarios (``rsc_sim_bridge.sim.run_trial``, scripted upstream
grasp, PzR synthesis on), feeds every PzR frame and the joint positions of the same
physics step to :class:`~rsc_sensing.contact_estimation.ContactEstimator`, and compares
with the per-pad ground truth of that step (world frame = palm frame):

- ``position_error_mm``: distance from the estimate to the truth contact point, split into
  ``tangential_error_mm`` (along the pad surface) and ``normal_offset_mm`` (signed, along
  the truth normal: positive = truth outside the estimate, toward the object);
- ``normal_error_deg``: angle between the estimated and the true normal (into the object);
- ``force_error_n``: force estimate minus the true normal force of the pad;
- ``making_delay_frames`` / ``breaking_delay_frames``: for each transition of a pad's
  truth contact (after the first frame), frames until the estimator follows it; events
  it never follows before the truth changes back are ``missed``;
- ``compute_ms_per_frame``: wall time of ``ContactEstimator.update`` per frame of 12 pads.

A pad with several estimated blobs is matched to its nearest one (the others count as
``extra_blobs``).

The scenarios close the grasp within the first PzR frame and keep it, so they have no
contact transitions to time. Each scenario is therefore also run as a ``+make_break``
variant (:data:`MAKE_BREAK`): the fixture holds the object throughout, no traction, and
the grasp torques are reversed twice (fingers open: contacts break) and restored
(contacts make again), once fast and once slowly.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsc_description import PAD_NAMES
from rsc_sensing.contact_bench import stats
from rsc_sensing.contact_estimation import ContactEstimator, ContactEstimatorConfig

#: Overrides of the ``+make_break`` variant of a scenario (scenario keys of rsc_sim_bridge).
MAKE_BREAK: dict[str, Any] = {
    "fixture.release_start": 100.0,
    "fixture.release_end": 101.0,
    "bench.profile": [[0.0, 0.0], [100.0, 0.0]],
    "grasp.force_schedule": [
        [0.0, 1.0], [0.5, 1.0], [0.52, -0.3], [0.7, -0.3], [0.72, 1.0],
        [1.0, 1.0], [1.1, -0.3], [1.3, -0.3], [1.4, 1.0], [100.0, 1.0],
    ],
}


def _transitions(truth: np.ndarray, det: np.ndarray, rising: bool) -> tuple[list[int], int]:
    """Delays [frames] of the estimator behind each truth transition of one pad, and misses.

    ``truth``, ``det``: bool arrays (M,) per frame. A rising (making) transition at frame i
    is followed at the first frame j >= i with det[j] true, provided the truth is still in
    contact through j; otherwise it is missed. Falling (breaking) transitions likewise.
    """
    want = rising
    delays: list[int] = []
    missed = 0
    for i in range(1, truth.size):
        if truth[i] == want and truth[i - 1] != want:
            j = i
            while j < truth.size and truth[j] == want and det[j] != want:
                j += 1
            if j < truth.size and truth[j] == want and det[j] == want:
                delays.append(j - i)
            else:
                missed += 1
    return delays, missed


def evaluate_trial(
    scenario: str,
    seed: int,
    duration: float | None = None,
    overrides: dict[str, Any] | None = None,
    config: ContactEstimatorConfig | None = None,
) -> dict[str, Any]:
    """Run one trial and return the raw per-frame comparisons (lists) and event delays."""
    from rsc_sim_bridge.sim import run_trial

    rec = run_trial(scenario, seed=seed, duration=duration, overrides=overrides)
    idx = np.searchsorted(rec.t, rec.pzr_t)
    if not np.allclose(rec.t[np.minimum(idx, rec.t.size - 1)], rec.pzr_t):
        raise RuntimeError(f"{scenario}/{seed}: PzR stamps do not match physics steps")
    est = ContactEstimator(config=config)
    pad = est.hand.pad
    m_frames = rec.pzr_t.size
    det = np.zeros((m_frames, len(PAD_NAMES)), dtype=bool)
    truth = np.asarray(rec.pad_in_contact, dtype=bool)[idx]
    # Truth contacts whose point lies outside the taxel array (e.g. on the fingertip) are
    # invisible to the PzR pad: counted, not scored.
    visible = truth.copy()
    out: dict[str, list[float]] = {
        k: []
        for k in (
            "position_error_mm", "tangential_error_mm", "normal_offset_mm", "normal_error_deg", "force_error_n",
            "compute_ms",
        )
    }
    extra = missed_frames = false_frames = outside_frames = 0
    for m in range(m_frames):
        n = idx[m]
        frame = dict(zip(PAD_NAMES, rec.pzr[m], strict=True))
        t0 = time.perf_counter()
        contacts = est.update(frame, rec.q[n], float(rec.pzr_t[m]))
        out["compute_ms"].append((time.perf_counter() - t0) * 1e3)
        if est.dropped:
            raise RuntimeError(f"{scenario}/{seed} frame {m}: pads dropped {est.dropped}")
        touching = [k for k in range(len(PAD_NAMES)) if truth[m, k]]
        if touching:
            H = est.kin.pad_placements(rec.q[n], [PAD_NAMES[k] for k in touching])
            for k, h in zip(touching, H, strict=True):
                u, s = pad.surface_coords(h[:3, :3].T @ (rec.pad_position[n, k] - h[:3, 3]))
                visible[m, k] = abs(float(u)) <= pad.half_length and abs(float(s)) <= pad.half_arc
        by_pad: dict[int, list] = {}
        for c in contacts:
            by_pad.setdefault(PAD_NAMES.index(c.pad_name), []).append(c)
        for k in range(len(PAD_NAMES)):
            det[m, k] = k in by_pad
            if truth[m, k] and not visible[m, k]:
                outside_frames += 1
            elif visible[m, k] and k in by_pad:
                p_true = rec.pad_position[n, k]
                n_true = rec.pad_normal[n, k]
                c = min(by_pad[k], key=lambda c: float(np.linalg.norm(c.position - p_true)))
                extra += len(by_pad[k]) - 1
                d = p_true - c.position
                along = float(d @ n_true)
                out["position_error_mm"].append(float(np.linalg.norm(d)) * 1e3)
                out["normal_offset_mm"].append(along * 1e3)
                out["tangential_error_mm"].append(float(np.linalg.norm(d - along * n_true)) * 1e3)
                cosang = float(np.clip(c.normal @ n_true, -1.0, 1.0))
                out["normal_error_deg"].append(float(np.degrees(np.arccos(cosang))))
                out["force_error_n"].append(c.force_estimate - float(rec.pad_normal_force[n, k]))
            elif visible[m, k]:
                missed_frames += 1
            elif k in by_pad:
                false_frames += 1
    make: list[int] = []
    brk: list[int] = []
    make_missed = brk_missed = 0
    for k in range(len(PAD_NAMES)):
        d, miss = _transitions(visible[:, k], det[:, k], rising=True)
        make += d
        make_missed += miss
        d, miss = _transitions(visible[:, k], det[:, k], rising=False)
        brk += d
        brk_missed += miss
    return {
        **out,
        "making_delay_frames": make,
        "breaking_delay_frames": brk,
        "making_missed": make_missed,
        "breaking_missed": brk_missed,
        "frames": m_frames,
        "truth_contact_frames": int(truth.sum()),
        "truth_outside_array_frames": outside_frames,
        "missed_contact_frames": missed_frames,
        "false_contact_frames": false_frames,
        "extra_blobs": extra,
    }


def summarize(raw: list[dict[str, Any]]) -> dict[str, Any]:
    """Pool per-trial results into the report's statistics."""
    pooled: dict[str, Any] = {}
    for key in (
        "position_error_mm", "tangential_error_mm", "normal_offset_mm", "normal_error_deg", "force_error_n",
        "making_delay_frames", "breaking_delay_frames",
    ):
        pooled[key] = stats([v for r in raw for v in r[key]])
    pooled["making_delay_frames"]["missed"] = sum(r["making_missed"] for r in raw)
    pooled["breaking_delay_frames"]["missed"] = sum(r["breaking_missed"] for r in raw)
    pooled["compute_ms_per_frame"] = stats([v for r in raw for v in r["compute_ms"]])
    for key in (
        "frames", "truth_contact_frames", "truth_outside_array_frames", "missed_contact_frames",
        "false_contact_frames", "extra_blobs",
    ):
        pooled[key] = sum(r[key] for r in raw)
    return pooled


def main(argv: list[str]) -> int:
    """Contact estimation against the simulator's ground truth: position, normal, making/breaking, compute (JSON)."""
    from rsc_sim_bridge.scenarios import list_scenarios

    ap = argparse.ArgumentParser(prog="rsc eval contacts", description=main.__doc__)
    ap.add_argument("--scenarios", nargs="+", default=None, help="scenario names (default: all of the simulator)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--duration", type=float, default=None, help="[s] simulated time per trial (default: the scenario's)")
    ap.add_argument("--no-make-break", action="store_true", help="skip the +make_break variants")
    ap.add_argument(
        "--response-time", type=float, default=0.0,
        help="[s] taxel response time the estimator compensates (ContactEstimatorConfig.response_time; 0: off)",
    )
    ap.add_argument("--json", type=Path, help="also write the report to this file")
    args = ap.parse_args(argv)
    scenarios = args.scenarios or list_scenarios()
    cases: list[tuple[str, str, dict[str, Any] | None]] = [(sc, sc, None) for sc in scenarios]
    if not args.no_make_break:
        cases += [(f"{sc}+make_break", sc, MAKE_BREAK) for sc in scenarios]
    config = ContactEstimatorConfig(response_time=args.response_time)
    raw_all: list[dict[str, Any]] = []
    per_scenario: dict[str, Any] = {}
    t_start = time.perf_counter()
    for label, sc, overrides in cases:
        raw = []
        for seed in args.seeds:
            raw.append(evaluate_trial(sc, seed, args.duration, overrides, config))
            print(f"[eval contacts] {label} seed {seed}: {raw[-1]['frames']} frames", file=sys.stderr, flush=True)
        raw_all += raw
        s = summarize(raw)
        per_scenario[label] = {
            k: s[k]
            for k in (
                "position_error_mm", "tangential_error_mm", "normal_offset_mm", "normal_error_deg",
                "making_delay_frames", "breaking_delay_frames", "truth_contact_frames", "truth_outside_array_frames",
                "missed_contact_frames", "false_contact_frames",
            )
        }
    report = {
        "scenarios": [c[0] for c in cases],
        "make_break_overrides": None if args.no_make_break else MAKE_BREAK,
        "estimator_config": dataclasses.asdict(config),
        "seeds": args.seeds,
        **summarize(raw_all),
        "per_scenario": per_scenario,
        "targets": {
            "position_error_mm.median": 1.0,
            "normal_error_deg.median": 5.0,
            "making_delay_frames.max": 1,
            "breaking_delay_frames.max": 1,
            "compute_ms_per_frame.median": 0.2,
        },
        "wall_s": time.perf_counter() - t_start,
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
