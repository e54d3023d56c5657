"""One description of the machine a measurement ran on, for every benchmark's JSON (no ROS, no simulator)."""

from __future__ import annotations

import os
import platform
from pathlib import Path

__all__ = ["machine_description"]


def machine_description() -> str:
    """"Linux x86_64, 2 CPU cores, <CPU model>, Python 3.11.7" (the model from /proc/cpuinfo where it exists)."""
    model = ""
    try:
        model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                      if line.startswith("model name")), "")
    except OSError:
        pass
    return (f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU cores, "
            f"{model or platform.processor() or 'unknown CPU'}, Python {platform.python_version()}")
