"""flexmove calibrate over real DDS on the simulated plant: the k and zeta it finds, and what it refuses."""

import subprocess
import sys

import pytest
import yaml
from test_tuning_e2e import start, stop, wait_for_samples  # the same node set

from flexmove_ros.core.beam import CantileverBeam

pytestmark = pytest.mark.timeout(600)


@pytest.mark.parametrize("mass", [0.02, 0.09])
def test_calibrate_finds_k_and_zeta_of_the_simulated_plant(probe, tmp_path, mass):
    k_true = CantileverBeam(tip_mass=mass).natural_frequency
    zeta = 0.01
    procs = start(
        tmp_path,
        ["-p", f"natural_frequency:={0.95 * k_true}"],
        ["-p", f"sim.tip_mass:={mass}", "-p", f"sim.damping_ratio:={zeta}", "-p", "sim.noise_std:=0.002"],
        monitor=False,
    )
    try:
        wait_for_samples(probe, procs)
        out = tmp_path / "cal"
        proc = subprocess.run(
            [sys.executable, "-m", "flexmove_ros.tools.cli", "calibrate", "--moves", "2", "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        doc = yaml.safe_load((out / "calibration.yaml").read_text())["planner"]["ros__parameters"]
        assert doc["natural_frequency"] == pytest.approx(k_true, rel=0.005)
        assert doc["damping_ratio"] == pytest.approx(zeta, rel=0.2)
        assert (out / "fits.png").stat().st_size > 5000
        # the planner's parameters are as they were
        assert probe.get_param("planner", "natural_frequency") == pytest.approx(0.95 * k_true)
        assert probe.get_param("planner", "periods") == 0.0
    finally:
        stop(procs)


def test_calibrate_refuses_when_there_is_nothing_to_measure(probe, tmp_path):
    # the beam flexes across the moves: the accelerometer sees noise only, whatever k is planned with (a
    # stiffer one than the rig's makes the moves and their windows short)
    procs = start(
        tmp_path,
        ["-p", "natural_frequency:=20.0"],
        ["-p", "sim.direction:=[0.0, 1.0, 0.0]", "-p", "sim.noise_std:=0.002"],
        monitor=False,
    )
    try:
        wait_for_samples(probe, procs)
        out = tmp_path / "cal"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "flexmove_ros.tools.cli",
                "calibrate",
                "--moves",
                "2",
                "--out",
                str(out),
                "--travel",
                "0.1",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 1
        assert "not writing a result" in proc.stderr and "noise" in proc.stderr
        assert not (out / "calibration.yaml").exists()
    finally:
        stop(procs)
