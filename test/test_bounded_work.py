"""Every request's work is bounded before it is allocated (duration floor, max_duration, sample and
knot counts), for every profile, in the core and in the CLI."""

import math
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest

from flexmove_ros.core.moves import PROFILES, MoveSettings, plan_move
from flexmove_ros.core.planning import Limits, PlanningError, TooMuchWork, duration_floor, plan_rigid
from flexmove_ros.core.rigid import RigidProfile

START, GOAL = [-0.205, 0.0, 0.0], [0.205, 0.0, 0.0]
LIMITS = ("max_velocity", "max_acceleration", "max_jerk", "actuator_max_velocity", "actuator_max_acceleration")


@pytest.mark.parametrize("limit", LIMITS)
@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_a_tiny_limit_is_refused_at_once_and_small(robot, limits, profile, limit):
    tiny = Limits(**{**limits.__dict__, limit: 1e-9})
    tracemalloc.start()
    t0 = time.process_time()
    try:
        with pytest.raises(TooMuchWork, match="max_duration"):
            plan_move(robot, tiny, START, GOAL, profile, MoveSettings(5.78, damping_ratio=0.005))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.process_time() - t0 < 1.0
    assert peak < 300e6


def test_the_floor_is_each_limit_alone(robot, limits):
    """Below every rigid time-optimal move (ruckig), and equal to it where one limit alone binds."""
    L = 0.41
    loose = dict(
        max_velocity=1e3, max_acceleration=1e5, max_jerk=1e7, actuator_max_velocity=1e3, actuator_max_acceleration=1e5
    )
    for name, value, closed_form in (
        ("max_jerk", 200.0, (32 * L / 200.0) ** (1 / 3)),
        ("max_acceleration", 10.0, 2 * math.sqrt(L / 10.0)),
        ("max_velocity", 0.01, L / 0.01),
    ):
        lim = Limits(**{**loose, name: value})
        assert duration_floor(robot, lim, START, GOAL) == pytest.approx(closed_form, rel=1e-12)
        assert RigidProfile.move(L, lim.max_velocity, lim.max_acceleration, lim.max_jerk).duration == pytest.approx(
            closed_form, rel=2e-3
        )
    rng = np.random.default_rng(3)
    for _ in range(20):
        lim = Limits(**{name: getattr(limits, name) * 10 ** rng.uniform(-1.5, 0.5) for name in LIMITS})
        try:
            rigid = plan_rigid(robot, lim, START, GOAL, 500.0)
        except PlanningError:
            continue
        assert duration_floor(robot, lim, START, GOAL) <= rigid.duration * (1 + 1e-9)


def test_a_move_longer_than_max_duration_is_refused_though_the_floor_is_below(robot, limits):
    with pytest.raises(TooMuchWork, match="longer than max_duration 5 s"):
        plan_move(robot, limits, START, GOAL, "sine", MoveSettings(5.78, periods=6, max_duration=5.0))
    # optimal and auto never search or screen beyond it
    slow = Limits(**{**limits.__dict__, "max_acceleration": 7e-4})  # a floor of 48 s
    assert duration_floor(robot, slow, START, GOAL) < 60.0
    with pytest.raises(PlanningError, match="max_duration"):
        plan_move(robot, slow, START, GOAL, "optimal", MoveSettings(5.78, max_duration=49.0))
    try:
        move = plan_move(robot, slow, START, GOAL, "auto", MoveSettings(5.78, max_duration=49.0))
    except TooMuchWork:
        pass
    else:
        assert move.trajectory.duration <= 49.0


@pytest.mark.parametrize("limit", ["--max-acceleration", "--max-jerk", "--max-velocity", "--actuator-max-acceleration"])
def test_the_cli_refuses_the_same_requests_in_one_line_exit_2(limit):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "flexmove_ros.tools.cli",
            "plan",
            "--profile",
            "auto",
            "--distance",
            "0.41",
            "--frequency",
            "5.78",
            limit,
            "1e-9",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "max_duration 60 s" in lines[0], proc.stderr
