"""``./rsc`` commands of the slip detector: bench detector, replay. (Training and evaluation on
simulated trials: rsc_experiments.detector_cli.)"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rsc_common.errors import exits_on_config_error, report


def write_json(path: str | None, data: dict) -> None:
    text = json.dumps(data, indent=2)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    print(text if not path else json.dumps(_headline(data), indent=2))


def _headline(d: dict) -> dict:
    keys = ("detector", "onset_delay_ms", "offset_delay_ms", "recall", "false_alarms_per_min", "per_hop_ms", "summary")
    return {k: d[k] for k in keys if k in d} or d


@exits_on_config_error("rsc bench detector")
def bench_detector(argv: list[str]) -> int:
    """Per-hop compute of features + detector for 12 channels at 10 kHz: median, p99, CPU share."""
    ap = argparse.ArgumentParser(prog="rsc bench detector", description=bench_detector.__doc__)
    ap.add_argument("--json", help="write the result here")
    ap.add_argument("--detector", choices=("gru", "baseline"), default="gru")
    ap.add_argument("--model", help="GRU model file (default: the shipped one)")
    ap.add_argument("--hops", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import torch

    from rsc_sensing.pad_load import PadLoad
    from rsc_sensing.pze_features import PzeFeatureExtractor
    from rsc_slip_detector.evaluation import make_detector
    from rsc_slip_detector.trials import synthetic_trial

    torch.set_num_threads(1)
    try:
        det = make_detector(args.detector, args.model)
    except ValueError as exc:  # a missing or malformed model file (ModelError)
        return report("rsc bench detector", exc)
    cfg = det.feature_config
    hop = cfg.hop_samples
    n = (args.hops + cfg.window_samples // hop + 2) * hop
    tr = synthetic_trial(args.seed, duration=max(1.0, n / cfg.sample_rate + 0.01))
    x = tr.pze[:n]
    effort = tr.effort[0]
    # Every pad touching, 2 N each (the gate passes everything: the full model cost).
    c = cfg.num_channels
    load = PadLoad(0.0, np.full(c, 2.0, np.float32), np.zeros(c, np.float32), np.ones(c, bool), np.ones(c, bool))
    ex = PzeFeatureExtractor(cfg)
    feat_ms, det_ms, total_ms = [], [], []
    for i in range(0, n, hop):
        t0 = time.perf_counter()
        frames = ex.push(i, x[i : i + hop], i / cfg.sample_rate, cfg.sample_rate)
        t1 = time.perf_counter()
        for f in frames:
            det.step(f, effort, None, load)
        t2 = time.perf_counter()
        if frames:
            feat_ms.append((t1 - t0) * 1e3)
            det_ms.append((t2 - t1) * 1e3)
            total_ms.append((t2 - t0) * 1e3)
    tot = np.array(total_ms)

    def stats(v: list[float]) -> dict:
        a = np.asarray(v)
        return {"median": float(np.median(a)), "p99": float(np.percentile(a, 99)), "mean": float(a.mean())}

    hop_ms = cfg.hop_s * 1e3
    result = {
        "detector": det.name,
        "channels": cfg.num_channels,
        "sample_rate_hz": cfg.sample_rate,
        "window_samples": cfg.window_samples,
        "hop_samples": hop,
        "hop_ms": hop_ms,
        "hops": len(total_ms),
        "per_hop_ms": stats(total_ms),
        "features_ms": stats(feat_ms),
        "detector_ms": stats(det_ms),
        "cpu_share_at_full_rate": float(tot.mean() / hop_ms),
        "cpu_share_note": "mean compute per hop / hop duration: fraction of one core at the 10 kHz input rate",
        "target_per_hop_ms": 0.5,
        "torch_threads": torch.get_num_threads(),
    }
    write_json(args.json, result)
    return 0


@exits_on_config_error("rsc replay")
def replay(argv: list[str]) -> int:
    """Replay a bag through the real pze_stream and slip_detector nodes (or --offline cores) and score it."""
    from rsc_slip_detector.replay import main as replay_main

    return replay_main(argv)
