import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmove_ros.core.planning import plan_sine
from flexmove_ros.core.plant import SingleModePlant
from flexmove_ros.core.sensor import STANDARD_GRAVITY, SensorModel
from flexmove_ros.core.simulation import RigConfig, VirtualRig, platform_motion

START = 1_800_000_000 * 10**9


@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_plant_is_exact_for_piecewise_linear_input(zeta):
    k = 6.0
    plant = SingleModePlant(k, zeta)
    h = 0.01
    t = np.arange(0, 1.0 + h / 2, h)
    u = np.sin(7 * t) + 0.3 * t
    states, tip = plant.simulate(u, h)

    def rhs(tt, y):
        return [y[1], -np.interp(tt, t, u) - 2 * zeta * k * y[1] - k * k * y[0]]

    y = np.zeros(2)
    for i in range(1, t.size):
        y = solve_ivp(rhs, (t[i - 1], t[i]), y, method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
        assert np.allclose(states[i], y, rtol=1e-8, atol=1e-13)
    assert tip[-1] == pytest.approx(-(k * k * y[0] + 2 * zeta * k * y[1]), rel=1e-8)
    # step() and simulate() agree
    p2 = SingleModePlant(k, zeta)
    for i in range(1, t.size):
        p2.step(u[i - 1], u[i], h)
    assert np.allclose(p2.state, states[-1], rtol=1e-12)


def test_sensor_model_round_trip_saturation_and_quantisation():
    s = SensorModel(sensitivity_v_per_g=1.0, offset_v=0.1, range_g=5.0)
    a = np.array([-3.0, 0.0, 9.80665])
    assert np.allclose(s.to_accel(s.to_volts(a)), a)
    assert s.to_volts(STANDARD_GRAVITY) == pytest.approx(1.1)
    assert s.saturated([0.1, 5.2, 6.0, 9.9999, -10.0]).tolist() == [False, True, True, True, True]
    q = s.quantize(np.array([0.123456, 12.0]))
    assert abs(q[0] - 0.123456) <= s.lsb_v / 2 and q[1] < 10.0
    with pytest.raises(ValueError):
        SensorModel(sensitivity_v_per_g=0.0)


def test_platform_motion_inverts_the_actuator_motion(robot, limits):
    traj = plan_sine(robot, limits, [-0.1, 0.05, -0.02], [0.15, -0.05, 0.1], 5.78)
    p, pd, pdd = platform_motion(robot, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    assert np.allclose(p, traj.position, atol=1e-13)
    assert np.allclose(pd, traj.velocity, atol=1e-12)
    assert np.allclose(pdd, traj.acceleration, atol=1e-11)


@pytest.mark.parametrize("ratio", [0.9, 1.0, 1.03, 1.1])
def test_rig_residual_matches_closed_form(robot, limits, ratio):
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78)
    k_true = 5.78 * ratio
    rig = VirtualRig(robot, RigConfig(natural_frequency=k_true, damping_ratio=0.0))
    rig.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    grid = START + 333_333 + np.arange(0, 6 * 1500) * 666_667  # another clock's grid
    measured, _volts, true = rig.samples(grid)
    assert np.array_equal(measured, true)  # no noise, no bias
    after = grid > START + traj.t[-1] * 1e9
    amplitude = np.max(np.abs(true[after])) / k_true**2
    expected = traj.profile.residual(k_true)
    if ratio == 1.0:
        assert amplitude < 1e-6
    else:
        assert amplitude == pytest.approx(expected, rel=0.005)
    # before the move the object is at rest and the sensor reads nothing
    assert np.all(true[grid < START] == 0.0)


def test_a_rig_read_before_its_first_setpoint_reads_rest_and_then_the_same_move(robot, limits):
    """Samples asked for before the drive has any setpoint (a call with none engaged) read an object
    at rest, and leave the rig to simulate the move that follows exactly as a twin read only from
    then on."""
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, periods=2.5)  # leaves it ringing
    cfg = RigConfig(natural_frequency=5.78, damping_ratio=0.0)
    early, twin = VirtualRig(robot, cfg), VirtualRig(robot, cfg)
    for rig in (early, twin):
        rig.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    before = START - np.arange(1500, 0, -1) * 666_667
    grid = START + np.arange(0, 3 * 1500) * 666_667
    assert np.array_equal(early.samples(before)[2], np.zeros(before.size))
    moved = early.samples(grid)[2]
    assert np.array_equal(moved, twin.samples(grid)[2])
    assert np.all(np.isfinite(moved)) and np.max(np.abs(moved[grid > START + traj.t[-1] * 1e9])) > 0.05


def test_rig_noise_bias_reset_and_direction(robot, limits):
    traj = plan_sine(robot, limits, [0, -0.2, 0], [0, 0.2, 0], 5.78)
    cfg = RigConfig(
        natural_frequency=6.3, damping_ratio=0.0, direction=(0.0, 1.0, 0.0), noise_std=0.01, bias=0.05, seed=3
    )
    rig = VirtualRig(robot, cfg)
    rig.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    grid = START + np.arange(-1500, 4 * 1500) * 666_667
    measured, _, true = rig.samples(grid)
    rest = grid < START
    assert np.mean(measured[rest]) == pytest.approx(0.05, abs=0.002)
    assert np.std(measured[rest]) == pytest.approx(0.01, rel=0.1)
    assert np.max(np.abs(true[grid > START + traj.t[-1] * 1e9])) > 0.1
    where = rig.actual_positions.copy()
    rig.reconfigure(cfg)
    assert np.array_equal(rig.actual_positions, where)  # a new object: the actuators stay where they are
    later = grid[-1] + np.arange(1, 100) * 666_667
    _, _, true2 = rig.samples(later)
    # back at rest, the move is over; what is left is the servos' exponential settling (~1e-13 m/s^2)
    assert np.max(np.abs(true2)) < 1e-9
    # an object whose flexible axis is across the move does not swing
    across = VirtualRig(robot, RigConfig(natural_frequency=6.3, direction=(1.0, 0.0, 0.0)))
    across.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    _, _, t3 = across.samples(grid)
    # all that reaches it is the servos' contouring error: actuator x follows the leg geometry of a
    # y move about 2/w = 4 ms late, a platform error along x below 0.1 mm
    assert np.max(np.abs(t3)) < 1e-3 * np.max(np.abs(true))


def test_a_change_of_object_takes_effect_at_its_own_time_whatever_was_simulated_before(robot, limits):
    """``reconfigure_at``: samples up to its time are those of the object the rig carried (a twin rig
    never reconfigured gives the same), the rest those of the new one at rest, in one call or many."""
    traj = plan_sine(robot, limits, [-0.205, 0, 0], [0.205, 0, 0], 5.78, periods=2.5)  # leaves it ringing
    cfg = RigConfig(natural_frequency=5.78, damping_ratio=0.0)
    end = START + round(traj.t[-1] * 1e9)
    change = end + 500_000_000  # half a second after the move, while it rings
    grid = START + np.arange(0, 5 * 1500) * 666_667
    rigs = [VirtualRig(robot, cfg) for _ in range(3)]
    for rig in rigs:
        rig.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    twin, whole, batched = rigs
    stiffer = RigConfig(natural_frequency=9.0, damping_ratio=0.0)
    whole.reconfigure_at(change, stiffer)
    batched.reconfigure_at(change, stiffer)
    _, _, ringing = twin.samples(grid)
    _, _, a = whole.samples(grid)
    b = np.concatenate([batched.samples(part)[2] for part in np.array_split(grid, 17)])
    before = grid <= change
    assert np.max(np.abs(ringing[before & (grid > end)])) > 0.05  # it rings until then
    assert np.array_equal(a[before], ringing[before]) and np.array_equal(b[before], ringing[before])
    # from then on: the new object, at rest on a robot at rest
    assert np.max(np.abs(a[~before])) < 1e-9 and np.array_equal(a, b)
    assert whole.config is stiffer and twin.config is cfg
    # a change at a sample's own time: that sample is still the old object's, and none is lost
    exact = VirtualRig(robot, cfg)
    exact.add_move(START, traj.t, traj.joint_position, traj.joint_velocity, traj.joint_acceleration)
    at = int(grid[2000])
    exact.reconfigure_at(at, stiffer)
    c = exact.samples(grid)[2]
    assert c.size == grid.size and np.array_equal(c[grid <= at], ringing[grid <= at])
    # a time already simulated takes effect at once; a configuration that is none is refused at once
    whole.reconfigure_at(START, cfg)
    assert whole.config is cfg
    with pytest.raises(ValueError, match="direction must be a non-zero 3-vector"):
        whole.reconfigure_at(int(grid[-1]) + 10**9, RigConfig(5.78, direction=(0.0, 0.0, 0.0)))


def test_the_rig_describes_what_it_carries_and_builds_that_plant():
    from flexmove_ros.core.beam import CantileverBeam
    from flexmove_ros.core.plant import BeamPlant

    one = RigConfig(natural_frequency=6.3, damping_ratio=0.01)
    assert one.describe() == "k = 6.3 rad/s, zeta = 0.01, one linear mode"
    assert isinstance(one.plant(), SingleModePlant) and one.plant().natural_frequency == 6.3
    beam = CantileverBeam(tip_mass=0.09)
    w = [m.frequency for m in beam.modes(3)]
    three = RigConfig(natural_frequency=beam.natural_frequency, beam=beam)
    assert three.describe() == (
        f"k = {w[0]:.5g} rad/s, zeta = 0.005, the beam's 3 modes ({w[0]:.4g}, {w[1]:.4g}, {w[2]:.4g} rad/s), "
        "the first 3 at large deflection"
    )
    plant = three.plant()
    assert isinstance(plant, BeamPlant) and plant.large is not None and plant.large.shapes == 3
    np.testing.assert_allclose(plant.frequencies, w, rtol=1e-12)
    single = RigConfig(natural_frequency=w[0], beam=beam, modes=1, large_deflection=False)
    assert single.describe() == f"k = {w[0]:.5g} rad/s, zeta = 0.005, the beam's 1 mode ({w[0]:.4g} rad/s)"
    assert single.plant().large is None and single.plant().frequencies.size == 1


def test_the_rig_reads_through_the_sensor_it_is_given(robot):
    """volts = offset + sensitivity * a / g: a sensor with its own sensitivity and offset reads the same
    true acceleration as other volts."""
    sensor = SensorModel(sensitivity_v_per_g=0.25, offset_v=0.1)
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0, quantize=True), sensor=sensor)
    t = np.arange(1, 11, dtype=np.int64) * 666_667
    _, volts, true = rig.samples(t)
    np.testing.assert_allclose(volts, sensor.quantize(0.1 + 0.25 * true / STANDARD_GRAVITY), rtol=0, atol=1e-12)


def test_setpoints_that_differ_in_length_are_refused_with_the_reason(robot):
    rig = VirtualRig(robot, RigConfig(natural_frequency=6.0))
    with pytest.raises(ValueError) as err:
        rig.command([1, 2, 3], np.zeros((3, 3)), velocities=np.zeros((2, 3)))
    assert str(err.value) == "setpoint times, positions, velocities and accelerations differ in length"
