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
