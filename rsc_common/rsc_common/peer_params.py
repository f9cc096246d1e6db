"""Read named parameters of the nodes that publish a topic (what their messages do not carry).

A subscriber sometimes depends on how its publisher was configured in ways the messages
do not say: the slip detector's model was trained on features made with one band-pass and
with or without the mains notches, and a ``PzeFeatures`` frame carries its layout (window,
hop, bands) but not those. :class:`PublisherParameters` asks each node that publishes the
topic for such parameters over its standard ``get_parameters`` service, once per publisher
(again if it goes away and comes back), and hands the answer to ``on_values``.

It is polled (:meth:`poll`, from a timer of the node's): no done-callbacks, which a custom
executor may run late, and no waiting in a callback. A publisher without a parameter
service (a bag player, a test probe) is asked until ``give_up_after`` polls and then left
alone; parameters it does not have are absent from ``values``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python


class PublisherParameters:
    """Fetch ``names`` from every publisher of ``topic`` (a resolved name) once.

    ``on_values(node_fqn, values)``: called once per publisher with the parameters it has
    (``{}`` if it has none of them)."""

    def __init__(self, node: Node, topic: str, names: Sequence[str],
                 on_values: Callable[[str, dict[str, Any]], None], give_up_after: int = 10,
                 on_gone: Callable[[str], None] | None = None) -> None:
        self.node, self.topic, self.names = node, topic, list(names)
        self.on_values = on_values
        self.on_gone = on_gone  # called with a publisher's fqn once it no longer publishes
        self.give_up_after = give_up_after
        self._clients: dict[str, Any] = {}
        self._pending: dict[str, list[Any]] = {}  # fqn -> a future per name
        self._tries: dict[str, int] = {}
        self.done: dict[str, dict[str, Any] | None] = {}  # fqn -> values (None: no parameter service)

    def _publishers(self) -> set[str]:
        own = self.node.get_fully_qualified_name()
        out = set()
        for info in self.node.get_publishers_info_by_topic(self.topic):
            ns = info.node_namespace.rstrip("/")
            fqn = f"{ns}/{info.node_name}"
            if fqn != own:
                out.add(fqn)
        return out

    def poll(self) -> None:
        """Collect answers, forget publishers that left, ask new ones."""
        for fqn, futs in list(self._pending.items()):
            if all(f.done() for f in futs):
                del self._pending[fqn]
                values = {}
                for name, fut in zip(self.names, futs, strict=True):
                    res = fut.result()
                    if res is not None and len(res.values) == 1:
                        py = parameter_value_to_python(res.values[0])
                        if py is not None:
                            values[name] = py
                self.done[fqn] = values
                self.on_values(fqn, values)
        live = self._publishers()
        for fqn in [f for f in self.done if f not in live]:
            del self.done[fqn]  # gone: asked again if it comes back (a restart may change it)
            self._tries.pop(fqn, None)
            if self.on_gone is not None:
                self.on_gone(fqn)
        for fqn in sorted(live - set(self.done) - set(self._pending)):
            client = self._clients.get(fqn)
            if client is None:
                client = self._clients[fqn] = self.node.create_client(GetParameters, f"{fqn}/get_parameters")
            if not client.service_is_ready():
                self._tries[fqn] = self._tries.get(fqn, 0) + 1
                if self._tries[fqn] >= self.give_up_after:
                    self.done[fqn] = None
                continue
            # One name a request: rclpy answers no values at all when one name is undeclared.
            self._pending[fqn] = [client.call_async(GetParameters.Request(names=[n])) for n in self.names]
