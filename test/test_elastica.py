"""The first mode at large deflection (core.elastica) and the multi-mode beam plant (plant.BeamPlant):
the linear limit exactly, and the large-deflection residuals of fast moves against an independent
nonlinear chain of rigid links (test/beam_chain.py)."""

import math

import numpy as np
import pytest
from beam_chain import matched

from flexmove_ros.core import residual
from flexmove_ros.core.beam import CantileverBeam
from flexmove_ros.core.elastica import LargeDeflectionMode, root_stress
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


def test_large_deflection_mode_is_the_linear_mode_at_small_deflection():
    mode = BEAM.modes(1)[0]
    large = LargeDeflectionMode(BEAM, mode, ZETA)
    assert large.mass(0.0) == pytest.approx(mode.modal_mass, rel=1e-6)
    assert large.participation == pytest.approx(mode.tip_participation, rel=1e-12)
    t = np.arange(0, 1501) / 1500.0
    u = 0.01 * np.sin(2 * math.pi * t)  # a 1.6 mm swing
    plant = BeamPlant([mode], ZETA, large)
    plant.simulate(u, t[1] - t[0])
    x, v = residual.end_state(u, t, mode.frequency, ZETA)
    assert (plant.q, plant.qd) == pytest.approx((mode.tip_participation * x, mode.tip_participation * v), rel=2e-4)


@pytest.mark.parametrize("uncertainty, rel", [(0.05, 0.04), (0.0, 0.08)])
def test_large_deflection_residual_agrees_with_the_nonlinear_chain(paper_moves, uncertainty, rel):
    """The move planned on one linear mode leaves far more on the real beam: the reduced model and the
    8-link chain agree on how much."""
    traj = paper_moves[uncertainty]
    u, t = traj.acceleration[:, 0], traj.t
    k = BEAM.natural_frequency
    linear = float(residual.band_residual(u, t, [k], ZETA)[0])
    plant = BeamPlant([BEAM.modes(1)[0]], ZETA, LargeDeflectionMode(BEAM, damping_ratio=ZETA))
    peak = 0.0
    for i in range(1, t.size):
        plant.step(u[i - 1], u[i], t[i] - t[i - 1])
        peak = max(peak, abs(plant.q))
    reduced = _amplitude(plant.q, plant.qd, k)
    chain = matched(BEAM, 8, ZETA)
    sol = chain.run(t, u, t[-1])
    x, v = chain.tip(sol.y[:, -1])
    independent = _amplitude(float(x), float(v), k)
    assert reduced == pytest.approx(independent, rel=rel)
    assert reduced > 1.5 * linear  # the large deflection is what matters here
    assert peak > 0.06  # tens of mm of swing during the move


def test_root_stress_of_a_static_tip_deflection():
    """sigma = E (t/2) kappa; a tip deflection d under an end load has root curvature 3 d / l^2."""
    d = 0.01
    assert float(root_stress(BEAM, 3 * d / BEAM.length**2)) == pytest.approx(
        BEAM.youngs_modulus * BEAM.thickness / 2 * 3 * d / BEAM.length**2
    )
    # the mode's own root curvature is near the static end-load shape's (a heavy tip mass)
    mode = BEAM.modes(1)[0]
    assert mode.curvature[0] == pytest.approx(3 / BEAM.length**2, rel=0.03)


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.6, 0.9])
@pytest.mark.parametrize("beam", [BEAM, CantileverBeam(tip_mass=0.05, tip_inertia=2e-5)], ids=["point", "inertia"])
def test_the_fitted_mass_and_restoring_force_are_the_energies_of_the_shape(fraction, beam):
    """m(q) and V'(q) of the fits against the kinetic and bending energy of the deflected shape,
    integrated here by the trapezoid rule and differentiated in q by central differences: the pull-back
    ``a(s) = int (1 - sqrt(1 - q^2 W'^2))`` and ``V = EI / 2 int kappa^2``, ``kappa = q W'' / sqrt(1 - q^2 W'^2)``."""
    mode = beam.modes(1)[0]
    large = LargeDeflectionMode(beam, mode, ZETA)
    x, slope, curv = mode.x, mode.slope, mode.curvature
    q, dq = fraction * large.q_max, 1e-6 * large.q_max

    def pull_back(q):
        f = 1.0 - np.sqrt(1.0 - (q * slope) ** 2)
        return np.concatenate([[0.0], np.cumsum(0.5 * np.diff(x) * (f[1:] + f[:-1]))])

    def bending(q):
        return 0.5 * beam.bending_stiffness * np.trapezoid((q * curv) ** 2 / (1.0 - (q * slope) ** 2), x)

    da = (pull_back(q + dq) - pull_back(q - dq)) / (2 * dq)
    theta = lambda q: math.asin(q * slope[-1])
    rot = (theta(q + dq) - theta(q - dq)) / (2 * dq)
    mass = (
        mode.modal_mass
        + beam.mass_per_length * np.trapezoid(da**2, x)
        + beam.tip_mass * da[-1] ** 2
        + beam.tip_inertia * (rot**2 - slope[-1] ** 2)
    )
    force = (bending(q + dq) - bending(q - dq)) / (2 * dq)
    assert large.mass(q) == pytest.approx(mass, rel=1e-5)
    assert large.restoring(q) == pytest.approx(force, rel=1e-5)
    assert large.restoring(-q) == pytest.approx(-force, rel=1e-5)  # odd in q, the mass even
    assert large.mass(-q) == large.mass(q)
    # its acceleration at rest, no input: the restoring force over the mass
    assert large.accel(q, 0.0, 0.0) == pytest.approx(-force / mass, rel=5e-4)
    assert large.beyond == 0


def test_beyond_its_reach_the_mode_is_held_at_its_edge_and_counts_it():
    large = LargeDeflectionMode(BEAM, damping_ratio=ZETA)
    edge = large.accel(large.q_max, 0.0, 0.0)
    assert large.beyond == 0
    assert large.accel(1.5 * large.q_max, 0.0, 0.0) == pytest.approx(1.5 * edge, rel=1e-12)
    assert large.beyond == 1
    assert large.mass(2.0 * large.q_max) == large.mass(large.q_max)
    # the restoring force too: the edge's stiffness, linear beyond it
    assert large.restoring(2.0 * large.q_max) == pytest.approx(2.0 * large.restoring(large.q_max), rel=1e-12)


def _second_difference_tip(states, u, h):
    """The tip's absolute acceleration from its simulated relative deflection: u + x'' by central
    differences (an independent reading of what the plant reports)."""
    x = states[:, 0]
    return u[1:-1] + (x[2:] - 2 * x[1:-1] + x[:-2]) / (h * h)


@pytest.mark.parametrize("drive", [2.0, 0.02], ids=["large swing", "near rest"])
def test_the_beam_plants_tip_acceleration_is_what_its_deflection_says(drive):
    """With the large-deflection mode swinging far (its nonlinear branch) and barely (below 2 mm and
    0.05 m/s^2: its linear branch), and two linear modes beside it."""
    h = 1 / 6000.0
    t = np.arange(0, 15001) * h
    u = drive * np.sin(2 * math.pi * 0.9 * t) * np.sin(0.5 * math.pi * t) ** 2 * (t < 2.0)  # smooth, 2 s
    plant = BeamPlant(BEAM.modes(3), ZETA, LargeDeflectionMode(BEAM, damping_ratio=ZETA))
    states, tip = plant.simulate(u, h)
    assert states[0].tolist() == [0.0, 0.0] and np.array_equal(plant.state, states[-1])
    swing = np.max(np.abs(states[:, 0]))
    assert (0.1 < swing < plant.large.q_max) if drive > 1 else (swing < 2e-3)
    reading = _second_difference_tip(states, u, h)
    np.testing.assert_allclose(tip[1:-1], reading, rtol=0, atol=1e-5 * np.max(np.abs(tip)))
    # at rest, the first reading is the input less what every mode takes of it
    at_rest = BeamPlant(BEAM.modes(3), ZETA, LargeDeflectionMode(BEAM, damping_ratio=ZETA))
    _, first = at_rest.simulate(np.array([drive, 0.0, 0.0]), h)
    taken = at_rest.participations[1:].sum() + at_rest.large.participation
    assert first[0] == pytest.approx(drive * (1.0 - taken), rel=0, abs=1e-6 * drive)  # m(0): a fit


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


def test_a_scaled_mode_has_its_frequency_and_damping_ratio_scaled_with_it():
    large = LargeDeflectionMode(BEAM, damping_ratio=ZETA)
    other = large.scaled(1.1)
    assert other.beyond == 0  # a new model: nothing beyond its reach yet
    k = 1.1 * large.natural_frequency
    assert other.natural_frequency == pytest.approx(k, rel=1e-15)
    assert large.natural_frequency == pytest.approx(BEAM.natural_frequency, rel=1e-12)  # itself unchanged
    assert other.accel(1e-7, 0.0, 0.0) == pytest.approx(-k * k * 1e-7, rel=1e-6)  # small swing: linear
    assert other.accel(0.0, 1e-3, 0.0) == pytest.approx(-2 * ZETA * k * 1e-3, rel=1e-6)
    assert other.accel(0.0, 0.0, 1.0) == pytest.approx(-large.participation, rel=1e-6)
    assert BeamPlant([(5.6, 1.0)]).damping_ratio == 0.0  # no damping unless asked


def test_the_large_deflection_mode_swings_freely_on_from_its_initial_state():
    """A second at rest from 0.1 mm (the linear limit): where it ends and the largest swing on the way
    are the damped free oscillation's, in closed form."""
    large = LargeDeflectionMode(BEAM, damping_ratio=ZETA)
    k, x0, duration = large.natural_frequency, 1e-4, 1.0
    t = np.arange(1501) / 1500
    q, v, peak = large.simulate_end(np.zeros_like(t), t, (x0, 0.0))
    wd = k * math.sqrt(1 - ZETA**2)
    decay = math.exp(-ZETA * k * duration)
    x = decay * x0 * (math.cos(wd * duration) + ZETA * k / wd * math.sin(wd * duration))
    assert q == pytest.approx(x, rel=1e-5)
    assert v == pytest.approx(-decay * x0 * k * k / wd * math.sin(wd * duration), rel=1e-5)
    assert peak == x0
