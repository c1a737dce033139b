"""The one move pipeline (core.moves), without ROS: each profile's move and the record that travels
with it, the bounds checked before any work, and the caveat of a non-integer sine."""

import math

import numpy as np
import pytest

from flexmove_ros.core.moves import PROFILES, MoveSettings, plan_move
from flexmove_ros.core.planning import PlanningError, TooMuchWork
from flexmove_ros.core.profiles import SineProfile
from flexmove_ros.core.shapers import SHAPERS

K = 5.78
A, B = np.array([-0.205, 0.0, 0.0]), np.array([0.205, 0.0, 0.0])


def test_every_profile_is_a_name_and_an_unknown_one_is_refused_with_the_list(robot, limits):
    assert set(PROFILES) == {"sine", "rigid", "optimal", "auto", *SHAPERS}
    with pytest.raises(PlanningError) as err:
        plan_move(robot, limits, A, B, "trapezoid", MoveSettings(K))
    assert str(err.value) == f"unknown profile 'trapezoid': one of {', '.join(PROFILES)}"


def test_the_paper_move_and_its_record(robot, limits):
    move = plan_move(robot, limits, A, B, "sine", MoveSettings(K, damping_ratio=0.005))
    assert move.trajectory.duration == pytest.approx(SineProfile(0.41, K, 2).duration, abs=1 / 1500)
    assert move.info == {"profile": "sine", "periods": "2", "natural_frequency": "5.78", "damping_ratio": "0.005"}
    assert move.caveat is None
    np.testing.assert_allclose(move.trajectory.position[[0, -1]], [A, B], atol=1e-12)


def test_a_sine_of_non_integer_periods_says_what_it_leaves(robot, limits):
    move = plan_move(robot, limits, A, B, "sine", MoveSettings(K, periods=2.5))
    mm = SineProfile(0.41, K, 2.5).residual(K) * 1e3
    assert mm > 1.0
    assert move.caveat == (
        f"periods = 2.5 is not an integer: residual oscillation is expected ({mm:.3g} mm at the nominal k)"
    )
    assert move.info["periods"] == "2.5"


def test_the_rigid_and_shaped_moves_name_themselves(robot, limits):
    rigid = plan_move(robot, limits, A, B, "rigid", MoveSettings(K))
    assert rigid.info["profile"] == "rigid" and rigid.info["periods"] == "" and rigid.caveat is None
    zv = plan_move(robot, limits, A, B, "zv", MoveSettings(K))
    assert zv.info["profile"] == "zv"
    assert zv.trajectory.duration > rigid.trajectory.duration  # the shaper's delay adds to the rigid move


def test_a_move_longer_than_max_duration_is_refused_before_it_is_planned(robot, limits):
    floor = plan_move(robot, limits, A, B, "rigid", MoveSettings(K)).trajectory.duration
    with pytest.raises(TooMuchWork, match="within these limits the move would take at least"):
        plan_move(robot, limits, A, B, "optimal", MoveSettings(K, max_duration=0.5 * floor))
    # the sine's own n then exceeds it: the paper's n = 2 takes 2.17 s
    with pytest.raises(PlanningError):
        plan_move(robot, limits, A, B, "sine", MoveSettings(K, periods=2, max_duration=2.0))


def test_a_sine_whose_smallest_n_outlasts_max_duration_says_so(robot, limits):
    """k = 30 rad/s: the peak velocity L k / (pi n) needs n >= 3.9, so n = 4 (0.84 s); a max_duration of
    0.5 s allows 2 pi n / k <= 0.5, n <= 2, and the refusal names both."""
    k = 30.0
    need = 0.41 * k / (math.pi * limits.max_velocity)
    with pytest.raises(PlanningError) as err:
        plan_move(robot, limits, A, B, "sine", MoveSettings(k, max_duration=0.5))
    assert str(err.value) == (
        f"no n <= 2 respects the limits (needs n >= {need:.4g}); raise the limits "
        "or max_duration (0.5 s allows n <= 2 at k = 30 rad/s)"
    )
    # plan_sine itself says that its cap stopped it; the limits alone refuse otherwise
    from flexmove_ros.core.planning import PeriodsCapped, plan_sine

    with pytest.raises(PeriodsCapped):
        plan_sine(robot, limits, A, B, k, max_periods=2)
    with pytest.raises(PlanningError) as err:
        plan_sine(robot, limits, A, B, k, damping_ratio=1.5)
    assert not isinstance(err.value, PeriodsCapped)
    move = plan_move(robot, limits, A, B, "sine", MoveSettings(k, max_duration=0.9))
    assert move.info["periods"] == "4" and move.trajectory.duration == pytest.approx(2 * math.pi * 4 / k, abs=1e-3)


def test_the_robust_moves_record_their_band_and_guarantee(robot, limits):
    s = MoveSettings(K, damping_ratio=0.005, frequency_uncertainty=0.05, residual_tolerance=1e-3)
    move = plan_move(robot, limits, A, B, "optimal", s)
    info = move.info
    assert info["profile"] == "optimal" and info["tolerance_mm"] == "1" and info["periods"] == ""
    assert info["band"] == f"{K * 0.95:.5g}..{K * 1.05:.5g} rad/s"
    worst = float(info["worst_residual_mm"])
    assert 0 < worst <= 1.0
    assert worst == pytest.approx(move.trajectory.profile.worst_residual * 1e3, rel=1e-3)
    auto = plan_move(robot, limits, A, B, "auto", s)
    assert auto.info["profile"].startswith("auto: ")
    assert auto.trajectory.duration <= move.trajectory.duration + 1e-9  # optimal is one of its candidates


def test_from_a_ringing_object_the_start_state_is_recorded_and_only_optimal_qualifies(robot, limits):
    s = MoveSettings(K, initial_state=(0.002, -0.001), object_axis=(1.0, 0.0, 0.0))
    move = plan_move(robot, limits, A, B, "auto", s)
    assert move.info["profile"] == "auto: optimal"
    assert move.info["start_state"] == "ringing x = 2 mm, v = -1 mm/s"
    assert math.isfinite(float(move.info["worst_residual_mm"]))
    # from that state, not from rest, the move leaves the object within the tolerance over the band
    # (the undamped mode integrated from it along the move's axis)
    from scipy.integrate import solve_ivp

    t, u = move.trajectory.t, move.trajectory.acceleration[:, 0]
    for k in (0.95 * K, K, 1.05 * K):
        f = lambda tt, y, k=k: [y[1], -np.interp(tt, t, u) - k * k * y[0]]
        x, v = solve_ivp(f, (t[0], t[-1]), [0.002, -0.001], max_step=5e-4, rtol=1e-10, atol=1e-13).y[:, -1]
        assert math.hypot(x, v / k) <= 1e-3 * 1.02, k


@pytest.mark.parametrize("shaper", sorted(SHAPERS))
def test_each_shaped_profile_is_its_shaper_tuned_to_the_settings(robot, limits, shaper):
    from flexmove_ros.core.autoselect import plan_shaped

    s = MoveSettings(K * 1.3, damping_ratio=0.05, rate_hz=1000.0)
    move = plan_move(robot, limits, A, B, shaper, s)
    alone = plan_shaped(robot, limits, A, B, K * 1.3, shaper=shaper, damping_ratio=0.05, rate_hz=1000.0)
    np.testing.assert_array_equal(move.trajectory.t, alone.t)
    np.testing.assert_array_equal(move.trajectory.position, alone.position)
    assert move.info == {"profile": shaper, "periods": "", "natural_frequency": "7.514", "damping_ratio": "0.05"}
    # tuned: an undamped object leaves a different move
    other = plan_move(robot, limits, A, B, shaper, MoveSettings(K * 1.3, damping_ratio=0.0, rate_hz=1000.0))
    assert not np.array_equal(other.trajectory.position, move.trajectory.position)


@pytest.mark.parametrize("profile", ["sine", "rigid"])
def test_the_sample_rate_reaches_the_sine_and_rigid_profiles(robot, limits, profile):
    move = plan_move(robot, limits, A, B, profile, MoveSettings(K, rate_hz=1000.0))
    assert move.trajectory.rate_hz == 1000.0 and np.diff(move.trajectory.t) == pytest.approx(1e-3)


def test_an_optimal_move_on_the_beam_records_what_each_model_leaves(robot, limits):
    """With the beam's modes and large deflection known, the record carries the linear and the
    large-deflection residual, the peak swing and root stress, and each higher mode's residual; with
    one linear mode it carries none of them."""
    from flexmove_ros.core.beam import CantileverBeam
    from flexmove_ros.core.optimal import beam_flexibility

    beam = CantileverBeam(tip_mass=0.09)
    k = beam.natural_frequency
    flex = beam_flexibility(beam, 2, True, 2 * 2 * math.pi * 20.0, k, 0.005)
    s = MoveSettings(k, damping_ratio=0.005, frequency_uncertainty=0.05, flexibility=flex)
    short = (np.array([-0.05, 0.0, 0.0]), np.array([0.05, 0.0, 0.0]))  # 0.1 m: a quicker plan
    move = plan_move(robot, limits, *short, "optimal", s)
    found = move.trajectory.profile.residuals
    assert move.info["large_residual_mm"] == f"{found['large'] * 1e3:.4g}"
    assert move.info["linear_residual_mm"] == f"{found['linear'] * 1e3:.4g}"
    assert move.info["peak_deflection_mm"] == f"{found['peak_deflection'] * 1e3:.4g}"
    assert move.info["peak_root_stress_mpa"] == f"{found['peak_root_stress'] / 1e6:.4g}"
    assert move.info["higher_residual_m_s2"] == ", ".join(f"{a:.3g}" for a in found["higher"])
    assert move.info["higher_across_band_m_s2"] == ", ".join(f"{a:.3g}" for a in found["higher_across"])
    assert float(move.info["large_residual_mm"]) <= 1.0
    plain = plan_move(robot, limits, *short, "optimal", MoveSettings(k, damping_ratio=0.005))
    assert not {"large_residual_mm", "linear_residual_mm", "higher_residual_m_s2", "higher_across_band_m_s2"} & set(
        plain.info
    )


def test_when_the_optimal_search_fails_auto_takes_the_best_qualifying_candidate(robot, limits, monkeypatch):
    """A shaped pick records no periods (only a sine has n), and its own worst residual over the band."""
    import flexmove_ros.core.moves as moves
    from flexmove_ros.core.autoselect import plan_auto

    def refused(*args, **kwargs):
        raise PlanningError("optimal: no optimal move found within 2 s of search")

    s = MoveSettings(K, damping_ratio=0.005, frequency_uncertainty=0.05)
    alone = plan_auto(robot, limits, A, B, K, 0.005, 0.05, 1e-3)
    monkeypatch.setattr(moves, "plan_optimal", refused)
    move = plan_move(robot, limits, A, B, "auto", s)
    assert not isinstance(alone.candidate.profile, SineProfile)
    assert move.info["profile"] == f"auto: {alone.candidate.name}" and move.info["periods"] == ""
    assert move.info["worst_residual_mm"] == f"{alone.candidate.worst_residual * 1e3:.4g}"
    np.testing.assert_array_equal(move.trajectory.position, alone.trajectory.position)
    # with no candidate either, the move is refused
    monkeypatch.setattr(moves, "plan_auto", refused)
    with pytest.raises(PlanningError, match="no optimal move found"):
        plan_move(robot, limits, A, B, "auto", s)


def test_auto_without_optimal_picks_the_paper_sine_where_it_is_the_fastest_that_qualifies(robot, limits, monkeypatch):
    """A stiff object (k = 40 rad/s) and a 50 mm move: the sine of n = 2 is within 1 mm over +-5 % and
    shorter than every shaped move. Should the optimal search fail, auto records that sine's n, and the
    move is the paper's profile."""
    import flexmove_ros.core.moves as moves

    def refused(*args, **kwargs):
        raise PlanningError("optimal: no optimal move found within 2 s of search")

    monkeypatch.setattr(moves, "plan_optimal", refused)
    k, distance = 40.0, 0.05
    start, goal = np.array([-distance / 2, 0.0, 0.0]), np.array([distance / 2, 0.0, 0.0])
    move = plan_move(robot, limits, start, goal, "auto", MoveSettings(k, frequency_uncertainty=0.05))
    assert move.info["profile"] == "auto: sine n=2" and move.info["periods"] == "2"
    paper = SineProfile(distance, k, 2)
    t = move.trajectory.t
    assert t[-1] == pytest.approx(paper.duration, abs=1 / 1500)
    # s(t) = L (t / t1 - sin(p t) / (2 pi)), the paper's closed form
    s = distance * (t / paper.duration - np.sin(k / 2 * t) / (2 * math.pi))
    np.testing.assert_allclose(move.trajectory.position[:, 0] - start[0], s, atol=1e-9)
    assert max(paper.residual(k * f) for f in (0.95, 1.05)) <= 1e-3
    assert float(move.info["worst_residual_mm"]) <= 1.0
