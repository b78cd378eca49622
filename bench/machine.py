"""What the benchmarks ran on: CPU model and core count, for bench/RESULTS.md."""

import os
import platform
from pathlib import Path


def cpu_model():
    """CPU model name from /proc/cpuinfo (platform.processor() elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def describe():
    """One line: CPU model, cores, Python version."""
    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"
