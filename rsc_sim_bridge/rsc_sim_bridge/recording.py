"""Recording a simulator run into a crash-safe rosbag2/MCAP bag (the writer is
:class:`rsc_bag.writer.BagWriter`; this module turns simulator steps into messages)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from rsc_bag.types import RosbagsTypes
from rsc_bag.writer import BagWriter

from rsc_description.hand import default_hand
from rsc_sim_bridge import messages as M

if TYPE_CHECKING:  # an annotation only: recording needs no physics (pybullet)
    from rsc_sim_bridge.sim import StepOutput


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
