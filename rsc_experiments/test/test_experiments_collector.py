"""The trial collector's drain condition: a trial's figures are taken only once the slip
states and controller cycles of the simulator's last chunks have arrived (issue 11: beside a
CPU hog they lag the simulator's end by 100 ms and more, and a fixed grace period cut them)."""

from __future__ import annotations

from rsc_experiments.collector import GraphCollector


class _Probe:
    def create_subscription(self, *args, **kwargs):
        return None


def _collector() -> GraphCollector:
    return GraphCollector(_Probe(), timing=False)


def test_not_drained_while_a_frame_is_still_due_for_the_simulated_time():
    col = _collector()
    assert not col.drained()  # nothing yet
    col.c.bench_t += [0.001 * k for k in range(1, 2001)]  # the simulator ran to 2.0 s
    col.c.slip_t += [0.0063 + 0.0016 * k for k in range(1000)]  # frames to 1.5947 s only
    assert not col.drained()
    col.c.slip_t += [0.0063 + 0.0016 * k for k in range(1000, 1247)]  # the last one, 1.9999 s
    col.c.status_t += col.c.slip_t[:-1]  # ... but not yet its controller cycle
    assert not col.drained()
    col.c.status_t.append(col.c.slip_t[-1])
    assert col.drained()


def test_a_graph_without_controller_statuses_is_drained_by_its_slip_states():
    col = _collector()
    col.c.bench_t += [0.5, 1.0]
    col.c.slip_t += [0.0063 + 0.0016 * k for k in range(622)]  # last frame 0.9999 s
    assert col.drained()


class _Reader:
    def __init__(self, topic: str) -> None:
        self.topic_name, self.matched = topic, 0

    def get_publisher_count(self) -> int:
        return self.matched


class _GraphProbe:
    """A probe whose readers are matched one by one (``matched``) while the graph has one
    publisher on every topic but the feature one (``count_publishers``)."""

    def __init__(self) -> None:
        self.readers: list[_Reader] = []

    def create_subscription(self, _type, topic, *args, **kwargs):
        self.readers.append(_Reader(topic))
        return self.readers[-1]

    def count_publishers(self, topic: str) -> int:
        return 0 if topic == "tactile/pze/features" else 1


def test_the_ground_truth_reader_opens_only_once_every_other_reader_is_matched():
    """The bridge's first step waits for a ground-truth reader: the probe opens it only when
    each of its readers is matched to every publisher on its topic (beside a CPU hog the
    probe once missed the first 0.3 s of slip states, matched late)."""
    probe = _GraphProbe()
    col = GraphCollector(probe)
    assert "bench/state" not in [r.topic_name for r in probe.readers]
    assert not col.observing()
    for r in probe.readers:
        r.matched = 1 if r.topic_name != "slip/state" else 0
    assert not col.observing()  # the slip states' reader is not matched yet
    next(r for r in probe.readers if r.topic_name == "slip/state").matched = 1
    assert col.observing()  # the feature topic has no publisher in this graph: nothing to wait for
    col.observe_bench()
    assert [r.topic_name for r in probe.readers].count("bench/state") == 1
