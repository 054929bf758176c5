"""The example design script runs on the public API and gives the design it asks for."""
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "design_script.py"


@pytest.mark.skipif(not SCRIPT.exists(), reason="needs the source tree's examples/")
def test_design_script_changes_energy_and_envelope_and_solves(tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1.500 kWh" in r.stdout.split("in all")[1]
    # same section, 1.5x the energy: 1.5x the 1 kWh rotor's 142.1 kg, over n modules
    n = int(r.stdout.split("flywheel: ")[1].split(" module")[0])
    mass = float(r.stdout.split("mass ")[1].split(" kg")[0])
    total = float(r.stdout.split("in all ")[1].split(" m, ")[1].split(" kg")[0])
    assert total == pytest.approx(1.5 * 142.09, rel=1e-3)
    assert n * mass == pytest.approx(total, rel=1e-3) and n >= 2
    assert "ppmd: " in r.stdout and "verified True" in r.stdout
    assert (tmp_path / "result.json").exists() and (tmp_path / "report.html").exists()
