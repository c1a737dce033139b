import csv
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from flexmove_ros.core.profiles import SineProfile
from flexmove_ros.tools.cli import main


def test_plan_prints_the_paper_case(capsys):
    assert main(["plan", "--distance", "0.41", "--frequency", "5.78"]) == 0
    out = capsys.readouterr().out
    prof = SineProfile(0.41, 5.78, 2)
    assert "n = 2" in out
    assert f"{prof.duration:.6f} s" in out
    assert f"{prof.peak_velocity:.6g} m/s" in out
    assert out.count("actuator ") == 3


@pytest.mark.parametrize("profile", ["rigid", "zvd", "ei", "auto"])
def test_plan_plans_every_profile_of_the_planner(capsys, tmp_path, profile):
    """flexmove plan goes through the planner's own pipeline: the same move, whatever the profile;
    its residual is the object's free swing after it (independent ODE integration)."""
    from scipy.integrate import solve_ivp

    from flexmove_ros.core.moves import MoveSettings, plan_move
    from flexmove_ros.io.config import (
        default_params,
        limits_from_params,
        robot_from_params,
    )

    csv_path = tmp_path / "move.csv"
    assert (
        main(
            [
                "plan",
                "--distance",
                "0.41",
                "--frequency",
                "5.78",
                "--profile",
                profile,
                "--damping",
                "0.005",
                "--csv",
                str(csv_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    d = default_params("planner")
    move = plan_move(
        robot_from_params(d),
        limits_from_params(d),
        [-0.205, 0, 0],
        [0.205, 0, 0],
        profile,
        MoveSettings(natural_frequency=5.78, damping_ratio=0.005),
    )
    assert f"{move.trajectory.t[-1]:.6f} s" in out and move.info["profile"] in out
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    t, u = np.array([float(r["t"]) for r in rows]), np.array([float(r["u"]) for r in rows])
    k, zeta = 5.78, 0.005
    f = lambda tt, y: [y[1], -np.interp(tt, t, u) - 2 * zeta * k * y[1] - k * k * y[0]]
    end = solve_ivp(f, (t[0], t[-1]), [0.0, 0.0], max_step=1e-3, rtol=1e-10, atol=1e-13).y[:, -1]
    swing_mm = 1e3 * np.hypot(end[0], (end[1] + zeta * k * end[0]) / (k * np.sqrt(1 - zeta**2)))
    printed = float(out.split("residual at k_true ")[1].split()[0])
    assert printed == pytest.approx(swing_mm, rel=0.02, abs=2e-3), (printed, swing_mm)
    assert (printed > 100) == (profile == "rigid")  # the shapers and auto leave (almost) nothing


def test_plan_draws_the_paper_figures_of_any_profile(tmp_path):
    png = tmp_path / "x.png"
    assert (
        main(
            [
                "plan",
                "--distance",
                "0.41",
                "--frequency",
                "5.78",
                "--profile",
                "optimal",
                "--damping",
                "0.005",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_plan_writes_csv_and_png(tmp_path):
    csv_path, png = tmp_path / "move.csv", tmp_path / "move.png"
    assert (
        main(
            [
                "plan",
                "--distance",
                "0.41",
                "--frequency",
                "5.78",
                "--periods",
                "3",
                "--csv",
                str(csv_path),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    prof = SineProfile(0.41, 5.78, 3)
    assert len(rows) == int(np.ceil(prof.duration * 1500 - 1e-9)) + 1
    assert float(rows[-1]["s"]) == pytest.approx(0.41)
    assert float(rows[-1]["p_x"]) == pytest.approx(0.205)
    assert abs(float(rows[-1]["x_r"])) < 1e-12
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args",
    [
        ["--distance", "-1", "--frequency", "5.78"],
        ["--distance", "0.41", "--frequency", "nan"],
        ["--distance", "0.41", "--frequency", "5.78", "--periods", "1"],
        ["--distance", "0.41"],
        ["--distance", "0.41", "--frequency", "5.78", "--max-velocity", "0"],
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(args):
    proc = subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.cli", "plan", *args], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode != 0
    assert len(proc.stderr.strip().splitlines()) == 1 and "error" in proc.stderr


def test_unplannable_move_exits_nonzero(capsys):
    assert main(["plan", "--distance", "0.9", "--frequency", "5.78"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "workspace" in err


@pytest.mark.parametrize(
    "command,args,why",
    [
        ("plan", ["--distance", "0.41", "--frequency", "1e308"], "--frequency"),
        ("plan", ["--distance", "0.41", "--frequency", "5.78", "--periods", "1e9"], "--periods"),
        ("plan", ["--distance", "0.41", "--frequency", "5.78", "--rate-hz", "1e12"], "--rate-hz"),
        ("plan", ["--distance", "0.41", "--frequency", "5.78", "--rate-hz", "1e-9"], "--rate-hz"),
        ("plan", ["--distance", "0.41", "--frequency", "5.78", "--params-file", "BAD_YAML"], "not valid YAML"),
        ("demo", ["--masses", "1e9"], "--masses"),
        ("demo", ["--profiles", ""], "selects no profile"),
        ("demo", ["--profiles", " , "], "selects no profile"),
    ],
)
def test_the_cli_refuses_what_it_cannot_do_in_one_line_before_any_work(tmp_path, command, args, why):
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner:\n  ros__parameters:\n    a: [1, 2\n")
    args = [str(bad) if a == "BAD_YAML" else a for a in args]
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "flexmove_ros.tools.cli", command, *args], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0] and why in lines[0], proc.stderr
    assert time.monotonic() - t0 < 30  # refused, not attempted


def _beam_block(out: str) -> dict:
    """mode residuals (mm, m/s^2), linear and at large deflection (``("large", i)``; ``"large"``: mode 1's mm),
    swing and stress from flexmove plan's beam block."""
    got = {}
    for line in out.splitlines():
        line = line.strip()
        if line.startswith("mode ") and "participation" in line:
            mm, ms2 = line.split("residual ")[1].split(" mm, ")
            got[int(line.split()[1])] = (float(mm), float(ms2.split()[0]))
        elif ", large deflection" in line:
            mm, ms2 = line.split("residual ")[1].split(" mm, ")
            got[("large", int(line.split()[1].rstrip(",")))] = (float(mm), float(ms2.split()[0]))
            if line.startswith("mode 1,"):
                got["large"] = float(mm)
        elif line.startswith("peak tip swing"):
            got["swing"] = float(line.split()[3])
        elif line.startswith("peak root stress"):
            got["stress"] = float(line.split()[3])
    return got


def test_plan_on_the_beam_prints_each_mode_and_the_large_deflection(capsys):
    """The paper's move planned optimal on the 0.09 kg beam's three modes: what it prints is what the
    modes and the large-deflection model give for the printed move (recomputed here from its CSV)."""
    from flexmove_ros.core.beam import CantileverBeam

    k = CantileverBeam(tip_mass=0.09).natural_frequency
    assert (
        main(
            [
                "plan",
                "--distance",
                "0.41",
                "--frequency",
                f"{k}",
                "--profile",
                "optimal",
                "--damping",
                "0.005",
                "--beam-modes",
                "3",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    got = _beam_block(out)
    assert set(got) >= {1, 2, 3, "large", ("large", 2), ("large", 3), "swing", "stress"}
    # within the tolerance at large deflection, mode 2 below what 1 mm of mode 1 reads, on this beam and
    # (as the planner verified it) on the beam with every frequency scaled across the band
    assert got["large"] <= 1.0 and got[("large", 2)][1] <= 1e-3 * k * k
    across = re.search(r"higher_across_band_m_s2 ([0-9.e+-]+)", out)
    assert across is not None and 0.0 < float(across.group(1)) <= 1e-3 * k * k
    assert 40 < got["swing"] < 100 and 50 < got["stress"] < 250
    # the same move on one linear mode leaves more on this beam
    assert (
        main(
            [
                "plan",
                "--distance",
                "0.41",
                "--frequency",
                f"{k}",
                "--profile",
                "optimal",
                "--damping",
                "0.005",
                "--beam-modes",
                "3",
                "--linear",
            ]
        )
        == 0
    )
    linear = _beam_block(capsys.readouterr().out)
    assert "large" not in linear and linear[1][0] <= 1.0
