"""The recorder node: the session's topics, serialized as they arrive, into a rosbag2 bag (MCAP)."""

from __future__ import annotations

import importlib
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..io import diagnostics as names
from ..io.bags import BagError, BagWriter, QosSpec, is_cut, recover_bag
from . import params
from . import status as diag
from .qos import KHZ_DEPTH
from .tap import RawTap, SequenceGaps

DEFAULT_TOPICS = [
    "joint_trajectory",
    "planned_trajectory",
    "planned_move",
    "accel",
    "accel_filtered",
    "residual_oscillation",
    "object_state",
    "sim/object_state",
    "/diagnostics",
    "/parameter_events",
]


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def default_out() -> str:
    return time.strftime("flexmove_session/%Y%m%d-%H%M%S/bag")


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        params.declare(
            self,
            "topics",
            list(DEFAULT_TOPICS),
            "topics to record (relative names resolve in the recorder's namespace)",
            read_only=True,
        )
        params.declare(self, "out", "", "bag folder to create; '' = flexmove_session/<time>/bag", read_only=True)
        out = self.get_parameter("out").value or default_out()
        if is_cut(out):  # a recorder before this one was killed: its bag is made whole, never written over
            counts = recover_bag(out)
            raise BagError(
                f"{out} was cut short (a recorder killed before closing it); recovered it in place, "
                f"{sum(counts.values())} messages on {len(counts)} topics, readable by every tool; "
                "choose a new bag folder to record"
            )
        self._writer = BagWriter(out)
        self.out = out
        self._wanted = {self.resolve_topic_name(t): t for t in self.get_parameter("topics").value}
        self._subs: dict = {}
        self._gaps: dict[str, SequenceGaps] = {}
        self._single: dict[str, bool] = {}
        self._tap = RawTap(self.get_name() + "_tap", self.get_namespace())
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(0.25, self._discover)
        self.create_timer(1.0, self._publish_diagnostics)
        self._discover()
        self.get_logger().info(f"recording {', '.join(sorted(self._wanted))} into {out} (MCAP)")

    def _discover(self) -> None:
        """Subscribe to each wanted topic once it has a publisher, with QoS matching its publishers.
        A topic the graph knows only from its subscribers is waited for: subscribed then, it would be
        best effort and volatile, and lose what a reliable publisher sends in bursts."""
        types = dict(self.get_topic_names_and_types())
        for topic in self._wanted:
            if topic in self._subs or topic not in types or self.count_publishers(topic) == 0:
                continue
            type_name = types[topic][0]
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"{topic}: type {type_name} is not available here; not recorded")
                self._subs[topic] = None
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            offered = [
                QosSpec(
                    history=int(p.qos_profile.history),
                    depth=int(p.qos_profile.depth),
                    reliability=int(p.qos_profile.reliability),
                    durability=int(p.qos_profile.durability),
                    liveliness=int(p.qos_profile.liveliness),
                )
                for p in pubs
            ]
            latched = bool(offered) and all(q.durability == int(DurabilityPolicy.TRANSIENT_LOCAL) for q in offered)
            reliable = bool(offered) and all(q.reliability == int(ReliabilityPolicy.RELIABLE) for q in offered)
            qos = QoSProfile(
                depth=KHZ_DEPTH if not latched else 100,
                reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
            )
            self._writer.add_topic(topic, type_name, offered)
            self._gaps[topic] = SequenceGaps()
            self._single[topic] = len(pubs) == 1
            self._tap.subscribe(cls, topic, qos, self._on_message)
            self._subs[topic] = type_name
            self.get_logger().info(
                f"recording {topic} ({type_name}, {'reliable' if reliable else 'best effort'}"
                f"{', latched' if latched else ''})"
            )
        for topic in self._subs:  # gaps in sequence numbers mean loss only with one publisher
            self._single[topic] = self.count_publishers(topic) == 1

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        self._writer.write(topic, info.get("received_timestamp") or time.time_ns(), data)
        self._gaps[topic].add(info, self._single[topic])

    @property
    def _lost(self) -> dict:
        return {t: g.missing for t, g in self._gaps.items()}

    def summary(self) -> str:
        parts = [
            f"{t}: {n}" + (f" ({self._lost.get(t, 0)} lost)" if self._lost.get(t) else "")
            for t, n in sorted(self._writer.counts.items())
        ]
        missing = sorted(t for t in self._wanted if t not in self._subs)
        text = ", ".join(parts) or "nothing recorded"
        if missing:
            text += "; never published: " + ", ".join(missing)
        return text

    def _publish_diagnostics(self) -> None:
        lost = sum(self._lost.values())
        values = {
            **dict(sorted(self._writer.counts.items())),
            **{f"lost {t}": n for t, n in sorted(self._lost.items()) if n},
        }
        self._diag_pub.publish(
            diag.array(
                self,
                [
                    diag.status(
                        names.name(self.get_name(), names.BAG),
                        self.get_fully_qualified_name(),
                        diag.WARN if lost else diag.OK,
                        f"{self.out}: {lost} messages lost" if lost else self.out,
                        values,
                    )
                ],
            )
        )

    def close(self) -> None:
        self._tap.close()
        self._writer.close()
        # printed, not logged: after Ctrl-C the context (and with it /rosout) is already gone
        print(f"[recorder] bag closed: {self.out} ({self.summary()})", file=sys.stderr, flush=True)


def main(args=None) -> None:
    """Record until Ctrl-C (or an external shutdown); the bag is closed in every case."""
    params.run_node(RecorderNode, "recorder", args)


def record_cli(topics, out) -> int:
    overrides = [Parameter("out", value=str(out))]
    if topics:
        overrides.append(Parameter("topics", value=list(topics)))
    params.run_node(lambda: RecorderNode(parameter_overrides=overrides), "recorder")
    return 0


if __name__ == "__main__":
    main()
