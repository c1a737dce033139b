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


def test_combine_counts_only_fits_that_are_valid_and_finite():
    # a fit marked invalid counts as invalid even when it carries a finite k, and the other way round
    marked_invalid = Identification(6.3, 0.005, 0.3, 0.999, 0.001, False)
    not_finite = Identification(math.inf, 0.005, 0.3, 0.999, 0.001, True)
    res = combine([fit(6.3), marked_invalid, not_finite, fit(6.31)])
    assert (res.valid, res.total, res.trusted) == (2, 4, True)
    assert res.natural_frequency == pytest.approx(6.305)


def test_a_refused_combination_carries_no_numbers():
    res = combine([fit(6.3, r2=0.97), fit(0, valid=False)], min_valid=2)
    assert res.trusted is False and (res.valid, res.total) == (1, 2)
    assert all(math.isnan(v) for v in (res.natural_frequency, res.damping_ratio, res.k_spread, res.zeta_spread))
    assert res.min_r2 == 0.97  # the valid fit's, though too few
    assert res.reason == ("only 1 of 2 moves gave a valid fit (need 2): the oscillation was not above the noise")
    empty = combine([])
    assert math.isnan(empty.min_r2) and (empty.valid, empty.total) == (0, 0)


def test_a_trusted_combination_reports_means_spreads_and_the_worst_fit():
    ks, zs, r2s = [6.30, 6.31, 6.32], [0.004, 0.005, 0.009], [0.99, 0.95, 0.999]
    res = combine([fit(k, z, r2) for k, z, r2 in zip(ks, zs, r2s)], max_k_spread=0.01)
    assert res.trusted is True and res.reason == ""
    assert (res.valid, res.total, res.min_r2) == (3, 3, 0.95)
    assert res.natural_frequency == pytest.approx(6.31, rel=1e-12)
    assert res.damping_ratio == pytest.approx(0.006, rel=1e-12)
    # sample standard deviations over the mean: 0.01 / 6.31 and sqrt(7e-6) / 0.006
    assert res.k_spread == pytest.approx(0.01 / 6.31, rel=1e-9)
    assert res.zeta_spread == pytest.approx(math.sqrt(7e-6) / 0.006, rel=1e-9)


def test_a_damping_identified_as_zero_has_an_infinite_spread():
    res = combine([fit(6.3, 0.0), fit(6.3, 0.0)])
    assert res.trusted and res.damping_ratio == 0.0 and res.zeta_spread == math.inf


def test_the_limits_of_combine_are_inclusive():
    assert combine([fit(6.3, r2=0.9), fit(6.3, r2=0.95)], min_r2=0.9).trusted
    below = combine([fit(6.3, r2=0.9), fit(6.3, r2=0.95)], min_r2=0.9001)
    assert below.reason == "a fit's quality R^2 = 0.900 is below 0.9001"
    ks = [6.3, 6.4]
    spread = combine([fit(k) for k in ks], max_k_spread=1.0).k_spread
    assert spread == pytest.approx(0.1 / math.sqrt(2) / 6.35, rel=1e-12)
    assert combine([fit(k) for k in ks], max_k_spread=spread).trusted
    wide = combine([fit(k) for k in ks], max_k_spread=0.005)
    assert wide.reason == "the fits disagree: k spreads by 1.11 % (more than 0.5 %)"
    assert wide.trusted is False and wide.natural_frequency == pytest.approx(6.35)


def test_bounded_step_without_a_floor_cannot_leave_zero():
    assert bounded_step(0.0, 1.0, 0.1) == 0.0
    assert bounded_step(-2.0, 0.0, 0.25) == pytest.approx(-1.5)  # the limit is of |current|


def test_tuning_evidence_reads_each_number_and_refuses_at_each_edge():
    from flexmove_ros.core.calibration import Evidence, tuning_evidence

    good = {"frequency_hz": "2.0", "damping_ratio": "0.02", "fit_r2": "0.9", "amplitude_mm": "0.05"}
    ev = tuning_evidence(good, False, "", min_fit_quality=0.9, min_amplitude_mm=0.05)  # both edges pass
    assert ev == Evidence(4 * math.pi, 0.02, 0.9, 0.05)
    unidentified = "the frequency was not identified (residual below the noise)"
    for freq in ("0", "-1.0", "inf", "nan", None):
        values = (
            {**good, "frequency_hz": freq} if freq is not None else {k: good[k] for k in good if k != "frequency_hz"}
        )
        assert tuning_evidence(values, False, "", 0.9, 0.05) == unidentified, freq
    assert (
        tuning_evidence({**good, "fit_r2": "0.8999"}, False, "", 0.9, 0.05)
        == "the fit's quality R^2 = 0.900 is too low"
    )
    no_r2 = {k: good[k] for k in good if k != "fit_r2"}
    assert tuning_evidence(no_r2, False, "", 0.9, 0.05) == "the fit's quality R^2 = nan is too low"
    assert tuning_evidence({**good, "amplitude_mm": "0.0499"}, False, "", 0.9, 0.05) == (
        "the residual ±0.0499 mm is too small to identify from"
    )
    assert tuning_evidence(good, True, "stalled", 0.9, 0.05) == "the monitor reports an error (stalled)"
    # a damping ratio that was not identified stays NaN: auto_tune then leaves zeta alone
    assert math.isnan(tuning_evidence({**good, "damping_ratio": "n/a"}, False, "", 0.9, 0.05).damping_ratio)
