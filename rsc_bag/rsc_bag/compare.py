"""Two bags compared message by message, log times aside (ROS-free).

What "two lockstep runs give identical bags" means, checked field by field: each topic holds
the same messages in the same order, with the same values, bit for bit (floats compared
exactly). Fields that measure the wall clock by definition (``compute_time_ms``,
``qp_solve_time_ms``) are masked; a caller names the topics whose content is wall-clock
by design (diagnostics) to leave out, and may select the messages compared (e.g. without
the commands a controller issues on its steady-clock liveness path).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsc_bag.reader import read_bag_rosbags

#: Fields that hold a wall-clock measurement, whatever the message.
WALL_CLOCK_FIELDS = frozenset({"compute_time_ms", "qp_solve_time_ms"})


def plain(msg: Any, masked: frozenset[str] = WALL_CLOCK_FIELDS) -> Any:
    """A decoded message as nested dicts / lists / scalars, without the ``masked`` fields."""
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is not None:
        return {k: plain(getattr(msg, k), masked) for k in fields if k not in masked and k != "__msgtype__"}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [plain(x, masked) for x in msg]
    return msg


def difference(a: Any, b: Any, path: str = "") -> str | None:
    """Where two plain messages differ first (``.field[i]: a vs b``), None if equal."""
    if type(a) is not type(b):
        return f"{path}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        for k in a:
            d = difference(a[k], b.get(k), f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} vs {len(b)} elements"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} vs {b!r}"


@dataclass
class TopicDifference:
    topic: str
    count_a: int
    count_b: int
    index: int | None  # first message that differs (None: all compared messages are equal)
    where: str  # the field and both values, or why the counts differ

    def __str__(self) -> str:
        at = f"message {self.index}: {self.where}" if self.index is not None else self.where
        return f"{self.topic} ({self.count_a} vs {self.count_b} messages): {at}"


Selection = Callable[[dict[str, list[dict]]], dict[str, list[dict]]]


def topic_messages(bag: str | Path, skip: Iterable[str] = (), select: Selection | None = None) -> dict[str, list[dict]]:
    """topic -> its messages as plain dicts (log times dropped), without the ``skip`` topics,
    passed through ``select`` (which may drop messages, e.g. by a field of another topic)."""
    skipped = set(skip)
    out = {topic: [plain(m) for _, m in msgs] for topic, msgs in read_bag_rosbags(bag).items() if topic not in skipped}
    return select(out) if select is not None else out


def compare_bags(a: str | Path, b: str | Path, skip: Iterable[str] = (),
                 select: Selection | None = None) -> list[TopicDifference]:
    """Every topic on which two bags differ (empty: identical, log times and masks aside)."""
    ma, mb = topic_messages(a, skip, select), topic_messages(b, skip, select)
    out = []
    for topic in sorted(set(ma) | set(mb)):
        x, y = ma.get(topic, []), mb.get(topic, [])
        first = next(((i, d) for i, (u, v) in enumerate(zip(x, y, strict=False)) if (d := difference(u, v))), None)
        if first is not None:
            out.append(TopicDifference(topic, len(x), len(y), first[0], first[1]))
        elif len(x) != len(y):
            out.append(TopicDifference(topic, len(x), len(y), None, "one bag has more messages, the common ones are equal"))
    return out


def without_repeats(rows: list[dict]) -> list[dict]:
    """Consecutive equal messages kept once (a parked publisher repeating its newest)."""
    return [r for i, r in enumerate(rows) if i == 0 or r != rows[i - 1]]
