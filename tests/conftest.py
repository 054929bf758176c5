import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def run_cli(tmp_path):
    """Run ``python -m dfwopt ARGS`` in a subprocess; returns CompletedProcess."""
    import subprocess

    def _run(*args, cwd=None, timeout=600):
        env = dict(os.environ)
        return subprocess.run([sys.executable, "-m", "dfwopt", *map(str, args)],
                              capture_output=True, text=True, cwd=cwd or tmp_path,
                              timeout=timeout, env=env)
    return _run
