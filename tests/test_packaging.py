"""The wheel ships the problem and study files (names resolve from an installed wheel)."""
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not (ROOT / "pyproject.toml").exists(), reason="needs the source tree")
def test_wheel_contains_shipped_problems_and_studies(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                        str(tmp_path), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (whl,) = tmp_path.glob("dfwopt-*.whl")
    names = zipfile.ZipFile(whl).namelist()
    for p in (ROOT / "problems").glob("*.toml"):
        assert f"dfwopt/_data/problems/{p.name}" in names
    for p in (ROOT / "studies").glob("*.toml"):
        assert f"dfwopt/_data/studies/{p.name}" in names
    assert "dfwopt/cli.py" in names
    entry = [n for n in names if n.endswith("entry_points.txt")]
    assert entry and "dfwopt = dfwopt.cli:main" in zipfile.ZipFile(whl).read(entry[0]).decode()
