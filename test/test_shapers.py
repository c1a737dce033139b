import math
import re

import numpy as np
import pytest

from flexmove_ros.core.autoselect import band, plan_auto, plan_shaped, worst_residual
from flexmove_ros.core.planning import PlanningError
from flexmove_ros.core.profiles import SineProfile
from flexmove_ros.core.residual import residual_band, residual_vibration
from flexmove_ros.core.rigid import RigidProfile, ShapedProfile
from flexmove_ros.core.shapers import SHAPERS, residual_ratio

# durations in vibration periods and the band tolerated at 5 % residual (Singer & Seering; Singhose)
DURATION = {"zv": 0.5, "mzv": 0.75, "zvd": 1.0, "ei": 1.0, "2hump_ei": 1.5}


def tolerated(name, f=1.0, zeta=0.0, level=0.05):
    a, t = SHAPERS[name](f, zeta)
    r = np.linspace(0.5, 1.5, 20001)
    v = residual_ratio(a, t, r * f, zeta)
    i = int(np.argmin(np.abs(r - 1)))
    lo = hi = i
    while lo > 0 and v[lo - 1] <= level:
        lo -= 1
    while hi < r.size - 1 and v[hi + 1] <= level:
        hi += 1
    return r[lo], r[hi]


@pytest.mark.parametrize("name", list(SHAPERS))
@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_amplitudes_times_and_duration(name, zeta):
    f = 2.5
    a, t = SHAPERS[name](f, zeta)
    assert np.all(a > 0) and a.sum() == pytest.approx(1.0)
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(DURATION[name] / (f * math.sqrt(1 - zeta**2)), rel=1e-12)


@pytest.mark.parametrize("name", ["zv", "mzv", "zvd", "2hump_ei"])
@pytest.mark.parametrize("zeta", [0.0, 0.02, 0.1])
def test_zero_vibration_at_the_design_frequency(name, zeta):
    a, t = SHAPERS[name](1.7, zeta)
    assert residual_ratio(a, t, 1.7, zeta) < 1e-12


def test_ei_leaves_its_tolerance_at_the_design_frequency():
    a, t = SHAPERS["ei"](1.0)
    assert residual_ratio(a, t, 1.0) == pytest.approx(0.05, abs=1e-12)


def test_insensitivity_bands_of_the_published_closed_forms():
    # ZVD: V = cos^2(pi r / 2), 5 % at r = 1 +- 0.1436
    lo, hi = tolerated("zvd")
    edge = 1 - 2 / math.pi * math.acos(math.sqrt(0.05))
    assert lo == pytest.approx(1 - edge, abs=1e-3) and hi == pytest.approx(1 + edge, abs=1e-3)
    assert tolerated("zv")[1] == pytest.approx(1 + 2 / math.pi * math.asin(0.05), abs=1e-3)  # V = |cos(pi r/2)|
    lo, hi = tolerated("ei")
    assert lo == pytest.approx(0.80, abs=0.01) and hi == pytest.approx(1.20, abs=0.01)  # +-20 %
    lo, hi = tolerated("2hump_ei")
    assert hi - lo > 0.7  # about +-36 %
    r = np.linspace(0.5, 1.5, 1001)
    a, t = SHAPERS["zvd"](1.0)
    assert np.allclose(residual_ratio(a, t, r), np.cos(np.pi * r / 2) ** 2, atol=1e-12)


def test_shaped_move_keeps_limits_and_cancels_at_the_design_frequency():
    k, zeta = 5.78, 0.01
    base = RigidProfile.move(0.41, 1.0, 10.0, 200.0)
    for name, shaper in SHAPERS.items():
        prof = ShapedProfile(base, *shaper(k / (2 * math.pi), zeta), name=name)
        t = np.linspace(0, prof.duration, 40001)
        s, v, a = prof.sample(t)
        assert s[-1] == 0.41 and v[-1] == 0 and a[-1] == 0
        assert np.max(np.abs(v)) <= 1.0 + 1e-9 and np.max(np.abs(a)) <= 10.0 + 1e-9
        assert np.max(np.abs(np.diff(a) / np.diff(t))) <= 200.0 * 1.01
        assert prof.duration == pytest.approx(base.duration + prof.times[-1])
        tb = np.linspace(0, base.duration, 40001)  # the envelope at the base move's own end
        unshaped = residual_vibration(base.sample(tb)[2], tb, k, zeta)
        for f in (k, 1.1 * k):  # superposition: the shaper's curve times the unshaped residual
            shaped = residual_vibration(a, t, f, zeta)
            expected = residual_vibration(base.sample(tb)[2], tb, f, zeta) * residual_ratio(
                prof.amplitudes, prof.times, f / (2 * math.pi), zeta
            )
            assert shaped == pytest.approx(expected, rel=1e-4, abs=1e-7 * unshaped)


def test_residual_band_matches_one_frequency_at_a_time():
    t = np.linspace(0, 2, 3001)
    a = np.sin(3 * t) * (t < 1.5)
    freqs = np.array([4.0, 5.78, 9.0])
    assert np.allclose(residual_band(a, t, freqs, 0.02), [residual_vibration(a, t, k, 0.02) for k in freqs])


def test_auto_is_the_fastest_candidate_within_the_band_and_beats_the_paper(robot, limits):
    choice = plan_auto(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, 0.005, 0.05, 1e-3)
    chosen = choice.candidate
    assert chosen.feasible and chosen.worst_residual <= 1e-3
    assert [c for c in choice.candidates if c.chosen] == [chosen] and chosen.chosen is True
    faster = [c for c in choice.candidates if c.duration < chosen.duration - 1e-9]
    assert all(not c.feasible or c.note for c in faster)
    # checked independently: dense sampling of the band on the planned trajectory itself
    traj = choice.trajectory
    d = (traj.goal - traj.start) / np.linalg.norm(traj.goal - traj.start)
    worst = residual_band(traj.acceleration @ d, traj.t, band(5.78, 0.05, 401), 0.005).max()
    assert worst <= 1.02e-3
    sine = choice.shortest_sine()
    assert isinstance(sine.profile, SineProfile) and sine.profile.periods >= 3
    assert worst_residual(SineProfile(0.41, 5.78, sine.profile.periods - 1), band(5.78, 0.05), 0.005) > 1e-3
    assert chosen.duration <= 0.5 * sine.duration


def test_auto_refuses_an_impossible_tolerance_with_the_best_it_found(robot, limits):
    """The refusal names the tolerance (in mm), the band (± in %) and the candidate that came closest,
    with its worst residual in mm (above the tolerance, below the travel)."""
    with pytest.raises(PlanningError) as exc:
        plan_auto(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, 0.0, 0.3, 1e-9)
    m = re.fullmatch(
        r"no candidate keeps the residual within 1e-06 mm over k = 5\.78 rad/s ± 30 %; the best is (.+) with (\S+) mm",
        str(exc.value),
    )
    assert m, str(exc.value)
    assert 1e-6 < float(m.group(2)) < 410.0


def test_plan_shaped_refuses_unknown_shaper(robot, limits):
    with pytest.raises(PlanningError, match="unknown shaper"):
        plan_shaped(robot, limits, [-0.2, 0, 0], [0.2, 0, 0], 5.78, "zz")


@pytest.mark.parametrize("k", [0.0, -5.78, math.nan, math.inf])
def test_plan_shaped_refuses_a_natural_frequency_that_is_none(robot, limits, k):
    with pytest.raises(PlanningError, match=rf"^natural_frequency must be > 0 rad/s, got {k!r}$"):
        plan_shaped(robot, limits, [-0.2, 0, 0], [0.2, 0, 0], k, "zv")


def test_candidates_longer_than_max_duration_are_named_and_not_evaluated(limits):
    from flexmove_ros.core.autoselect import EXTRA_SINE_PERIODS, SCALES, screen

    out = screen(0.41, limits, 5.78, 0.005, 0.05, 1e-3, n_min=2, max_duration=0.01)
    sines = [f"sine n={n}" for n in range(2, 2 + EXTRA_SINE_PERIODS + 1)]
    shaped = [s if scale == 1.0 else f"{s} a,j x{scale:g}" for scale in SCALES for s in SHAPERS]
    assert [c.name for c in out] == sines + shaped
    assert all(c.worst_residual == math.inf and not c.feasible for c in out)
    assert out[0].note == f"{SineProfile(0.41, 5.78, 2).duration:.4g} s, longer than max_duration"


def test_a_shaped_candidates_worst_residual_is_its_sampled_residual_over_the_band():
    base = RigidProfile.move(0.41, 1.0, 10.0, 200.0)
    amps, times = SHAPERS["zvd"](5.78 / (2 * math.pi), 0.005)
    prof = ShapedProfile(base, amps, times, name="zvd")
    freqs = band(5.78, 0.1)
    t = np.linspace(0.0, prof.duration, 20001)
    dense = float(np.max(residual_band(prof.sample(t)[2], t, freqs, 0.005)))
    assert worst_residual(prof, freqs, 0.005) == pytest.approx(dense, rel=0.02)


@pytest.mark.parametrize("frequency_hz", [0.0, -1.0, math.inf, math.nan])
def test_a_shaper_needs_a_finite_positive_frequency(frequency_hz):
    for design in SHAPERS.values():
        with pytest.raises(ValueError):
            design(frequency_hz, 0.0)


@pytest.mark.parametrize(
    "kwargs,why",
    [
        ({"tolerance_m": 0.0}, "residual tolerance must be > 0, got 0.0"),
        ({"tolerance_m": math.nan}, "residual tolerance must be > 0, got nan"),
        ({"uncertainty": 1.5}, "frequency_uncertainty must lie in [0, 1), got 1.5"),
        ({"uncertainty": -0.1}, "frequency_uncertainty must lie in [0, 1), got -0.1"),
    ],
)
def test_auto_refuses_a_bad_tolerance_or_band_saying_why(robot, limits, kwargs, why):
    args = {"damping_ratio": 0.005, "uncertainty": 0.05, "tolerance_m": 1e-3, **kwargs}
    with pytest.raises(PlanningError) as err:
        plan_auto(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, **args)
    assert str(err.value) == why


def test_with_no_sine_within_max_duration_auto_still_offers_the_shaped_moves(robot, limits):
    """k = 30 rad/s: the peak velocity needs n >= 3.9, n = 4 takes 0.84 s; with max_duration 0.7 s no sine
    is a candidate at all, and auto picks the fastest shaped move that qualifies, within that duration."""
    args = (robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 30.0, 0.005, 0.0, 1e-3)
    choice = plan_auto(*args, max_duration=0.7)
    assert not any(isinstance(c.profile, SineProfile) for c in choice.candidates)
    assert isinstance(choice.candidate.profile, ShapedProfile) and choice.trajectory.duration <= 0.7
    assert any(isinstance(c.profile, SineProfile) and c.feasible for c in plan_auto(*args, max_duration=0.9).candidates)
