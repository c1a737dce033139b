"""optimal on the real beam (core only): the paper's move planned with mode 1's participation, mode 2
bounded over +-10 % of its frequency, and corrected for large deflection on the beam's first three
shapes; what it leaves is checked on an independent Ritz model of the elastica (test/beam_ritz.py) and
on the exact modal simulation."""

import math
import re

import numpy as np
import pytest
from beam_ritz import Ritz

from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.elastica import Elastica
from flexmove_ros.core.optimal import LARGE_MARGIN, Flexibility, beam_flexibility, plan_optimal
from flexmove_ros.core.plant import BeamPlant
from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params

BEAM = CantileverBeam(tip_mass=0.09)
ZETA = 0.005


def _paper_move(uncertainty: float):
    """The paper's 0.41 m move, optimal for the beam's modes (participation, mode 2 bounded, three shapes
    at large deflection), as the planner's beam.modes 3 plans it."""
    modes = BEAM.modes(3)
    flex = beam_flexibility(BEAM, 3, True, 2 * np.pi * 40.0, modes[0].frequency, ZETA)
    p = default_params("planner")
    traj = plan_optimal(
        robot_from_params(p),
        limits_from_params(p),
        [-0.205, 0.0, 0.0],
        [0.205, 0.0, 0.0],
        modes[0].frequency,
        ZETA,
        uncertainty,
        1e-3,
        flex=flex,
        max_solve_s=120.0,
    )
    return traj, modes


def _on_the_beam(traj, factor: float = 1.0):
    """``(mode 1's residual m, mode 2's m/s^2)`` the move leaves on the test's own Ritz model of the
    beam, its stiffness scaled so that every frequency is ``factor`` times the beam's."""
    beam = CantileverBeam(tip_mass=0.09, youngs_modulus=BEAM.youngs_modulus * factor**2)
    model = Ritz(beam, 3, ZETA)
    amplitudes = model.amplitudes(*model.run(traj.t, traj.acceleration[:, 0]))
    return float(amplitudes[0]), float(amplitudes[1] * model.frequencies[1] ** 2)


@pytest.fixture(scope="module")
def exact_move():
    return _paper_move(0.0)


def test_the_exact_k_move_leaves_a_hundredth_of_a_mm_on_the_beam(exact_move):
    """The issue's mark: at most 0.01 mm of mode 1 and 0.0033 m/s^2 of mode 2, where the move planned on
    one linear mode leaves 30 mm and 0.4 m/s^2 (on one large-deflection shape, 1.6 mm and 0.5 m/s^2)."""
    traj, _ = exact_move
    mode1, mode2 = _on_the_beam(traj)
    assert mode1 <= 1e-5 and mode2 <= 0.0033
    k = BEAM.natural_frequency
    assert traj.profile.residuals["large"] <= 1e-5 and traj.profile.residuals["higher"][0] <= 1e-4 * k * k
    assert traj.t[-1] <= 0.98  # 0.96 s on one linear mode
    assert 0.12 < traj.profile.residuals["peak_deflection"] < 0.16


def _mode_2_worst(u, t, mode) -> float:
    """The largest residual acceleration (m/s^2) of ``mode`` over +-10 % of its frequency, simulated (the
    modes' exact steps, not the program's closed form)."""
    worst = 0.0
    for factor in np.linspace(0.9, 1.1, 41):
        w = mode.frequency * factor
        plant = BeamPlant([(w, mode.tip_participation)], ZETA)
        plant.simulate(u, t[1] - t[0])
        y, yd = plant.state
        worst = max(worst, w * w * math.hypot(y, yd / w))
    return worst


@pytest.fixture(scope="module")
def robust_move():
    return _paper_move(0.05)


def test_the_robust_move_is_within_its_claims_by_its_own_verification(robust_move):
    traj, _ = robust_move
    r = traj.profile.residuals
    assert traj.profile.duration <= 1.55  # the mark; 1.53 s on the linear modes, which leaves 2.5 mm
    # within the margin the large-deflection model is planned to, for how the robot follows the stream
    assert r["large"] <= LARGE_MARGIN * 1e-3 and r["higher"][0] <= 1e-3 * BEAM.natural_frequency**2
    assert r["linear"] > 1.5e-3  # on one linear mode it would not end at rest: the correction is real
    assert 0.04 < r["peak_deflection"] < 0.1


@pytest.mark.parametrize("factor", [0.95, 0.975, 1.0, 1.025, 1.05])
def test_the_robust_move_leaves_at_most_1_mm_on_the_beam_across_the_band(robust_move, factor):
    """At most 1.0 mm of mode 1 and 0.0334 m/s^2 of mode 2 (what 1 mm of mode 1 reads) on the
    independent model wherever in the band the beam's frequencies are.  Mode 2's forcing at large
    deflection is mode 1's swing, which differs across the band: corrected for on the nominal beam
    only, the move leaves 0.045-0.11 m/s^2 of mode 2 with every frequency 5 % off."""
    traj, _ = robust_move
    mode1, mode2 = _on_the_beam(traj, factor)
    assert mode1 <= 1e-3
    assert mode2 <= 1e-3 * BEAM.natural_frequency**2


def test_a_move_beyond_the_swing_or_stress_limit_is_refused():
    """The planner's beam.max_deflection_mm and beam.max_stress_mpa: the exact-k paper move swings 139 mm,
    235 MPa (its figures, to ``_check_swing``); a 5 cm move at exact k, 23 mm and 38 MPa (through plan_move)."""
    from flexmove_ros.core.beam import CantileverBeam
    from flexmove_ros.core.moves import MoveSettings, plan_move
    from flexmove_ros.core.optimal import _check_swing, beam_flexibility
    from flexmove_ros.core.planning import PlanningError
    from flexmove_ros.io.config import (
        default_params,
        limits_from_params,
        robot_from_params,
    )

    beam = CantileverBeam(tip_mass=0.09)
    k = beam.natural_frequency
    flex = beam_flexibility(beam, 3, True, 2 * np.pi * 40.0, k, 0.005)
    d = default_params("planner")
    settings = {"natural_frequency": k, "damping_ratio": 0.005, "frequency_uncertainty": 0.0, "flexibility": flex}
    found = {"peak_deflection": 0.139, "peak_root_curvature": 4.2}  # the exact-k move's
    with pytest.raises(
        PlanningError, match=r"swing 139 mm from the platform during the move, beyond beam\.max_deflection_mm 100$"
    ):
        _check_swing(found, flex, 0.1, math.inf)
    _check_swing(found, flex, 0.14, math.inf)
    assert found["peak_root_stress"] == pytest.approx(beam.youngs_modulus * beam.thickness / 2 * 4.2)
    with pytest.raises(
        PlanningError, match=r"root would see 3\d\.\d MPa during the move, beyond beam\.max_stress_mpa 30$"
    ):
        plan_move(
            robot_from_params(d),
            limits_from_params(d),
            [-0.025, 0, 0],
            [0.025, 0, 0],
            "optimal",
            MoveSettings(**settings, max_stress=30e6),
        )


@pytest.mark.parametrize("distance", [0.05, 0.2])
def test_auto_picks_only_a_candidate_that_holds_on_the_beam(distance):
    """Every candidate auto may pick (sine, shaped, optimal) is judged on the beam: what it picks leaves at
    most 1 mm of mode 1 and what 1 mm of it reads of mode 2 on the independent model."""
    from flexmove_ros.core.moves import MoveSettings, plan_move
    from flexmove_ros.core.optimal import beam_flexibility
    from flexmove_ros.core.residual import band_residual

    k = BEAM.natural_frequency
    flex = beam_flexibility(BEAM, 3, True, 2 * np.pi * 40.0, k, ZETA)
    p = default_params("planner")
    move = plan_move(
        robot_from_params(p),
        limits_from_params(p),
        [-distance / 2, 0, 0],
        [distance / 2, 0, 0],
        "auto",
        MoveSettings(natural_frequency=k, damping_ratio=ZETA, flexibility=flex),
    )
    mode1, mode2 = _on_the_beam(move.trajectory)
    assert mode1 <= 1e-3 and mode2 <= 1e-3 * k * k
    if move.trajectory.profile.name != "optimal":  # small enough for the linear modes to say so too
        u, t = move.trajectory.acceleration[:, 0], move.trajectory.t
        g = BEAM.modes(1)[0].tip_participation
        assert g * max(band_residual(u, t, np.linspace(0.95 * k, 1.05 * k, 81), ZETA)) <= 1e-3 * 1.001


def test_bounding_mode_2_at_exact_k_costs_only_what_its_bound_needs():
    """At exact k mode 2 may read as 0.1 mm of mode 1 (``HIGHER_FLOOR``: 1e-4 k^2 m/s^2). The program keeps
    it there, simulated over +-10 % of its frequency, and spends most of it: a bound tighter than stated
    would cost duration (the issue's 0 to 1.7 %) for nothing."""
    modes = BEAM.modes(2)
    k = modes[0].frequency
    p = default_params("planner")
    args = (robot_from_params(p), limits_from_params(p), [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], k, ZETA, 0.0, 1e-3)
    plain = plan_optimal(*args, flex=Flexibility(modes[0].tip_participation), max_solve_s=60.0)
    higher = ((modes[1].frequency, modes[1].tip_participation),)
    traj = plan_optimal(*args, flex=Flexibility(modes[0].tip_participation, higher), max_solve_s=60.0)
    u, t = traj.acceleration[:, 0], traj.t
    worst = _mode_2_worst(u, t, modes[1])
    allowance = 1e-4 * k * k
    assert 0.5 * allowance <= worst <= allowance
    assert plain.t[-1] <= traj.t[-1] <= 1.017 * plain.t[-1]


def test_a_large_deflection_correction_not_settled_within_its_attempts_is_refused_saying_so(monkeypatch):
    """One correction allowed: the exact-k move planned on the linear mode leaves about 30 mm at large
    deflection, one correction does not bring it to 0.01 mm, and the refusal counts every search made."""
    import flexmove_ros.core.optimal as optimal
    from flexmove_ros.core.planning import PlanningError

    monkeypatch.setattr(optimal, "LARGE_ATTEMPTS", 1)
    with pytest.raises(PlanningError) as err:
        _paper_move(0.0)
    message = str(err.value)
    assert "mm of mode 1 at large deflection" in message
    assert message.endswith(f"against 0.01 mm, after {optimal.ATTEMPTS + 1} searches")


def test_verify_judges_large_deflection_across_the_whole_band():
    """The paper's sine planned for 0.97 k leaves least there and most at the band's far edge (1.05 k):
    verify's large-deflection residual is the worst over the band, read at nine points across it."""
    from flexmove_ros.core import residual
    from flexmove_ros.core.optimal import robustness, verify
    from flexmove_ros.core.planning import plan_sine

    modes = BEAM.modes(1)
    k = modes[0].frequency
    p = default_params("planner")
    traj = plan_sine(robot_from_params(p), limits_from_params(p), [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], 0.97 * k)
    u, t = traj.acceleration[:, 0], traj.t
    large = Elastica(BEAM, 3, ZETA)
    spec, freqs = robustness(k, ZETA, 0.05, 1e-3)
    found = verify(u, t, spec, freqs, Flexibility(modes[0].tip_participation, large=large))
    band = np.linspace(0.95 * k, 1.05 * k, 9)
    ends = [large.scaled(w / k).simulate(u, t) for w in band]
    each = [residual.free_amplitude(e.q[0, 0], e.v[0, 0], w, ZETA) for e, w in zip(ends, band)]
    assert int(np.argmax(each)) == 8 and found["large"] == pytest.approx(max(each), rel=1e-9)
    assert found["worst"] == found["large"]


def _exact_k_on_mode_1_alone():
    """The paper's move planned optimal at exact k on mode 1 alone (its participation): it swings 14 cm
    and rings mode 2 at 0.4 m/s^2."""
    mode = BEAM.modes(1)[0]
    p = default_params("planner")
    return plan_optimal(
        robot_from_params(p),
        limits_from_params(p),
        [-0.205, 0.0, 0.0],
        [0.205, 0.0, 0.0],
        mode.frequency,
        ZETA,
        0.0,
        1e-3,
        flex=Flexibility(mode.tip_participation),
    )


def test_verify_reads_mode_2_finely_and_judges_a_move_by_it():
    """Mode 2's residual is read on a grid fine enough to find its worst within 0.1 % (against a grid of
    3500 points: the paper's sine peaks between the points of a coarser one), and a move that rings mode 2
    beyond what its bound reads as mode 1 is judged by it: the exact-k move planned on mode 1 alone
    leaves next to nothing there, but 0.4 m/s^2 of mode 2."""
    from flexmove_ros.core import residual
    from flexmove_ros.core.optimal import HIGHER_FLOOR, higher_grid, robustness, verify
    from flexmove_ros.core.planning import plan_sine

    modes = BEAM.modes(2)
    k = modes[0].frequency
    p = default_params("planner")
    robot, limits = robot_from_params(p), limits_from_params(p)
    w2, g2 = modes[1].frequency, modes[1].tip_participation
    flex = Flexibility(modes[0].tip_participation, ((w2, g2),))
    spec, freqs = robustness(k, ZETA, 0.0, 1e-3)
    sine = plan_sine(robot, limits, [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0], k)
    u, t = sine.acceleration[:, 0], sine.t
    dense = higher_grid(w2, flex.higher_band, t[-1] - t[0], 400)
    truth = float(np.max(abs(g2) * dense**2 * residual.band_residual(u, t, dense, ZETA)))
    assert 0.999 * truth <= verify(u, t, spec, freqs, flex)["higher"][0] <= truth * (1 + 1e-9)
    plain = _exact_k_on_mode_1_alone()
    found = verify(plain.acceleration[:, 0], plain.t, spec, freqs, flex)
    assert found["higher"][0] > 0.1  # m/s^2
    # as mode 1: HIGHER_FLOOR (0.1 mm) of mode 1 reads HIGHER_FLOOR k^2; scaled to the exact tolerance
    as_mode1 = found["higher"][0] / (k * k) * spec.allowed / HIGHER_FLOOR
    assert found["linear"] <= spec.allowed < found["worst"] == pytest.approx(as_mode1, rel=1e-12)


def test_the_program_bounds_the_higher_modes_of_the_beam_scaled_to_the_band_ends_and_half_way():
    from flexmove_ros.core.optimal import scaled_rows

    k = BEAM.natural_frequency
    assert scaled_rows(np.linspace(0.95 * k, 1.05 * k, 9), k) == [0, 2, 6, 8]
    assert scaled_rows(np.linspace(0.9 * k, 1.1 * k, 17), k) == [0, 4, 12, 16]
    assert scaled_rows(np.array([k]), k) == []  # exact k: no band


def test_the_scaled_beams_derivatives_are_their_own_pushed_knots_or_between_their_neighbours():
    """The program's scaled beams (every frequency scaled across mode 1's band): at the band's end each
    has its own recorded inputs and the derivatives of its own pushed knots (the scaled beam simulated
    alone, here), a beam between two pushed ones the interpolation of theirs, and a chord step another
    move's own inputs with these derivatives."""
    from flexmove_ros.core.optimal import JACOBIAN_STEP, Robustness, _large_excess, lp_frequencies

    modes = BEAM.modes(2)
    k = modes[0].frequency
    large = Elastica(BEAM, 3, ZETA)
    flex = Flexibility(modes[0].tip_participation, ((modes[1].frequency, modes[1].tip_participation),), large=large)
    spec = Robustness(k, ZETA, 0.05, 1e-3)
    n, h = 30, 0.04
    t = np.arange(n + 1) * h
    u = 8.0 * np.sin(2 * np.pi * t / t[-1])
    u[0] = u[-1] = 0.0
    freqs = lp_frequencies(spec)
    corr = _large_excess(u, t, spec, flex, freqs, None, jacobian=True)
    factors = [f for f, _ in corr.scaled]
    assert factors == pytest.approx([w / k for w in freqs if not math.isclose(w, k)], rel=1e-12)
    end, between, next_pushed = (c for _, c in corr.scaled[:3])  # 0.95 k, 0.9625 k, 0.975 k
    beam = large.scaled(factors[0])
    base = beam.simulate(u, t, record=True)
    np.testing.assert_allclose(end.inputs, base.inputs[:, 0, 1:], rtol=1e-9, atol=1e-12)
    for j in (1, 13, n - 1):
        pushed = u.copy()
        pushed[j] += JACOBIAN_STEP
        moved = beam.simulate(pushed, t, record=True).inputs[:, 0, 1:]
        np.testing.assert_allclose(
            end.inputs_jac[:, :, j], (moved - base.inputs[:, 0, 1:]) / JACOBIAN_STEP, rtol=1e-6, atol=1e-9
        )
    assert not end.inputs_jac[:, :, 0].any() and not end.inputs_jac[:, :, n].any()  # at rest at both ends
    np.testing.assert_allclose(
        between.inputs_jac, 0.5 * (end.inputs_jac + next_pushed.inputs_jac), rtol=1e-9, atol=1e-12
    )
    assert not np.allclose(end.inputs_jac, next_pushed.inputs_jac, rtol=1e-3)  # they do differ
    # a chord step: another move's own inputs, these derivatives taken again
    other = _large_excess(0.9 * u, t, spec, flex, freqs, None, jacobian=True, scaled_from=corr)
    again = other.scaled[0][1]
    assert again.inputs_jac is end.inputs_jac and np.array_equal(again.knots, 0.9 * u)
    np.testing.assert_allclose(
        again.inputs, beam.simulate(0.9 * u, t, record=True).inputs[:, 0, 1:], rtol=1e-9, atol=1e-12
    )


def test_verify_reads_mode_2_on_the_beam_scaled_across_mode_1s_band(monkeypatch):
    """At large deflection mode 1's swing drives mode 2, and it differs across mode 1's band: on the
    exact-k move planned on mode 1 alone, mode 2's residual on the beam with every frequency scaled
    ranges over 0.8-2.1 m/s^2 across +-5 %.  verify's ``higher_across`` (the Duhamel integral of the
    recorded inputs, on a band shrunk to each scaled beam's own mode 2) is the worst of the end states
    each scaled beam's own simulation reaches."""
    from flexmove_ros.core import optimal, residual
    from flexmove_ros.core.optimal import robustness, verify

    modes = BEAM.modes(2)
    k = modes[0].frequency
    plain = _exact_k_on_mode_1_alone()
    u, t = plain.acceleration[:, 0], plain.t
    large = Elastica(BEAM, 3, ZETA)
    flex = Flexibility(modes[0].tip_participation, ((modes[1].frequency, modes[1].tip_participation),), large=large)
    spec, freqs = robustness(k, ZETA, 0.05, 1e-3)
    monkeypatch.setattr(optimal, "SCALED_BAND", 1e-9)
    found = verify(u, t, spec, freqs, flex)
    each = []
    for w in np.linspace(0.95 * k, 1.05 * k, 9):
        beam = large.scaled(w / k)
        end, w2 = beam.simulate(u, t), beam.frequencies[1]
        each.append(w2 * w2 * residual.free_amplitude(end.q[0, 1], end.v[0, 1], w2, ZETA))
    assert max(each) > 2 * min(each)  # it does differ across the band
    assert found["higher_across"][0] == pytest.approx(max(each), rel=1e-3)
    assert found["worst"] >= found["higher_across"][0] / (k * k) * spec.allowed / optimal._higher_allowed(spec)


def _small_sine(periods: float, distance: float = 0.02):
    """The paper's sine over ``distance`` for the beam's k, sampled at 1.5 kHz: a 1.4 mm swing, where
    the large-deflection model is the linear mode."""
    from flexmove_ros.core.profiles import SineProfile

    profile = SineProfile(distance, BEAM.natural_frequency, periods)
    t = np.minimum(np.arange(math.ceil(profile.duration * 1500) + 1) / 1500, profile.duration)
    return profile.sample(t)[2], t


def test_verify_judges_large_deflection_between_the_ends_of_the_band():
    """Given a band by its two ends, the large-deflection residual is judged across it: the sine of
    n = 2 leaves nothing at k and 1.5 k (n = 2, 3) and most in between, as the exact linear residual."""
    from flexmove_ros.core.optimal import Robustness, verify
    from flexmove_ros.core.residual import band_residual

    mode = BEAM.modes(1)[0]
    k, g = mode.frequency, mode.tip_participation
    u, t = _small_sine(2)
    flex = Flexibility(g, large=Elastica(BEAM, 1, ZETA))
    found = verify(u, t, Robustness(k, ZETA, 0.5, 1e-3), [k, 1.5 * k], flex)
    inside = g * band_residual(u, t, np.linspace(k, 1.5 * k, 9), ZETA)
    assert max(inside[0], inside[-1]) < 0.1 * max(inside)
    assert found["large"] == pytest.approx(max(inside), rel=1e-3)


def test_verify_on_large_deflection_swings_on_from_a_ringing_start():
    """A second at rest from 1 mm of mode 1: what is left is the damped free swing, on the
    large-deflection model as on the linear one."""
    from flexmove_ros.core.optimal import Robustness, verify

    mode = BEAM.modes(1)[0]
    k, x0, duration = mode.frequency, 1e-3, 1.0
    t = np.arange(1501) / 1500
    flex = Flexibility(mode.tip_participation, large=Elastica(BEAM, 3, ZETA))
    found = verify(np.zeros_like(t), t, Robustness(k, ZETA, 0.0, 1e-3), [k], flex, initial=(x0, 0.0))
    wd = k * math.sqrt(1 - ZETA**2)
    decay = math.exp(-ZETA * k * duration)
    x = decay * x0 * (math.cos(wd * duration) + ZETA * k / wd * math.sin(wd * duration))
    v = -decay * x0 * k * k / wd * math.sin(wd * duration)
    expected = math.hypot(x, (v + ZETA * k * x) / wd)
    assert found["large"] == pytest.approx(expected, rel=1e-4)
    assert found["linear"] == pytest.approx(expected, rel=1e-9)


def test_a_beam_flexibility_for_a_calibrated_k_scales_its_large_deflection_mode_to_it():
    """The plan's k may be calibrated rather than the beam model's: the large-deflection mode is then
    the beam's scaled to that k, its participation and mode 2 the beam's."""
    from flexmove_ros.core.optimal import beam_flexibility

    modes = BEAM.modes(2)
    k = 1.1 * modes[0].frequency
    flex = beam_flexibility(BEAM, 2, True, 2 * np.pi * 40.0, k, ZETA)
    assert flex.large.natural_frequency == pytest.approx(k, rel=1e-12)
    assert flex.large.accel(np.array([[1e-7, 0]]), np.zeros((1, 2)), 0.0)[0, 0] == pytest.approx(
        -k * k * 1e-7, rel=1e-6
    )
    assert flex.participation == modes[0].tip_participation
    assert flex.higher == ((modes[1].frequency, modes[1].tip_participation),)
    assert beam_flexibility(BEAM, 2, False, 2 * np.pi * 40.0, k, ZETA).large is None


def test_the_large_deflection_residual_is_in_mm_in_what_auto_says_of_a_candidate(robot, limits):
    """A candidate refused on the beam is named with what it leaves, in mm: a sine of 2.5 periods over
    20 mm leaves its closed form times mode 1's participation."""
    from flexmove_ros.core.autoselect import _beam_problem
    from flexmove_ros.core.planning import plan_sine
    from flexmove_ros.core.profiles import SineProfile

    mode = BEAM.modes(1)[0]
    k = mode.frequency
    flex = Flexibility(mode.tip_participation, large=Elastica(BEAM, 1, 0.0))  # undamped
    start, goal = np.array([-0.01, 0.0, 0.0]), np.array([0.01, 0.0, 0.0])
    traj = plan_sine(robot, limits, start, goal, k, periods=2.5)
    said = _beam_problem(traj, start, goal, 0.0, flex, k=k, zeta=0.0, tolerance_m=1e-5)
    found = re.fullmatch(r"on the object's modes and large deflection it leaves (\S+) mm \(as mode 1\)", said)
    expected = mode.tip_participation * SineProfile(0.02, k, 2.5).residual(k)
    assert float(found.group(1)) == pytest.approx(expected * 1e3, rel=2e-3)
    exact = plan_sine(robot, limits, start, goal, k, periods=2)  # leaves nothing, undamped
    assert _beam_problem(exact, start, goal, 0.0, flex, k=k, zeta=0.0, tolerance_m=1e-5) is None
    # at exact k the tolerance is the exact one (0.01 mm), whatever larger one is asked
    assert _beam_problem(traj, start, goal, 0.0, flex, k=k, zeta=0.0, tolerance_m=1e-3) is not None


def test_what_large_deflection_adds_to_a_ringing_start_is_nothing_at_small_swings():
    """The correction fed back to the program is the large-deflection end state less the linear one,
    the object's initial swing included: nil from 0.1 mm (the linear limit), some % of the swing from
    10 cm."""
    from flexmove_ros.core.optimal import Robustness, _large_excess

    mode = BEAM.modes(1)[0]
    k = mode.frequency
    flex = Flexibility(mode.tip_participation, large=Elastica(BEAM, 3, ZETA))
    t = np.linspace(0.0, 1.0, 51)
    band = np.array([0.95 * k, k, 1.05 * k])
    for swing, low, high in ((1e-4, 0.0, 1e-5), (0.1, 0.01, 0.1)):
        excess = np.abs(_large_excess(np.zeros_like(t), t, Robustness(k, ZETA, 0.05), flex, band, (swing, 0.0)).mode1)
        assert np.all((excess >= low * k * swing) & (excess <= high * k * swing)), (swing, excess)


def test_a_settle_for_the_beam_holds_on_the_independent_model_where_one_for_one_mode_rings_mode_2():
    """A 20 mm ring of mode 1 settled for the beam (participation, mode 2 bounded, large deflection;
    +-5 %) leaves at most 1 mm of mode 1 and 0.0334 m/s^2 of mode 2 (what 1 mm of mode 1 reads) on the
    Ritz model across the band; settled for one linear mode it leaves more of mode 2 than that (0.043
    m/s^2 at its own frequency, 0.3 within +-10 % of it)."""
    from flexmove_ros.core.settle import plan_settle

    k = BEAM.natural_frequency
    p = default_params("planner")
    robot, limits = robot_from_params(p), limits_from_params(p)
    ring = (0.02, 0.0)
    flex = beam_flexibility(BEAM, 3, True, 2 * np.pi * 40.0, k, ZETA)
    args = (robot, limits, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], k, ZETA, ring, 1e-3)
    beam_settle = plan_settle(*args, uncertainty=0.05, flex=flex)
    one_mode = plan_settle(*args, uncertainty=0.05)

    def left(traj, factor):
        beam = CantileverBeam(tip_mass=0.09, youngs_modulus=BEAM.youngs_modulus * factor**2)
        model = Ritz(beam, 3, ZETA)
        amplitudes = model.amplitudes(*model.run(traj.t, traj.acceleration[:, 0], initial=[ring[0], 0, 0, 0, 0, 0]))
        return float(amplitudes[0]), float(amplitudes[1] * model.frequencies[1] ** 2)

    for factor in (0.95, 1.0, 1.05):
        mode1, mode2 = left(beam_settle, factor)
        assert mode1 <= 1e-3 and mode2 <= 1e-3 * k * k, (factor, mode1, mode2)
    assert left(one_mode, 1.0)[1] > 1e-3 * k * k
