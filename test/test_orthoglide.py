import math

import numpy as np
import pytest

from flexmove_ros.core.orthoglide import Orthoglide


def _inside(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(robot.workspace_min, robot.workspace_max, (n, 3))
    ok = np.array([robot.check(p) is None for p in pts])
    return pts[ok]


def test_legs_have_their_length(robot):
    pts = _inside(robot, 500)
    rho = robot.inverse(pts)
    for i in range(3):
        joint = np.zeros_like(pts)
        joint[:, i] = rho[:, i]
        assert np.allclose(np.linalg.norm(pts - joint, axis=1), robot.leg_length, rtol=0, atol=1e-13)


def test_inverse_forward_round_trip(robot):
    pts = _inside(robot, 2000, seed=1)
    assert len(pts) > 500
    assert np.max(np.abs(robot.forward(robot.inverse(pts)) - pts)) < 1e-12
    rho = robot.inverse(pts)
    assert np.max(np.abs(robot.inverse(robot.forward(rho)) - rho)) < 1e-12


def test_forward_picks_the_isotropic_assembly_mode(robot):
    L = robot.leg_length
    assert np.allclose(robot.forward([L, L, L]), 0.0, atol=1e-15)
    # the other root of the quadratic would put the platform at 2L/3 on every axis
    assert not np.allclose(robot.forward([L, L, L]), 2 * L / 3)


def test_jacobian_is_identity_at_isotropic_point(robot):
    assert np.array_equal(robot.jacobian(np.zeros(3)), np.eye(3))
    assert np.allclose(robot.transmission_factors(np.zeros(3)), 1.0)


def test_jacobian_against_finite_differences(robot):
    pts = _inside(robot, 50, seed=2)
    h = 1e-6
    for p in pts:
        num = np.column_stack([(robot.inverse(p + h * e) - robot.inverse(p - h * e)) / (2 * h) for e in np.eye(3)])
        assert np.allclose(robot.jacobian(p), num, atol=1e-8)
    # vectorised form agrees with the per-point one
    assert np.allclose(robot.jacobian(pts), np.stack([robot.jacobian(p) for p in pts]))


def test_path_derivatives_against_finite_differences(robot):
    rng = np.random.default_rng(3)
    for p in _inside(robot, 20, seed=4):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        rho, d1, d2 = robot.path_derivatives(p, d)
        h = 1e-4
        f = lambda s: robot.inverse(p + s * d)
        assert np.allclose(rho, f(0.0), atol=1e-15)
        assert np.allclose(d1, (f(h) - f(-h)) / (2 * h), atol=1e-7)
        assert np.allclose(d2, (f(h) - 2 * f(0.0) + f(-h)) / h**2, atol=1e-5)
        assert np.allclose(d1, robot.jacobian(p) @ d, atol=1e-14)


def test_reference_move_is_legal(robot):
    line = np.outer(np.linspace(-0.205, 0.205, 401), [1.0, 0, 0])
    assert robot.check(line) is None


def test_outside_workspace_refused_with_reason(robot):
    v = robot.check([robot.workspace_max[0] + 0.01, 0, 0])
    assert v is not None and v.kind == "workspace" and "workspace" in v.message


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_workspace_box_is_closed_and_nothing_beyond_it_passes(robot, axis):
    """Its faces belong to it (within 1e-12 m of rounding); a micrometre beyond either face does not."""
    for bound, beyond in ((robot.workspace_min, -1e-6), (robot.workspace_max, 1e-6)):
        p = np.zeros(3)
        p[axis] = bound[axis]
        assert robot.check(p) is None or robot.check(p).kind != "workspace"
        p[axis] = bound[axis] + beyond
        v = robot.check(p)
        assert v is not None and v.kind == "workspace", (axis, bound[axis] + beyond)


def test_near_singularity_refused_with_reason(robot):
    # the corner (+,+,+) of the box folds the legs towards a singular configuration
    corner = np.array(robot.workspace_max)
    v = robot.check(corner)
    assert v is not None and v.kind == "singularity" and "transmission" in v.message
    tf = robot.transmission_factors(corner)
    assert tf[0] < robot.transmission_min or tf[-1] > robot.transmission_max
    # the message gives the smallest and the largest factor (here three distinct ones), and the bounds
    edge = np.array([robot.workspace_max[0], robot.workspace_max[1], 0.0])
    tf = robot.transmission_factors(edge)
    assert tf[0] < tf[1] < tf[2]
    assert robot.check(edge).message.endswith(
        f"velocity transmission factors {tf[0]:.3f}..{tf[2]:.3f} outside "
        f"[{robot.transmission_min:g}, {robot.transmission_max:g}]"
    )


def test_stroke_refused_with_reason():
    robot = Orthoglide(0.5, (-0.3,) * 3, (0.3,) * 3, (0.4,) * 3, (0.6,) * 3)
    v = robot.check([0.15, 0, 0])  # rho_x = 0.65 > 0.6
    assert v is not None and v.kind == "stroke" and "stroke" in v.message


def test_path_check_names_the_first_bad_sample(robot):
    line = np.outer(np.linspace(0.0, 0.4, 41), [1.0, 0, 0])
    v = robot.check(line)
    assert v is not None and v.kind == "workspace"
    assert line[v.index, 0] > robot.workspace_max[0] and line[v.index - 1, 0] <= robot.workspace_max[0]


def test_nonfinite_and_unreachable_points(robot):
    assert robot.check([np.nan, 0, 0]).kind == "invalid"
    big = Orthoglide(0.1, (-1,) * 3, (1,) * 3, (-5,) * 3, (5,) * 3)
    assert big.check([0.0, 0.09, 0.09]).kind == "singularity"  # legs cannot reach
    assert np.all(np.isnan(big.inverse([0.0, 0.09, 0.09])[[0]]))


@pytest.mark.parametrize(
    "kwargs",
    [dict(leg_length=0), dict(workspace_min=(0.3, 0, 0)), dict(stroke_min=(1, 1, 1)), dict(transmission_min=1.5)],
)
def test_bad_geometry_refused(kwargs):
    base = dict(
        leg_length=0.5,
        workspace_min=(-0.2,) * 3,
        workspace_max=(0.2,) * 3,
        stroke_min=(0.1,) * 3,
        stroke_max=(0.8,) * 3,
    )
    with pytest.raises(ValueError):
        Orthoglide(**(base | kwargs))


def test_transmission_factors_are_inverse_singular_values(robot):
    pts = _inside(robot, 200, seed=5)
    expected = np.sort(1.0 / np.linalg.svd(robot.jacobian(pts), compute_uv=False), axis=-1)
    assert np.allclose(robot.transmission_factors(pts), expected, rtol=1e-10)


def test_a_machine_description_is_checked_field_by_field_with_the_reason():
    ok = dict(
        leg_length=0.5,
        workspace_min=[-0.3, -0.3, -0.3],
        workspace_max=(0.3, 0.3, 0.3),
        stroke_min=(0.4,) * 3,
        stroke_max=(0.6,) * 3,
    )
    robot = Orthoglide(**ok)
    assert robot.workspace_min == (-0.3, -0.3, -0.3) and isinstance(robot.workspace_min, tuple)
    assert (robot.transmission_min, robot.transmission_max) == (0.5, 2.0)
    assert Orthoglide(**ok, transmission_min=0.01, transmission_max=1.01).transmission_max == 1.01
    refusals = [
        ({"leg_length": 0.0}, "leg_length must be > 0 m, got 0.0"),
        ({"leg_length": math.inf}, "leg_length must be > 0 m, got inf"),
        ({"stroke_max": (0.6, 0.6)}, "stroke_max must be three finite numbers (m), got (0.6, 0.6)"),
        (
            {"workspace_min": (-0.3, math.nan, 0.0)},
            "workspace_min must be three finite numbers (m), got (-0.3, nan, 0.0)",
        ),
        ({"workspace_max": (0.3, -0.3, 0.3)}, "workspace_min must be below workspace_max on every axis"),
        ({"stroke_min": (0.4, 0.6, 0.4)}, "stroke_min must be below stroke_max on every actuator"),
        ({"transmission_min": 0.0}, "transmission bounds must satisfy 0 < min < 1 < max"),
        ({"transmission_min": 1.0}, "transmission bounds must satisfy 0 < min < 1 < max"),
        ({"transmission_max": 1.0}, "transmission bounds must satisfy 0 < min < 1 < max"),
    ]
    for change, why in refusals:
        with pytest.raises(ValueError) as err:
            Orthoglide(**{**ok, **change})
        assert str(err.value) == why, change


def test_a_path_check_names_the_first_bad_sample_of_each_kind():
    short = Orthoglide(0.2, (-0.3,) * 3, (0.3,) * 3, (-1.0,) * 3, (1.0,) * 3)
    v = short.check([[0.0, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.25, 0.0], [0.0, 0.28, 0.0]])
    assert (v.kind, v.index) == ("singularity", 2) and "out of reach of the legs" in v.message
    v = short.check([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [math.nan, 0.0, 0.0]])
    assert (v.kind, v.index, v.message) == ("invalid", 2, "point 2 is not finite: [nan, 0.0, 0.0]")
    v = short.check(np.zeros((2, 2)))
    assert (v.kind, v.index, v.message) == ("invalid", 0, "points must be N x 3, got shape (2, 2)")
