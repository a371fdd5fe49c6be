"""Running a coupled LIGGGHTS + OpenFOAM case from its folder.

A coupled case folder holds ``coupled.toml``, a LIGGGHTS input and an
OpenFOAM case::

    case/
      coupled.toml         what to run (below)
      dem/in.dem           LIGGGHTS input, uses ${endpoint} ${interval} ${timeout} ${dt} ${steps}
      cfd/                 OpenFOAM case for bgkParcelFoam; constant/couplingProperties
                           has  zmqParcelSourceCoeffs { #include "couplingRun" }

``coupled.toml``::

    [dem]
    input = "dem/in.dem"
    ranks = 1
    timestep = 1e-4          # DEM dt [s]
    variables = {}           # extra -var NAME VALUE for the input
    [cfd]
    case = "cfd"
    ranks = 1
    prepare = ["blockMesh"]  # run once, before decomposePar
    split = "z"              # more than one rank: slabs across this axis (method simple)
    [coupling]
    interval = 10            # DEM steps per exchange
    timeout = 60             # s, both sides

End time and CFD time step come from ``cfd/system/controlDict``. The run
checks before starting that the coupling window (interval x DEM dt) is a whole
number of CFD steps and that the end time is a whole number of windows.

Checkpoints and restart. The DEM input also gets ``${checkpoint}``, the DEM
steps between two CFD writes (``writeInterval``, 0 when the CFD does not write
at fixed simulated times), ``${restart}`` (0 or 1) and ``${restartfile}``; an
input that checkpoints says::

    if "${restart} == 0" then "read_data parcels.data" else "read_restart ${restartfile}"
    ...
    restart ${checkpoint} restart.*

so that it writes ``dem/restart.<step>`` whenever the CFD writes a time
directory. ``run_coupled(folder, restart=True)`` continues from the latest
time that has both (a CFD time directory and the DEM restart file of the same
step): the CFD starts from it (``startFrom startTime``, ``startTime`` set in
the controlDict), the DEM reads the restart file and runs the remaining steps
to ``endTime``; the logs of the earlier runs are kept as ``log.<code>.1``,
``.2``, ... A CFD restarted from a time after 0 checks that its first exchange
is at that time.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from ._liggghts import find_launcher, mpi_environment

_REPO = Path(__file__).resolve().parents[2]
OPENFOAM_ENV = _REPO / "openfoam-solver" / "env.sh"


class CoupledRunError(RuntimeError):
    """A coupled run could not start or one of its codes failed."""


@dataclass
class CoupledCase:
    """The settings of a coupled case folder (see module docstring)."""

    folder: Path
    dem_input: Path
    dem_ranks: int
    dem_dt: float
    dem_variables: dict[str, str]
    cfd_case: Path
    cfd_ranks: int
    prepare: list[str]
    interval: int
    timeout: float
    split_axis: str = "z"
    cfd_dt: float = 0.0
    end_time: float = 0.0
    write_interval: float = 0.0
    start_time: float = 0.0
    start_name: str = "0"
    restart_file: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def window(self) -> float:
        return self.interval * self.dem_dt

    @property
    def dem_steps(self) -> int:
        """DEM steps of this run: from the start (0 or the restart time) to the end time."""
        return round((self.end_time - self.start_time) / self.dem_dt)

    @property
    def checkpoint_steps(self) -> int:
        """DEM steps between two CFD writes (0: the CFD does not write at fixed times)."""
        if self.write_interval <= 0:
            return 0
        steps = self.write_interval / self.dem_dt
        return round(steps) if abs(steps - round(steps)) <= 1e-6 * steps else 0


def _positive(value: Any, what: str, kind: type) -> Any:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or value <= 0 or (
            kind is int and not isinstance(value, int)):
        raise CoupledRunError(f"coupled.toml: {what} = {value!r}: expected {'an integer' if kind is int else 'a number'} > 0")
    return kind(value)


def _control_word(case: Path, key: str) -> str | None:
    text = (case / "system" / "controlDict").read_text()
    m = re.search(rf"^\s*{key}\s+([^;\s]+)\s*;", text, re.M)
    return m.group(1) if m else None


def _control(case: Path, key: str) -> float:
    word = _control_word(case, key)
    if word is None:
        raise CoupledRunError(f"{case}/system/controlDict: no '{key}' entry")
    try:
        return float(word)
    except ValueError:
        raise CoupledRunError(f"{case}/system/controlDict: {key} = '{word}': expected a number") from None


def _write_interval(case: Path, cfd_dt: float) -> float:
    """Simulated time between CFD writes, 0 if the CFD writes on wall-clock or CPU time."""
    control = _control_word(case, "writeControl") or "timeStep"
    if control in ("runTime", "adjustableRunTime"):
        return _control(case, "writeInterval")
    if control == "timeStep":
        return _control(case, "writeInterval") * cfd_dt
    return 0.0


def load_case(folder: str | os.PathLike[str], *, dem_ranks: int | None = None,
              cfd_ranks: int | None = None) -> CoupledCase:
    """Read and check ``coupled.toml`` and the CFD controlDict.

    Raises
    ------
    CoupledRunError
        A missing file, a bad value, or a coupling window that is not a whole
        number of CFD steps (named with its values).
    """
    folder = Path(folder).resolve()
    cfg_path = folder / "coupled.toml"
    if not cfg_path.exists():
        raise CoupledRunError(f"{folder}: no coupled.toml (not a coupled case folder)")
    cfg = tomllib.loads(cfg_path.read_text())
    dem, cfd, cpl = cfg.get("dem", {}), cfg.get("cfd", {}), cfg.get("coupling", {})
    case = CoupledCase(
        folder=folder,
        dem_input=folder / dem.get("input", "dem/in.dem"),
        dem_ranks=_positive(dem_ranks or dem.get("ranks", 1), "dem.ranks", int),
        dem_dt=_positive(dem.get("timestep", 0), "dem.timestep", float),
        dem_variables={k: str(v) for k, v in dem.get("variables", {}).items()},
        cfd_case=folder / cfd.get("case", "cfd"),
        cfd_ranks=_positive(cfd_ranks or cfd.get("ranks", 1), "cfd.ranks", int),
        prepare=list(cfd.get("prepare", ["blockMesh"])),
        interval=_positive(cpl.get("interval", 0), "coupling.interval", int),
        timeout=_positive(cpl.get("timeout", 60), "coupling.timeout", float),
        split_axis=str(cfd.get("split", "z")),
        extra=cfg.get("case", {}),
    )
    if case.split_axis not in ("x", "y", "z"):
        raise CoupledRunError(f"coupled.toml: cfd.split = {case.split_axis!r}: expected 'x', 'y' or 'z'")
    for path, what in ((case.dem_input, "DEM input"), (case.cfd_case / "system" / "controlDict", "CFD controlDict")):
        if not path.exists():
            raise CoupledRunError(f"{what} {path} does not exist")
    case.cfd_dt = _control(case.cfd_case, "deltaT")
    case.end_time = _control(case.cfd_case, "endTime")
    case.write_interval = _write_interval(case.cfd_case, case.cfd_dt)
    ratio = case.window / case.cfd_dt
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6 * ratio:
        raise CoupledRunError(
            f"coupling window interval x DEM dt = {case.interval} x {case.dem_dt} = {case.window} s is not a whole "
            f"number of CFD steps (deltaT {case.cfd_dt} s, ratio {ratio:.6g})")
    windows = case.end_time / case.window
    if abs(windows - round(windows)) > 1e-6 * max(windows, 1):
        raise CoupledRunError(f"endTime {case.end_time} s is not a whole number of coupling windows "
                              f"({case.window} s; ratio {windows:.6g})")
    return case


def _bash(script: str, cwd: Path, log: Path) -> subprocess.Popen[bytes]:
    """Run a bash script with the OpenFOAM environment, in its own process group (stopped by ``_kill``)."""
    env = mpi_environment()
    with open(log, "wb") as out:
        return subprocess.Popen(["bash", "-c", f'source "{OPENFOAM_ENV}"\n{script}'], cwd=cwd, env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def run_openfoam(command: str, case: str | os.PathLike[str], *, log: str | os.PathLike[str] | None = None,
                 timeout: float | None = None) -> Path:
    """Run an OpenFOAM command (``blockMesh``, a solver, ...) in a case with ``openfoam-solver/env.sh`` sourced.

    Parameters
    ----------
    command
        The command line (run by bash).
    case
        The case folder (working directory).
    log
        Its output (default ``case/log.<first word of command>``).
    timeout
        Wall-time limit [s] (None: none); a command over it is stopped.

    Returns
    -------
    Path
        The log.

    Raises
    ------
    CoupledRunError
        It failed (the log's error lines and tail) or ran over ``timeout``.
    """
    case = Path(case)
    log = Path(log) if log is not None else case / f"log.{command.split()[0]}"
    p = _bash(f"exec {command}", case, log)
    try:
        rc = p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(p)
        raise CoupledRunError(f"'{command}' in {case} did not finish in {timeout:.0f} s; see {log}") from None
    except BaseException:
        _kill(p)
        raise
    if rc != 0:
        raise CoupledRunError(f"'{command}' failed (exit {rc}) in {case}; see {log}:\n{_tail(log)}")
    return log


def _tail(log: Path, lines: int = 15) -> str:
    try:
        text = log.read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return "(no log)"
    errors = [ln for ln in text if "ERROR" in ln or "FATAL" in ln or "Error" in ln]
    return "\n".join((errors[:5] if errors else []) + text[-lines:])


def prepare_cfd(case: CoupledCase, endpoint: str) -> None:
    """Mesh (once), coupling settings for this run, decomposition."""
    cfd = case.cfd_case
    if not (cfd / "constant" / "polyMesh" / "faces").exists():
        for cmd in case.prepare:
            run_openfoam(cmd, cfd)
    (cfd / "constant" / "couplingRun").write_text(
        "// written by bgkcfd run-coupled for this run; included by couplingProperties\n"
        f'transport        zmq;\nendpoint         "{endpoint}";\ndemRanks         {case.dem_ranks};\n'
        f"couplingInterval {case.interval};\ndemTimeStep      {case.dem_dt!r};\n"
        f"timeout          {case.timeout!r};\nhandshakeTimeout {case.timeout!r};\n")
    for d in cfd.glob("processor*"):
        shutil.rmtree(d)
    if case.cfd_ranks > 1:
        # slabs across one axis: Debian's OpenFOAM v1912 has only a dummy scotch library
        n = ["1", "1", "1"]
        n["xyz".index(case.split_axis)] = str(case.cfd_ranks)
        (cfd / "system" / "decomposeParDict").write_text(
            "FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }\n"
            f"// written by bgkcfd run-coupled\nnumberOfSubdomains {case.cfd_ranks};\n"
            f"method simple;\ncoeffs {{ n ({' '.join(n)}); }}\n")
        times = f" -time {case.start_name}" if case.start_time > 0 else ""
        run_openfoam(f"decomposePar -force{times}", cfd)


def _time_dirs(path: Path) -> dict[float, str]:
    """Time directories (name by value) of an OpenFOAM case or processor directory that hold a U field."""
    out: dict[float, str] = {}
    if path.is_dir():
        for d in path.iterdir():
            try:
                t = float(d.name)
            except ValueError:
                continue
            if (d / "U").exists():
                out[t] = d.name
    return out


def _dem_restarts(dem_dir: Path) -> dict[int, Path]:
    """DEM restart files ``restart.<step>`` by step."""
    return {int(f.name.split(".", 1)[1]): f for f in dem_dir.glob("restart.*") if f.name.split(".", 1)[1].isdigit()}


def latest_checkpoint(case: CoupledCase) -> tuple[float, str, Path]:
    """The latest time with both a CFD time directory and the DEM restart file of the same step.

    Returns
    -------
    (time, CFD time-directory name, DEM restart file)

    Raises
    ------
    CoupledRunError
        No such pair (the times found on each side are named).
    """
    cfd = {**_time_dirs(case.cfd_case / "processor0"), **_time_dirs(case.cfd_case)}
    dem = _dem_restarts(case.dem_input.parent)
    steps = {t: round(t / case.dem_dt) for t in cfd if t > 0}
    pairs = [(t, cfd[t], dem[step]) for t, step in steps.items()
             if step in dem and abs(step * case.dem_dt - t) <= 1e-6 * case.window]
    if not pairs:
        raise CoupledRunError(
            f"{case.folder}: nothing to restart from: CFD times {sorted(t for t in cfd if t > 0)} s, DEM restart "
            f"steps {sorted(dem)} (x {case.dem_dt} s); a restart needs both written at the same time (the DEM "
            "input's 'restart ${checkpoint} restart.*' and the CFD's writeInterval)")
    return max(pairs)


def _prepare_restart(case: CoupledCase) -> None:
    """Start both sides from the latest checkpoint: the CFD time (reconstructed if only its processor
    directories have it) set as startTime, the DEM restart file, the logs of the earlier runs kept."""
    t, name, dem_file = latest_checkpoint(case)
    if t >= case.end_time - 1e-9 * case.window:
        raise CoupledRunError(f"{case.folder}: the latest checkpoint is at {name} s, not before endTime "
                              f"{case.end_time} s: raise endTime in {case.cfd_case}/system/controlDict to continue")
    cfd = case.cfd_case
    if not (cfd / name / "U").exists():
        run_openfoam(f"reconstructPar -time {name}", cfd)
    control = cfd / "system" / "controlDict"
    text = control.read_text()
    for key, value in (("startFrom", "startTime"), ("startTime", name)):
        text, n = re.subn(rf"^(\s*{key}\s+)[^;\s]+(\s*;)", rf"\g<1>{value}\g<2>", text, flags=re.M)
        if n != 1:
            raise CoupledRunError(f"{control}: expected one '{key}' entry to set for the restart, found {n}")
    control.write_text(text)
    case.start_time, case.start_name, case.restart_file = t, name, dem_file
    for log in (cfd / "log.bgkParcelFoam", case.dem_input.parent / "log.liggghts",
                case.dem_input.parent / "screen.liggghts"):
        if log.exists():  # it becomes the newest of the numbered ones
            log.rename(log.with_name(f"{log.name}.{len(run_logs(log))}"))


def run_logs(log: str | os.PathLike[str]) -> list[Path]:
    """The logs of a run and of the runs it restarted from, oldest first (``log.X.1``, ``log.X.2``, ..., ``log.X``)."""
    log = Path(log)
    older = sorted((f for f in log.parent.glob(log.name + ".*") if f.name[len(log.name) + 1:].isdigit()),
                   key=lambda f: int(f.name[len(log.name) + 1:]))
    return older + ([log] if log.exists() else [])


def _kill(p: subprocess.Popen[bytes] | None, grace: float = 5.0) -> None:
    """Stop a process group: SIGINT, then SIGTERM, then SIGKILL."""
    if p is None or p.poll() is not None:
        return
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        try:
            p.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


def run_coupled(folder: str | os.PathLike[str], *, dem_ranks: int | None = None, cfd_ranks: int | None = None,
                restart: bool = False, progress: TextIO | None = sys.stderr,
                every_seconds: float = 5.0) -> CoupledCase:
    """Run a coupled case: prepare the CFD case, start both codes, watch them.

    Parameters
    ----------
    folder
        The case folder (with ``coupled.toml``).
    dem_ranks, cfd_ranks
        Override the rank counts of ``coupled.toml`` (a restart may use other counts).
    restart
        Continue from the latest checkpoint to the controlDict's endTime (module docstring).
        Without it, a folder whose DEM side holds restart files is refused, so that a
        fresh start never mixes with the checkpoints of an earlier run.
    progress
        Where progress lines (simulated time, wall time, ETA) go; None = quiet.

    Returns
    -------
    CoupledCase
        The settings used; logs are ``cfd/log.bgkParcelFoam`` and ``dem/log.liggghts``.

    Raises
    ------
    CoupledRunError
        Bad settings, a failed preparation step, or a code that exited with
        an error (its message and the tail of its log). The other code is
        stopped. Ctrl-C stops both and re-raises KeyboardInterrupt.
    """
    case = load_case(folder, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks)
    old_restarts = sorted(f.name for f in _dem_restarts(case.dem_input.parent).values())
    if restart:
        _prepare_restart(case)
    elif old_restarts:
        raise CoupledRunError(
            f"{case.dem_input.parent} holds restart files of an earlier run ({', '.join(old_restarts)}): "
            "continue it with restart=True (bgkcfd run-coupled --restart), or remove them for a fresh start")
    sock_dir = Path(tempfile.mkdtemp(prefix="bgkcfd-"))
    endpoint = f"ipc://{sock_dir}/ch{{channel}}"
    prepare_cfd(case, endpoint)
    cfd_log = case.cfd_case / "log.bgkParcelFoam"
    dem_log = case.dem_input.parent / "log.liggghts"
    parallel = f"mpirun -np {case.cfd_ranks} bgkParcelFoam -parallel" if case.cfd_ranks > 1 else "bgkParcelFoam"
    cfd = dem = None
    start = time.monotonic()
    try:
        cfd = _bash(f"exec {parallel}", case.cfd_case, cfd_log)
        variables = {"endpoint": endpoint, "interval": str(case.interval), "timeout": repr(case.timeout),
                     "dt": repr(case.dem_dt), "steps": str(case.dem_steps), "checkpoint": str(case.checkpoint_steps),
                     "restart": "1" if case.restart_file else "0",
                     "restartfile": str(case.restart_file) if case.restart_file else "none", **case.dem_variables}
        cmd = [str(find_launcher()), "-in", str(case.dem_input), "-log", str(dem_log)]
        for k, v in variables.items():
            cmd += ["-var", k, v]
        if case.dem_ranks > 1:
            cmd = ["mpirun", "-np", str(case.dem_ranks)] + cmd
        with open(case.dem_input.parent / "screen.liggghts", "wb") as screen:
            dem = subprocess.Popen(cmd, cwd=case.dem_input.parent, env=mpi_environment(), stdout=screen,
                                   stderr=subprocess.STDOUT, start_new_session=True)
        last = 0.0
        while True:
            rc_cfd, rc_dem = cfd.poll(), dem.poll()
            if rc_cfd is not None and rc_dem is not None:
                break
            failed = [(n, rc, log) for n, rc, log in (("OpenFOAM", rc_cfd, cfd_log), ("LIGGGHTS", rc_dem, dem_log))
                      if rc not in (None, 0)]
            if failed:
                name, rc, log = failed[0]
                _kill(dem)
                _kill(cfd)
                raise CoupledRunError(f"{name} exited with code {rc}; the other code was stopped. "
                                      f"{log}:\n{_tail(log)}")
            now = time.monotonic()
            if progress is not None and now - last >= every_seconds:
                last = now
                t = _cfd_time(cfd_log)
                wall = now - start
                done = t - case.start_time
                eta = wall / done * (case.end_time - t) if done > 0 else float("nan")
                progress.write(f"[{case.folder.name}] t = {t:.4g} / {case.end_time:.4g} s  wall {wall:6.1f} s  "
                               f"ETA {eta:6.1f} s\n")
                progress.flush()
            time.sleep(0.2)
        for name, rc, log in (("OpenFOAM", cfd.returncode, cfd_log), ("LIGGGHTS", dem.returncode, dem_log)):
            if rc != 0:
                raise CoupledRunError(f"{name} exited with code {rc}. {log}:\n{_tail(log)}")
    except BaseException:
        _kill(dem)
        _kill(cfd)
        raise
    finally:
        shutil.rmtree(sock_dir, ignore_errors=True)
    if progress is not None:
        progress.write(f"[{case.folder.name}] done in {time.monotonic() - start:.1f} s\n")
    return case


def _cfd_time(log: Path) -> float:
    try:
        with open(log, "rb") as f:
            f.seek(max(0, os.path.getsize(log) - 4000))
            tail = f.read().decode(errors="replace")
    except FileNotFoundError:
        return 0.0
    times = re.findall(r"^Time = ([0-9.eE+-]+)", tail, re.M)
    return float(times[-1]) if times else 0.0
