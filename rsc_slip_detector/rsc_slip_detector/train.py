"""Training of the GRU detector and tuning of its decision thresholds. ROS-free.

Sequences are whole trials, cut into consecutive chunks trained with truncated
back-propagation through time while the hidden state is carried across the chunks of a
trial (as in streaming, where the state starts at zero at the trial start). Loss: binary
cross-entropy per pad and frame, with the first ``onset_window_s`` of each pad's slip event
weighted ``onset_weight`` times (a long slip has many frames that are easy once it is
flagged; the frames that decide the onset delay and a brief re-slip are few). The
hysteresis thresholds are then chosen on the validation trials (never on the held-out test
trials).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import LOAD_FEATURES
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.detector import DecisionConfig, Hysteresis
from rsc_slip_detector.gru import (
    LOAD_NORM_FLOOR_N,
    NOISE_FLOOR_RISE_PER_S,
    HandSlots,
    PerPadLayout,
    SlipGRUNet,
    assemble_inputs,
    input_size,
    pad_joints,
    per_pad_input_size,
    per_pad_load_slots,
)
from rsc_slip_detector.metrics import MERGE_GAP, aggregate, score_trial, truth_events
from rsc_slip_detector.trials import FrameSet


@dataclass(frozen=True)
class TrainConfig:
    hidden_size: int = 64
    num_layers: int = 2
    epochs: int = 30
    batch_size: int = 16
    chunk_frames: int = 128
    lr: float = 1.5e-3
    weight_decay: float = 1e-4
    pos_weight: float = 1.5
    gain_jitter: float = 0.3  # [log10 units] per-trial, per-channel feature offset (sensor gain)
    pzr_dropout: float = 0.1  # share of training trials fed without pad loads (a PzR stream that is down)
    per_pad: bool = True  # one GRU with shared weights per pad (model version 3), else one for the hand (2)
    onset_weight: float = 1.0  # loss weight of a pad's slip frames within onset_window_s of its event onset
    onset_window_s: float = 0.030
    light_load_n: float = 0.0  # [N] a touching pad loaded below this ...
    light_load_weight: float = 1.0  # ... has all its frames weighted this much (its PzE signature is weak)
    load_norm: bool = False  # whole hand: append the load-normalized energies (model version 4)
    noise_floor: bool = False  # whole hand: append the energies over their causal noise floor (model version 5)
    # Whole hand: share of training sequences relabelled by a symmetry of the hand (phalanges of
    # every finger reordered, f1 <-> f3 and f2 <-> f4 swapped; :func:`hand_symmetries`), so the
    # network sees every pad position slip, not only those the families touch with.
    pad_permute: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.load_norm and self.per_pad:
            raise ValueError("load_norm is for the whole-hand model (per_pad=False)")
        if self.noise_floor and self.per_pad:
            raise ValueError("noise_floor is for the whole-hand model (per_pad=False)")
        if not 0.0 <= self.pad_permute <= 1.0 or (self.pad_permute and self.per_pad):
            raise ValueError(f"pad_permute must be in [0, 1] and for the whole-hand model, got {self.pad_permute!r}")


def _layout(net: SlipGRUNet) -> PerPadLayout | None:
    if not net.per_pad:
        return None
    own, finger = pad_joints(PAD_NAMES, JOINT_NAMES)
    return PerPadLayout(JOINT_NAMES, own, finger)


def _xy(fs: FrameSet, layout: PerPadLayout | None = None, load_norm_floor: float | None = None,
        noise_floor_rise: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (F, input_size), or (F, C, input_size) per pad, and labels (F, C)."""
    load, valid = fs.load_features()
    if layout is not None:
        return layout.inputs(fs.log_energy, fs.effort, fs.d_effort, load, valid), fs.labels.astype(np.float32)
    x = assemble_inputs(fs.log_energy, fs.effort, fs.d_effort, load, valid, load_norm_floor, noise_floor_rise)
    return x, fs.labels.astype(np.float32)


def hand_symmetries(pad_names: Sequence[str] = PAD_NAMES, joint_names: Sequence[str] = JOINT_NAMES
                    ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Relabellings of the hand as (pad source, joint source) index arrays, the identity first:
    position i after the relabelling holds what pad (joint) ``src[i]`` sensed. The phalanges of
    every finger are reordered alike (6 orders; joint jK carries phalanx K: proximal, intermediate,
    distal), and f1 <-> f3 (both with a rotation joint), f2 <-> f4 are each swapped or not (4):
    24 in all."""
    phal = ("proximal", "intermediate", "distal")
    pads = {n: i for i, n in enumerate(pad_names)}
    joints = {n: i for i, n in enumerate(joint_names)}
    out = []
    for order in itertools.permutations(range(3)):
        for swap13, swap24 in itertools.product((False, True), repeat=2):
            finger = {"f1": "f3" if swap13 else "f1", "f3": "f1" if swap13 else "f3",
                      "f2": "f4" if swap24 else "f2", "f4": "f2" if swap24 else "f4"}
            p_src = np.empty(len(pad_names), np.intp)
            for name, i in pads.items():
                f, ph = name.split("_", 1)
                p_src[i] = pads[f"{finger[f]}_{phal[order[phal.index(ph)]]}"]
            j_src = np.empty(len(joint_names), np.intp)
            for name, i in joints.items():
                f, jn = name.split("_", 1)
                src = jn if jn == "rot" else f"j{order[int(jn[1:]) - 1] + 1}"
                j_src[i] = joints[f"{finger[f]}_{src}"]
            out.append((p_src, j_src))
    return out


def symmetry_input_index(p_src: np.ndarray, j_src: np.ndarray, num_bands: int, load_norm: bool,
                         noise_floor: bool = False) -> np.ndarray:
    """Column index of a whole-hand input (:func:`assemble_inputs` order) after the relabelling
    (``x[:, index]``): the energies, loads and normalized energies of pad ``p_src[i]`` go to pad
    i, effort and its change of joint ``j_src[i]`` to joint i."""
    sl = HandSlots(len(p_src), num_bands, len(j_src), pad_load=True, load_norm=load_norm, noise_floor=noise_floor)
    nl = len(LOAD_FEATURES)
    le = (p_src[:, None] * num_bands + np.arange(num_bands)[None, :]).reshape(-1)
    parts = [sl.energy.start + le, sl.effort.start + j_src, sl.d_effort.start + j_src,
             sl.load.start + (p_src[:, None] * nl + np.arange(nl)[None, :]).reshape(-1), np.array([sl.paired])]
    if load_norm:
        parts.append(sl.norm.start + le)
    if noise_floor:
        parts.append(sl.excess.start + le)
    return np.concatenate(parts)


def _recent(load: np.ndarray) -> np.ndarray:
    """(F, C) bool: the pad touches now or did within the hold (the "recent contact" feature)."""
    return load[:, :, 2] > 0.5


def gate(p: np.ndarray, fs: FrameSet) -> np.ndarray:
    """Contact gating of per-pad probabilities (F, C), as :class:`StreamingDetector` does it."""
    load, valid = fs.load_features()
    recent = _recent(load)
    return np.where(valid[:, None] & ~recent, 0.0, p)


def _weight(fs: FrameSet, cfg: TrainConfig | None = None) -> np.ndarray:
    """Loss weight per frame and pad, shape (F, C): 0 before the trial's scoring start;
    ``cfg.onset_weight`` on a pad's slip frames within ``cfg.onset_window_s`` of the onset
    of each of its slip events (the pad's truth merged as the scoring merges it, 50 ms);
    ``cfg.light_load_weight`` on every frame of a pad that touches with less than
    ``cfg.light_load_n`` of normal force (PzR, as the detector sees it)."""
    cfg = cfg or TrainConfig()
    w = np.repeat((fs.stamp >= fs.trial.score_start).astype(np.float32)[:, None], fs.labels.shape[1], axis=1)
    if cfg.onset_weight != 1.0:
        w *= onset_emphasis(fs.stamp, fs.labels, cfg.onset_weight, cfg.onset_window_s)
    if cfg.light_load_weight != 1.0 and cfg.light_load_n > 0.0:
        load, valid = fs.load_features()
        force = np.expm1(load[:, :, 0])
        light = valid[:, None] & _recent(load) & (force < cfg.light_load_n)
        w *= np.where(light, np.float32(cfg.light_load_weight), np.float32(1.0))
    return w


def onset_emphasis(stamp: np.ndarray, labels: np.ndarray, weight: float, window_s: float) -> np.ndarray:
    """(F, C) factors: ``weight`` where pad c slips within ``window_s`` after the onset of
    one of its events, else 1."""
    out = np.ones(labels.shape, np.float32)
    for c in range(labels.shape[1]):
        for on, _off in truth_events(stamp, labels[:, c], MERGE_GAP):
            near = (stamp >= on) & (stamp < on + window_s) & labels[:, c]
            out[near, c] = weight
    return out


def pad_sequences(
    fs: FrameSet, layout: PerPadLayout, cfg: TrainConfig | None = None
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The training sequences of a per-pad model in one trial: (inputs (F, input_size),
    labels (F, 1), loss weights (F, 1)) of each pad that touches the object at some frame
    (or slips). A pad that touches nothing is gated to 0 in the detector whatever the
    network says, so it teaches nothing; nor do the frames it is gated on (the weight is
    0 there, as before the trial's scoring start)."""
    x, y = _xy(fs, layout)
    load, valid = fs.load_features()
    recent = _recent(load)
    live = ~valid[:, None] | recent  # (F, C): what the gate lets through
    touches = (valid[:, None] & recent).any(axis=0) | y.any(axis=0)
    w = _weight(fs, cfg) * live
    return [(x[:, c], y[:, c : c + 1], w[:, c : c + 1]) for c in np.flatnonzero(touches)]


def normalization(sets: Sequence[FrameSet], layout: PerPadLayout | None = None,
                  load_norm_floor: float | None = None, noise_floor_rise: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    if layout is not None:
        xs = [x for s in sets for x, _, _ in pad_sequences(s, layout)]
    else:
        xs = [_xy(s, None, load_norm_floor, noise_floor_rise)[0] for s in sets]
    x = np.concatenate([v.reshape(-1, v.shape[-1]) for v in xs], axis=0).astype(np.float64)
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    return mean.astype(np.float32), np.maximum(std, 1e-3).astype(np.float32)


def train_gru(
    train_sets: Sequence[FrameSet],
    val_sets: Sequence[FrameSet],
    feature_config: FeatureConfig,
    num_joints: int,
    cfg: TrainConfig,
    progress: bool = True,
) -> tuple[SlipGRUNet, dict]:
    """Train a :class:`SlipGRUNet`; return it (best validation loss) and the history."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    c, b = feature_config.num_channels, feature_config.num_bands
    if cfg.per_pad:
        net = SlipGRUNet(per_pad_input_size(b), cfg.hidden_size, cfg.num_layers, 1)
    else:
        floor = LOAD_NORM_FLOOR_N if cfg.load_norm else None
        rise = NOISE_FLOOR_RISE_PER_S * feature_config.hop_s if cfg.noise_floor else None
        net = SlipGRUNet(input_size(c, b, num_joints, pad_load=True, load_norm=cfg.load_norm, noise_floor=cfg.noise_floor),
                         cfg.hidden_size, cfg.num_layers, c, load_norm_floor=floor, noise_floor_rise=rise)
    layout = _layout(net)
    mean, std = normalization(train_sets, layout, net.load_norm_floor, net.noise_floor_rise)
    if cfg.per_pad:
        # Per pad: the load slots (3 features + paired) after the 3 B energy slots; the
        # gain of a channel shifts its own energies and their difference to the median pad.
        slots = per_pad_load_slots(b)
        load_at, load_end, jitter_slots = slots.start, slots.stop + 1, 2 * b
        norm_slots = slice(0, 0)
    else:
        hand = HandSlots(c, b, num_joints, pad_load=True, load_norm=cfg.load_norm, noise_floor=cfg.noise_floor)
        load_at, load_end, jitter_slots = hand.load_and_paired.start, hand.load_and_paired.stop, hand.energy.stop
        norm_slots = hand.norm  # version 4: the load-normalized energies (empty otherwise)
    neutral_load = mean[load_at:load_end].copy()
    neutral_load[-1] = 0.0  # what GruSlipDetector feeds when no PzR frame is paired
    net.in_mean.copy_(torch.from_numpy(mean))
    net.in_std.copy_(torch.from_numpy(std))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(cfg.epochs, 1))
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=torch.tensor(cfg.pos_weight), reduction="none")
    symmetries: list[tuple[np.ndarray, np.ndarray]] = []  # whole hand with pad_permute only
    if layout is not None:
        # Each touching pad of each trial is one sequence (the network runs per pad).
        data = [seq for s in train_sets for seq in pad_sequences(s, layout, cfg)]
        val = [seq for s in val_sets for seq in pad_sequences(s, layout, cfg)]
        c_out = 1
    else:
        data = [(*_xy(s, None, net.load_norm_floor, net.noise_floor_rise), _weight(s, cfg)) for s in train_sets]
        val = [(*_xy(s, None, net.load_norm_floor, net.noise_floor_rise), _weight(s, cfg)) for s in val_sets]
        c_out = c
        if cfg.pad_permute:
            symmetries = [(p_src, symmetry_input_index(p_src, j_src, b, cfg.load_norm, cfg.noise_floor))
                          for p_src, j_src in hand_symmetries()[1:]]
    history: dict = {"train_loss": [], "val_loss": [], "epoch_s": []}
    best = (math.inf, None)
    bar = tqdm(range(cfg.epochs), desc="train GRU", unit="epoch", disable=not progress)
    for _epoch in bar:
        t_ep = time.perf_counter()
        net.train()
        order = rng.permutation(len(data))
        total, count = 0.0, 0
        for start in range(0, len(order), cfg.batch_size):
            batch = [data[i] for i in order[start : start + cfg.batch_size]]
            t_max = max(x.shape[0] for x, _, _ in batch)
            xb = np.zeros((len(batch), t_max, data[0][0].shape[1]), np.float32)
            yb = np.zeros((len(batch), t_max, c_out), np.float32)
            mb = np.zeros((len(batch), t_max, c_out), np.float32)
            for k, (x, y, w) in enumerate(batch):
                if symmetries and rng.random() < cfg.pad_permute:  # the same trial on other pads
                    p_src, index = symmetries[int(rng.integers(len(symmetries)))]
                    x, y, w = x[:, index], y[:, p_src], w[:, p_src]
                xb[k, : len(x)] = x
                if rng.random() < cfg.pzr_dropout:  # the PzR stream is down for this sequence
                    xb[k, : len(x), load_at:load_end] = neutral_load
                    if cfg.load_norm:  # unpaired: the normalized energies read the energies
                        xb[k, : len(x), norm_slots] = xb[k, : len(x), :jitter_slots]
                # Per-channel gain jitter: shifts all bands of a channel (log energy + log gain^2).
                if cfg.per_pad:
                    xb[k, : len(x), :jitter_slots] += np.float32(rng.normal(0, cfg.gain_jitter))
                else:
                    gain = np.repeat(rng.normal(0, cfg.gain_jitter, c).astype(np.float32), b)[None, :]
                    xb[k, : len(x), :jitter_slots] += gain
                    if cfg.load_norm:  # the same gain shifts the normalized energies
                        xb[k, : len(x), norm_slots] += gain
                    # The energies over their noise floor do not move: a constant gain shifts
                    # a band's floor as much as its energy.
                yb[k, : len(y)] = y
                mb[k, : len(y)] = w
            xt, yt, mt = torch.from_numpy(xb), torch.from_numpy(yb), torch.from_numpy(mb)
            h = None
            for s0 in range(0, t_max, cfg.chunk_frames):
                sl = slice(s0, s0 + cfg.chunk_frames)
                logits, h = net(xt[:, sl], h)
                h = h.detach()
                m = mt[:, sl]
                n = float(m.sum())
                if n == 0:
                    continue
                loss = (loss_fn(logits, yt[:, sl]) * m).sum() / n
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(net.parameters(), 1.0)
                opt.step()
                total += float(loss.detach()) * n
                count += n
        sched.step()
        vl = validation_loss(net, val, c_out, cfg.pos_weight)
        history["train_loss"].append(total / max(count, 1))
        history["val_loss"].append(vl)
        history["epoch_s"].append(time.perf_counter() - t_ep)
        if vl < best[0]:
            best = (vl, {k: v.detach().clone() for k, v in net.state_dict().items()})
        bar.set_postfix(train=f"{history['train_loss'][-1]:.4f}", val=f"{vl:.4f}")
    if best[1] is not None:
        net.load_state_dict(best[1])
    history["best_val_loss"] = best[0]
    return net.eval(), history


@torch.no_grad()
def validation_loss(
    net: SlipGRUNet, val: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], c: int, pos_weight: float
) -> float:
    net.eval()
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=torch.tensor(pos_weight), reduction="none")
    total, n = 0.0, 0.0
    for x, y, w in val:
        logits, _ = net(torch.from_numpy(x)[None])
        total += float((loss_fn(logits[0], torch.from_numpy(y)) * torch.from_numpy(w)).sum())
        n += float(w.sum())
    return total / max(n, 1.0)


@torch.no_grad()
def sequence_probabilities(net: SlipGRUNet, fs: FrameSet) -> np.ndarray:
    """Per-frame, per-channel probabilities (F, C) of a whole trial in one forward pass.

    Equal (to float rounding) to streaming the frames one by one through the detector
    when every channel is valid (contact gating included); used to tune thresholds fast.
    """
    x, _ = _xy(fs, _layout(net), net.load_norm_floor, net.noise_floor_rise)
    return gate(net.probabilities(torch.from_numpy(x)[None])[0].numpy(), fs)


def decide(p_grasp: np.ndarray, stamp: np.ndarray, dec: DecisionConfig) -> np.ndarray:
    """Flag sequence of the shared hysteresis (warm-up included) from grasp probabilities."""
    h = Hysteresis(dec)
    out = np.zeros(len(p_grasp), bool)
    for k, (p, t) in enumerate(zip(p_grasp, stamp, strict=True)):
        out[k] = False if k < dec.warmup_frames else h.update(float(p), float(t))
    return out


def score_sets(p_grasp: Sequence[np.ndarray], sets: Sequence[FrameSet], dec: DecisionConfig, name: str) -> dict:
    scores = []
    for p, fs in zip(p_grasp, sets, strict=True):
        flags = decide(p, fs.stamp, dec)
        tr = fs.trial
        scores.append(score_trial(fs.stamp, flags, tr.truth_t, tr.truth_slip, tr.scenario, t_start=tr.score_start))
    return aggregate(scores, name)


def _cost(r: dict) -> float:
    on_p95 = r["onset_delay_ms"]["p95"]
    off_med = r["offset_delay_ms"]["median"]
    if on_p95 is None or off_med is None:
        return math.inf
    return on_p95 + abs(off_med)


def setting_summary(g: dict) -> dict:
    """One row of a tuning grid for the report: its settings and headline scores."""
    rep = g["report"]
    return {
        **{k: g[k] for k in ("params", "decision") if k in g},
        "recall": rep["recall"],
        "onset_p95_ms": rep["onset_delay_ms"]["p95"],
        "offset_median_ms": rep["offset_delay_ms"]["median"],
        "false_alarms_per_min_all": rep["false_alarms_per_min_all"],
        "false_alarms_per_min_no_slip_trials": rep.get("false_alarms_per_min_no_slip_trials"),
        "false_alarms_per_min_no_slip_trials_upper95": rep.get("false_alarms_per_min_no_slip_trials_upper95"),
        "no_slip_trials_minutes": rep.get("no_slip_trials_minutes"),
        "flag_on_no_slip_fraction": rep.get("flag_on_no_slip_fraction"),
    }


def no_slip_false_alarms_per_min(report: dict) -> float:
    """False alarms per minute of the trials without any slip event (else of the no-slip
    manipulation scenario, else of all trials), as the tuning rule counts them."""
    v = report.get("false_alarms_per_min_no_slip_trials")
    return (v if v is not None else report["false_alarms_per_min"]) or 0.0


#: The tuning rule's false-alarm budget: false alarms per minute of no-slip trials (issue 12's target).
FALSE_ALARM_BUDGET_PER_MIN = 1.0


def check_budget(budget: float, name: str = "the false-alarm budget") -> None:
    """Refuse a false-alarm budget that is not a finite rate > 0 per minute (NaN, inf, <= 0),
    naming it as ``name``."""
    if not (math.isfinite(budget) and budget > 0.0):
        raise ValueError(f"{name} must be a finite number of false alarms per minute > 0, got {budget}")


def matched_budget(p_grasp: Sequence[np.ndarray], sets: Sequence[FrameSet], dec: DecisionConfig,
                   name: str = "the reference model") -> tuple[float, dict]:
    """The false alarms per minute of no-slip trials that grasp probabilities ``p_grasp`` give at
    ``dec`` on ``sets`` (a budget for :func:`tune_decision`, so that another model is tuned at
    this one's measured rate), with that setting's scores. ValueError naming ``name`` if it is
    not a usable budget (no false alarm at all on these trials)."""
    rep = score_sets(p_grasp, sets, dec, "gru")
    budget = no_slip_false_alarms_per_min(rep)
    try:
        check_budget(budget, f"the false alarms a minute of {name}")
    except ValueError as exc:
        raise ValueError(f"{exc}: it gives none on these trials") from exc
    return budget, setting_summary({"decision": asdict(dec), "report": rep})


def pick_setting(grid: Sequence[dict], budget: float = FALSE_ALARM_BUDGET_PER_MIN) -> dict:
    """The tuning rule shared by the GRU and the baseline (on validation trials).

    False alarms per minute are those of the trials without any slip event (else of the
    no-slip manipulation scenario, else of all trials); "quiet" means at most ``budget`` per
    minute (default 1) and the flag on for at most 0.5 % of the time without slip.

    1. recall >= 99 % and quiet: smallest onset p95 + |offset median|;
    2. else, among quiet settings: best recall, then that cost;
    3. else: fewest false alarms, then least flag-on time without slip, then best recall.
    """

    def fa(g: dict) -> float:
        return no_slip_false_alarms_per_min(g["report"])

    def on_time(g: dict) -> float:
        return g["report"].get("flag_on_no_slip_fraction") or 0.0

    def rec(g: dict) -> float:
        return g["report"]["recall"] or 0.0

    check_budget(budget)

    def quiet(g: dict) -> bool:
        return fa(g) <= budget and on_time(g) <= 0.005

    ok = [g for g in grid if rec(g) >= 0.99 and quiet(g)]
    if ok:
        return min(ok, key=lambda g: _cost(g["report"]))
    calm = [g for g in grid if quiet(g)]
    if calm:
        return min(calm, key=lambda g: (-round(rec(g), 3), _cost(g["report"])))
    return min(grid, key=lambda g: (fa(g), on_time(g), -rec(g)))


def decision_grid(warmup_frames: int = 3) -> list[DecisionConfig]:
    """The hysteresis settings the GRU's tuning chooses from."""
    return [DecisionConfig(on, off, n_on, n_off, warmup_frames) for on, off, n_on, n_off in itertools.product(
        (0.4, 0.5, 0.6, 0.7, 0.8, 0.9), (0.2, 0.3, 0.4, 0.5, 0.6), (1, 2, 3), (1, 2, 3, 5)) if off <= on]


def tune_decision(
    p_grasp: Sequence[np.ndarray], sets: Sequence[FrameSet], name: str, warmup_frames: int = 3,
    budget: float = FALSE_ALARM_BUDGET_PER_MIN,
) -> tuple[DecisionConfig, list[dict]]:
    """Choose the hysteresis on validation trials by :func:`pick_setting` (at most ``budget``
    false alarms per minute of no-slip trials); return it and the scored grid."""
    grid = []
    for dec in decision_grid(warmup_frames):
        rep = score_sets(p_grasp, sets, dec, name)
        grid.append({"decision": asdict(dec), "report": rep})

    best = pick_setting(grid, budget)
    return DecisionConfig(**best["decision"]), [setting_summary(g) for g in grid]
