"""What every source of the accelerometer node shares: its counters, and what the node hands it
(``Wiring``).  A source (``UdpSource``, ``CsvReplay``, ``SimulatedSource``) reads its own parameters,
publishes its samples through the node, and runs as ``loops`` the node supervises."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from ...io import fa101

FAILURE_SHOWN_S = 10.0  # how long diagnostics stay ERROR after a source loop failed or the rig missed setpoints


class Counters:
    def __init__(self):
        self.lock = threading.Lock()
        self.published = 0
        self.dropped = 0
        self.setpoints_malformed = 0  # stream messages that are not one point of the rig's 3 joints
        self.setpoints_lost = 0  # stream messages that never arrived (gaps in the publisher's sequence)
        self.setpoints_interleaved = 0  # stream messages refused because two streams were interleaved
        self.last_interleaved_wall = -1e9  # time.monotonic() when the last such message arrived
        self.last_loss_wall = -1e9  # time.monotonic() of the last loss
        self.malformed: dict[str, int] = {}
        self.rejected_sender = 0
        self.out_of_order = 0
        self.saturated = 0
        self.loop_failures = 0  # times a source loop failed and was restarted
        self.last_failure = ""  # its cause, for diagnostics
        self.last_failure_wall = -1e9  # time.monotonic() of the last failure
        self.last_sample_wall: float | None = None

    def as_values(self, tracker) -> dict:
        with self.lock:
            values = {
                "published": self.published,
                "dropped": self.dropped,
                "malformed": sum(self.malformed.values()),
                "out_of_order": self.out_of_order,
                "rejected_sender": self.rejected_sender,
                "sequence_gaps": tracker.gaps,
                "sender_restarts": tracker.restarts,
                "senders": tracker.senders,
                "saturated": self.saturated,
                "loop_failures": self.loop_failures,
            }
            values.update({f"malformed.{k}": v for k, v in sorted(self.malformed.items())})
        return values


@dataclass(frozen=True)
class Wiring:
    """What the node gives its source: itself (parameters, publishers, subscriptions, logger), where the
    samples go (``publish(t_ns, volts)``), how many subscribers hear them, the counters, and the event
    that ends every loop."""

    node: object
    publish: Callable
    subscribers: Callable[[], int]
    counters: Counters
    stop: threading.Event


class Source:
    """A source of FA101 samples.  ``detail`` says what it reads, for the start-up line; ``tracker``
    holds the UDP senders' sequences (none for the others)."""

    def __init__(self, wiring: Wiring, sensor):
        self._node = wiring.node
        self._log = wiring.node.get_logger()
        self._publish_samples = wiring.publish
        self._subscribers = wiring.subscribers
        self._counters = wiring.counters
        self._stop = wiring.stop
        self._sensor = sensor
        self.tracker = fa101.Sessions()
        self.detail = ""

    def _param(self, name: str):
        return self._node.get_parameter(name).value

    def loops(self) -> list:
        """``(thread name, body)`` of each loop the node runs for this source, restarting it if it fails."""
        return []

    def apply(self, names: set, sensor) -> None:
        """Parameters ``names`` changed (already validated); ``sensor`` is the FA101 model now."""
        self._sensor = sensor

    def state(self, level, message: str, values: dict) -> tuple:
        """The source's own part of the diagnostics: further ``values``, and the level and message."""
        return level, message

    def close(self) -> None:
        """Release what the source holds (its loops have ended or are ending)."""
