"""``flexmove bench profiles``: every candidate profile's duration and worst-case residual over the
frequency band, the optimal move beside them as ratios, and its planning time."""

from __future__ import annotations

import time

import numpy as np

from .common import print_table


def bench_profiles(cases, uncertainty: float, tolerance_mm: float, damping: float) -> int:
    from ...core.autoselect import plan_auto
    from ...core.planning import PlanningError
    from ...io.config import default_params, limits_from_params, robot_from_params

    params = default_params("planner")
    robot, limits = robot_from_params(params), limits_from_params(params)
    print(
        f"flexmove bench profiles: worst-case residual over k (1 ± {uncertainty:g}), damping {damping:g}, "
        f"tolerance {tolerance_mm:g} mm; baseline: the shortest integer-n sine profile within the same bound"
    )
    for distance, k in cases:
        start, goal = np.array([-distance / 2, 0, 0]), np.array([distance / 2, 0, 0])
        print(f"\nL = {distance:g} m, k = {k:g} rad/s ({k / (2 * np.pi):.3f} Hz)")
        t0 = time.perf_counter()
        try:
            choice = plan_auto(
                robot,
                limits,
                start,
                goal,
                k,
                damping_ratio=damping,
                uncertainty=uncertainty,
                tolerance_m=tolerance_mm * 1e-3,
            )
        except PlanningError as exc:
            print(f"  auto refuses: {exc}")
            continue
        sine = _print_choice(choice, time.perf_counter() - t0)
        _bench_optimal(
            robot,
            limits,
            start,
            goal,
            k,
            damping=damping,
            uncertainty=uncertainty,
            tolerance_mm=tolerance_mm,
            choice=choice,
            sine=sine,
        )
    return 0


def _print_choice(choice, elapsed: float):
    """auto's candidates, shortest first, and its choice against the shortest sine within the bound
    (returned, None if there is none)."""
    rows = [
        [
            ("-> " if c.chosen else "   ") + c.name,
            f"{c.duration:.3f}",
            f"{c.peak_acceleration:.3f}",
            f"{c.worst_residual * 1e3:.3f}",
            "yes" if c.feasible else "",
            c.note[:60],
        ]
        for c in sorted(choice.candidates, key=lambda c: c.duration)
    ]
    print_table(["candidate", "duration s", "peak accel m/s²", "worst residual mm", "within", "note"], rows)
    sine = choice.shortest_sine()
    ratio = choice.candidate.duration / sine.duration if sine else float("nan")
    print(
        f"  auto: {choice.candidate.name}, {choice.candidate.duration:.3f} s, worst case "
        f"{choice.candidate.worst_residual * 1e3:.3f} mm; shortest sine within the bound: "
        f"{sine.name if sine else 'none'} {sine.duration if sine else float('nan'):.3f} s; "
        f"ratio auto / sine = {ratio:.3f} (target <= 0.5 for the paper's case); chosen in {elapsed * 1e3:.0f} ms"
    )
    return sine


def _bench_optimal(
    robot, limits, start, goal, k, damping, uncertainty, tolerance_mm, choice, sine, repeats: int = 11
) -> None:
    """The optimal move beside the screened candidates: its duration as ratios to them, and its
    planning time (p50/p99 of ``repeats`` plans, the first one, warming up scipy, left out)."""
    from ...core.moves import MoveSettings, plan_move
    from ...core.planning import PlanningError

    times = []
    settings = MoveSettings(
        k, damping_ratio=damping, frequency_uncertainty=uncertainty, residual_tolerance=tolerance_mm * 1e-3
    )
    try:
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            traj = plan_move(robot, limits, start, goal, "optimal", settings=settings).trajectory
            times.append(time.perf_counter() - t0)
    except PlanningError as exc:
        print(f"  optimal refuses: {exc}")
        return
    ms = np.array(times[1:]) * 1e3
    d = traj.t[-1]
    best = min((c for c in choice.candidates if c.feasible), key=lambda c: c.duration)
    print(
        f"  optimal: {d:.3f} s, worst case {traj.profile.worst_residual * 1e3:.3f} mm (verified on the samples at "
        f"81 frequencies); each candidate's duration / optimal: fastest screened ({best.name}) "
        f"{best.duration / d:.3f}, shortest sine {sine.duration / d if sine else float('nan'):.3f}; "
        f"planned in p50 {np.percentile(ms, 50):.0f} ms, p99 {np.percentile(ms, 99):.0f} ms "
        "(targets: 150 and 400 ms for the paper's case)"
    )
