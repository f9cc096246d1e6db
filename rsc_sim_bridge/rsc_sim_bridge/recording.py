"""MCAP bags in the rosbag2 layout, written crash-safe, without ROS.

Layout: a folder with ``metadata.yaml`` (rosbag2 version 9) and ``<name>_0.mcap``
(profile ``ros2``, ``ros2msg`` schemas with their nested definitions, CDR payloads,
zstd-compressed chunks), as ``ros2 bag record -s mcap`` writes it.

Crash safety: the data are committed chunk by chunk; each commit writes the new chunk
and a provisional MCAP footer (no summary) in one ``pwrite`` at the end of the committed
data, so at every instant the file on disk is a complete, readable MCAP file (the mcap
and rosbags readers scan it without an index). ``metadata.yaml`` is written at the start
and rewritten atomically (tmp + rename) at every commit and at the end. A clean close
writes the summary section (index, statistics). A kill loses at most the chunk in
memory.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterable, Sequence
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rsc_description.hand import default_hand
from rsc_description.paths import shipped_path
from rsc_sim_bridge import messages as M

if TYPE_CHECKING:  # an annotation only: the recorder needs no physics (pybullet)
    from rsc_sim_bridge.sim import StepOutput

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


def rsc_msgs_dir() -> Path:
    """Folder of the rsc_msgs .msg files (installed share folder, else the source tree)."""
    p = shipped_path("rsc_msgs", "msg", Path(__file__).resolve().parents[2] / "rsc_msgs")
    if p.is_dir():
        return p
    raise FileNotFoundError("rsc_msgs message definitions not found (ament index or source tree)")


@lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags typestore: ROS 2 Jazzy types plus every rsc_msgs message."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for f in sorted(rsc_msgs_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(encoding="utf-8"), f"rsc_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


class _NoAliasDumper(yaml.SafeDumper):
    """YAML without anchors/aliases (rosbag2's metadata.yaml has none)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _dump(obj: Any) -> str:
    return yaml.dump(obj, Dumper=_NoAliasDumper, sort_keys=False)


class RosbagsTypes:
    """Message back-end of :mod:`rsc_sim_bridge.messages` on rosbags dataclasses."""

    def __init__(self) -> None:
        self.ts = typestore()
        self._cache: dict[str, Any] = {}

    def __call__(self, typename: str) -> Any:
        t = self._cache.get(typename)
        if t is None:
            t = self._cache[typename] = self.ts.types[typename]
        return t

    @staticmethod
    def f64(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    @staticmethod
    def f32(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float32)

    def serialize(self, msg: Any, typename: str) -> bytes:
        return bytes(self.ts.serialize_cdr(msg, typename))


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
        self.writer.start(profile="ros2", library="rsc_sim_bridge")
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
            "custom_data": {"writer": "rsc_sim_bridge"},
            "ros_distro": "jazzy",
        }
        return {"rosbag2_bagfile_information": info}

    def _write_metadata(self) -> None:
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(_dump(self._metadata()), encoding="utf-8")
        tmp.replace(self.path / "metadata.yaml")


class SimRecorder:
    """Records a :class:`~rsc_sim_bridge.sim.Simulation` run, topic by topic.

    Parameters
    ----------
    path : Path
        Bag folder.
    scenario : str
    seed : int
    topics : iterable of str, optional
        Subset of :data:`rsc_sim_bridge.messages.TOPICS` names (default: all).
    every : dict topic -> int, optional
        Record one step out of ``n`` for that topic (default 1: every step; PzR frames
        are recorded whenever one is produced).
    commit_period : float
        [s] of simulated time per chunk.
    """

    def __init__(
        self,
        path: str | Path,
        scenario: str,
        seed: int,
        topics: Iterable[str] | None = None,
        every: dict[str, int] | None = None,
        commit_period: float = 0.25,
    ) -> None:
        names = [t for t, _, _ in M.TOPICS]
        chosen = list(topics) if topics is not None else names
        bad = [t for t in chosen if t not in names]
        if bad:
            raise ValueError(f"unknown topics {bad}; recordable: {names}")
        self.bag = BagWriter(path, [x for x in M.TOPICS if x[0] in chosen])
        self.T = RosbagsTypes()
        self.scenario, self.seed = scenario, int(seed)
        self.every = {t: max(1, int((every or {}).get(t, 1))) for t in chosen}
        self.hand = default_hand()
        self.commit_period = float(commit_period)
        self._next_commit = self.commit_period

    def record(self, out: StepOutput) -> None:
        T, bag, k = self.T, self.bag, out.step
        t_ns = round(out.t * 1e9)
        for topic in self.every:
            if topic == "/tactile/pzr/frames":
                if out.pzr is None:
                    continue
                msg = M.pzr_frame(T, out, self.hand)
            elif k % self.every[topic]:
                continue
            elif topic == "/clock":
                msg = M.clock(T, out)
            elif topic == "/joint_states":
                msg = M.joint_state(T, out)
            elif topic == "/tactile/pze/raw":
                msg = M.pze_chunk(T, out)
            elif topic == "/bench/state":
                msg = M.bench_state(T, out, self.scenario, self.seed)
            else:
                msg = M.torque_command(T, out.t, out.tau_base, "upstream")
            bag.write(topic, t_ns, T.serialize(msg, bag.topics[topic]["type"]))
        if out.t >= self._next_commit:
            bag.commit()
            self._next_commit += self.commit_period

    def close(self) -> None:
        self.bag.close()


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
