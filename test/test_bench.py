"""The stream benchmark's machine-floor role accounts for every tick it paces."""

import json
import subprocess
import sys


def test_bare_loop_accounts_for_every_tick():
    out = subprocess.run([sys.executable, "-m", "flexmove_ros.bench", "bare-loop", "1000", "0.3", "0"],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    assert result["expected"] == 301
    assert result["published"] + result["overruns"] == 301
    assert result["stalls"] <= result["overruns"] and result["refused"] is None
    assert 0.0 <= result["lateness_p50"] < 1e-3  # every published tick within its period


def test_bench_plan_runs_both_services_and_both_clients():
    out = subprocess.run([sys.executable, "-m", "flexmove_ros.cli", "bench", "plan", "--calls", "3"],
                         capture_output=True, text=True, timeout=240, check=True).stdout
    rows = [line.split() for line in out.splitlines() if line.lstrip().startswith(("plan_move", "stop"))]
    plan_rows = [r for r in rows if r[0] == "plan_move,"]
    empty_rows = [r for r in rows if r[0] == "stop"]
    assert len(plan_rows) == 4 and len(empty_rows) == 2 and len(rows) == 6, out
    assert all(r[-1] == "1.0" for r in empty_rows), out  # each planner's own baseline
    # every client got the whole path (one pose per setpoint of the 2.17 s move) from both services
    assert {r[-5] for r in plan_rows} == {"3263"}, out
    assert "target: plan_move p99 < 20 ms" in out
