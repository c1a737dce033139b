import math

import pytest

from flexmove_ros.core.calibration import bounded_step, combine
from flexmove_ros.core.signal import Identification


def fit(k, zeta=0.005, r2=0.999, valid=True):
    return Identification(k if valid else math.nan, zeta if valid else math.nan, 0.3, r2, 0.001, valid)


def test_combine_trusts_agreeing_good_fits():
    res = combine([fit(6.30), fit(6.31), fit(6.305)])
    assert res.trusted and res.valid == 3
    assert res.natural_frequency == pytest.approx(6.305)
    assert res.k_spread == pytest.approx(0.005 / 6.305, rel=1e-6)


@pytest.mark.parametrize(
    "fits,why",
    [
        ([fit(6.3), fit(6.9)], "disagree"),
        ([fit(6.3), fit(6.3, r2=0.5)], "quality"),
        ([fit(6.3), fit(0, valid=False), fit(0, valid=False)], "only 1 of 3"),
        ([], "only 0 of 0"),
    ],
)
def test_combine_refuses_untrustworthy_data(fits, why):
    res = combine(fits)
    assert not res.trusted and why in res.reason


def test_bounded_step():
    assert bounded_step(5.78, 6.358, 0.1) == pytest.approx(6.358)  # exactly 10 %: allowed
    assert bounded_step(5.78, 7.0, 0.1) == pytest.approx(5.78 * 1.1)
    assert bounded_step(5.78, 5.0, 0.1) == pytest.approx(5.78 * 0.9)
    assert bounded_step(0.0, 0.005, 0.1, floor=0.01) == pytest.approx(0.001)


def test_auto_tune_acts_only_on_good_evidence_and_in_bounded_steps():
    from flexmove_ros.core.calibration import Evidence, tuned, tuning_evidence

    good = {"frequency_hz": "1.0", "damping_ratio": "0.02", "fit_r2": "0.95", "amplitude_mm": "0.8"}
    ev = tuning_evidence(good, False, "", min_fit_quality=0.9, min_amplitude_mm=0.05)
    assert isinstance(ev, Evidence) and ev.natural_frequency == pytest.approx(2 * math.pi)
    for change, why in [
        ({}, None),
        ({"fit_r2": "0.5"}, "R^2 = 0.500"),
        ({"amplitude_mm": "0.01"}, "too small"),
        ({"frequency_hz": "nan"}, "not identified"),
        ({"frequency_hz": "x"}, "not identified"),
    ]:
        got = tuning_evidence({**good, **change}, False, "", 0.9, 0.05)
        assert (why is None and isinstance(got, Evidence)) or (why is not None and why in got), (change, got)
    assert "error (no motion)" in tuning_evidence(good, True, "no motion", 0.9, 0.05)
    # at most 10 % a move, towards the evidence; zeta can leave 0 (floor 0.01) and stays below 0.99
    k, z = tuned(5.0, 0.0, ev, 0.1)
    assert k == pytest.approx(5.5) and z == pytest.approx(0.001)
    k, z = tuned(6.2, 0.98, Evidence(6.0, 5.0, 1.0, 1.0), 0.1)
    assert k == pytest.approx(6.0) and z == 0.99
    assert tuned(6.0, 0.3, Evidence(6.0, float("nan"), 1.0, 1.0), 0.1) == (6.0, 0.3)


class _Arriving(list):
    """Samples that go on arriving while they are read: the tap's thread appends one in the middle
    of every pass over them."""

    def __iter__(self):
        n = list.__len__(self)
        for i in range(n):
            if i == 1:
                self.append((list.__getitem__(self, -1)[0] + 1, 0.0))
            yield list.__getitem__(self, i)


def test_calibrate_cuts_its_window_from_a_snapshot_while_samples_arrive():
    from flexmove_ros.tools.calibrate import _window

    samples = _Arriving((i, 0.1 * i) for i in range(100))
    for _ in range(5):
        t, a = _window(samples, 10, 10**9)
        assert t.size == a.size > 0
        assert (a[t < 100] == 0.1 * t[t < 100]).all()  # each value beside its own stamp


def test_a_move_whose_stream_stalled_or_was_stopped_is_not_fitted():
    """Calibration fits only moves that went as planned: a stream that stalled beyond its look-ahead held
    the robot and jumped (the higher modes ring: a 0.02 kg beam's mode 2 was once fitted as k = 129 rad/s),
    a stopped move is not the planned one; its record says so."""
    from dataclasses import replace

    from flexmove_ros.io.move_info import MoveInfo
    from flexmove_ros.tools.calibrate import disturbed

    rec = MoveInfo(
        start_ns=10**18,
        duration_s=1.4,
        natural_frequency=11.27,
        damping_ratio=0.0,
        profile="sine",
        periods="2.5",
        distance_m=0.2,
        direction=(1.0, 0.0, 0.0),
        peak_acceleration=1.0,
        setpoints=2093,
        rate_hz=1500.0,
    )
    assert disturbed(None) is None and disturbed(rec) is None
    assert "11 ms beyond its look-ahead" in disturbed(replace(rec, stalled_s=0.011))
    assert "stopped" in disturbed(replace(rec, stopped=True))
    # what the planner publishes is what calibration reads
    assert disturbed(MoveInfo.from_values(replace(rec, stalled_s=0.011).to_values())) == disturbed(
        replace(rec, stalled_s=0.011)
    )
