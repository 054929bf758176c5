"""The machine a benchmark ran on, measured when it runs (imported by the benchmark scripts)."""
from __future__ import annotations

import os
import platform


def machine() -> str:
    """``load average L on N cores (CPU), Python V``: the 1-minute load average, the cores this
    process may use, the processor name where the platform gives one."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cpu = platform.processor() or platform.machine()
    return f"load average {load:.2f} on {cores} cores ({cpu}), Python {platform.python_version()}"
