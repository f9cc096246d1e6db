"""Checks of incoming message content, one reason per defect (ROS-free).

Every node validates each message once, at the top of its callback, with these helpers.
Each check returns None when the value is acceptable, else a :class:`Reason`: a ``str``
that names the field, what was expected and the value received (in the manner of
pytransform3d's ``check_matrix``), and carries the field name in ``.field`` so a node can
count and throttle its warnings per field::

    why = check_stamp(msg.header.stamp) or check_size(msg.data, "data", n * c)
    if why:
        warn(f"bad_{why.field}", f"PzE chunk dropped: {why}")
        return

They never raise on a wire value (any int of the field's width, NaN, inf, 1e300, empty or
oversized arrays, any string). The stamp policy of one stream is :class:`StampOrder`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence, Sized
from typing import Any

import numpy as np

from rsc_common.conversions import INT32_MAX, NSEC_PER_SEC, UINT32_MAX

#: [s] Far-future bound of accepted stamps: one day before the int32 seconds of
#: builtin_interfaces/Time run out (2038-01-18), so that a stamp derived from an
#: accepted one (a frame's newest sample, a slip onset) is still representable.
MAX_STAMP_SEC = INT32_MAX - 86_400

#: [s] A stamp this much before the newest accepted one of its stream starts the stream
#: again (a simulator or driver restart); a smaller step back is a duplicated or
#: reordered message, refused.
DEFAULT_RESTART_AFTER = 1.0

#: [rad] Joint positions may leave the hand's limits by this much (the simulator's soft
#: limits overshoot by ~1e-3 rad under contact); beyond, the joint state is refused.
JOINT_LIMIT_MARGIN = 0.1


class Reason(str):
    """Why a value was refused (the text), and which field (``.field``)."""

    field: str

    def __new__(cls, field: str, text: str) -> Reason:
        obj = super().__new__(cls, text)
        obj.field = field
        return obj


def invalid(field: str, expected: str, value: Any) -> Reason:
    """``"<field> = <value>: expected <expected>"`` (values shortened to 80 characters)."""
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return Reason(field, f"{field} = {text}: expected {expected}")


def first_problem(*reasons: Reason | None) -> Reason | None:
    """The first reason that is not None (checks that do not depend on each other)."""
    for r in reasons:
        if r is not None:
            return r
    return None


# -- stamps -------------------------------------------------------------------------------
def check_stamp(stamp: Any, field: str = "header.stamp", allow_zero: bool = False,
                max_sec: float = MAX_STAMP_SEC) -> Reason | None:
    """A ``builtin_interfaces/Time`` (anything with ``sec`` and ``nanosec``) a sensor could give.

    Refused: ``nanosec`` >= 10^9, a negative time, zero (an unset header, unless
    ``allow_zero``), a time after ``max_sec`` (default :data:`MAX_STAMP_SEC`).
    """
    sec, nsec = int(stamp.sec), int(stamp.nanosec)
    if not 0 <= nsec < NSEC_PER_SEC:
        return invalid(f"{field}.nanosec", "0 <= nanosec < 10^9", nsec)
    if sec < 0:
        return invalid(f"{field}.sec", "a time >= 0 s", sec)
    if sec == 0 and nsec == 0 and not allow_zero:
        return Reason(field, f"{field} is zero: expected the sensor time (an unset header?)")
    if sec + nsec * 1e-9 > max_sec:
        return invalid(f"{field}.sec", f"a time before the far-future bound {max_sec:.0f} s", sec)
    return None


class StampOrder:
    """The stamp policy of one stream: valid stamps, strictly increasing, restarts allowed.

    :meth:`check` says whether a stamp may be accepted (without changing anything); the
    caller calls :meth:`accept` once the whole message passed its checks, so a message
    dropped for another reason does not move the stream on.

    Parameters
    ----------
    field : str
        Name used in reasons ("header.stamp").
    restart_after : float
        [s] a stamp more than this before the newest accepted one restarts the stream
        (accepted; :attr:`restarted` says so until the next :meth:`check`); a stamp at or
        before the newest one by less is a duplicate or reordered message (refused).
    allow_zero_first : bool
        Accept a zero stamp as the first of the stream (sim time starts at 0: the first
        PzE chunk holds sample 0 at t = 0). Elsewhere zero means an unset header.
    max_sec : float
        [s] far-future bound (:data:`MAX_STAMP_SEC`).
    """

    def __init__(self, field: str = "header.stamp", restart_after: float = DEFAULT_RESTART_AFTER,
                 allow_zero_first: bool = False, max_sec: float = MAX_STAMP_SEC) -> None:
        self.field = field
        self.restart_after = float(restart_after)
        self.allow_zero_first = allow_zero_first
        self.max_sec = max_sec
        self.last_ns: int | None = None
        self.restarts = 0
        self.restarted: Reason | None = None

    def reset(self) -> None:
        """Forget the newest stamp (the next valid one starts the stream)."""
        self.last_ns = None

    def check(self, stamp: Any) -> Reason | None:
        """None if ``stamp`` may be accepted (then :attr:`restarted` tells a restart), else why not."""
        self.restarted = None
        why = check_stamp(stamp, self.field, allow_zero=self.allow_zero_first and self.last_ns is None,
                          max_sec=self.max_sec)
        if why is not None:
            return why
        ns = int(stamp.sec) * NSEC_PER_SEC + int(stamp.nanosec)
        if self.last_ns is not None and ns <= self.last_ns:
            back = (self.last_ns - ns) * 1e-9
            if back <= self.restart_after:
                what = "a duplicate of" if ns == self.last_ns else f"{back:.9f} s before"
                return Reason(self.field, f"{self.field} {_fmt_ns(ns)} s is {what} the newest accepted one "
                                          f"({_fmt_ns(self.last_ns)} s): expected a later stamp")
            self.restarted = Reason(self.field, f"{self.field} went back {back:.3f} s, from {_fmt_ns(self.last_ns)} "
                                                f"to {_fmt_ns(ns)} s (more than {self.restart_after} s): stream restarted")
        return None

    def accept(self, stamp: Any) -> None:
        """Make ``stamp`` (checked) the newest of the stream."""
        if self.restarted is not None:
            self.restarts += 1
        self.last_ns = int(stamp.sec) * NSEC_PER_SEC + int(stamp.nanosec)


def _fmt_ns(ns: int) -> str:
    return f"{ns // NSEC_PER_SEC}.{ns % NSEC_PER_SEC:09d}"


# -- numbers and arrays -----------------------------------------------------------------
def check_finite(values: Any, field: str) -> Reason | None:
    """Every element finite (a scalar or an array of any shape)."""
    arr = np.asarray(values, dtype=float)
    if arr.size and not np.isfinite(arr).all():
        flat = arr.reshape(-1)
        i = int(np.flatnonzero(~np.isfinite(flat))[0])
        n = int((~np.isfinite(flat)).sum())
        where = f"{field}[{i}]" if arr.ndim else field
        return Reason(field, f"{where} = {float(flat[i])!r}: expected finite values ({n} non-finite in {field})")
    return None


def check_range(values: Any, field: str, low: Any, high: Any, names: Sequence[str] | None = None,
                unit: str = "") -> Reason | None:
    """Every element finite and within [low, high] (scalars or arrays broadcast to ``values``).

    ``names`` name the elements in the reason (e.g. joint names), else their index.
    """
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size and np.ndim(low) == 0 and np.ndim(high) == 0:
        # Fast path (every message of a 1 kHz stream comes here): min and max carry a
        # NaN if there is one; only a refusal needs the element-wise search below.
        mn, mx = float(arr.min()), float(arr.max())
        if math.isfinite(mn) and math.isfinite(mx) and low <= mn and mx <= high:
            return None
    elif arr.size and np.shape(low) == arr.shape and np.shape(high) == arr.shape:
        # Fast path for per-element limits (joint limits): a NaN compares False.
        with np.errstate(invalid="ignore"):
            if bool(((arr >= low) & (arr <= high)).all()):
                return None
    lo = np.broadcast_to(np.asarray(low, dtype=float).reshape(-1) if np.ndim(low) else low, arr.shape)
    hi = np.broadcast_to(np.asarray(high, dtype=float).reshape(-1) if np.ndim(high) else high, arr.shape)
    with np.errstate(invalid="ignore"):
        bad = ~(np.isfinite(arr) & (arr >= lo) & (arr <= hi))
    if not bad.any():
        return None
    i = int(np.flatnonzero(bad)[0])
    label = f"{field}[{names[i]!r}]" if names is not None and i < len(names) else f"{field}[{i}]"
    u = f" {unit}" if unit else ""
    return Reason(field, f"{label} = {float(arr[i])!r}{u}: expected a value in [{lo[i]:.6g}, {hi[i]:.6g}]{u}")


def check_int(value: int, field: str, low: int, high: int) -> Reason | None:
    """An integer field within [low, high] (e.g. an index that must fit int64)."""
    if not low <= int(value) <= high:
        return invalid(field, f"an integer in [{low}, {high}]", int(value))
    return None


def check_size(values: Sized, field: str, expected: int, what: str = "") -> Reason | None:
    """``len(values) == expected``; ``what`` says where the expectation comes from."""
    n = len(values)
    if n != expected:
        why = f" ({what})" if what else ""
        return Reason(field, f"len({field}) = {n}: expected {expected}{why}")
    return None


def check_choice(value: Any, field: str, choices: Iterable[Any]) -> Reason | None:
    """``value`` is one of ``choices``."""
    allowed = list(choices)
    if value not in allowed:
        return invalid(field, f"one of {allowed}", value)
    return None


# -- names ------------------------------------------------------------------------------
def check_names(names: Sequence[str], field: str, configured: Sequence[str] | None = None,
                allow_extra: bool = False, require_all: bool = True) -> Reason | None:
    """Names of a message's elements against the configured ones.

    Refused: a duplicated name; a name not in ``configured`` (unless ``allow_extra``: a
    robot's joint_states carries joints this node does not use); a configured name
    missing (if ``require_all``).
    """
    seen: set[str] = set()
    for n in names:
        if n in seen:
            return Reason(field, f"{field} has {n!r} twice: expected each name once")
        seen.add(n)
    if configured is None:
        return None
    conf = set(configured)
    if not allow_extra:
        unknown = [n for n in names if n not in conf]
        if unknown:
            return Reason(field, f"{field} has unknown name {unknown[0]!r}: expected names of {list(configured)}")
    if require_all:
        missing = [n for n in configured if n not in seen]
        if missing:
            return Reason(field, f"{field} lacks {missing[:4]}{'...' if len(missing) > 4 else ''}: "
                                 f"expected all of {len(conf)} configured names")
    return None


class NameMap:
    """Index of the configured names in a message's name list (cached per name tuple).

    ``index(names)`` gives (idx, None), ``values[idx]`` being in configured order, or
    (None, reason) after :func:`check_names` (duplicates, unknown unless ``allow_extra``,
    missing).
    """

    def __init__(self, configured: Sequence[str], field: str, allow_extra: bool = False) -> None:
        self.configured = tuple(configured)
        self.field = field
        self.allow_extra = allow_extra
        self._cache: dict[tuple[str, ...], tuple[np.ndarray | None, Reason | None]] = {}

    def index(self, names: Sequence[str]) -> tuple[np.ndarray | None, Reason | None]:
        key = tuple(names)
        hit = self._cache.get(key)
        if hit is None:
            why = check_names(key, self.field, self.configured, allow_extra=self.allow_extra)
            if why is not None:
                hit = (None, why)
            else:
                pos = {n: i for i, n in enumerate(key)}
                hit = (np.array([pos[n] for n in self.configured], dtype=np.intp), None)
            if len(self._cache) < 64:  # a fuzzer must not grow it without bound
                self._cache[key] = hit
        return hit


class JointStateCheck:
    """A ``sensor_msgs/JointState``'s content for a node that uses some of its fields.

    Parameters
    ----------
    joint_names : sequence of str
        The joints the node needs, in its own order (extra joints in a message are
        allowed and ignored; duplicated or missing ones refused).
    position_limits : (lower, upper) arrays in ``joint_names`` order, optional
        [rad] Positions must lie within them, widened by ``margin``.
    margin : float
        [rad] :data:`JOINT_LIMIT_MARGIN` by default.
    effort_bound : array in ``joint_names`` order, optional
        [N m] |effort| must not exceed it (else only finite).
    need : tuple of "position", "velocity", "effort"
        Fields that must be present (one value per name); the others may be empty, and
        are checked (finite) when present.
    """

    FIELDS = ("position", "velocity", "effort")

    def __init__(self, joint_names: Sequence[str], position_limits: tuple[Any, Any] | None = None,
                 margin: float = JOINT_LIMIT_MARGIN, effort_bound: Any = None,
                 need: Sequence[str] = ("position",)) -> None:
        self.joint_names = tuple(joint_names)
        self.names = NameMap(self.joint_names, "name", allow_extra=True)
        self.lower = self.upper = None
        if position_limits is not None:
            self.lower = np.asarray(position_limits[0], dtype=float) - margin
            self.upper = np.asarray(position_limits[1], dtype=float) + margin
        self.effort_bound = None if effort_bound is None else np.asarray(effort_bound, dtype=float)
        self.need = tuple(need)

    def check(self, names: Sequence[str], position: Sequence[float] = (), velocity: Sequence[float] = (),
              effort: Sequence[float] = ()) -> tuple[dict[str, np.ndarray] | None, Reason | None]:
        """({field: values in joint_names order} for the fields present, None) or (None, why)."""
        idx, why = self.names.index(names)
        if why is not None:
            return None, why
        out: dict[str, np.ndarray] = {}
        for field, values in zip(self.FIELDS, (position, velocity, effort), strict=True):
            if len(values) == 0 and field not in self.need:
                continue
            if (why := check_size(values, field, len(names), "one per name")) is not None:
                return None, why
            v = np.asarray(values, dtype=float)[idx]
            if field == "position" and self.lower is not None:
                why = check_range(v, field, self.lower, self.upper, self.joint_names, "rad")
            elif field == "effort" and self.effort_bound is not None:
                why = check_range(v, field, -self.effort_bound, self.effort_bound, self.joint_names, "N m")
            else:
                why = check_finite(v, field)
            if why is not None:
                return None, why
            out[field] = v
        return out, None


def joint_position_limits(limits: Mapping[str, Sequence[float]], joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) [rad] in ``joint_names`` order from ``{name: (lower, upper, ...)}``
    (``rsc_description.hand.HandSpec.joint_limits()``)."""
    lo = np.array([float(limits[n][0]) for n in joint_names])
    hi = np.array([float(limits[n][1]) for n in joint_names])
    return lo, hi


__all__ = [
    "DEFAULT_RESTART_AFTER", "JOINT_LIMIT_MARGIN", "MAX_STAMP_SEC", "UINT32_MAX", "JointStateCheck", "NameMap",
    "Reason", "StampOrder", "check_choice", "check_finite", "check_int", "check_names", "check_range",
    "check_size", "check_stamp", "first_problem", "invalid", "joint_position_limits",
]
