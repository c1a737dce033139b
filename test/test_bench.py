"""The stream benchmark's machine-floor role accounts for every tick it paces."""

import json
import subprocess
import sys


def test_bare_loop_accounts_for_every_tick():
    out = subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.bench", "bare-loop", "1000", "0.3", "0"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    result = json.loads(out.strip().splitlines()[-1])
    assert result["expected"] == 301
    assert result["published"] + result["overruns"] == 301
    assert result["stalls"] <= result["overruns"] and result["refused"] is None
    assert 0.0 <= result["lateness_p50"] < 1e-3  # every published tick within its period


def test_bench_plan_compares_the_sampled_path_with_every_setpoint():
    out = subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.cli", "bench", "plan", "--calls", "3"],
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    ).stdout
    rows = {
        line.rsplit(None, 5)[0].strip(): line.rsplit(None, 5)[1:]
        for line in out.splitlines()
        if line.lstrip().startswith(("plan_move", "stop"))
    }
    assert set(rows) == {
        "plan_move, path_rate_hz default",
        "plan_move, every setpoint (baseline)",
        "plan_move, profile optimal",
        "stop (empty call)",
    }, out
    # the 2.17 s move: 219 poses at 100 Hz (the last kept), 3263 at every setpoint
    assert rows["plan_move, path_rate_hz default"][0] == "219", out
    assert rows["plan_move, every setpoint (baseline)"][0] == "3263", out
    assert rows["plan_move, every setpoint (baseline)"][-1] == "1.000", out
    assert "planned_trajectory of that move (3263 points): encoded as bytes" in out
    assert "target: plan_move p99 < 20 ms" in out


def test_bench_profiles_puts_the_optimal_move_beside_the_candidates():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "flexmove_ros.tools.cli",
            "bench",
            "profiles",
            "--distance",
            "0.41",
            "--frequency",
            "5.78",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        check=True,
    ).stdout
    line = next(x for x in out.splitlines() if x.strip().startswith("optimal:"))
    duration = float(line.split("optimal: ")[1].split(" s")[0])
    screened = float(line.split("fastest screened (")[1].split(") ")[1].split(",")[0])
    assert duration <= 1.5 and screened > 1.3, line  # shorter than ZVD's 2.3 s by far
    assert "planned in p50" in line
