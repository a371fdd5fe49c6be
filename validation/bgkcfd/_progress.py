"""Progress of a LIGGGHTS run from its thermo lines: step, sim time, wall time, ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ThermoProgress:
    """Callable for ``run_liggghts(on_line=...)`` that prints a progress line.

    Parameters
    ----------
    total_steps
        Steps of the run being watched.
    label
        Prefix of each line.
    every_seconds
        Minimum wall time between two lines.
    """

    def __init__(self, total_steps: int, *, label: str = "", every_seconds: float = 2.0,
                 stream: TextIO = sys.stderr) -> None:
        self.total = total_steps
        self.label = label
        self.every = every_seconds
        self.stream = stream
        self.start = time.monotonic()
        self.last = -1e9
        self.step0: int | None = None

    def __call__(self, line: str) -> None:
        words = line.split()
        if len(words) < 2 or not words[0].isdigit():
            return
        step = int(words[0])
        if self.step0 is None:
            self.step0 = step
        now = time.monotonic()
        done = step - self.step0
        if now - self.last < self.every and done < self.total:
            return
        self.last = now
        wall = now - self.start
        eta = wall / done * (self.total - done) if done > 0 else float("nan")
        self.stream.write(f"{self.label}step {done}/{self.total}  wall {wall:6.1f} s  ETA {eta:6.1f} s\n")
        self.stream.flush()
