"""The progress printer of every run bgkcfd watches (bgkcfd._progress): a run with a known end (ETA) and
one without (a case folder's LIGGGHTS input), fed with lines as LIGGGHTS prints them. No run is started."""

from __future__ import annotations

import io
import re

import pytest

from bgkcfd import _progress
from bgkcfd._progress import Progress, ThermoProgress

LOG = ["LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)", "Setting up run ...", "Step Atoms KinEng",
       "100 8000 1.5", "WARNING: a message between thermo rows (x.cpp:1)", "150 8000 1.2", "200 8000 1.0",
       "Loop time of 0.5 on 1 procs for 100 steps with 8000 atoms", "Step Atoms KinEng", "200 8000 1.0",
       "300 8000 0.8", "Loop time of 0.5 on 1 procs for 100 steps with 8000 atoms"]


class Clock:
    """time.monotonic of _progress, advanced by hand."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.t = 1000.0
        monkeypatch.setattr(_progress.time, "monotonic", lambda: self.t)


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Clock:
    return Clock(monkeypatch)


def test_known_end_prints_position_wall_and_eta_at_most_every_interval(clock: Clock) -> None:
    out = io.StringIO()
    p = Progress(0.0, 1.0, label="[bed] ", position="t = {value:.4g} / {end:.4g} s", every_seconds=2.0,
                 stream=out)
    clock.t += 1.0
    p.update(0.25)          # first line: always due
    clock.t += 1.0
    p.update(0.5)           # 1 s later: not due
    clock.t += 1.0
    p.update(0.6)           # 2 s after the first line
    clock.t += 0.5
    p.update(1.0)           # the end always prints
    p.finish()
    assert out.getvalue().splitlines() == [
        "[bed] t = 0.25 / 1 s  wall    1.0 s  ETA    3.0 s",
        "[bed] t = 0.6 / 1 s  wall    3.0 s  ETA    2.0 s",
        "[bed] t = 1 / 1 s  wall    3.5 s  ETA    0.0 s",
        "[bed] done in 3.5 s",
    ]


def test_eta_is_not_a_number_before_the_run_moves(clock: Clock) -> None:
    out = io.StringIO()
    Progress(5.0, 10.0, position="{value:g}/{end:g}", stream=out).update(5.0)
    assert out.getvalue() == "5/10  wall    0.0 s  ETA    nan s\n"


def test_unknown_end_prints_position_and_wall_without_eta(clock: Clock) -> None:
    out = io.StringIO()
    p = Progress(0, None, label="[box] ", position="step {value:.0f}", every_seconds=5.0, stream=out)
    p.update(10)
    clock.t += 4.0
    p.update(20)            # not due: an unknown end never forces a line
    clock.t += 1.0
    p.update(30)
    p.finish()
    assert out.getvalue().splitlines() == ["[box] step 10  wall    0.0 s", "[box] step 30  wall    5.0 s",
                                           "[box] done in 5.0 s"]


def test_thermo_progress_counts_the_steps_of_the_run_from_its_first_thermo_row(clock: Clock) -> None:
    out = io.StringIO()
    watch = ThermoProgress(200, label="[box] ", every_seconds=0.0, stream=out)
    for line in LOG:
        clock.t += 1.0
        watch(line)
    watch.finish()
    lines = out.getvalue().splitlines()
    assert [ln.split("  ")[0] for ln in lines[:-1]] == [
        "[box] step 0/200", "[box] step 50/200", "[box] step 100/200", "[box] step 100/200", "[box] step 200/200"]
    assert all(re.search(r"  wall +[\d.]+ s  ETA +([\d.]+|nan) s$", ln) for ln in lines[:-1])
    assert lines[-1] == "[box] done in 12.0 s"


def test_thermo_progress_without_a_total_prints_liggghts_steps_without_eta(clock: Clock) -> None:
    out = io.StringIO()
    watch = ThermoProgress(None, label="[mybox] ", every_seconds=0.0, stream=out)
    for line in LOG:
        clock.t += 1.0
        watch(line)
    watch.finish()
    assert out.getvalue().splitlines() == [
        "[mybox] step 100  wall    4.0 s", "[mybox] step 150  wall    6.0 s", "[mybox] step 200  wall    7.0 s",
        "[mybox] step 200  wall   10.0 s", "[mybox] step 300  wall   11.0 s", "[mybox] done in 12.0 s"]


def test_lines_go_to_stderr_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    Progress(0, None, position="step {value:.0f}").update(3)
    assert capsys.readouterr().err.startswith("step 3  wall ")
