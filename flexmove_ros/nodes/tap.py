"""Raw subscriptions drained in batches by a thread of their own, outside the executor.

rclpy's executor costs about a hundred microseconds of Python per message; at kilohertz rates that
is most of a core.  A ``RawTap`` owns a private node that no executor spins; a thread wakes every
few milliseconds and takes every waiting message of each subscription at a few microseconds each,
handing ``(topic, data, info)`` to a sink.  ``info`` carries rmw's ``publication_sequence_number``,
so a sink can count what never arrived.
"""

from __future__ import annotations

import threading

import rclpy


class RawTap:
    def __init__(self, name: str, namespace: str = "/", period_s: float = 0.005):
        self.node = rclpy.create_node(name, namespace=namespace or "/",
                                      start_parameter_services=False, enable_rosout=False)
        self._subs: list = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period = float(period_s)
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"{name}-drain")
        self._thread.start()

    def subscribe(self, msg_type, topic: str, qos, sink) -> None:
        """``sink(topic, data: bytes, info: dict)`` for each message of ``topic`` (absolute name)."""
        sub = self.node.create_subscription(msg_type, topic, lambda _m: None, qos, raw=True)
        with self._lock:
            self._subs.append((topic, sub, sink))

    def drain(self) -> int:
        """Take and hand out everything waiting now; returns how many messages."""
        count = 0
        with self._lock:
            subs = list(self._subs)
        for topic, sub, sink in subs:
            with sub.handle:
                take = sub.handle.take_message
                while True:
                    got = take(sub.msg_type, True)
                    if got is None:
                        break
                    sink(topic, got[0], got[1])
                    count += 1
        return count

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            try:
                self.drain()
            except Exception:  # the context is going away
                if self._stop.is_set() or not rclpy.ok():
                    return
                raise

    def close(self) -> None:
        """Stop the thread, hand out what is still waiting, and end the node."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.drain()
        except Exception:  # the context is already shut down: nothing more can be taken
            pass
        self.node.destroy_node()


class SequenceGaps:
    """Messages that never arrived, from gaps in a single publisher's sequence numbers."""

    def __init__(self):
        self.last: int | None = None
        self.missing = 0

    def add(self, info: dict, single_publisher: bool) -> None:
        seq = info.get("publication_sequence_number")
        if seq is None or not single_publisher:
            self.last = None
            return
        if self.last is not None and seq > self.last + 1:
            self.missing += seq - self.last - 1
        self.last = seq
