"""Whole rosbag2/MCAP bags decoded, with either of the two readers the project uses."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from rsc_bag.types import typestore


def read_bag_rosbags(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """All messages of a bag with rosbags: topic -> [(t_ns, message)].

    Messages are decoded with the definitions stored in the bag (a bag recorded before
    a message changed stays readable), falling back to this workspace's for types the
    bag does not describe.
    """
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=typestore()) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, r.deserialize(raw, conn.msgtype)))
    return out


def read_bag_mcap(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """All messages of a bag's .mcap files with the mcap reader and its ROS 2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[int, Any]]] = {}
    for f in sorted(Path(path).glob("*.mcap")):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages():
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def committed_messages(path: str | Path) -> int:
    """Messages a bag folder holds durably, from its ``metadata.yaml`` (0 if it has none
    yet): the writer rewrites it by a rename at each commit, so it is never half-written."""
    meta = Path(path) / "metadata.yaml"
    if not meta.is_file():
        return 0
    info = yaml.safe_load(meta.read_text(encoding="utf-8") or "{}") or {}
    return int(info.get("rosbag2_bagfile_information", {}).get("message_count", 0))
