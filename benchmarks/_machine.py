"""What machine a benchmark ran on (shared by the benchmark scripts)."""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo, else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def nproc() -> str:
    """The cores this process may use, as ``nproc`` prints them."""
    return subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
