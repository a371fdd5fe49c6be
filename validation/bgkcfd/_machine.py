"""The machine a run or benchmark ran on, for its results JSON."""

from __future__ import annotations

import platform
from pathlib import Path


def machine_info() -> dict[str, str]:
    """Host name (``node``), platform and CPU model (from /proc/cpuinfo; empty if not readable)."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"node": platform.node(), "platform": platform.platform(), "cpu": cpu}
