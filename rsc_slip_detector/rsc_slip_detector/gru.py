"""The history-aware GRU slip detector and its model file (trained with torch, stepped in numpy).

Input of one step (one feature frame), in this order:
``log_energy`` (C x B, row-major) | joint effort (J) [N m] | effort change since the
previous frame (J) [N m] | (version 2 models) the pad loads, C x 3 row-major
(:data:`rsc_sensing.pad_load.LOAD_FEATURES`: log(1 + normal force / 1 N),
asinh(force rate / 10 N/s), recent contact) and 1 if a PzR frame was paired (else 0, the
loads then read their training mean); all normalized with the training mean and
standard deviation.
Output: C logits (per-pad slip). The hidden state is kept between steps; one frame is
processed at a time, causally.

Model file (``torch.save`` of a plain dict, loaded with ``weights_only=True``)::

    {"format": "rsc-slip-gru", "version": 2,
     "metadata": {"feature_config": {...}, "channel_names": [...], "joint_names": [...],
                  "pad_load": {"features": [...], "lag": PZR_LAG} (version 2; absent in 1),
                  "architecture": {"input_size", "hidden_size", "num_layers", "output_size"},
                  "decision": {...}, "training": {...}},
     "state_dict": {...}}
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Sequence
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
VERSION = 2
#: Versions this code loads: 1 (PzE + efforts), 2 (+ pad loads).
VERSIONS = (1, 2)
MAX_MODEL_BYTES = 1_000_000


class ModelError(ValueError):
    """A model file is missing, unreadable, or does not match what is expected."""


def input_size(num_channels: int, num_bands: int, num_joints: int, pad_load: bool = False) -> int:
    extra = num_channels * len(LOAD_FEATURES) + 1 if pad_load else 0
    return num_channels * num_bands + 2 * num_joints + extra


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

    def __init__(self, input_size: int, hidden_size: int, num_layers: int, output_size: int) -> None:
        super().__init__()
        self.register_buffer("in_mean", torch.zeros(input_size))
        self.register_buffer("in_std", torch.ones(input_size))
        self.gru = nn.GRU(input_size, hidden_size, num_layers=num_layers, batch_first=True)
        self.head = nn.Linear(hidden_size, output_size)

    def forward(self, x: torch.Tensor, h: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (batch, time, input_size) -> logits (batch, time, C), hidden (layers, batch, H)."""
        z = (x - self.in_mean) / self.in_std
        y, h = self.gru(z, h)
        return self.head(y), h


def assemble_inputs(
    log_energy: np.ndarray,
    effort: np.ndarray,
    d_effort: np.ndarray,
    load: np.ndarray | None = None,
    load_valid: np.ndarray | None = None,
) -> np.ndarray:
    """Stack the inputs of a sequence: (T, C, B), (T, J), (T, J)[, (T, C, 3), (T,)] -> (T, input_size) float32."""
    le = np.asarray(log_energy, dtype=np.float32)
    parts = [le.reshape(le.shape[0], -1), np.asarray(effort, np.float32), np.asarray(d_effort, np.float32)]
    if load is not None:
        ld = np.asarray(load, dtype=np.float32)
        parts += [ld.reshape(ld.shape[0], -1), np.asarray(load_valid, np.float32).reshape(-1, 1)]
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
    pad_load = meta.get("pad_load") is not None
    if pad_load and list(meta["pad_load"].get("features", [])) != list(LOAD_FEATURES):
        raise ModelError(
            f"model file {path}: pad-load features {meta['pad_load'].get('features')} differ from {list(LOAD_FEATURES)}"
        )
    expect_in = input_size(fcfg.num_channels, fcfg.num_bands, len(joints), pad_load)
    if arch["input_size"] != expect_in or arch["output_size"] != fcfg.num_channels:
        loads = f" + {fcfg.num_channels} x {len(LOAD_FEATURES)} pad loads + 1" if pad_load else ""
        raise ModelError(
            f"model file {path}: architecture {arch} does not match the feature layout "
            f"(input {expect_in} = {fcfg.num_channels} ch x {fcfg.num_bands} bands + 2 x {len(joints)} joints"
            f"{loads}, output {fcfg.num_channels})"
        )
    return fcfg, arch, dec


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
        super().__init__(fcfg, decision or dec, metadata["channel_names"], metadata["joint_names"])
        torch.set_num_threads(1)
        self.net = net.eval()
        self.metadata = metadata
        self.uses_load = metadata.get("pad_load") is not None
        # Effort fed when no joint state is known: the training mean (normalizes to 0).
        n_le = fcfg.num_channels * fcfg.num_bands
        self._neutral_effort = net.in_mean[n_le : n_le + len(self.joint_names)].numpy().astype(np.float32)
        # Pad loads fed when no PzR frame is paired: their training mean, and "not paired".
        self._load_at = n_le + 2 * len(self.joint_names)
        self._neutral_load = net.in_mean[self._load_at :].numpy().astype(np.float32)
        if self.uses_load:
            self._neutral_load[-1] = 0.0
        self._step = NumpyGRUStep(net)
        self._x = np.zeros(net.gru.input_size, np.float32)
        self._in_mean = self._step.in_mean
        self._h: list[np.ndarray] | None = None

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
        net = SlipGRUNet(arch["input_size"], arch["hidden_size"], arch["num_layers"], arch["output_size"])
        try:
            net.load_state_dict(blob["state_dict"], strict=True)
        except (KeyError, RuntimeError, TypeError) as exc:
            raise ModelError(f"model file {path}: weights do not fit the architecture {arch} ({exc})") from exc
        for name, t in net.state_dict().items():
            if not torch.isfinite(t).all():
                raise ModelError(f"model file {path}: non-finite values in {name}")
        det = cls(net, meta, decision)
        det.path = path
        return det

    def _reset_model(self) -> None:
        self._h = None

    def _probabilities(
        self,
        log_energy: np.ndarray,
        valid: np.ndarray,
        effort: np.ndarray | None,
        d_effort: np.ndarray,
        load: PadLoad | None,
    ) -> np.ndarray:
        fcfg = self.feature_config
        n_le = fcfg.num_channels * fcfg.num_bands
        x = self._x
        le = np.asarray(log_energy, dtype=np.float32).reshape(-1)
        # An invalid channel is fed its training mean (normalized 0), like a silent average pad.
        if not valid.all():
            le = np.where(np.repeat(~valid, fcfg.num_bands), self._in_mean[:n_le], le)
        x[:n_le] = le
        nj = len(self.joint_names)
        x[n_le : n_le + nj] = effort if effort is not None else self._neutral_effort
        x[n_le + nj : self._load_at] = d_effort
        if self.uses_load:
            if load is None:
                x[self._load_at :] = self._neutral_load
            else:
                x[self._load_at : -1] = load.features().reshape(-1)
                x[-1] = 1.0
        if self._h is None:
            self._h = self._step.initial_state()
        # ValueError on a non-finite normalized input: the step is refused, the state kept.
        p, self._h = self._step(x, self._h)
        return p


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
        self.layers = [
            (f32(getattr(g, f"weight_ih_l{k}")), f32(getattr(g, f"bias_ih_l{k}")),
             f32(getattr(g, f"weight_hh_l{k}")), f32(getattr(g, f"bias_hh_l{k}")))
            for k in range(g.num_layers)
        ]
        self.head_w, self.head_b = f32(net.head.weight), f32(net.head.bias)

    def initial_state(self) -> list[np.ndarray]:
        return [np.zeros(self.hidden, np.float32) for _ in self.layers]

    def __call__(self, x: np.ndarray, h: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
        """Probabilities (C,) and the new hidden state for input ``x`` (input_size,) and state ``h``."""
        inp = (x - self.in_mean) / self.in_std
        if not np.isfinite(inp).all():
            # The hidden state would carry a NaN forever: refuse the step, keep the state.
            raise ValueError("GRU input is not finite after normalization; step refused, hidden state kept")
        H = self.hidden
        out = []
        for (w_ih, b_ih, w_hh, b_hh), h_k in zip(self.layers, h, strict=True):
            gi = w_ih @ inp + b_ih
            gh = w_hh @ h_k + b_hh
            rz = gi[: 2 * H] + gh[: 2 * H]
            rz = expit(rz)
            n = np.tanh(gi[2 * H :] + rz[:H] * gh[2 * H :])
            z = rz[H:]
            inp = n + z * (h_k - n)  # (1 - z) n + z h
            out.append(inp)
        logits = self.head_w @ inp + self.head_b
        return expit(logits), out


def save_model(
    path: str | Path,
    net: SlipGRUNet,
    feature_config: FeatureConfig,
    channel_names: Sequence[str],
    joint_names: Sequence[str],
    decision: DecisionConfig,
    training: dict,
    pad_load: bool = True,
) -> str:
    """Write a model file (version 2 with ``pad_load``, else 1); return the sha256 of its bytes."""
    arch = {
        "input_size": net.gru.input_size,
        "hidden_size": net.gru.hidden_size,
        "num_layers": net.gru.num_layers,
        "output_size": net.head.out_features,
    }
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
    if pad_load:
        meta["pad_load"] = {"features": list(LOAD_FEATURES), "lag": PZR_LAG}
    _check_metadata(meta, Path(path))
    buf = io.BytesIO()
    state = {k: v.detach().clone().contiguous() for k, v in net.state_dict().items()}
    torch.save({"format": FORMAT, "version": VERSION if pad_load else 1, "metadata": meta, "state_dict": state}, buf)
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


