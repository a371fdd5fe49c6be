"""Running the ``liggghts-bgk`` launcher and reading what it writes."""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_REPO = Path(__file__).resolve().parents[2]


class LiggghtsError(RuntimeError):
    """LIGGGHTS stopped with an error.

    Attributes
    ----------
    message : str
        The ``ERROR ...`` line(s) LIGGGHTS printed.
    output : str
        Everything it printed.
    """

    def __init__(self, message: str, output: str) -> None:
        super().__init__(message)
        self.message = message
        self.output = output


@dataclass(frozen=True)
class LiggghtsRun:
    """A finished run: its screen output and the path of its log file."""

    output: str
    log: Path
    workdir: Path


def find_launcher() -> Path:
    """Path of ``liggghts-bgk``: ``$BGK_LIGGGHTS``, the project's venv, or ``PATH``."""
    env = os.environ.get("BGK_LIGGGHTS")
    candidates = [Path(env)] if env else []
    candidates.append(_REPO / ".venv" / "bin" / "liggghts-bgk")
    found = shutil.which("liggghts-bgk")
    if found:
        candidates.append(Path(found))
    for c in candidates:
        if c.exists():
            return c
    raise FileNotFoundError("liggghts-bgk not found: run ./setup.sh (or set BGK_LIGGGHTS)")


def mpi_environment() -> dict[str, str]:
    """Environment for mpirun: allows root (CI runs as root) and oversubscription; waiting ranks yield."""
    env = dict(os.environ)
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    # a coupled run puts two mpiruns on the same cores in lock step: a rank
    # waiting in MPI must give its core to the other code (Open MPI does this
    # by itself only when one mpirun alone oversubscribes)
    env.setdefault("OMPI_MCA_mpi_yield_when_idle", "1")
    env.setdefault("OMPI_MCA_btl_vader_single_copy_mechanism", "none")
    return env


def run_liggghts(
    input_file: str | os.PathLike[str],
    *,
    workdir: str | os.PathLike[str] | None = None,
    nprocs: int = 1,
    variables: dict[str, str] | None = None,
    timeout: float = 600.0,
    log: str = "log.liggghts",
    on_line: Callable[[str], None] | None = None,
) -> LiggghtsRun:
    """Run ``liggghts-bgk -in input_file``.

    Parameters
    ----------
    input_file
        The LIGGGHTS input script.
    workdir
        Directory to run in (default: the script's).
    nprocs
        MPI ranks; more than 1 runs under ``mpirun``.
    variables
        ``-var NAME VALUE`` pairs.
    timeout
        Seconds before the run is killed (then ``subprocess.TimeoutExpired``).
    log
        Log file name, relative to ``workdir``.
    on_line
        Called with every line LIGGGHTS prints, as it prints it (progress).

    Raises
    ------
    LiggghtsError
        If LIGGGHTS exits with an error; its message is ``.message``.
    """
    if nprocs < 1:
        raise ValueError(f"nprocs = {nprocs}: expected an integer >= 1")
    input_path = Path(input_file).resolve()
    cwd = Path(workdir) if workdir is not None else input_path.parent
    cmd = [str(find_launcher()), "-in", str(input_path), "-log", log]
    for name, value in (variables or {}).items():
        cmd += ["-var", name, str(value)]
    if nprocs > 1:
        cmd = ["mpirun", "-np", str(nprocs)] + cmd
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    with subprocess.Popen(
        cmd, cwd=cwd, env=mpi_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, errors="replace",
    ) as proc:
        assert proc.stdout is not None
        # a watchdog thread kills a run that outlives its timeout, even if it prints nothing
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            for line in proc.stdout:
                lines.append(line)
                if on_line is not None:
                    on_line(line.rstrip("\n"))
            proc.wait()
        finally:
            timer.cancel()
    if time.monotonic() > deadline:
        raise subprocess.TimeoutExpired(cmd, timeout, output="".join(lines))
    output = "".join(lines)
    errors = [line for line in output.splitlines() if line.startswith("ERROR")]
    if proc.returncode != 0 or errors:
        message = "\n".join(errors) if errors else f"liggghts-bgk exited with code {proc.returncode}"
        raise LiggghtsError(message, output)
    return LiggghtsRun(output=output, log=cwd / log, workdir=cwd)


def read_thermo(log: str | os.PathLike[str]) -> list[dict[str, np.ndarray]]:
    """Thermo output of a LIGGGHTS log, one dict of columns per ``run``.

    Column names are those of the header (LIGGGHTS prints ``f_ID[1]`` as
    ``ID[1]`` and ``v_name`` as ``name``). Lines that are not thermo rows
    (messages between them) are ignored; a block ends at ``Loop time``.

    Parameters
    ----------
    log
        Path of the log file (or of any file holding the screen output).
    """
    blocks: list[dict[str, np.ndarray]] = []
    header: list[str] | None = None
    rows: list[list[float]] = []

    def close() -> None:
        if header is not None and rows:
            data = np.array(rows)
            blocks.append({name: data[:, k] for k, name in enumerate(header)})

    for line in Path(log).read_text(errors="replace").splitlines():
        words = line.split()
        if words[:1] == ["Step"]:
            close()
            header, rows = words, []
            continue
        if header is None:
            continue
        if line.startswith("Loop time of"):
            close()
            header, rows = None, []
            continue
        try:
            values = [float(w) for w in words]
        except ValueError:
            continue  # messages between thermo rows (insertion, warnings)
        if len(values) == len(header):
            rows.append(values)
    close()
    return blocks


def read_dump(path: str | os.PathLike[str]) -> list[tuple[int, dict[str, np.ndarray]]]:
    """Snapshots of a ``dump custom`` text file, sorted by atom id.

    Returns
    -------
    list of (timestep, columns)
    """
    snapshots: list[tuple[int, dict[str, np.ndarray]]] = []
    lines = Path(path).read_text().splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step = int(lines[k + 1])
            natoms = int(lines[k + 3])
            names = lines[k + 8].split()[2:]
            data = np.array([[float(w) for w in line.split()] for line in lines[k + 9 : k + 9 + natoms]])
            data = data.reshape(natoms, len(names))
            if "id" in names:
                data = data[np.argsort(data[:, names.index("id")])]
            snapshots.append((step, {n: data[:, j] for j, n in enumerate(names)}))
            k += 9 + natoms
        else:
            k += 1
    return snapshots
