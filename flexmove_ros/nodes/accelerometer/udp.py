"""The accelerometer's UDP source: FA101 datagrams from the sensor, checked (sender, format, clock,
order) before their samples are published; every one dropped is counted by its reason."""

from __future__ import annotations

import socket
import time

import numpy as np

from ...core.timecheck import plausible, why_not
from ...io import fa101
from .source import Source


class UdpSource(Source):
    """FA101 datagrams on ``udp.bind_address``:``udp.port``, from ``udp.allowed_sender`` if it names one."""

    def __init__(self, wiring, sensor):
        super().__init__(wiring, sensor)
        self._allowed_sender = fa101.sender_rule(self._param("udp.allowed_sender"))
        addr = self._param("udp.bind_address")
        port = self._param("udp.port")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self._sock.bind((addr, port))
        self._sock.settimeout(0.2)
        self.detail = f"on udp://{addr}:{self._sock.getsockname()[1]}"

    def loops(self) -> list:
        return [("udp", self._loop)]

    def apply(self, names: set, sensor) -> None:
        super().apply(names, sensor)
        if "udp.allowed_sender" in names:
            self._allowed_sender = fa101.sender_rule(self._param("udp.allowed_sender"))

    def close(self) -> None:
        self._sock.close()

    def _loop(self) -> None:
        c = self._counters
        while not self._stop.is_set():
            try:
                data, (sender, port) = self._sock.recvfrom(fa101.MAX_DATAGRAM + 1)[:2]
            except TimeoutError:
                continue
            except OSError:
                break
            allowed, allowed_port = self._allowed_sender
            if (allowed and sender != allowed) or (allowed_port is not None and port != allowed_port):
                with c.lock:
                    c.rejected_sender += 1
                    c.dropped += 1
                continue
            try:
                packet = fa101.decode(data)
            except fa101.DatagramError as exc:
                with c.lock:
                    c.malformed[exc.kind] = c.malformed.get(exc.kind, 0) + 1
                    c.dropped += 1
                continue
            times = packet.times_ns()
            if not np.all(plausible(times[[0, -1]], time.time_ns())):
                with c.lock:
                    c.malformed["clock"] = c.malformed.get("clock", 0) + 1
                    c.dropped += 1
                self._log.warning(
                    f"a datagram from {sender}:{port} {why_not(int(times[-1]), time.time_ns()) or ''}; dropped",
                    throttle_duration_sec=5.0,
                )
                continue
            keep, new = self.tracker.accept((sender, port), packet)
            if new and self.tracker.senders > 1:
                self._log.warning(
                    f"a second sender, {sender}:{port}, sends FA101 datagrams to this port "
                    f"({self.tracker.senders} senders); each has its own sequence. Name the one "
                    "to take in udp.allowed_sender (ADDRESS:PORT)"
                )
            if not keep:
                with c.lock:
                    c.out_of_order += 1
                    c.dropped += 1
                continue
            self._publish_samples(times, packet.volts.astype(float))
