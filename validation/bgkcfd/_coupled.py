"""Running a coupled LIGGGHTS + OpenFOAM case from its folder.

A coupled case folder holds ``coupled.toml``, a LIGGGHTS input and an
OpenFOAM case::

    case/
      coupled.toml         what to run (below)
      dem/in.dem           LIGGGHTS input, uses ${endpoint} ${interval} ${timeout} ${lag} ${dt} ${steps}
      cfd/                 OpenFOAM case for bgkParcelFoam; constant/couplingProperties
                           has  zmqParcelSourceCoeffs { #include "couplingRun" }

``coupled.toml`` (every key, with type, default and range: ``bgkcfd._config.SCHEMA``;
unknown keys, wrong types and non-finite numbers are refused)::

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
    endpoint = "ipc"         # or "tcp://127.0.0.1:5600"; other hosts need bind_all_interfaces = true

End time and CFD time step come from ``cfd/system/controlDict``, read by
OpenFOAM's ``foamDictionary`` (`read_control`: includes and macros as the
solver reads them). The run
checks before starting that the coupling window (interval x DEM dt) is a whole
number of CFD steps and that the end time is a whole number of windows.

Admission. Each run gets a token of 256 random bits (``secrets``), given to
both codes in the environment variable ``BGK_COUPLING_TOKEN`` (a process's
environment is readable by its owner only; ``ps`` shows command lines to
everyone): the DEM sends it in its HELLO, and the CFD admits only a HELLO
with it, so a stranger or a DEM of another run that connects first is refused
without taking the channel (coupling/PROTOCOL.md, section 5). With
``bind_all_interfaces`` the CFD gets ``bindAllInterfaces true`` and the DEM
input ``${bind_all_interfaces}`` = ``yes`` (``no`` otherwise), for fix
cfd/coupling's keyword of that name, which a DEM connecting to a non-loopback
host needs.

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

A restart uses the latest checkpoint whose files are complete: a DEM restart
file is checked first (``bgkcfd._restart``: LIGGGHTS writes it in place, and
reads a truncated one without noticing), a CFD time directory must hold whole
files; an incomplete checkpoint is skipped with a `CoupledRunWarning`. CFD
time directories after the start (of an earlier run, or of a skipped
checkpoint) are removed before the run, and a parallel CFD run is
reconstructed at its end (``reconstructPar -newTimes``), so that ``cfd/<time>``
always holds the run that happened.

Supervision (``bgkcfd._procs``): one runner per folder (the lock file
``.bgkcfd.lock``); SIGTERM, SIGHUP and Ctrl-C stop both codes; both codes get
SIGTERM when the runner dies, even by SIGKILL, and a watcher process then
removes the socket folder and the lock; the socket folder is removed on every
exit. A failed run shows the ERROR lines of LIGGGHTS (its screen output) and
the FOAM FATAL ERROR block of OpenFOAM.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import shlex
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from bgk_coupling import TOKEN_VARIABLE

from ._config import ConfigError, Endpoint, check_config, check_value, parse_endpoint
from ._config import key as schema_key
from ._liggghts import find_launcher, mpi_environment
from ._procs import LOCK_NAME, FolderLock, FolderLockedError, RunnerSignal, Watch, child_setup, stop_signals
from ._progress import Progress
from ._restart import restart_problem

_REPO = Path(__file__).resolve().parents[2]
OPENFOAM_ENV = _REPO / "openfoam-solver" / "env.sh"


class CoupledRunError(RuntimeError):
    """A coupled run could not start or one of its codes failed."""


class CoupledRunWarning(UserWarning):
    """Something the runner did on its own: a checkpoint skipped, stale results removed, a stale lock taken
    over, an endpoint open to other machines."""


__all__ = ["CoupledCase", "CoupledRunError", "CoupledRunWarning", "RunnerSignal", "latest_checkpoint", "load_case",
           "prepare_cfd", "read_control", "run_coupled", "run_logs", "run_openfoam"]


def _notice(message: str) -> None:
    warnings.warn(message, CoupledRunWarning, stacklevel=3)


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
    control: dict[str, str] = field(default_factory=dict)  # the controlDict's entries (read_control)
    extra: dict[str, Any] = field(default_factory=dict)
    endpoint: str = "ipc"
    bind_all_interfaces: bool = False
    lag: int = 0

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


CONTROL_KEYS = ("deltaT", "endTime", "writeControl", "writeInterval", "startFrom", "startTime")


def read_control(case: str | os.PathLike[str], keys: tuple[str, ...] = CONTROL_KEYS) -> dict[str, str]:
    """Top-level entries of an OpenFOAM case's ``system/controlDict``, as OpenFOAM reads them.

    Read by OpenFOAM's ``foamDictionary`` with ``openfoam-solver/env.sh`` sourced, so that ``#include``,
    ``$macros``, ``#calc`` and comments mean what they mean to the solver; numbers come at 17 significant
    digits (the tool's default precision, 6, would round a time such as 0.123456789 to 0.123457).

    Parameters
    ----------
    case
        The OpenFOAM case folder.
    keys
        The entries wanted (words: no spaces or quotes).

    Returns
    -------
    dict
        key -> the entry's value as text; a key the file does not have is absent.

    Raises
    ------
    CoupledRunError
        foamDictionary cannot read the file (its FOAM FATAL ERROR block), or is not there.
    """
    case = Path(case)
    script = ('d=system/controlDict\n'
              'keys=$(foamDictionary -keywords "$d") || exit 3\n'
              f'for k in {" ".join(keys)}; do\n'
              '  if printf "%s\\n" "$keys" | grep -qxF -- "$k"; then\n'
              '    v=$(foamDictionary -entry "$k" -value -precision 17 "$d") || exit 4\n'
              '    printf "%s\\t%s\\n" "$k" "$v"\n'
              '  fi\n'
              'done\n')
    out = _foam_dictionary(case, script, "read it")
    entries = {}
    for line in out.stdout.splitlines():
        key, _, value = line.partition("\t")
        if key in keys:
            entries[key] = " ".join(value.split())
    return entries


def set_control(case: str | os.PathLike[str], entries: dict[str, str]) -> None:
    """Set top-level entries of an OpenFOAM case's ``system/controlDict`` with OpenFOAM's ``foamDictionary``.

    The file stays what OpenFOAM reads (its includes, macros and other entries untouched), whatever its
    layout; an entry the file lacks is added.

    Parameters
    ----------
    case
        The OpenFOAM case folder.
    entries
        key -> the value to write (OpenFOAM syntax: a word or a number written with ``repr``).

    Raises
    ------
    CoupledRunError
        foamDictionary cannot read or write the file (its FOAM FATAL ERROR block).
    """
    case = Path(case)
    script = "".join(f"foamDictionary -entry {shlex.quote(k)} -set {shlex.quote(v)} -precision 17 system/controlDict "
                     f">/dev/null || exit 3\n" for k, v in entries.items())
    _foam_dictionary(case, script, f"set {', '.join(entries)}")


def _foam_dictionary(case: Path, script: str, what: str) -> subprocess.CompletedProcess[str]:
    """Run a bash script of foamDictionary calls on the case's controlDict with the OpenFOAM environment;
    CoupledRunError naming the file, ``what`` was asked and OpenFOAM's FATAL ERROR block if it fails."""
    control = case / "system" / "controlDict"
    try:
        out = subprocess.run(["bash", "-c", f'source "{OPENFOAM_ENV}"\n{script}'], cwd=case, capture_output=True,
                             text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise CoupledRunError(f"{control}: foamDictionary did not run: {e}") from None
    if out.returncode != 0:
        lines = (out.stdout + out.stderr).splitlines()
        raise CoupledRunError(f"{control}: OpenFOAM cannot {what} (foamDictionary, exit {out.returncode}):\n"
                              + _excerpt(lines, openfoam_errors(lines)))
    return out


def _control(case: CoupledCase, key: str) -> float:
    """A number of the controlDict read by `load_case`."""
    word = case.control.get(key)
    where = f"{case.cfd_case}/system/controlDict"
    if word is None:
        raise CoupledRunError(f"{where}: no '{key}' entry")
    try:
        return float(word)
    except ValueError:
        raise CoupledRunError(f"{where}: {key} = '{word}': expected a number") from None


def _write_interval(case: CoupledCase) -> float:
    """Simulated time between CFD writes, 0 if the CFD writes on wall-clock or CPU time."""
    control = case.control.get("writeControl", "timeStep")
    if control in ("runTime", "adjustableRunTime"):
        return _control(case, "writeInterval")
    if control == "timeStep":
        return _control(case, "writeInterval") * case.cfd_dt
    return 0.0


def load_case(folder: str | os.PathLike[str], *, dem_ranks: int | None = None,
              cfd_ranks: int | None = None, bind_all_interfaces: bool | None = None) -> CoupledCase:
    """Read and check ``coupled.toml`` (against ``bgkcfd._config.SCHEMA``) and the CFD controlDict.

    Parameters
    ----------
    folder
        The case folder.
    dem_ranks, cfd_ranks, bind_all_interfaces
        Override ``dem.ranks``, ``cfd.ranks``, ``coupling.bind_all_interfaces`` (None: the file's).

    Raises
    ------
    CoupledRunError
        A missing file, invalid TOML, an unknown key, a bad value (one line each), or a coupling
        window that is not a whole number of CFD steps (named with its values).
    """
    folder = Path(folder).resolve()
    cfg_path = folder / "coupled.toml"
    if not cfg_path.exists():
        raise CoupledRunError(f"{folder}: no coupled.toml (not a coupled case folder)")
    try:
        cfg = tomllib.loads(cfg_path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise CoupledRunError(f"{cfg_path}: not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise CoupledRunError(f"{cfg_path}: not UTF-8 text: {e}") from None
    try:
        values = check_config(cfg, str(cfg_path))
        for name, override, where in (("dem.ranks", dem_ranks, "dem_ranks"), ("cfd.ranks", cfd_ranks, "cfd_ranks"),
                                      ("coupling.bind_all_interfaces", bind_all_interfaces, "bind_all_interfaces")):
            if override is not None:
                values[name] = check_value(schema_key(name), override, where)
        parse_endpoint(values["coupling.endpoint"], dem_ranks=values["dem.ranks"],
                       bind_all_interfaces=values["coupling.bind_all_interfaces"],
                       where=f"{cfg_path}: coupling.endpoint")
    except ConfigError as e:
        raise CoupledRunError(str(e)) from None
    case = CoupledCase(
        folder=folder,
        dem_input=folder / values["dem.input"],
        dem_ranks=values["dem.ranks"],
        dem_dt=values["dem.timestep"],
        dem_variables=values["dem.variables"],
        cfd_case=folder / values["cfd.case"],
        cfd_ranks=values["cfd.ranks"],
        prepare=values["cfd.prepare"],
        interval=values["coupling.interval"],
        timeout=values["coupling.timeout"],
        split_axis=values["cfd.split"],
        extra=values["case.*"],
        endpoint=values["coupling.endpoint"],
        bind_all_interfaces=values["coupling.bind_all_interfaces"],
        lag=values["coupling.lag"],
    )
    for path, what in ((case.dem_input, "DEM input"), (case.cfd_case / "system" / "controlDict", "CFD controlDict")):
        if not path.is_file():
            raise CoupledRunError(f"{what} {path} does not exist")
    case.control = read_control(case.cfd_case)
    case.cfd_dt = _control(case, "deltaT")
    case.end_time = _control(case, "endTime")
    for name, value in (("deltaT", case.cfd_dt), ("endTime", case.end_time)):
        if not (value > 0 and value < float("inf")):
            raise CoupledRunError(f"{case.cfd_case}/system/controlDict: {name} = {value!r}: expected a finite "
                                  "number > 0")
    case.write_interval = _write_interval(case)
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


def _bash(script: str, cwd: Path, log: Path, extra_env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
    """Run a bash script with the OpenFOAM environment (and ``extra_env``), in its own process group (stopped
    by ``_kill``); it gets SIGTERM if this process dies (``bgkcfd._procs.child_setup``)."""
    env = {**mpi_environment(), **(extra_env or {})}
    with open(log, "wb") as out:
        return subprocess.Popen(["bash", "-c", f'source "{OPENFOAM_ENV}"\n{script}'], cwd=cwd, env=env,
                                stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=child_setup())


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
        It failed (its FOAM FATAL ERROR block, or the log's tail) or ran over ``timeout``.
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
        raise CoupledRunError(f"'{command}' failed (exit {rc}) in {case}; see {log}:\n"
                              + _excerpt(_lines(log), openfoam_errors(_lines(log))))
    return log


def _lines(path: Path) -> list[str]:
    try:
        return path.read_text(errors="replace").splitlines()
    except OSError:
        return []


_FOAM_END = ("FOAM exiting", "FOAM aborting", "FOAM parallel run exiting", "FOAM parallel run aborting")
_CRASH = re.compile(r"^\s*(\[\d+\]\s*)?(terminate called|what\(\):|#\d+\s+(Foam::|\?|\S+\s+(in|at)\s)|"
                    r".*(Floating point exception \(core dumped\)|Segmentation fault|Bus error|signal \d+ \())")


def openfoam_errors(lines: list[str]) -> list[str]:
    """The FOAM FATAL (IO) ERROR blocks of an OpenFOAM log, each up to its "FOAM exiting" line (the first two
    different ones: every MPI rank may print one), else the lines of a crash (an uncaught exception, a
    signal's stack trace)."""
    blocks: list[list[str]] = []
    i = 0
    while i < len(lines) and len(blocks) < 2:
        if "FOAM FATAL" not in lines[i]:
            i += 1
            continue
        block, j = [], i
        while j < len(lines) and j < i + 40:
            if lines[j].strip():
                block.append(lines[j].rstrip())
            if any(end in lines[j] for end in _FOAM_END):
                break
            j += 1
        if block not in blocks:
            blocks.append(block)
        i = j + 1
    if blocks:
        return [ln for b in blocks for ln in b]
    return [ln.rstrip() for ln in lines if _CRASH.match(ln)][:12]


def liggghts_errors(lines: list[str]) -> list[str]:
    """The ERROR lines of LIGGGHTS output (``ERROR: ...``, ``ERROR on proc N: ...``), once each; else the lines
    of a crash."""
    found = list(dict.fromkeys(ln.rstrip() for ln in lines if ln.startswith("ERROR")))
    return found or [ln.rstrip() for ln in lines if _CRASH.match(ln)][:12]


def _excerpt(lines: list[str], errors: list[str], tail: int = 15) -> str:
    """The error lines, or the last lines of a log without any."""
    if errors:
        return "\n".join(errors)
    return "\n".join(lines[-tail:]) if lines else "(empty log)"


def _code_report(case: CoupledCase, name: str, failed: bool) -> str:
    """What a code said: its errors (LIGGGHTS: screen output and log; OpenFOAM: its log); a failed code
    without any, its last lines."""
    if name == "LIGGGHTS":
        screen, log = case.dem_input.parent / "screen.liggghts", case.dem_input.parent / "log.liggghts"
        errors = liggghts_errors(_lines(screen) + _lines(log))
        shown = screen
    else:
        shown = case.cfd_case / "log.bgkParcelFoam"
        errors = openfoam_errors(_lines(shown))
    if not errors and not failed:
        return ""
    where = shown.relative_to(case.folder) if shown.is_relative_to(case.folder) else shown
    body = _excerpt(_lines(shown), errors, tail=10)
    return f"{name} ({where}{'' if errors else ', no error message; its last lines'}):\n" + "\n".join(
        "  " + ln for ln in body.splitlines())


def _failure(case: CoupledCase, name: str, rc: int, other: str, other_rc: int | None, stopped: bool) -> str:
    """The message of a failed run: who failed first, what became of the other, what each said."""
    fate = "the other code was stopped" if stopped else f"{other} exited with code {other_rc}"
    reports = [r for r in (_code_report(case, name, True),
                           _code_report(case, other, other_rc not in (0, None) and not stopped)) if r]
    return f"{name} exited with code {rc}; {fate}.\n" + "\n".join(reports)


def prepare_cfd(case: CoupledCase, endpoint: str) -> None:
    """Mesh (once), coupling settings for this run (``endpoint``: where the CFD binds), decomposition."""
    cfd = case.cfd_case
    if not (cfd / "constant" / "polyMesh" / "faces").exists():
        for cmd in case.prepare:
            run_openfoam(cmd, cfd)
    (cfd / "constant" / "couplingRun").write_text(
        "// written by bgkcfd run-coupled for this run; included by couplingProperties\n"
        f'transport        zmq;\nendpoint         "{endpoint}";\ndemRanks         {case.dem_ranks};\n'
        f"couplingInterval {case.interval};\ndemTimeStep      {case.dem_dt!r};\n"
        f"timeout          {case.timeout!r};\nhandshakeTimeout {case.timeout!r};\n"
        f"bindAllInterfaces {'true' if case.bind_all_interfaces else 'false'};\n")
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


_FOAM_FOOTER = b"// ************************************************************************* //"


def _cfd_time_problem(case: CoupledCase, name: str) -> str | None:
    """What is incomplete in a CFD time directory (``cfd/<name>``, else every ``processor*/<name>``): a
    missing processor directory, or a file without OpenFOAM's closing line (cut while written). None: whole."""
    cfd = case.cfd_case
    if (cfd / name / "U").exists():
        dirs = [cfd / name]
    else:
        procs = sorted(cfd.glob("processor[0-9]*"))
        dirs = [p / name for p in procs]
        missing = [d.parent.name for d in dirs if not (d / "U").exists()]
        if missing:
            return f"has no time {name} in {', '.join(missing)}"
    for d in dirs:
        for f in sorted(d.rglob("*")):
            if not f.is_file() or f.suffix == ".gz":
                continue
            with open(f, "rb") as fh:
                fh.seek(max(0, f.stat().st_size - 200))
                if not fh.read().rstrip().endswith(_FOAM_FOOTER):
                    return f"file {f.relative_to(case.folder)} is incomplete (no closing line)"
    return None


def latest_checkpoint(case: CoupledCase) -> tuple[float, str, Path]:
    """The latest time with both a CFD time directory and the DEM restart file of the same step, both complete.

    A checkpoint with a truncated or corrupt DEM restart file (``bgkcfd._restart.restart_problem``) or an
    incomplete CFD time directory is skipped, with a `CoupledRunWarning` naming the file and the problem.

    Returns
    -------
    (time, CFD time-directory name, DEM restart file)

    Raises
    ------
    CoupledRunError
        No such pair (the times found on each side are named), or none of them complete (each problem named).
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
    skipped: list[str] = []
    for t, name, dem_file in sorted(pairs, reverse=True):
        problem = restart_problem(dem_file)  # its step is checked by the CFD against its own time
        if problem is not None:
            skipped.append(f"the checkpoint at {name} s is skipped: {dem_file.relative_to(case.folder)} {problem}")
            continue
        problem = _cfd_time_problem(case, name)
        if problem is not None:
            skipped.append(f"the checkpoint at {name} s is skipped: CFD time {name} {problem}")
            continue
        for message in skipped:
            _notice(f"{case.folder}: {message}; restarting from {name} s")
        return t, name, dem_file
    raise CoupledRunError(f"{case.folder}: no complete checkpoint to restart from: " + "; ".join(skipped))


def _remove_times_after(case: CoupledCase, start: float, why: str) -> None:
    """Remove the CFD time directories after ``start`` in the case folder (results of an earlier run that
    this one does not continue), with a `CoupledRunWarning` naming them."""
    stale = sorted((t, d) for d in case.cfd_case.iterdir() if d.is_dir()
                   for t in [_time_value(d.name)] if t is not None and t > start + 1e-9 * case.window)
    if not stale:
        return
    for _, d in stale:
        shutil.rmtree(d)
    _notice(f"{case.cfd_case}: removed the time directories {', '.join(d.name for _, d in stale)} of an earlier "
            f"run ({why} from {start:g} s)")


def _time_value(name: str) -> float | None:
    try:
        t = float(name)
    except ValueError:
        return None
    return t if t == t and abs(t) != float("inf") else None


def _prepare_restart(case: CoupledCase) -> None:
    """Start both sides from the latest complete checkpoint: the CFD time (reconstructed if only its processor
    directories have it) set as startTime, the DEM restart file, the logs of the earlier runs kept, the CFD
    times after the checkpoint removed."""
    t, name, dem_file = latest_checkpoint(case)
    if t >= case.end_time - 1e-9 * case.window:
        raise CoupledRunError(f"{case.folder}: the latest checkpoint is at {name} s, not before endTime "
                              f"{case.end_time} s: raise endTime in {case.cfd_case}/system/controlDict to continue")
    cfd = case.cfd_case
    if not (cfd / name / "U").exists():
        run_openfoam(f"reconstructPar -time {name}", cfd)
    set_control(cfd, {"startFrom": "startTime", "startTime": name})
    case.start_time, case.start_name, case.restart_file = t, name, dem_file
    _remove_times_after(case, t, "a restart")
    for log in (cfd / "log.bgkParcelFoam", case.dem_input.parent / "log.liggghts",
                case.dem_input.parent / "screen.liggghts"):
        if log.exists():  # it becomes the newest of the numbered ones
            log.rename(log.with_name(f"{log.name}.{len(run_logs(log))}"))


def _fresh_start_time(case: CoupledCase) -> float | None:
    """The time a run without restart starts from: the controlDict's startTime (0 if it has none); None when
    it starts from another time (``startFrom latestTime`` or ``firstTime``)."""
    if case.control.get("startFrom", "startTime") != "startTime":
        return None
    return _control(case, "startTime") if "startTime" in case.control else 0.0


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
                restart: bool = False, progress: TextIO | None = sys.stderr, every_seconds: float = 5.0,
                bind_all_interfaces: bool | None = None, stop: threading.Event | None = None) -> CoupledCase:
    """Run a coupled case: prepare the CFD case, start both codes, watch them.

    Parameters
    ----------
    folder
        The case folder (with ``coupled.toml``).
    dem_ranks, cfd_ranks
        Override the rank counts of ``coupled.toml`` (a restart may use other counts).
    restart
        Continue from the latest complete checkpoint to the controlDict's endTime (module docstring).
        Without it, a folder whose DEM side holds restart files is refused, so that a
        fresh start never mixes with the checkpoints of an earlier run.
    progress
        Where progress lines (simulated time, wall time, ETA) go; None = quiet.
    bind_all_interfaces
        Override ``coupling.bind_all_interfaces``: allow a tcp endpoint reachable from other machines.
    stop
        Set by another thread to stop the run as SIGTERM would (a run outside the main thread, where
        signals do not reach it: `bgkcfd._procs.run_in_parallel`).

    Returns
    -------
    CoupledCase
        The settings used; logs are ``cfd/log.bgkParcelFoam``, ``dem/log.liggghts`` and
        ``dem/screen.liggghts``.

    Raises
    ------
    CoupledRunError
        Bad settings, another runner in the folder, a failed preparation step, or a code that exited
        with an error (the ERROR lines of both codes, else the tail of the failed one's log). The other
        code is stopped.
    KeyboardInterrupt, RunnerSignal
        Ctrl-C, SIGTERM or SIGHUP (or ``stop`` set): both codes are stopped first.

    Warns
    -----
    CoupledRunWarning
        A checkpoint skipped, CFD times of an earlier run removed, a stale lock taken over, an endpoint
        open to other machines.
    """
    case = load_case(folder, dem_ranks=dem_ranks, cfd_ranks=cfd_ranks, bind_all_interfaces=bind_all_interfaces)
    old_restarts = sorted(f.name for f in _dem_restarts(case.dem_input.parent).values())
    if old_restarts and not restart:
        raise CoupledRunError(
            f"{case.dem_input.parent} holds restart files of an earlier run ({', '.join(old_restarts)}): "
            "continue it with restart=True (bgkcfd run-coupled --restart), or remove them for a fresh start")
    with stop_signals() as guard:
        try:
            lock = FolderLock(case.folder, _notice)
        except FolderLockedError as e:
            raise CoupledRunError(str(e)) from None
        except OSError as e:
            raise CoupledRunError(f"{case.folder}: cannot create the lock file {LOCK_NAME}: {e.strerror}") from None
        watch: Watch | None = None
        sock_dir: Path | None = None
        cfd = dem = None
        meter = None if progress is None else Progress(
            case.start_time, case.end_time, label=f"[{case.folder.name}] ", position="t = {value:.4g} / {end:.4g} s",
            every_seconds=every_seconds, stream=progress)
        try:
            watch = Watch(keep_fds=(lock.fd,))
            watch.remove_file(lock.path)
            if restart:
                _prepare_restart(case)
            elif (fresh := _fresh_start_time(case)) is not None:
                _remove_times_after(case, fresh, "a fresh start")
            if case.endpoint == "ipc":
                sock_dir = Path(tempfile.mkdtemp(prefix="bgkcfd-"))
                watch.remove_folder(sock_dir)
            ep = parse_endpoint(case.endpoint, dem_ranks=case.dem_ranks, bind_all_interfaces=case.bind_all_interfaces,
                                ipc_folder=str(sock_dir))
            if ep.exposed:
                _notice(f"coupling endpoint {case.endpoint}: the CFD listens on {ep.bind} ({case.dem_ranks} "
                        "port(s) from there), reachable from other machines: only a DEM with this run's token is "
                        "admitted, but the coupling traffic is not encrypted")
            prepare_cfd(case, ep.bind)
            token = {TOKEN_VARIABLE: new_token()}
            cfd = _bash(f"exec {cfd_command(case)}", case.cfd_case, case.cfd_case / "log.bgkParcelFoam", token)
            watch.stop_group(cfd)
            with open(case.dem_input.parent / "screen.liggghts", "wb") as screen:
                dem = subprocess.Popen(dem_command(case, ep), cwd=case.dem_input.parent,
                                       env={**mpi_environment(), **token}, stdout=screen, stderr=subprocess.STDOUT,
                                       start_new_session=True, preexec_fn=child_setup())
            watch.stop_group(dem)
            _watch_codes(case, cfd, dem, meter, stop)
            if case.cfd_ranks > 1:  # cfd/<time> holds the run that happened
                run_openfoam("reconstructPar -newTimes", case.cfd_case)
        except BaseException:
            guard.quiet()
            _kill(dem)
            _kill(cfd)
            raise
        finally:
            guard.quiet()
            if sock_dir is not None:
                shutil.rmtree(sock_dir, ignore_errors=True)
            if watch is not None:
                watch.close()
            lock.release()
    if meter is not None:
        meter.finish()
    return case


def new_token() -> str:
    """A run's token: 256 random bits from `secrets`, as 64 hex digits."""
    return secrets.token_hex(32)


def cfd_command(case: CoupledCase) -> str:
    """The solver's command line (mpirun for more than one rank)."""
    return f"mpirun -np {case.cfd_ranks} bgkParcelFoam -parallel" if case.cfd_ranks > 1 else "bgkParcelFoam"


def dem_command(case: CoupledCase, ep: Endpoint) -> list[str]:
    """LIGGGHTS' command line with the runner's variables (module docstring); never the token."""
    variables = {"endpoint": ep.connect, "interval": str(case.interval), "timeout": repr(case.timeout),
                 "lag": str(case.lag), "bind_all_interfaces": "yes" if case.bind_all_interfaces else "no",
                 "dt": repr(case.dem_dt), "steps": str(case.dem_steps),
                 "checkpoint": str(case.checkpoint_steps), "restart": "1" if case.restart_file else "0",
                 "restartfile": str(case.restart_file) if case.restart_file else "none",
                 **case.dem_variables}
    cmd = [str(find_launcher()), "-in", str(case.dem_input), "-log", str(case.dem_input.parent / "log.liggghts")]
    for k, v in variables.items():
        cmd += ["-var", k, v]
    if case.dem_ranks > 1:
        cmd = ["mpirun", "-np", str(case.dem_ranks)] + cmd
    return cmd


def _watch_codes(case: CoupledCase, cfd: subprocess.Popen[bytes], dem: subprocess.Popen[bytes],
                 meter: Progress | None, stop: threading.Event | None = None) -> None:
    """Wait for both codes, with progress lines (the CFD log's time) if ``meter``; a code that fails gives the
    other a moment to end by itself (it may be printing why: an ABORT from its peer), then both are stopped and
    `CoupledRunError` raised. ``stop`` set: `RunnerSignal` (SIGTERM), for the caller to stop both codes."""
    cfd_log = case.cfd_case / "log.bgkParcelFoam"
    if meter is not None:
        meter.start_value = case.start_time  # a restart's
    while True:
        rc_cfd, rc_dem = cfd.poll(), dem.poll()
        if rc_cfd is not None and rc_dem is not None:
            break
        if stop is not None and stop.is_set():
            raise RunnerSignal(signal.SIGTERM)
        failed = [(n, rc) for n, rc in (("OpenFOAM", rc_cfd), ("LIGGGHTS", rc_dem)) if rc not in (None, 0)]
        if failed:
            name, rc = failed[0]
            other, other_name = (dem, "LIGGGHTS") if name == "OpenFOAM" else (cfd, "OpenFOAM")
            try:
                other.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                pass
            stopped = other.poll() is None
            _kill(dem)
            _kill(cfd)
            raise CoupledRunError(_failure(case, name, rc, other_name, other.returncode, stopped))
        if meter is not None and meter.due():
            meter.update(max(_cfd_time(cfd_log), case.start_time))
        time.sleep(0.2)
    for name, rc, other_name, other_rc in (("OpenFOAM", cfd.returncode, "LIGGGHTS", dem.returncode),
                                           ("LIGGGHTS", dem.returncode, "OpenFOAM", cfd.returncode)):
        if rc != 0:
            raise CoupledRunError(_failure(case, name, rc, other_name, other_rc, False))


def _cfd_time(log: Path) -> float:
    try:
        with open(log, "rb") as f:
            f.seek(max(0, os.path.getsize(log) - 4000))
            tail = f.read().decode(errors="replace")
    except FileNotFoundError:
        return 0.0
    times = re.findall(r"^Time = ([0-9.eE+-]+)", tail, re.M)
    return float(times[-1]) if times else 0.0
