"""The beam at large deflection (core.elastica) and the multi-mode beam plant (plant.BeamPlant): the
linear limit exactly, the equations against the energies and an independent Ritz model
(test/beam_ritz.py), and the residuals of fast moves against it and a nonlinear chain of rigid links
(test/beam_chain.py)."""

import math

import numpy as np
import pytest
from beam_chain import matched
from beam_ritz import Ritz

from flexmove_ros.core import residual
from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.elastica import Elastica, root_stress
from flexmove_ros.core.optimal import plan_optimal
from flexmove_ros.core.plant import BeamPlant, SingleModePlant
from flexmove_ros.io.config import default_params, limits_from_params, robot_from_params

BEAM = CantileverBeam(tip_mass=0.09)
ZETA = 0.005


def _amplitude(x, v, k, zeta=ZETA):
    wd = k * math.sqrt(1 - zeta * zeta)
    return math.hypot(x, (v + zeta * k * x) / wd)


@pytest.fixture(scope="module")
def paper_moves():
    """The paper's 0.41 m move, optimal as planned on one linear mode: +-5 % / 1 mm and exact k."""
    p = default_params("planner")
    robot, limits = robot_from_params(p), limits_from_params(p)
    start, goal = np.array([-0.205, 0.0, 0.0]), np.array([0.205, 0.0, 0.0])
    return {u: plan_optimal(robot, limits, start, goal, BEAM.natural_frequency, ZETA, u, 1e-3) for u in (0.05, 0.0)}


def test_beam_plant_of_one_unit_mode_is_the_single_mode_plant():
    u, h = 3.0 * np.sin(np.linspace(0.0, 6.0, 3000)), 0.002
    single = SingleModePlant(5.6, 0.01).simulate(u, h)
    beam = BeamPlant([(5.6, 1.0)], 0.01).simulate(u, h)
    assert np.allclose(single[0], beam[0], rtol=0, atol=1e-14) and np.allclose(single[1], beam[1], rtol=0, atol=1e-13)


def test_each_linear_mode_leaves_its_participation_times_the_closed_form():
    modes = BEAM.modes(3)
    t = np.arange(0, 1501) / 1500.0
    u = 4.0 * np.sin(2 * math.pi * t) ** 3
    plant = BeamPlant(modes, ZETA)
    plant.simulate(u, t[1] - t[0])
    for m, (y, yd) in zip(modes, plant.modal):
        x, v = residual.end_state(u, t, m.frequency, ZETA)
        assert (y, yd) == pytest.approx((m.tip_participation * x, m.tip_participation * v), rel=1e-6, abs=1e-12)


def test_the_elastica_is_the_linear_modes_at_small_deflection():
    modes = BEAM.modes(3)
    large = Elastica(BEAM, 3, ZETA)
    assert large.frequencies == pytest.approx([m.frequency for m in modes], rel=1e-12)
    assert large.participations == pytest.approx([m.tip_participation for m in modes], rel=1e-6)
    t = np.arange(0, 1501) / 1500.0
    u = 0.01 * np.sin(2 * math.pi * t)  # a 1.6 mm swing
    swing = large.simulate(u, t)
    for m, q, qd in zip(modes, swing.q[0], swing.v[0]):
        x, v = residual.end_state(u, t, m.frequency, ZETA)
        assert (q, qd) == pytest.approx((m.tip_participation * x, m.tip_participation * v), rel=3e-4, abs=1e-10)


@pytest.mark.parametrize("uncertainty", [0.05, 0.0])
def test_the_elastica_agrees_with_an_independent_ritz_model_and_the_chain(paper_moves, uncertainty):
    """The move planned on one linear mode leaves far more on the real beam: the elastica (Gauss
    quadrature, RK4) and the test's own Ritz model (trapezoid rule, DOP853) agree to a hair on mode 1 and
    mode 2; the 8-link chain, which converges to them as its links shorten, within its own error."""
    traj = paper_moves[uncertainty]
    u, t = traj.acceleration[:, 0], traj.t
    k = BEAM.natural_frequency
    linear = float(residual.band_residual(u, t, [k], ZETA)[0])
    large = Elastica(BEAM, 3, ZETA)
    swing = large.simulate(u, t)
    ours = Ritz(BEAM, 3, ZETA).amplitudes(swing.q[0], swing.v[0])
    oracle = Ritz(BEAM, 3, ZETA)
    theirs = oracle.amplitudes(*oracle.run(t, u))
    assert ours[0] == pytest.approx(theirs[0], rel=1e-3)
    assert ours[1] == pytest.approx(theirs[1], rel=1e-2)  # mode 2: 0.1-0.5 m/s^2
    assert ours[1] * large.frequencies[1] ** 2 > 0.05
    chain = matched(BEAM, 8, ZETA)
    x, v = chain.tip(chain.run(t, u, t[-1], rtol=1e-7).y[:, -1])  # to 25 %: a loose tolerance is plenty
    assert _amplitude(float(x), float(v), k) == pytest.approx(ours[0], rel=0.25)
    assert ours[0] > 1.5 * linear  # the large deflection is what matters here
    assert swing.peak_deflection[0] > 0.06  # tens of mm of swing during the move


def test_root_stress_of_a_static_tip_deflection():
    """sigma = E (t/2) kappa; a tip deflection d under an end load has root curvature 3 d / l^2."""
    d = 0.01
    assert float(root_stress(BEAM, 3 * d / BEAM.length**2)) == pytest.approx(
        BEAM.youngs_modulus * BEAM.thickness / 2 * 3 * d / BEAM.length**2
    )
    # the mode's own root curvature is near the static end-load shape's (a heavy tip mass)
    mode = BEAM.modes(1)[0]
    assert mode.curvature[0] == pytest.approx(3 / BEAM.length**2, rel=0.03)


@pytest.mark.parametrize("beam", [BEAM, CantileverBeam(tip_mass=0.05, tip_inertia=2e-5)], ids=["point", "inertia"])
def test_a_free_swing_keeps_its_energy(beam):
    """Undamped and let go from 120 mm (every shape a little displaced, moving), the elastica's
    kinetic plus bending energy, computed by the test's own Ritz model from the shape, stays what it was:
    every term of its equations (the foreshortening inertia, its velocity terms, the curvature's
    stiffening) is the Lagrangian's."""
    large, oracle = Elastica(beam, 3, 0.0), Ritz(beam, 3, 0.0, every=8)
    q, v = np.array([[0.12, 4e-5, -3e-6]]), np.array([[0.2, -2e-3, 1e-3]])
    start = sum(oracle.energy(q[0], v[0]))
    h, energies = 2e-4, []
    for _ in range(1500):  # 0.3 s: a quarter period and more, through the largest curvature
        q, v = large.step(q, v, 0.0, 0.0, h)
        energies.append(sum(oracle.energy(q[0], v[0])))
    assert max(abs(e - start) for e in energies) < 2e-5 * start
    assert min(energies) < start  # it did swing: not a state that stood still
    assert large.beyond == 0


def test_the_elastica_is_the_independent_model_at_any_state():
    """q'' at a deflected, moving state with the base accelerating: the same as the test's model's."""
    large, oracle = Elastica(BEAM, 3, ZETA), Ritz(BEAM, 3, ZETA, every=4)
    for q, v, u in [([0.14, 5e-5, -4e-6], [0.9, 3e-3, -1e-3], 9.0), ([-0.05, -1e-5, 2e-6], [-0.3, 1e-3, 0.0], -4.0)]:
        ours = large.accel(np.array([q]), np.array([v]), u)[0]
        theirs = oracle.rhs(0.0, np.r_[q, v], lambda _: u)[3:]
        np.testing.assert_allclose(ours, theirs, rtol=2e-5, atol=1e-6 * np.max(np.abs(theirs)))


def test_below_the_linear_branchs_threshold_a_free_swing_is_its_linear_modes_to_a_hair():
    """The beam plant steps a free swing of mode 1 under FREE_BELOW (20 mm) as the linear modes: the
    elastica's own free swing from there reads within 1e-4 of it over the monitor's 3 periods, and
    ends within 0.01 mm of it."""
    from flexmove_ros.core.plant import FREE_BELOW as LINEAR_BELOW

    large = Elastica(BEAM, 3, ZETA)
    linear = BeamPlant(list(zip(large.frequencies, large.participations)), ZETA)
    linear._y = [[LINEAR_BELOW, 0.0], [0.0, 0.0], [0.0, 0.0]]
    q, v, h = np.array([[LINEAR_BELOW, 0.0, 0.0]]), np.zeros((1, 3)), 1 / 1500
    ours, theirs = [LINEAR_BELOW], [LINEAR_BELOW]
    for _ in range(int(3 * 2 * math.pi / large.natural_frequency / h)):
        q, v = large.step(q, v, 0.0, 0.0, h)
        linear.step(0.0, 0.0, h)
        ours.append(float(q[0, 0]))
        theirs.append(linear._y[0][0])
    assert np.ptp(ours) == pytest.approx(np.ptp(theirs), rel=1e-4)
    assert abs(ours[-1] - theirs[-1]) < 1e-5


def test_beyond_its_reach_the_elastica_is_held_at_its_edge_and_counts_it():
    large = Elastica(BEAM, 3, ZETA)
    edge = 0.9 / np.max(np.abs(BEAM.modes(1)[0].slope))  # mode 1 alone at the reach's slope
    assert np.all(np.isfinite(large.accel(np.array([[0.99 * edge, 0, 0]]), np.zeros((1, 3)), 0.0)))
    assert large.beyond == 0
    assert np.all(np.isfinite(large.accel(np.array([[1.5 * edge, 0, 0]]), np.zeros((1, 3)), 0.0)))
    assert large.beyond == 1
    with pytest.raises(ValueError, match=r"shapes must be an integer in 1\.\.3"):
        Elastica(BEAM, 4)


def _second_difference_tip(states, u, h):
    """The tip's absolute acceleration from its simulated relative deflection: u + x'' by central
    differences (an independent reading of what the plant reports)."""
    x = states[:, 0]
    return u[1:-1] + (x[2:] - 2 * x[1:-1] + x[:-2]) / (h * h)


@pytest.mark.parametrize("drive", [2.0, 0.02], ids=["large swing", "near rest"])
def test_the_beam_plants_tip_acceleration_is_what_its_deflection_says(drive):
    """With the elastica swinging far (its nonlinear branch) and barely (below 2 mm and 0.05 m/s^2: its
    linear branch), and a linear mode beside it."""
    h = 1 / 6000.0
    t = np.arange(0, 15001) * h
    u = drive * np.sin(2 * math.pi * 0.9 * t) * np.sin(0.5 * math.pi * t) ** 2 * (t < 2.0)  # smooth, 2 s
    plant = BeamPlant(BEAM.modes(4), ZETA, Elastica(BEAM, 3, ZETA))
    states, tip = plant.simulate(u, h)
    assert states[0].tolist() == [0.0, 0.0] and np.array_equal(plant.state, states[-1])
    swing = np.max(np.abs(states[:, 0]))
    assert (0.1 < swing < 0.2) if drive > 1 else (swing < 2e-3)
    reading = _second_difference_tip(states, u, h)
    np.testing.assert_allclose(tip[1:-1], reading, rtol=0, atol=1e-5 * np.max(np.abs(tip)))
    # at rest, the first reading is the input less what every mode takes of it
    at_rest = BeamPlant(BEAM.modes(4), ZETA, Elastica(BEAM, 3, ZETA))
    _, first = at_rest.simulate(np.array([drive, 0.0, 0.0]), h)
    taken = at_rest.participations.sum()
    assert first[0] == pytest.approx(drive * (1.0 - taken), rel=0, abs=1e-9 * drive)


def test_the_single_mode_plant_simulates_on_from_its_state():
    h, k = 1 / 1500.0, 5.78
    plant = SingleModePlant(k, ZETA)
    plant.state = np.array([2e-3, -0.01])
    u = 0.5 * np.cos(np.arange(3000) * h * 3.0)
    states, tip = plant.simulate(u, h)
    assert states[0].tolist() == [2e-3, -0.01] and np.array_equal(plant.state, states[-1])
    np.testing.assert_allclose(tip[1:-1], _second_difference_tip(states, u, h), rtol=0, atol=1e-5 * np.max(np.abs(tip)))
    again, _ = plant.simulate(u[:2], h)  # on from where it stopped
    np.testing.assert_array_equal(again[0], states[-1])


def test_a_scaled_elastica_has_every_frequency_scaled_and_its_damping_ratio_kept():
    large = Elastica(BEAM, 3, ZETA)
    other = large.scaled(1.1)
    assert other.frequencies == pytest.approx(1.1 * large.frequencies, rel=1e-15)
    assert large.natural_frequency == pytest.approx(BEAM.natural_frequency, rel=1e-12)  # itself unchanged
    k = other.natural_frequency
    small = np.array([[1e-7, 0.0, 0.0]])
    assert other.accel(small, np.zeros((1, 3)), 0.0)[0, 0] == pytest.approx(-k * k * 1e-7, rel=1e-6)
    assert other.accel(np.zeros((1, 3)), np.array([[1e-3, 0, 0]]), 0.0)[0, 0] == pytest.approx(-2 * ZETA * k * 1e-3)
    assert other.accel(np.zeros((1, 3)), np.zeros((1, 3)), 1.0)[0] == pytest.approx(-large.participations)
    # a batch of factors at once: each row its own beam
    swing = large.simulate(np.full(301, 0.5), np.linspace(0.0, 0.3, 301), factors=(1.0, 1.1))
    alone = other.simulate(np.full(301, 0.5), np.linspace(0.0, 0.3, 301))
    np.testing.assert_allclose(swing.q[1], alone.q[0], rtol=1e-12)
    assert BeamPlant([(5.6, 1.0)]).damping_ratio == 0.0  # no damping unless asked


def test_two_swings_of_one_move_joined_are_the_batch_of_both():
    """The planner's derivative rows are simulated after the band's, which verify already has."""
    large = Elastica(BEAM, 3, ZETA)
    t = np.linspace(0.0, 0.3, 301)
    u = np.c_[np.sin(20 * t), 2 * np.sin(20 * t), np.cos(20 * t)] * 5.0
    both = large.simulate(u, t, factors=(1.0, 1.1, 0.9), record=True)
    joined = large.simulate(u[:, :1], t, record=True).joined(
        large.simulate(u[:, 1:], t, factors=(1.1, 0.9), record=True)
    )
    for field in ("q", "v", "peak_deflection", "peak_root_curvature", "inputs"):
        np.testing.assert_allclose(getattr(joined, field), getattr(both, field), rtol=1e-9, atol=1e-12)
    assert joined.q.shape == (3, 3) and joined.inputs.shape[1] == 3
    with pytest.raises(ValueError, match="different steps"):
        joined.joined(large.simulate(u[:, :1], t[:200]))
