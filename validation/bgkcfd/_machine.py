"""The machine a run or benchmark ran on, for its results JSON."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path


def machine_info() -> dict[str, str | int]:
    """Host name (``node``), platform, CPU model (from /proc/cpuinfo; empty if not readable) and the number of
    logical CPUs (``cores``)."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"node": platform.node(), "platform": platform.platform(), "cpu": cpu, "cores": os.cpu_count() or 0}


# tracked files that runs write (committed results, pictures, rendered reports): not a change of the code
RESULT_PATHS = (":(exclude,glob)cases/*/results/**", ":(exclude,glob)validation/*.md",
                ":(exclude,glob)validation/benchmarks/*.json", ":(exclude,glob)validation/benchmarks/*.png",
                ":(exclude,glob)validation/benchmarks/*.md")


def provenance(command: str) -> dict[str, object]:
    """What made a results file: the command, the git commit of the checkout (and
    whether its tracked files differed from it, other than the results and the
    reports rendered from them, which a chain of runs writes as it goes), the
    machine and its load average.

    Parameters
    ----------
    command
        The command line that produced the results, as a user would type it.
    """
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str:
        try:
            out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            return ""
        return out.stdout.strip() if out.returncode == 0 else ""

    commit = git("rev-parse", "HEAD")
    dirty = bool(git("status", "--porcelain", "--untracked-files=no", "--", ".", *RESULT_PATHS)) if commit else None
    try:
        load = [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        load = []
    return {"command": command, "commit": commit or "unknown", "dirty": dirty, "machine": machine_info(),
            "load_average": load}
