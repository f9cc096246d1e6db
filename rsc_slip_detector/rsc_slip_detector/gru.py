"""The history-aware GRU slip detector and its model file (trained with torch, stepped in numpy).

Two layouts of the input.

**Whole-hand** (model versions 1 and 2): one GRU sees every pad at once. Input of one
step (one feature frame), in this order: ``log_energy`` (C x B, row-major) | joint effort
(J) [N m] | effort change since the previous frame (J) [N m] | (version 2) the pad loads,
C x 3 row-major (:data:`rsc_sensing.pad_load.LOAD_FEATURES`: log(1 + normal force / 1 N),
asinh(force rate / 10 N/s), recent contact) and 1 if a PzR frame was paired (else 0, the
loads then read their training mean). Output: C logits (per-pad slip).

**Whole hand, load-normalized** (version 4): version 2's inputs followed by C x B more, each
pad's log band energies less 2 log10(max(normal force, 1 N) / 1 N) (:func:`load_normalized`;
the energies unchanged on a frame without a PzR pairing). The PzE slip signature's amplitude
scales with the pad's normal load, so a 4 N distal pad's slip reads ~0.8 log10 units weaker
than a 10 N pad's; normalized, both read alike, and the raw energies beside them still tell
a slip from the noise floor.

**Whole hand, over the noise floor** (version 5): the inputs of version 2 (or of version 4,
with ``load_norm``) followed by C x B more, each band's log energy above its causal noise
floor (:func:`noise_floor_excess`): the floor follows a band's quietest frames since the
(re)start and rises by at most ``rise_per_frame`` log10 units per frame (1 decade a second),
so a stationary noise (amplifier noise, mains hum, a pad resonance) reads 0 whatever its
level, while a slip, a knock or a creep that lasts under a second stands out. Amplifier
noise and hum at levels the training never drew read as they do at the trained ones.

**Per pad** (version 3): one GRU with shared weights runs once per pad, its hidden state
per pad, and answers for that pad only. Its input is what a pad sees, in the same terms
for every pad (:data:`PER_PAD_FEATURES`): the pad's B log band energies, the same minus
the median pad's (what is local to the pad), the median pad's (what the whole hand
feels: hum, knocks), the pad's load (3) and the PzR-paired flag, the effort of the joint
that carries the pad and its change, and the summed |effort change| of the pad's finger
and of the hand. A whole-hand GRU learns which input belongs to which pad, so a pad it
never saw slip during training (a grasp on the proximal pads) is out of its experience;
a per-pad GRU has no notion of which pad it runs on, only of what the pad senses. Which
joint carries which pad, and which joints form its finger, are stored in the model
(``per_pad.own_joint``, ``per_pad.finger_joints``).

**Ensemble** (version 6): N version 5 networks of the same recipe, trained on the same
trials with other training seeds (so with the same input normalization), each stepped with
its own hidden state on the same inputs; a pad's probability is the mean of the members'.
One run's weights are one draw of the training's luck (docs/measurements-history.md: the
same recipe and trials give 4.4 to 5.9 false alarms a minute held out by seed alone); the
mean of a few draws has less of it. Each member costs one more GRU step (~20 us) per frame.

All inputs are normalized with the training mean and standard deviation. The hidden
state is kept between steps; one frame is processed at a time, causally.

Model file (``torch.save`` of a plain dict, loaded with ``weights_only=True``)::

    {"format": "rsc-slip-gru", "version": 3,
     "metadata": {"feature_config": {...}, "channel_names": [...], "joint_names": [...],
                  "pad_load": {"features": [...], "lag": PZR_LAG} (versions 2 and 3),
                  "per_pad": {"features": [...], "own_joint": [...], "finger_joints": [[...], ...]} (version 3),
                  "load_norm": {"floor_n": ...} (version 4, and 5 with the normalized energies),
                  "noise_floor": {"rise_per_frame": ..., "rise_per_s": ...} (version 5),
                  "architecture": {"input_size", "hidden_size", "num_layers", "output_size"},
                  "ensemble": {"members": N, "combine": ..., "member_training": [...]} (version 6),
                  "decision": {...}, "training": {...}},
     "state_dict": {...}}                 (version 6: "state_dicts": [{...}, ...], one per member)
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.special import expit
from torch import nn

from rsc_description.paths import shipped_path
from rsc_sensing.pad_load import LOAD_FEATURES, PadLoad
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.detector import DecisionConfig, StreamingDetector
from rsc_slip_detector.pairing import PZR_LAG

FORMAT = "rsc-slip-gru"
VERSION = 5
#: Versions this code loads: 1 (PzE + efforts), 2 (+ pad loads), 3 (per pad, shared weights),
#: 4 (whole hand, version 2's inputs + the band energies normalized by each pad's load),
#: 5 (whole hand, version 2's or 4's inputs + the band energies over their causal noise floor),
#: 6 (an ensemble of version 5 networks: the mean of their probabilities).
VERSIONS = (1, 2, 3, 4, 5, 6)
#: Version 6: how the members' outputs are combined (stored in the file, checked on load).
ENSEMBLE_COMBINE = "mean of the members' per-pad probabilities"
#: Version 6: the most members a file may hold (each is one more GRU step per frame).
MAX_MEMBERS = 8
#: [N] version 4: a pad's log band energies less 2 log10(max(force, floor) / 1 N); a pad
#: below the floor (touching lightly, or not at all), or a frame without a PzR pairing, reads
#: its energies unchanged.
LOAD_NORM_FLOOR_N = 1.0
#: [log10 units / s] version 5: how fast a band's noise floor may rise (:func:`noise_floor_excess`).
NOISE_FLOOR_RISE_PER_S = 1.0
#: One network is ~0.3 MB; an ensemble holds up to :data:`MAX_MEMBERS` of them.
MAX_MODEL_BYTES = 4_000_000
#: The inputs of a per-pad model (version 3), for B bands: what one pad sees.
PER_PAD_FEATURES = ("log_energy[B]", "log_energy_minus_median_pad[B]", "median_pad_log_energy[B]",
                    *LOAD_FEATURES, "pzr_paired", "own_joint_effort", "own_joint_effort_change",
                    "finger_abs_effort_change", "hand_abs_effort_change")
_PHALANX_JOINT = {"proximal": "j1", "intermediate": "j2", "distal": "j3"}


class ModelError(ValueError):
    """A model file is missing, unreadable, or does not match what is expected."""


@dataclass(frozen=True)
class HandSlots:
    """Where each input of a whole-hand model sits in its input vector, in :func:`assemble_inputs`
    order: C x B log band energies (pad-major), J efforts, J effort changes; with ``pad_load``
    (versions 2 and 4) C x len(LOAD_FEATURES) load features (pad-major) and the paired flag;
    with ``load_norm`` (version 4) C x B load-normalized energies. The one statement of the
    layout: assembling (training), the node's per-frame fill, training's augmentations and the
    hand's relabellings all read it from here."""

    num_channels: int
    num_bands: int
    num_joints: int
    pad_load: bool = False
    load_norm: bool = False
    noise_floor: bool = False

    def __post_init__(self) -> None:
        if self.load_norm and not self.pad_load:
            raise ValueError("load-normalized inputs need the pad loads")
        if self.noise_floor and not self.pad_load:
            raise ValueError("the energies over their noise floor are for a model with pad loads")

    @property
    def energy(self) -> slice:
        return slice(0, self.num_channels * self.num_bands)

    @property
    def effort(self) -> slice:
        at = self.energy.stop
        return slice(at, at + self.num_joints)

    @property
    def d_effort(self) -> slice:
        at = self.effort.stop
        return slice(at, at + self.num_joints)

    @property
    def load(self) -> slice:
        """The load features, C x len(LOAD_FEATURES) (empty without ``pad_load``)."""
        at = self.d_effort.stop
        return slice(at, at + (self.num_channels * len(LOAD_FEATURES) if self.pad_load else 0))

    @property
    def paired(self) -> int | None:
        """Index of the paired flag (None without ``pad_load``)."""
        return self.load.stop if self.pad_load else None

    @property
    def load_and_paired(self) -> slice:
        """The load features and the paired flag: what an unpaired frame gets neutral values in."""
        return slice(self.load.start, self.load.stop + (1 if self.pad_load else 0))

    @property
    def norm(self) -> slice:
        """The load-normalized energies, C x B (empty without ``load_norm``)."""
        at = self.load_and_paired.stop
        return slice(at, at + (self.num_channels * self.num_bands if self.load_norm else 0))

    @property
    def excess(self) -> slice:
        """The energies over their noise floor, C x B (empty without ``noise_floor``)."""
        at = self.norm.stop
        return slice(at, at + (self.num_channels * self.num_bands if self.noise_floor else 0))

    @property
    def width(self) -> int:
        return self.excess.stop


def input_size(num_channels: int, num_bands: int, num_joints: int, pad_load: bool = False,
               load_norm: bool = False, noise_floor: bool = False) -> int:
    """Input width of a whole-hand model (versions 1, 2, 4 with ``load_norm``, 5 with ``noise_floor``)."""
    return HandSlots(num_channels, num_bands, num_joints, pad_load, load_norm, noise_floor).width


def noise_floor_excess(log_energy: np.ndarray, rise_per_frame: float) -> np.ndarray:
    """Version 5's extra inputs: (T, C, B) log10 band energies of frames 0..T-1 since a (re)start
    less their causal noise floor, float32.

    The floor of frame t is min over s <= t of (le_s + r (t - s)), r = ``rise_per_frame``: a
    band's quietest frame so far, allowed to rise by r a frame since. So the excess is >= 0, 0 on
    a new quietest frame, and a stationary noise reads ~0 at any level. Computed as
    r t + cummin(le_s - r s), in float32, exactly as :class:`NoiseFloor` does it frame by frame."""
    le = np.asarray(log_energy, dtype=np.float32)
    drift = np.float32(rise_per_frame) * np.arange(le.shape[0], dtype=np.float32)
    drift = drift.reshape((-1,) + (1,) * (le.ndim - 1))
    floor = drift + np.minimum.accumulate(le - drift, axis=0)
    return (le - floor).astype(np.float32)


class NoiseFloor:
    """:func:`noise_floor_excess` one frame at a time (the node's side): the same float32
    arithmetic, so a stream and its whole sequence give identical inputs."""

    def __init__(self, rise_per_frame: float) -> None:
        self.rise = np.float32(rise_per_frame)
        self.reset()

    def reset(self) -> None:
        self.frames = 0
        self._low: np.ndarray | None = None  # min over the frames so far of le_s - r s

    def peek(self, log_energy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(excess of this frame, the state after it), without keeping it (:meth:`commit`)."""
        le = np.asarray(log_energy, dtype=np.float32)
        drift = self.rise * np.float32(self.frames)
        cand = le - drift
        low = cand if self._low is None else np.minimum(self._low, cand)
        return (le - (drift + low)).astype(np.float32), low

    def commit(self, low: np.ndarray) -> None:
        self._low = low
        self.frames += 1


def load_normalized(log_energy: np.ndarray, load: np.ndarray | None, floor: float = LOAD_NORM_FLOOR_N) -> np.ndarray:
    """Version 4's extra inputs: (..., C, B) log10 band energies less 2 log10(max(F, floor) / 1 N)
    per pad, F the normal force read back from the load features (..., C, 3) (``log1p(F)`` first,
    so training and the node compute it from the same float32); ``load`` None: unchanged.

    The simulated PzE slip signature (texture tone, stick-slip bursts) has an amplitude
    proportional to the pad's normal load, so its band energy grows with the load squared:
    this takes the load out of it, which the GRU does not learn from log(1 + F) beside it."""
    le = np.asarray(log_energy, dtype=np.float32)
    if load is None:
        return le.copy()
    force = np.expm1(np.asarray(load, np.float32)[..., 0])
    shift = np.float32(2.0) * np.log10(np.maximum(force, np.float32(floor))).astype(np.float32)
    return (le - shift[..., None]).astype(np.float32)


def per_pad_input_size(num_bands: int) -> int:
    """Input width of a per-pad model (version 3): :data:`PER_PAD_FEATURES` for B bands."""
    return 3 * num_bands + len(LOAD_FEATURES) + 5


def per_pad_load_slots(num_bands: int) -> slice:
    """Where a per-pad input holds the pad's load features (the paired flag follows them)."""
    return slice(3 * num_bands, 3 * num_bands + len(LOAD_FEATURES))


def pad_joints(channel_names: Sequence[str], joint_names: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """(the joint that carries each pad, the flexion joints of its finger) from the
    hand's naming (``fN_proximal|intermediate|distal`` on ``fN_j1|j2|j3``); ValueError if a
    pad has no such joint."""
    own, finger = [], []
    for name in channel_names:
        f, _, phalanx = name.partition("_")
        j = f"{f}_{_PHALANX_JOINT.get(phalanx, '?')}"
        fj = [f"{f}_{k}" for k in ("j1", "j2", "j3") if f"{f}_{k}" in joint_names]
        if j not in joint_names or not fj:
            raise ValueError(f"pad {name!r}: no joint {j!r} among {list(joint_names)}")
        own.append(j)
        finger.append(fj)
    return own, finger


class PerPadLayout:
    """Builds per-pad inputs (T, C, F) from a frame sequence's arrays (and one frame's)."""

    def __init__(self, joint_names: Sequence[str], own_joint: Sequence[str], finger_joints: Sequence[Sequence[str]]) -> None:
        index = {n: i for i, n in enumerate(joint_names)}
        try:
            self.own = np.array([index[j] for j in own_joint], dtype=np.intp)
            self.finger = np.zeros((len(own_joint), len(joint_names)), np.float32)
            for c, fj in enumerate(finger_joints):
                self.finger[c, [index[j] for j in fj]] = 1.0
        except KeyError as exc:
            raise ValueError(f"per-pad joint {exc} is not a joint of the model") from None

    def inputs(self, log_energy: np.ndarray, effort: np.ndarray, d_effort: np.ndarray,
               load: np.ndarray | None, load_valid: np.ndarray | None) -> np.ndarray:
        """(T, C, B), (T, J), (T, J), (T, C, 3) or None, (T,) or None -> (T, C, F) float32."""
        le = np.asarray(log_energy, dtype=np.float32)
        t, c, _b = le.shape
        med = np.median(le, axis=1, keepdims=True)  # (T, 1, B)
        eff = np.asarray(effort, np.float32)
        d = np.asarray(d_effort, np.float32)
        abs_d = np.abs(d)
        parts = [le, le - med, np.broadcast_to(med, le.shape)]
        if load is None:
            parts += [np.zeros((t, c, len(LOAD_FEATURES)), np.float32), np.zeros((t, c, 1), np.float32)]
        else:
            paired = np.asarray(load_valid, np.float32).reshape(t, 1, 1)
            parts += [np.asarray(load, np.float32), np.broadcast_to(paired, (t, c, 1))]
        parts += [eff[:, self.own, None], d[:, self.own, None], (abs_d @ self.finger.T)[:, :, None],
                  np.broadcast_to(abs_d.sum(axis=1).reshape(t, 1, 1), (t, c, 1))]
        return np.concatenate(parts, axis=2)


class SlipGRUNet(nn.Module):
    """Normalization, stacked GRU, linear head (one logit per channel).

    Parameters
    ----------
    input_size : int
        C * B + 2 J.
    hidden_size, num_layers : int
        GRU width and depth.
    output_size : int
        C.
    """

    def __init__(self, input_size: int, hidden_size: int, num_layers: int, output_size: int,
                 load_norm_floor: float | None = None, noise_floor_rise: float | None = None) -> None:
        super().__init__()
        #: [N] version 4 (load-normalized energies appended to the inputs), else None.
        self.load_norm_floor = load_norm_floor
        #: [log10 units / frame] version 5 (energies over their noise floor appended), else None.
        self.noise_floor_rise = noise_floor_rise
        self.register_buffer("in_mean", torch.zeros(input_size))
        self.register_buffer("in_std", torch.ones(input_size))
        self.gru = nn.GRU(input_size, hidden_size, num_layers=num_layers, batch_first=True)
        self.head = nn.Linear(hidden_size, output_size)

    @property
    def per_pad(self) -> bool:
        """One logit per step: the network runs once per pad (version 3)."""
        return self.head.out_features == 1

    def forward(self, x: torch.Tensor, h: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (batch, time, input_size) -> logits (batch, time, C), hidden (layers, batch, H);
        per pad: x (batch, time, C, input_size) -> logits (batch, time, C), hidden (layers, batch * C, H)."""
        z = (x - self.in_mean) / self.in_std
        if z.dim() == 4:
            n, t, c, f = z.shape
            y, h = self.gru(z.permute(0, 2, 1, 3).reshape(n * c, t, f), h)
            return self.head(y).reshape(n, c, t).permute(0, 2, 1), h
        y, h = self.gru(z, h)
        return self.head(y), h

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Per-pad probabilities (batch, time, C) of whole sequences from a zero state."""
        return torch.sigmoid(self(x)[0])


def _architecture(net: SlipGRUNet) -> dict[str, int]:
    return {"input_size": net.gru.input_size, "hidden_size": net.gru.hidden_size,
            "num_layers": net.gru.num_layers, "output_size": net.head.out_features}


class SlipGRUEnsemble(nn.Module):
    """Version 6: whole-hand networks of one recipe, trained on the same trials with other
    training seeds; a pad's probability is the mean of the members' (:data:`ENSEMBLE_COMBINE`).

    It answers the attributes of a :class:`SlipGRUNet` that describe the inputs (``gru``,
    ``head``, ``in_mean``, ``in_std``, ``load_norm_floor``, ``noise_floor_rise``) with its
    first member's: the members must agree on all of them, the normalization included
    (ModelError naming the member that differs). It is assembled, not trained.
    """

    def __init__(self, members: Sequence[SlipGRUNet]) -> None:
        super().__init__()
        members = list(members)
        if not 2 <= len(members) <= MAX_MEMBERS:
            raise ModelError(f"an ensemble needs 2 to {MAX_MEMBERS} networks, got {len(members)}")
        first = members[0]
        for k, m in enumerate(members):
            if m.per_pad or m.noise_floor_rise is None:
                raise ModelError(f"ensemble member {k}: only whole-hand version 5 networks (over the noise floor) "
                                 "can be combined")
            if k == 0:
                continue
            for what, a, b in (("architecture", _architecture(m), _architecture(first)),
                               ("load_norm floor", m.load_norm_floor, first.load_norm_floor),
                               ("noise_floor rise", m.noise_floor_rise, first.noise_floor_rise)):
                if a != b:
                    raise ModelError(f"ensemble member {k}: {what} {a} differs from member 0's {b}")
            if not (torch.equal(m.in_mean, first.in_mean) and torch.equal(m.in_std, first.in_std)):
                raise ModelError(f"ensemble member {k}: its input normalization differs from member 0's "
                                 "(members must be trained on the same trials)")
        self.members = nn.ModuleList(members)

    per_pad = False

    @property
    def first(self) -> SlipGRUNet:
        return self.members[0]

    @property
    def gru(self) -> nn.GRU:
        return self.first.gru

    @property
    def head(self) -> nn.Linear:
        return self.first.head

    @property
    def in_mean(self) -> torch.Tensor:
        return self.first.in_mean

    @property
    def in_std(self) -> torch.Tensor:
        return self.first.in_std

    @property
    def load_norm_floor(self) -> float | None:
        return self.first.load_norm_floor

    @property
    def noise_floor_rise(self) -> float | None:
        return self.first.noise_floor_rise

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """The mean of the members' per-pad probabilities (batch, time, C)."""
        return torch.stack([m.probabilities(x) for m in self.members]).mean(dim=0)


def assemble_inputs(
    log_energy: np.ndarray,
    effort: np.ndarray,
    d_effort: np.ndarray,
    load: np.ndarray | None = None,
    load_valid: np.ndarray | None = None,
    load_norm_floor: float | None = None,
    noise_floor_rise: float | None = None,
) -> np.ndarray:
    """Stack the inputs of a sequence: (T, C, B), (T, J), (T, J)[, (T, C, 3), (T,)] -> (T, input_size) float32;
    with ``load_norm_floor`` (version 4) the :func:`load_normalized` energies follow (unchanged
    energies on frames without a PzR pairing); with ``noise_floor_rise`` (version 5) the
    :func:`noise_floor_excess` energies last (the sequence is frames 0..T-1 since a start)."""
    le = np.asarray(log_energy, dtype=np.float32)
    parts = [le.reshape(le.shape[0], -1), np.asarray(effort, np.float32), np.asarray(d_effort, np.float32)]
    if load is not None:
        ld = np.asarray(load, dtype=np.float32)
        parts += [ld.reshape(ld.shape[0], -1), np.asarray(load_valid, np.float32).reshape(-1, 1)]
    if load_norm_floor is not None:
        if load is None:
            raise ValueError("load-normalized inputs need the pad loads")
        paired = np.asarray(load_valid, bool).reshape(-1, 1, 1)
        norm = np.where(paired, load_normalized(le, ld, load_norm_floor), le)
        parts.append(norm.reshape(le.shape[0], -1))
    if noise_floor_rise is not None:
        if load is None:
            raise ValueError("the energies over their noise floor are for a model with pad loads")
        parts.append(noise_floor_excess(le, noise_floor_rise).reshape(le.shape[0], -1))
    return np.concatenate(parts, axis=1)


def _check_metadata(meta: Any, path: Path) -> tuple[FeatureConfig, dict, DecisionConfig]:
    if not isinstance(meta, dict):
        raise ModelError(f"model file {path}: metadata is missing")
    try:
        fcfg = FeatureConfig.from_dict(meta["feature_config"])
        arch = {k: int(meta["architecture"][k]) for k in ("input_size", "hidden_size", "num_layers", "output_size")}
        dec = DecisionConfig(**meta.get("decision", {}))
        channels = list(meta["channel_names"])
        joints = list(meta["joint_names"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"model file {path}: invalid metadata ({exc})") from exc
    if len(channels) != fcfg.num_channels:
        raise ModelError(
            f"model file {path}: {len(channels)} channel names for {fcfg.num_channels} feature channels"
        )
    ranges = (meta.get("input_ranges") or {}).get("noise_level")
    if ranges is not None:
        from rsc_slip_detector.input_range import FloorRanges

        try:
            fr = FloorRanges.from_dict(ranges)
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"model file {path}: invalid input_ranges metadata ({exc})") from exc
        if fr.low.shape != (fcfg.num_channels, fcfg.num_bands):
            raise ModelError(f"model file {path}: input_ranges of shape {fr.low.shape} for "
                             f"{fcfg.num_channels} channels x {fcfg.num_bands} bands")
    pad_load = meta.get("pad_load") is not None
    if pad_load and list(meta["pad_load"].get("features", [])) != list(LOAD_FEATURES):
        raise ModelError(
            f"model file {path}: pad-load features {meta['pad_load'].get('features')} differ from {list(LOAD_FEATURES)}"
        )
    per_pad = meta.get("per_pad")
    if per_pad is not None:
        try:
            if list(per_pad["features"]) != list(PER_PAD_FEATURES):
                raise ValueError(f"features {per_pad['features']} differ from {list(PER_PAD_FEATURES)}")
            if len(per_pad["own_joint"]) != len(channels) or len(per_pad["finger_joints"]) != len(channels):
                raise ValueError("own_joint and finger_joints need one entry per channel")
            PerPadLayout(joints, per_pad["own_joint"], per_pad["finger_joints"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"model file {path}: invalid per_pad metadata ({exc})") from exc
        if not pad_load:
            raise ModelError(f"model file {path}: a per-pad model needs its pad_load metadata")
        want = per_pad_input_size(fcfg.num_bands)
        if arch["input_size"] != want or arch["output_size"] != 1:
            raise ModelError(f"model file {path}: architecture {arch} does not match the per-pad layout "
                             f"(input {want} = {len(PER_PAD_FEATURES)} features with {fcfg.num_bands} bands, output 1)")
        return fcfg, arch, dec
    # The extra whole-hand inputs of versions 4 and 5: each needs the pad loads and a valid setting.
    present = {}
    for section, read, what in (("load_norm", load_norm_floor, "load-normalized energies"),
                                ("noise_floor", noise_floor_rise, "the energies over their noise floor")):
        present[section] = meta.get(section) is not None
        if not present[section]:
            continue
        if not pad_load:
            raise ModelError(f"model file {path}: {what} need the pad_load metadata")
        try:
            read(meta)
        except ValueError as exc:
            raise ModelError(f"model file {path}: invalid {section} metadata ({exc})") from exc
    load_norm, noise = present["load_norm"], present["noise_floor"]
    expect_in = input_size(fcfg.num_channels, fcfg.num_bands, len(joints), pad_load, load_norm, noise)
    if arch["input_size"] != expect_in or arch["output_size"] != fcfg.num_channels:
        loads = f" + {fcfg.num_channels} x {len(LOAD_FEATURES)} pad loads + 1" if pad_load else ""
        norm = f" + {fcfg.num_channels} x {fcfg.num_bands} load-normalized" if load_norm else ""
        over = f" + {fcfg.num_channels} x {fcfg.num_bands} over the noise floor" if noise else ""
        raise ModelError(
            f"model file {path}: architecture {arch} does not match the feature layout "
            f"(input {expect_in} = {fcfg.num_channels} ch x {fcfg.num_bands} bands + 2 x {len(joints)} joints"
            f"{loads}{norm}{over}, output {fcfg.num_channels})"
        )
    return fcfg, arch, dec


def _positive_setting(meta: dict, section: str, key: str, what: str) -> float | None:
    """``meta[section][key]``, a finite number > 0 (ValueError naming it otherwise); None
    without the section."""
    part = meta.get(section)
    if part is None:
        return None
    value = part.get(key) if isinstance(part, dict) else None
    if not isinstance(value, (int, float)) or not (np.isfinite(value) and value > 0.0):
        raise ValueError(f"{key} must be {what} > 0, got {value!r}")
    return float(value)


def load_norm_floor(meta: dict) -> float | None:
    """The load-normalization floor [N] of a version 4 (or 5) model's metadata, None for the others."""
    return _positive_setting(meta, "load_norm", "floor_n", "a finite force [N]")


def noise_floor_rise(meta: dict) -> float | None:
    """The noise floor's rise [log10 units / frame] of a version 5 model's metadata, None for the others."""
    return _positive_setting(meta, "noise_floor", "rise_per_frame", "a finite rate [log10 units / frame]")


class GruSlipDetector(StreamingDetector):
    """Streaming GRU detector. Build with :meth:`load` (or from a trained network).

    Parameters
    ----------
    net : SlipGRUNet
    metadata : dict
        As stored in the model file.
    decision : DecisionConfig, optional
        Overrides the decision config of the metadata.
    """

    name = "gru"

    def __init__(self, net: SlipGRUNet, metadata: dict, decision: DecisionConfig | None = None) -> None:
        fcfg, _arch, dec = _check_metadata(metadata, Path("<memory>"))
        self._noise: NoiseFloor | None = None  # version 5's noise floor (the base class resets it)
        super().__init__(fcfg, decision or dec, metadata["channel_names"], metadata["joint_names"])
        torch.set_num_threads(1)
        self.net = net.eval()
        self.metadata = metadata
        self.uses_load = metadata.get("pad_load") is not None
        self._step = NumpyEnsembleStep(net) if isinstance(net, SlipGRUEnsemble) else NumpyGRUStep(net)
        self._h: list[np.ndarray] | None = None
        pp = metadata.get("per_pad")
        self.per_pad = PerPadLayout(self.joint_names, pp["own_joint"], pp["finger_joints"]) if pp else None
        if self.per_pad is not None:
            # Efforts fed when no joint state is known: zero change, the training mean effort.
            self._load_slots = per_pad_load_slots(fcfg.num_bands)
            self._neutral_own_effort = float(net.in_mean[self._load_slots.stop + 1])  # after the paired flag
            self._neutral_load = net.in_mean[self._load_slots].numpy().astype(np.float32)
            return
        self._norm_floor = load_norm_floor(metadata)
        if self._norm_floor is not None and net.load_norm_floor != self._norm_floor:
            raise ModelError(f"load_norm floor {self._norm_floor} N of the metadata differs from the "
                             f"network's {net.load_norm_floor}")
        rise = noise_floor_rise(metadata)
        if rise is not None and net.noise_floor_rise != rise:
            raise ModelError(f"noise_floor rise {rise} of the metadata differs from the network's {net.noise_floor_rise}")
        self._noise = NoiseFloor(rise) if rise is not None else None
        self._slots = slots = HandSlots(fcfg.num_channels, fcfg.num_bands, len(self.joint_names), self.uses_load,
                                        self._norm_floor is not None, rise is not None)
        # Effort fed when no joint state is known: the training mean (normalizes to 0).
        self._neutral_effort = net.in_mean[slots.effort].numpy().astype(np.float32)
        # Pad loads fed when no PzR frame is paired: their training mean, and "not paired".
        self._neutral_load = net.in_mean[slots.load_and_paired].numpy().astype(np.float32)
        if self.uses_load:
            self._neutral_load[-1] = 0.0
        self._x = np.zeros(net.gru.input_size, np.float32)
        self._in_mean = self._step.in_mean

    @classmethod
    def load(
        cls,
        path: str | Path,
        decision: DecisionConfig | None = None,
        expect_config: FeatureConfig | None = None,
        expect_channels: Sequence[str] | None = None,
        expect_joints: Sequence[str] | None = None,
    ) -> GruSlipDetector:
        """Load and check a model file.

        Raises
        ------
        ModelError
            Missing, unreadable or corrupt file; inconsistent metadata; weights that do
            not fit the architecture; or a feature layout, channel or joint list that
            differs from the ``expect_*`` arguments given.
        """
        path = Path(path)
        if not path.is_file():
            raise ModelError(f"model file {path} does not exist")
        size = path.stat().st_size
        if size > MAX_MODEL_BYTES:
            raise ModelError(f"model file {path} is {size} bytes, more than the {MAX_MODEL_BYTES} allowed")
        try:
            blob = torch.load(io.BytesIO(path.read_bytes()), map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many types on a corrupt file
            first = (str(exc).strip().splitlines() or [""])[0][:160]
            raise ModelError(f"model file {path} is corrupt or not a torch file ({type(exc).__name__}: {first})") from exc
        if not isinstance(blob, dict) or blob.get("format") != FORMAT:
            raise ModelError(f"model file {path} is not an {FORMAT!r} model")
        if blob.get("version") not in VERSIONS:
            raise ModelError(f"model file {path} has format version {blob.get('version')!r}, expected one of {VERSIONS}")
        if (blob.get("version") == 1) != (not (blob.get("metadata") or {}).get("pad_load")):
            raise ModelError(f"model file {path}: version {blob.get('version')} and its pad_load metadata disagree")
        if (blob.get("version") == 3) != bool((blob.get("metadata") or {}).get("per_pad")):
            raise ModelError(f"model file {path}: version {blob.get('version')} and its per_pad metadata disagree")
        md = blob.get("metadata") or {}
        if (blob.get("version") in (5, 6)) != bool(md.get("noise_floor")):
            raise ModelError(f"model file {path}: version {blob.get('version')} and its noise_floor metadata disagree")
        if blob.get("version") not in (5, 6) and (blob.get("version") == 4) != bool(md.get("load_norm")):
            raise ModelError(f"model file {path}: version {blob.get('version')} and its load_norm metadata disagree")
        if (blob.get("version") == 6) != bool(md.get("ensemble")):
            raise ModelError(f"model file {path}: version {blob.get('version')} and its ensemble metadata disagree")
        meta = blob.get("metadata")
        fcfg, arch, _dec = _check_metadata(meta, path)
        if expect_config is not None and expect_config != fcfg:
            raise ModelError(
                f"model file {path} was trained on features {fcfg.to_dict()}, but the stream gives {expect_config.to_dict()}"
            )
        if expect_channels is not None and list(expect_channels) != list(meta["channel_names"]):
            raise ModelError(f"model file {path}: channels {meta['channel_names']} differ from {list(expect_channels)}")
        if expect_joints is not None and list(expect_joints) != list(meta["joint_names"]):
            raise ModelError(f"model file {path}: joints {meta['joint_names']} differ from {list(expect_joints)}")
        if blob.get("version") == 6:
            net = _load_ensemble(path, blob, meta, arch)
        else:
            net = _load_net(path, blob.get("state_dict"), meta, arch)
        det = cls(net, meta, decision)
        det.path = path
        return det

    def _reset_model(self) -> None:
        self._h = None
        if self._noise is not None:
            self._noise.reset()

    def _probabilities(
        self,
        log_energy: np.ndarray,
        valid: np.ndarray,
        effort: np.ndarray | None,
        d_effort: np.ndarray,
        load: PadLoad | None,
    ) -> np.ndarray:
        if self.per_pad is not None:
            return self._per_pad_probabilities(log_energy, valid, effort, d_effort, load)
        fcfg = self.feature_config
        sl = self._slots
        x = self._x
        le = np.asarray(log_energy, dtype=np.float32).reshape(-1)
        # An invalid channel is fed its training mean (normalized 0), like a silent average pad,
        # in each part that derives from its energies.
        bad = None if valid.all() else np.flatnonzero(np.repeat(~valid, fcfg.num_bands))
        if bad is not None:
            le = le.copy()
            le[bad] = self._in_mean[sl.energy][bad]
        x[sl.energy] = le
        x[sl.effort] = effort if effort is not None else self._neutral_effort
        x[sl.d_effort] = d_effort
        if self.uses_load:
            lf = None if load is None else load.features()
            if lf is None:
                x[sl.load_and_paired] = self._neutral_load
            else:
                x[sl.load] = lf.reshape(-1)
                x[sl.paired] = 1.0
            if self._norm_floor is not None:  # version 4; no pairing: the energies unchanged
                x[sl.norm] = le if lf is None else load_normalized(
                    le.reshape(fcfg.num_channels, fcfg.num_bands), lf, self._norm_floor).reshape(-1)
                if bad is not None:
                    x[bad + sl.norm.start] = self._in_mean[bad + sl.norm.start]
        low = None
        if self._noise is not None:  # version 5: the floor follows the energies the model is fed
            x[sl.excess], low = self._noise.peek(le)
            if bad is not None:
                x[bad + sl.excess.start] = self._in_mean[bad + sl.excess.start]
        if self._h is None:
            self._h = self._step.initial_state()
        # ValueError on a non-finite normalized input: the step is refused, the state kept
        # (the noise floor's too).
        p, self._h = self._step(x, self._h)
        if low is not None:
            self._noise.commit(low)
        return p

    def _per_pad_probabilities(self, log_energy: np.ndarray, valid: np.ndarray, effort: np.ndarray | None,
                               d_effort: np.ndarray, load: PadLoad | None) -> np.ndarray:
        assert self.per_pad is not None
        le = np.asarray(log_energy, dtype=np.float32)
        if not valid.all():
            # An invalid channel reads like the median valid pad (nothing local to it);
            # with none valid, like a silent pad at the training mean.
            fill = (np.median(le[valid], axis=0) if valid.any()
                    else self._step.in_mean[: self.feature_config.num_bands])
            le = np.where(valid[:, None], le, fill[None, :])
        nj = len(self.joint_names)
        eff = np.asarray(effort, np.float32) if effort is not None else np.full(nj, self._neutral_own_effort, np.float32)
        if load is None:
            ld, paired = None, None
        else:
            ld, paired = load.features()[None], np.ones(1, np.float32)
        x = self.per_pad.inputs(le[None], eff[None], np.asarray(d_effort, np.float32)[None], ld, paired)[0]
        if load is None and self.uses_load:
            x[:, self._load_slots] = self._neutral_load
        if self._h is None:
            self._h = self._step.initial_state(len(le))
        # ValueError on a non-finite normalized input: the step is refused, the state kept.
        p, self._h = self._step(x, self._h)
        return p


def _load_net(path: Path, state: Any, meta: dict, arch: dict, what: str = "") -> SlipGRUNet:
    net = SlipGRUNet(arch["input_size"], arch["hidden_size"], arch["num_layers"], arch["output_size"],
                     load_norm_floor(meta), noise_floor_rise(meta))
    try:
        net.load_state_dict(state, strict=True)
    except (KeyError, RuntimeError, TypeError, AttributeError) as exc:
        raise ModelError(f"model file {path}: {what}weights do not fit the architecture {arch} ({exc})") from exc
    for name, t in net.state_dict().items():
        if not torch.isfinite(t).all():
            raise ModelError(f"model file {path}: {what}non-finite values in {name}")
    return net


def _load_ensemble(path: Path, blob: dict, meta: dict, arch: dict) -> SlipGRUEnsemble:
    ens, states = meta.get("ensemble"), blob.get("state_dicts")
    if not isinstance(ens, dict) or ens.get("combine") != ENSEMBLE_COMBINE:
        raise ModelError(f"model file {path}: ensemble combine {ens.get('combine') if isinstance(ens, dict) else ens!r} "
                         f"is not {ENSEMBLE_COMBINE!r}")
    if not isinstance(states, list) or ens.get("members") != len(states):
        raise ModelError(f"model file {path}: the ensemble metadata says {ens.get('members')!r} members, the file "
                         f"holds {len(states) if isinstance(states, list) else 'no list of'} weights")
    members = [_load_net(path, st, meta, arch, f"ensemble member {k}: ") for k, st in enumerate(states)]
    try:
        return SlipGRUEnsemble(members)
    except ModelError as exc:
        raise ModelError(f"model file {path}: {exc}") from exc


class NumpyGRUStep:
    """One step of a :class:`SlipGRUNet` in numpy (float32): normalization, GRU layers, head, sigmoid.

    The same recurrence as ``torch.nn.GRU`` (gates r, z, n in torch's weight layout;
    tested equal to the sequence forward pass), at a fraction of torch's per-operation
    cost: ~12 small numpy operations per layer instead of torch's dispatcher, which was
    most of the detector node's compute per frame (issue 11).
    """

    def __init__(self, net: SlipGRUNet) -> None:
        def f32(t: torch.Tensor) -> np.ndarray:
            return np.ascontiguousarray(t.detach().cpu().numpy(), dtype=np.float32)

        g = net.gru
        self.hidden = int(g.hidden_size)
        self.in_mean = f32(net.in_mean)
        self.in_std = f32(net.in_std)
        # Transposed, so one step takes an input (F,) or a batch of them (C, F): x @ W.T.
        self.layers = [
            (f32(getattr(g, f"weight_ih_l{k}")).T.copy(), f32(getattr(g, f"bias_ih_l{k}")),
             f32(getattr(g, f"weight_hh_l{k}")).T.copy(), f32(getattr(g, f"bias_hh_l{k}")))
            for k in range(g.num_layers)
        ]
        self.head_w, self.head_b = f32(net.head.weight).T.copy(), f32(net.head.bias)

    def initial_state(self, batch: int | None = None) -> list[np.ndarray]:
        """Zero state: (H,) per layer, or (batch, H) for a per-pad model's pads."""
        shape = (self.hidden,) if batch is None else (batch, self.hidden)
        return [np.zeros(shape, np.float32) for _ in self.layers]

    def __call__(self, x: np.ndarray, h: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        """Probabilities and the new hidden state for input ``x`` and state ``h``: x (input_size,)
        gives (C,) (whole hand); x (C, input_size), one row per pad, gives (C,) (per pad)."""
        inp = (x - self.in_mean) / self.in_std
        if not np.isfinite(inp).all():
            # The hidden state would carry a NaN forever: refuse the step, keep the state.
            raise ValueError("GRU input is not finite after normalization; step refused, hidden state kept")
        H = self.hidden
        out = []
        for (w_ih, b_ih, w_hh, b_hh), h_k in zip(self.layers, h, strict=True):
            gi = inp @ w_ih + b_ih
            gh = h_k @ w_hh + b_hh
            rz = expit(gi[..., : 2 * H] + gh[..., : 2 * H])
            n = np.tanh(gi[..., 2 * H :] + rz[..., :H] * gh[..., 2 * H :])
            z = rz[..., H:]
            inp = n + z * (h_k - n)  # (1 - z) n + z h
            out.append(inp)
        logits = inp @ self.head_w + self.head_b
        return expit(logits).reshape(-1), out


class NumpyEnsembleStep:
    """One step of a :class:`SlipGRUEnsemble` in numpy: the members' :class:`NumpyGRUStep`
    recurrences stacked, so that each layer is one batched product for all members (the cost
    of ~1.5 single steps for 2-3 members, not N); each member keeps its own hidden state and
    a pad's probability is the mean of the members'. Equal to stepping each member alone to
    float rounding (tested)."""

    def __init__(self, net: SlipGRUEnsemble) -> None:
        steps = [NumpyGRUStep(m) for m in net.members]
        self.hidden, self.n = steps[0].hidden, len(steps)
        self.in_mean, self.in_std = steps[0].in_mean, steps[0].in_std
        # Per layer: (N, F_k, 3H), (N, 3H), (N, H, 3H), (N, 3H).
        self.layers = [tuple(np.stack([s.layers[k][i] for s in steps]) for i in range(4))
                       for k in range(len(steps[0].layers))]
        self.head_w = np.stack([s.head_w for s in steps])  # (N, H, C)
        self.head_b = np.stack([s.head_b for s in steps])  # (N, C)

    def initial_state(self, batch: int | None = None) -> list[np.ndarray]:
        """Zero state: (N, H) per layer, a row per member (whole hand only: ``batch`` must be None)."""
        if batch is not None:
            raise ValueError("an ensemble is whole-hand: it has no per-pad batch")
        return [np.zeros((self.n, self.hidden), np.float32) for _ in self.layers]

    def __call__(self, x: np.ndarray, h: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        """Mean probabilities (C,) and the new state for input ``x`` (input_size,) and state ``h``."""
        inp = (x - self.in_mean) / self.in_std
        if not np.isfinite(inp).all():
            raise ValueError("GRU input is not finite after normalization; step refused, hidden state kept")
        H = self.hidden
        out = []
        for k, ((w_ih, b_ih, w_hh, b_hh), h_k) in enumerate(zip(self.layers, h, strict=True)):
            # Layer 0: the members share the input (F,) -> (N, 3H); then each its own (N, H).
            gi = (inp @ w_ih if k == 0 else np.matmul(inp[:, None, :], w_ih)[:, 0]) + b_ih
            gh = np.matmul(h_k[:, None, :], w_hh)[:, 0] + b_hh
            rz = expit(gi[:, : 2 * H] + gh[:, : 2 * H])
            n = np.tanh(gi[:, 2 * H :] + rz[:, :H] * gh[:, 2 * H :])
            inp = n + rz[:, H:] * (h_k - n)
            out.append(inp)
        logits = np.matmul(inp[:, None, :], self.head_w)[:, 0] + self.head_b
        return expit(logits).mean(axis=0, dtype=np.float32), out


def save_model(
    path: str | Path,
    net: SlipGRUNet | SlipGRUEnsemble,
    feature_config: FeatureConfig,
    channel_names: Sequence[str],
    joint_names: Sequence[str],
    decision: DecisionConfig,
    training: dict,
    pad_load: bool = True,
    input_ranges: dict | None = None,
) -> str:
    """Write a model file (version 6 for an ensemble, 3 for a per-pad network, 5 for the energies
    over their noise floor, 4 for load-normalized energies, else 2 with ``pad_load``, else 1);
    return the sha256 of its bytes. An ensemble's ``training`` may carry ``member_training``
    (one dict per member), stored in its ``ensemble`` metadata. ``input_ranges``: what the
    training's inputs spanned (``{"noise_level": FloorRanges.to_dict()}``,
    :mod:`rsc_slip_detector.input_range`), checked by the node at run time."""
    arch = _architecture(net)
    ensemble = isinstance(net, SlipGRUEnsemble)
    training = dict(training)
    member_training = training.pop("member_training", None)
    meta = {
        "feature_config": feature_config.to_dict(),
        "channel_names": list(channel_names),
        "joint_names": list(joint_names),
        "architecture": arch,
        "decision": {
            "on_threshold": decision.on_threshold,
            "off_threshold": decision.off_threshold,
            "min_on_frames": decision.min_on_frames,
            "min_off_frames": decision.min_off_frames,
            "warmup_frames": decision.warmup_frames,
        },
        "training": training,
    }
    if pad_load or net.per_pad:
        meta["pad_load"] = {"features": list(LOAD_FEATURES), "lag": PZR_LAG}
    if net.per_pad:
        own, finger = pad_joints(channel_names, joint_names)
        meta["per_pad"] = {"features": list(PER_PAD_FEATURES), "own_joint": own, "finger_joints": finger}
    if net.load_norm_floor is not None:
        if net.per_pad or not pad_load:
            raise ModelError("load-normalized energies are for a whole-hand model with pad loads")
        meta["load_norm"] = {"floor_n": float(net.load_norm_floor),
                             "features": "log_energy - 2 log10(max(force, floor_n) / 1 N), per pad"}
    if net.noise_floor_rise is not None:
        if net.per_pad or not pad_load:
            raise ModelError("the energies over their noise floor are for a whole-hand model with pad loads")
        meta["noise_floor"] = {"rise_per_frame": float(net.noise_floor_rise),
                               "rise_per_s": float(net.noise_floor_rise) / feature_config.hop_s,
                               "features": "log_energy - min over frames s <= t since the (re)start of "
                                           "(log_energy_s + rise_per_frame (t - s))"}
    if ensemble:
        meta["ensemble"] = {"members": len(net.members), "combine": ENSEMBLE_COMBINE,
                            **({"member_training": member_training} if member_training is not None else {})}
    elif member_training is not None:
        raise ModelError("member_training is for an ensemble")
    if input_ranges is not None:
        meta["input_ranges"] = input_ranges
    _check_metadata(meta, Path(path))
    buf = io.BytesIO()

    def state(m: nn.Module) -> dict:
        return {k: v.detach().clone().contiguous() for k, v in m.state_dict().items()}

    version = (6 if ensemble else 3 if net.per_pad else 5 if net.noise_floor_rise is not None
               else 4 if net.load_norm_floor is not None else 2 if pad_load else 1)
    weights = {"state_dicts": [state(m) for m in net.members]} if ensemble else {"state_dict": state(net)}
    torch.save({"format": FORMAT, "version": version, "metadata": meta, **weights}, buf)
    data = buf.getvalue()
    try:  # the file must load the way GruSlipDetector.load reads it (plain types only)
        torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types
        raise ModelError(f"model metadata is not loadable with weights_only=True: {exc}") from exc
    if len(data) > MAX_MODEL_BYTES:
        raise ModelError(f"model would be {len(data)} bytes, more than {MAX_MODEL_BYTES}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_bytes(data)
    return hashlib.sha256(data).hexdigest()


def default_model_path() -> Path:
    """The model shipped with the package (share/rsc_slip_detector/models, else the source tree)."""
    return shipped_path("rsc_slip_detector", "models/slip_gru.pt", Path(__file__).resolve().parent.parent)


