"""Progress lines of a run: how far it is, wall time and ETA.

One printer for every run ``bgkcfd`` watches: a LIGGGHTS run (its thermo
lines give the step, `ThermoProgress`; a case folder's input, whose number of
steps is not known, without an ETA) and a coupled run (the CFD log gives the
simulated time, ``bgkcfd._coupled``). Plain lines, not a live bar: they read
the same in a terminal, a log file and CI output.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


class Progress:
    """Prints ``<label><position>  wall W s  ETA E s`` at most every ``every_seconds``.

    Parameters
    ----------
    start, end
        The run's first and last position (step, simulated time, ...); the ETA
        assumes the rest goes at the pace so far. ``end`` None: a run whose end
        is not known, lines ``<label><position>  wall W s`` without an ETA.
    label
        Prefix of each line, e.g. ``"[settling] "``.
    position
        Format of the position, with the fields ``value`` (where the run is, from
        ``start``) and ``end``; e.g. ``"t = {value:.4g} / {end:.4g} s"``.
    every_seconds
        Minimum wall time between two lines (the last one, at ``end``, always prints).
    stream
        Where the lines go (default: ``sys.stderr`` when it is made).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> p = Progress(0, 100, label="[box] ", position="step {value:.0f}/{end:.0f}", stream=out)
    >>> p.update(100)
    >>> out.getvalue().split("  ")[0]
    '[box] step 100/100'
    """

    def __init__(self, start: float, end: float | None, *, label: str = "",
                 position: str = "{value:.4g} / {end:.4g}", every_seconds: float = 2.0,
                 stream: TextIO | None = None) -> None:
        self.start_value, self.end = start, end
        self.label, self.position = label, position
        self.every = every_seconds
        self.stream = stream if stream is not None else sys.stderr
        self.started = time.monotonic()
        self.last = -math.inf

    def due(self) -> bool:
        """Whether a line would print now (lets a caller skip reading its position in between)."""
        return time.monotonic() - self.last >= self.every

    def update(self, value: float) -> None:
        """Print a line for ``value`` if one is due or the run has reached its end."""
        now = time.monotonic()
        if now - self.last < self.every and (self.end is None or value < self.end):
            return
        self.last = now
        wall = now - self.started
        line = f"{self.label}{self.position.format(value=value, end=self.end)}  wall {wall:6.1f} s"
        if self.end is not None:
            done = value - self.start_value
            eta = wall / done * (self.end - value) if done > 0 else math.nan
            line += f"  ETA {eta:6.1f} s"
        self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """The closing line: ``<label>done in W s``."""
        self.stream.write(f"{self.label}done in {time.monotonic() - self.started:.1f} s\n")
        self.stream.flush()


class ThermoSteps:
    """The step of each thermo row of a LIGGGHTS log read line by line (rows between a thermo header
    ``Step ...`` and the run's ``Loop time`` line); None for every other line."""

    def __init__(self) -> None:
        self.in_thermo = False

    def step(self, line: str) -> int | None:
        words = line.split()
        if words[:1] == ["Step"]:
            self.in_thermo = True
        elif words[:2] == ["Loop", "time"]:
            self.in_thermo = False
        elif self.in_thermo and len(words) >= 2 and words[0].isdigit():
            return int(words[0])
        return None


class ThermoProgress:
    """Callable for ``run_liggghts(on_line=...)``: a `Progress` line from the step of LIGGGHTS' thermo lines.

    Parameters
    ----------
    total_steps
        Steps of the run being watched (counted from its first thermo line): lines ``step N/total ... ETA``.
        None: an input whose number of steps is not known; lines ``step N  wall W s`` with LIGGGHTS' own
        step number.
    label
        Prefix of each line.
    every_seconds
        Minimum wall time between two lines.
    stream
        Where the lines go (default: ``sys.stderr`` when it is made).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> watch = ThermoProgress(None, label="[box] ", every_seconds=0, stream=out)
    >>> for line in ["Step Atoms", "100 8000", "Loop time of 1 on 1 procs"]:
    ...     watch(line)
    >>> out.getvalue().split("  ")[0]
    '[box] step 100'
    """

    def __init__(self, total_steps: int | None, *, label: str = "", every_seconds: float = 2.0,
                 stream: TextIO | None = None) -> None:
        position = "step {value:.0f}" if total_steps is None else "step {value:.0f}/{end:.0f}"
        self.progress = Progress(0, total_steps, label=label, position=position, every_seconds=every_seconds,
                                 stream=stream)
        self.counted = total_steps is not None
        self.step0: int | None = None
        self.thermo = ThermoSteps()

    def __call__(self, line: str) -> None:
        step = self.thermo.step(line)
        if step is None:
            return
        if self.step0 is None:
            self.step0 = step
        self.progress.update(step - self.step0 if self.counted else step)

    def finish(self) -> None:
        """The closing line: ``<label>done in W s``."""
        self.progress.finish()
