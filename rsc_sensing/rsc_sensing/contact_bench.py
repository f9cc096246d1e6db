"""``./rsc bench contacts``: contact estimation on synthetic PzR frames (accuracy, compute).

ROS-free. Frames come from :mod:`rsc_sensing.contact_synthetic` (known contacts on the
curved pad); the simulator evaluation is ``./rsc eval contacts``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.contact_estimation import ContactEstimator
from rsc_sensing.contact_synthetic import SyntheticContact, render_pad
from rsc_sensing.pad_blobs import PadBlobFinder

FOOTPRINTS = (("gaussian", 0.001), ("gaussian", 0.0015), ("gaussian", 0.0025), ("hertz", 0.002), ("hertz", 0.003))


def stats(values: list[float] | np.ndarray) -> dict[str, float]:
    """median, p95, p99, max, mean and count of ``values`` (NaN when empty)."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"median": float("nan"), "p95": float("nan"), "p99": float("nan"), "max": float("nan"), "mean": float("nan"), "n": 0}
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "n": int(a.size),
    }


def accuracy(rng: np.random.Generator, n: int, noise_kpa: float) -> dict[str, dict]:
    """Pad-frame location error [mm] per footprint and zone, with and without edge correction."""
    pad = default_hand().pad
    finders = {
        "corrected": PadBlobFinder(pad, ContactEstimatorConfig()),
        "plain_centroid": PadBlobFinder(pad, ContactEstimatorConfig(edge_correction=False)),
    }
    out: dict[str, dict] = {}
    for shape, size in FOOTPRINTS:
        for zone in ("interior", "edge"):
            errs: dict[str, list[float]] = {k: [] for k in finders}
            missed = {k: 0 for k in finders}
            for _ in range(n):
                if zone == "interior":
                    u, s = rng.uniform(-0.004, 0.004, 2)
                else:
                    u = rng.uniform(0.005, 0.0078) * rng.choice([-1.0, 1.0])
                    s = rng.uniform(-0.0078, 0.0078)
                    if rng.random() < 0.5:
                        u, s = s, u
                p = render_pad(pad, [SyntheticContact(u, s, rng.uniform(0.5, 5.0), size, shape)], noise_kpa, rng)
                truth = pad.surface_point(u, s)
                for name, f in finders.items():
                    contacts, _ = f.find(p, 0)
                    if len(contacts) != 1:
                        missed[name] += 1
                        continue
                    errs[name].append(float(np.linalg.norm(contacts[0].position_pad - truth) * 1e3))
            key = f"{shape}_{size * 1e3:.1f}mm_{zone}"
            out[key] = {name: {**stats(e), "not_one_contact": missed[name]} for name, e in errs.items()}
    return out


def compute(rng: np.random.Generator, frames: int, repeats: int) -> dict[str, dict]:
    """Compute per ``ContactEstimator.update`` [ms] for 12 pads with 0, 4 and 12 in contact."""
    hand = default_hand()
    lim = hand.joint_limits()
    lo = np.array([lim[n][0] for n in JOINT_NAMES])
    hi = np.array([lim[n][1] for n in JOINT_NAMES])
    out: dict[str, dict] = {}
    for n_active in (0, 4, 12):
        est = ContactEstimator(hand)
        seq = []
        for _ in range(frames):
            pads = {}
            for i, name in enumerate(PAD_NAMES):
                cs = [SyntheticContact(*rng.uniform(-0.005, 0.005, 2), 2.0)] if i < n_active else []
                pads[name] = render_pad(hand.pad, cs, 0.3, rng).astype(np.float32)
            seq.append((pads, rng.uniform(lo, hi)))
        times = []
        t = 0.0
        for _ in range(repeats):
            for pads, q in seq:
                t += 0.01
                t0 = time.perf_counter()
                est.update(pads, q, t)
                times.append((time.perf_counter() - t0) * 1e3)
        out[f"{n_active}_pads_in_contact"] = stats(times)
    return out


def main(argv: list[str]) -> int:
    """Contact estimation on synthetic PzR frames: location error and compute per frame (JSON)."""
    ap = argparse.ArgumentParser(prog="rsc bench contacts", description=main.__doc__)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=300, help="random contacts per footprint and zone")
    ap.add_argument("--noise-kpa", type=float, default=0.5, help="taxel noise standard deviation [kPa]")
    ap.add_argument("--frames", type=int, default=50, help="frames per compute case")
    ap.add_argument("--repeats", type=int, default=20, help="passes over the frames per compute case")
    ap.add_argument("--json", type=Path, help="also write the report to this file")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    report = {
        "seed": args.seed,
        "noise_kpa": args.noise_kpa,
        "position_error_mm": accuracy(rng, args.samples, args.noise_kpa),
        "compute_ms_per_frame": compute(rng, args.frames, args.repeats),
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
