"""MCAP bags in the rosbag2 layout, written crash-safe, without ROS.

Layout: a folder with ``metadata.yaml`` (rosbag2 version 9) and ``<name>_0.mcap``
(profile ``ros2``, ``ros2msg`` schemas with their nested definitions, CDR payloads,
zstd-compressed chunks), as ``ros2 bag record -s mcap`` writes it. The MCAP records are
written by the ``mcap`` library's :class:`mcap.writer.Writer`; the definitions and type
hashes come from rosbags (:func:`rsc_bag.types.typestore`).

What this module adds, and why it is not ``rosbags.rosbag2.Writer``: crash safety. The
rosbags writer (like rosbag2's own) writes ``metadata.yaml`` only when the bag is closed,
and its MCAP storage leaves a file without a footer until then: a killed recorder leaves a
bag that no reader opens. Here the data are committed chunk by chunk; each commit writes
the new chunk and a provisional MCAP footer (no summary) in one ``pwrite`` at the end of
the committed data, so at every instant the file on disk is a complete, readable MCAP file
(the mcap and rosbags readers scan it without an index). ``metadata.yaml`` is written at
the start and rewritten atomically (tmp + rename) at every commit and at the end. A clean
close writes the summary section (index, statistics). A kill loses at most the chunk in
memory.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from rsc_bag.types import typestore

_MAGIC = b"\x89MCAP0\r\n"
#: Footer record (opcode 0x02, length 20) with summary_start = 0: "no summary, scan me".
_PROVISIONAL_FOOTER = struct.pack("<BQQQI", 0x02, 20, 0, 0, 0) + _MAGIC

_QOS_SENSOR = {"history": "keep_last", "depth": 5, "reliability": "best_effort", "durability": "volatile"}
_QOS_RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}
_QOS_CLOCK = {"history": "keep_last", "depth": 10, "reliability": "best_effort", "durability": "volatile"}
_QOS_TIMES = {
    "deadline": {"sec": 0, "nsec": 0},
    "lifespan": {"sec": 0, "nsec": 0},
    "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0},
    "avoid_ros_namespace_conventions": False,
}


def qos_profile(kind: str) -> list[dict]:
    """rosbag2 (v9) offered_qos_profiles of a topic kind: "sensor", "reliable", "clock"."""
    base = {"sensor": _QOS_SENSOR, "reliable": _QOS_RELIABLE, "clock": _QOS_CLOCK}[kind]
    d = dict(base)
    d.update(_QOS_TIMES)
    return [
        {
            k: d[k]
            for k in (
                "history",
                "depth",
                "reliability",
                "durability",
                "deadline",
                "lifespan",
                "liveliness",
                "liveliness_lease_duration",
                "avoid_ros_namespace_conventions",
            )
        }
    ]


class _NoAliasDumper(yaml.SafeDumper):
    """YAML without anchors/aliases (rosbag2's metadata.yaml has none)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _dump(obj: Any) -> str:
    return yaml.dump(obj, Dumper=_NoAliasDumper, sort_keys=False)


class _CommitFile:
    """Byte sink for mcap.Writer that reaches the disk only at :meth:`commit`."""

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.pos = 0
        self.buf = bytearray()

    def write(self, data: bytes | bytearray | memoryview) -> int:
        self.buf += data
        return len(data)

    def tell(self) -> int:
        return self.pos + len(self.buf)

    def flush(self) -> None:
        """Called by ``Writer.flush()`` once a chunk is complete: commit it."""
        self.commit(provisional_footer=True)

    def commit(self, provisional_footer: bool) -> None:
        data = bytes(self.buf) + (_PROVISIONAL_FOOTER if provisional_footer else b"")
        if data:
            os.pwrite(self.fd, data, self.pos)
        self.pos += len(self.buf)
        self.buf.clear()

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class BagWriter:
    """Crash-safe rosbag2/MCAP writer.

    Parameters
    ----------
    path : Path
        Bag folder to create (must not exist, or be empty).
    topics : sequence of (topic, type, qos kind)
        Connections; type like ``"rsc_msgs/msg/PzeChunk"``, kind "sensor" / "reliable" / "clock".
    """

    def __init__(self, path: str | Path, topics: Sequence[tuple[str, str, str]]) -> None:
        self.path = Path(path)
        if self.path.exists() and any(self.path.iterdir()):
            raise ValueError(f"bag folder {self.path} exists and is not empty")
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_name = f"{self.path.name}_0.mcap"
        self.ts = typestore()
        self._file = _CommitFile(self.path / self.mcap_name)
        self.writer = Writer(self._file, chunk_size=1 << 30, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="rsc_bag")
        self.topics: dict[str, dict[str, Any]] = {}
        schemas: dict[str, int] = {}
        for topic, typename, kind in topics:
            if typename not in schemas:
                msgdef, _ = self.ts.generate_msgdef(typename, ros_version=2)
                schemas[typename] = self.writer.register_schema(typename, "ros2msg", msgdef.encode())
            qos = qos_profile(kind)
            cid = self.writer.register_channel(topic, "cdr", schemas[typename], {"offered_qos_profiles": _dump(qos)})
            self.topics[topic] = {
                "id": cid,
                "type": typename,
                "qos": qos,
                "count": 0,
                "hash": self.ts.hash_rihs01(typename),
            }
        self.t_min: int | None = None
        self.t_max = 0
        self.closed = False
        self._file.commit(provisional_footer=True)
        self._write_metadata()

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Add one serialized (CDR) message, log and publish time ``t_ns``."""
        info = self.topics.get(topic)
        if info is None:
            raise ValueError(f"topic {topic!r} was not declared; declared: {sorted(self.topics)}")
        self.writer.add_message(info["id"], log_time=t_ns, data=data, publish_time=t_ns)
        info["count"] += 1
        self.t_min = t_ns if self.t_min is None else min(self.t_min, t_ns)
        self.t_max = max(self.t_max, t_ns)

    def commit(self) -> None:
        """Close the current chunk and make it durable (file stays readable), update metadata."""
        self.writer.flush()
        self._write_metadata()

    def close(self) -> None:
        if self.closed:
            return
        self.writer.add_metadata(
            "rosbag2", {"serialized_metadata": _dump(self._metadata()["rosbag2_bagfile_information"])}
        )
        self.writer.finish()
        self._file.commit(provisional_footer=False)
        self._file.close()
        self._write_metadata()
        self.closed = True

    def _metadata(self) -> dict:
        start = self.t_min or 0
        duration = max(0, self.t_max - start)
        count = sum(i["count"] for i in self.topics.values())
        info = {
            "version": 9,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": topic,
                        "type": i["type"],
                        "serialization_format": "cdr",
                        "offered_qos_profiles": i["qos"],
                        "type_description_hash": i["hash"],
                    },
                    "message_count": i["count"],
                }
                for topic, i in self.topics.items()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.mcap_name],
            "files": [
                {
                    "path": self.mcap_name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": {"writer": "rsc_bag"},
            "ros_distro": "jazzy",
        }
        return {"rosbag2_bagfile_information": info}

    def _write_metadata(self) -> None:
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(_dump(self._metadata()), encoding="utf-8")
        tmp.replace(self.path / "metadata.yaml")
