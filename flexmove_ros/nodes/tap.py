"""Raw subscriptions drained in batches by a thread of their own, outside the executor.

rclpy's executor costs about a hundred microseconds of Python per message; at kilohertz rates that
is most of a core.  A ``RawTap`` owns a private node that no executor spins.  Its thread blocks in
the middleware (no Python runs, no GIL held) until a message is waiting, then lets a batch gather
for ``period_s`` and takes every waiting message of each subscription at a few microseconds each,
handing ``(topic, data, info)`` to a sink, then calls ``after_drain()`` once.  An idle topic costs
nothing; a busy one costs one wake-up per period.  ``info`` carries rmw's
``publication_sequence_number``, so a sink can count what never arrived.

``thread=False``: no thread; the owner calls ``drain()`` from a loop of its own.
"""

from __future__ import annotations

import threading

import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

IDLE_WAIT_NS = 500_000_000  # a blocked wait returns this often to see new subscriptions and close()


class RawTap:
    def __init__(self, name: str, namespace: str = "/", period_s: float = 0.02, after_drain=None, thread: bool = True):
        self.node = rclpy.create_node(
            name, namespace=namespace or "/", start_parameter_services=False, enable_rosout=False
        )
        self._subs: list = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._period = float(period_s)
        self._after = after_drain
        self._wake = self.node.create_guard_condition(lambda: None)  # close() wakes a blocked wait
        self._ws = None  # (subscriptions it was built for, the wait set)
        self._latest_takers: list = []  # subscribe_latest's: each hands on the newest of a batch
        self._thread = None
        if thread:
            self._thread = threading.Thread(target=self._run, daemon=True, name=f"{name}-drain")
            self._thread.start()

    def subscribe(self, msg_type, topic: str, qos, sink) -> None:
        """``sink(topic, data: bytes, info: dict)`` for each message of ``topic`` (absolute name)."""
        sub = self.node.create_subscription(msg_type, topic, lambda _m: None, qos, raw=True)
        with self._lock:
            self._subs.append((topic, sub, sink))

    def subscribe_latest(self, msg_type, topic: str, qos, callback) -> None:
        """``callback(msg)`` in this tap's thread with the newest message of ``topic`` of each batch,
        deserialized (a state topic such as joint_states: only the latest matters, and it never wakes
        an executor); a message that does not deserialize is dropped."""
        from rclpy.serialization import deserialize_message

        newest: list = []

        def sink(_topic, data, _info):
            newest[:] = [data]

        def take():
            if newest:
                data = newest.pop()
                try:
                    msg = deserialize_message(data, msg_type)
                except Exception:  # noqa: BLE001 - a malformed message carries nothing
                    return
                callback(msg)

        self.subscribe(msg_type, topic, qos, sink)
        with self._lock:
            self._latest_takers.append(take)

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
        with self._lock:
            takers = list(self._latest_takers)
        for take in takers:
            take()
        return count

    def wait(self, timeout_ns: int = IDLE_WAIT_NS) -> bool:
        """Block, without holding the GIL, until a message is waiting on a subscription, ``close()``
        is called or ``timeout_ns`` passes; whether a message is waiting.  The wait set is built once
        for the subscriptions there are, and again only when one is added."""
        with self._lock:
            subs = [s for _, s, _ in self._subs]
        context = self.node.context
        with context.handle, self._wake.handle:
            if self._ws is None or self._ws[0] != len(subs):
                self._ws = (len(subs), _rclpy.WaitSet(len(subs), 1, 0, 0, 0, 0, context.handle))
            ws = self._ws[1]
            ws.clear_entities()
            for sub in subs:
                ws.add_subscription(sub.handle)
            ws.add_guard_condition(self._wake.handle)
            ws.wait(int(timeout_ns))
            return bool(ws.get_ready_entities("subscription"))

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if not self.wait():
                    continue
                if self._stop.wait(self._period):  # let a batch gather
                    return
                self.drain()
                if self._after is not None:
                    self._after()
            except Exception:  # the context is going away
                if self._stop.is_set() or not rclpy.ok():
                    return
                raise

    def close(self) -> None:
        """Stop the thread, hand out what is still waiting, and end the node."""
        self._stop.set()
        try:
            self._wake.trigger()
        except Exception:  # noqa: BLE001, S110 - the context is already shut down
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self.drain()
            if self._after is not None:
                self._after()
        except Exception:  # noqa: BLE001, S110 - the context is already shut down: nothing more can be taken
            pass
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001, S110 - the context is already shut down
            pass


class SequenceGaps:
    """Messages that never arrived, from gaps in a single publisher's sequence numbers.  A number
    that goes back is a new publisher (a restarted stream process): counting starts again."""

    def __init__(self):
        self.last: int | None = None
        self.missing = 0
        self.received = 0

    def add(self, info: dict, single_publisher: bool = True) -> int:
        """Count one message; returns how many went missing just before it."""
        self.received += 1
        seq = info.get("publication_sequence_number")
        if seq is None or not single_publisher:
            self.last = None
            return 0
        gap = 0
        if self.last is not None and seq > self.last + 1:
            gap = seq - self.last - 1
            self.missing += gap
        self.last = seq
        return gap
