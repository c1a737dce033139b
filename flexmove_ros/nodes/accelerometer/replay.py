"""The accelerometer's CSV replay: a recorded file of samples (V or m/s²) published at its own pace,
once someone listens, once or in a loop."""

from __future__ import annotations

import time

import numpy as np

from ...core.units import stamps_ns
from ...io import fa101
from .source import Source


class CsvReplay(Source):
    """The samples of ``csv.path`` (``fa101.read_csv``), replayed from when the first subscriber is there."""

    def __init__(self, wiring, sensor):
        super().__init__(wiring, sensor)
        path = self._param("csv.path")
        t, values, unit = fa101.read_csv(path)
        self._csv = (t, values if unit == "V" else self._sensor.to_volts(values))
        self.detail = f"replaying {path} ({t.size} samples, {t[-1] - t[0]:.3f} s, {unit}) once a subscriber is there"

    def loops(self) -> list:
        return [("csv", self._loop)]

    def _loop(self) -> None:
        t, volts = self._csv
        rel_ns = stamps_ns(0, t, t[0])
        # a replay nobody hears is lost: start it when the first subscriber is there
        while self._subscribers() == 0 and not self._stop.wait(0.05):
            pass
        while not self._stop.is_set():
            start_ns = time.time_ns() + 100_000_000
            i = 0
            while i < t.size and not self._stop.is_set():
                now = time.time_ns()
                due = np.searchsorted(rel_ns, now - start_ns, side="right")
                if due > i:
                    self._publish_samples(start_ns + rel_ns[i:due], volts[i:due])
                    i = due
                if i < t.size:
                    time.sleep(max(0.0, min(0.005, (start_ns + rel_ns[i] - time.time_ns()) * 1e-9)))
            if not self._param("csv.loop"):
                self.detail += ", replay finished"
                break
