"""Supervising the processes of a run: signals, a parent-death watch, a folder lock.

* `stop_signals`: inside it SIGTERM and SIGHUP raise `RunnerSignal` (and
  Ctrl-C `KeyboardInterrupt`) once; further signals are ignored while the
  runner stops its codes and cleans up.
* `run_in_parallel`: runs in threads (stages of a case side by side); a
  signal to the main thread stops every one of them, since signals reach
  only the main thread.
* `child_setup`: for ``subprocess.Popen(preexec_fn=...)``: on Linux the child
  gets SIGTERM when the runner dies (``prctl(PR_SET_PDEATHSIG)``), however it
  dies, SIGKILL included; no change in the codes is needed.
* `Watch`: a small watcher process (this file run as a script, standard
  library only, in its own session) that reads a pipe from the runner. When
  the pipe closes without a ``done`` line (the runner died), it stops the
  process groups it was told of (the MPI ranks under mpirun too), removes the
  socket folder and the lock file.
* `FolderLock`: ``<folder>/.bgkcfd.lock`` (``flock``, holding the runner's
  PID); a second runner on the same folder is refused with the folder and the
  PID; a lock file left by a dead runner is taken over. The watcher holds the
  lock too, so a folder stays locked until the codes of a killed runner are
  gone.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TypeVar

T = TypeVar("T")

LOCK_NAME = ".bgkcfd.lock"


class RunnerSignal(BaseException):
    """The runner got SIGTERM or SIGHUP (``signum``); like KeyboardInterrupt, not an error of the run."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"{signal.Signals(signum).name} received")
        self.signum = signum


class SignalGuard:
    """What `stop_signals` yields: `quiet` makes the three signals be ignored until the block ends."""

    def __init__(self) -> None:
        self.fired = False

    def quiet(self) -> None:
        """Ignore SIGTERM, SIGHUP and SIGINT from now on (while the runner stops its codes and cleans up)."""
        self.fired = True


@contextlib.contextmanager
def stop_signals() -> Iterator[SignalGuard]:
    """SIGTERM/SIGHUP raise `RunnerSignal`, SIGINT raises KeyboardInterrupt, the first time only.

    Later signals of the three (or any after `SignalGuard.quiet`) are ignored until the block ends, so
    that the clean-up after the first one runs to its end. Outside the main thread (where Python cannot
    set handlers) this only yields. A SIGINT ignored when the block starts (a background job) stays ignored.
    """
    guard = SignalGuard()
    if threading.current_thread() is not threading.main_thread():
        yield guard
        return

    def handler(signum: int, frame: object) -> None:
        if guard.fired:
            return
        guard.fired = True
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise RunnerSignal(signum)

    previous = {}
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        previous[sig] = signal.getsignal(sig)
        if sig == signal.SIGINT and previous[sig] == signal.SIG_IGN:
            continue
        signal.signal(sig, handler)
    try:
        yield guard
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)


def run_in_parallel(tasks: dict[str, Callable[[threading.Event], T]], workers: int | None = None) -> dict[str, T]:
    """Run the tasks in threads, at most ``workers`` at a time (default: all at once), and return their results
    by name.

    Each task gets one shared `threading.Event` and must stop soon after it is set (`run_coupled`'s
    ``stop``). It is set when the main thread is interrupted while it waits (SIGTERM, SIGHUP or Ctrl-C
    under `stop_signals`): then the running tasks are stopped, the waiting ones not started, and all
    waited for before the interruption goes on. A task that fails does not stop the others (each keeps
    the work it does); once all have ended, the first failure in the order of ``tasks`` is raised.
    """
    stop = threading.Event()
    queue = list(tasks.items())
    taken = threading.Lock()
    results: dict[str, T] = {}
    failures: dict[str, BaseException] = {}

    def work(done: threading.Event) -> None:
        try:
            while not stop.is_set():
                with taken:
                    if not queue:
                        return
                    name, task = queue.pop(0)
                try:
                    results[name] = task(stop)
                except BaseException as e:  # handed to the main thread
                    failures[name] = e
        finally:
            done.set()

    # each thread's end is waited for through an event of its own: a Thread.join interrupted by the signal's
    # exception can report the thread as ended while it still cleans up
    ended = [threading.Event() for _ in range(min(len(tasks), workers or len(tasks)))]
    for k, done in enumerate(ended):
        threading.Thread(target=work, args=(done,), name=f"task-{k}", daemon=True).start()
    def wait_all() -> None:
        for done in ended:
            while not done.wait(0.2):  # short waits: the main thread takes its signals between them
                pass

    try:
        wait_all()
    except BaseException:
        stop.set()
        wait_all()
        raise
    for name in tasks:
        if name in failures:
            raise failures[name]
    return results


def _pdeathsig_setter() -> Callable[[], None] | None:
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return None
    pr_set_pdeathsig = 1

    args = [ctypes.c_ulong(v) for v in (int(signal.SIGTERM), 0, 0, 0)]  # prctl reads unsigned longs

    def setter() -> None:
        prctl(ctypes.c_int(pr_set_pdeathsig), *args)

    return setter


_SET_PDEATHSIG = _pdeathsig_setter()


def child_setup() -> Callable[[], None] | None:
    """``preexec_fn`` for a code started by the runner: SIGTERM to the child when the runner dies (Linux).

    The check of the parent's PID after ``prctl`` closes the window in which the runner died between the
    fork and the call. None where no such call exists (the `Watch` still stops the codes there).
    """
    if _SET_PDEATHSIG is None:
        return None
    setter, parent = _SET_PDEATHSIG, os.getpid()

    def preexec() -> None:
        setter()
        if os.getppid() != parent:
            os._exit(1)

    return preexec


def _start_time(pid: int) -> str:
    """Start time of a process (field 22 of /proc/PID/stat), "" where there is no /proc."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat[stat.rindex(")") + 2:].split()[19]


class Watch:
    """A watcher process that cleans up after the runner if the runner dies (module docstring).

    Parameters
    ----------
    keep_fds
        File descriptors the watcher keeps open while it lives (the lock file's).
    """

    def __init__(self, keep_fds: tuple[int, ...] = ()) -> None:
        self._proc = subprocess.Popen([sys.executable, "-I", str(Path(__file__).resolve())],
                                      stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True, pass_fds=keep_fds)
        assert self._proc.stdin is not None
        self._pipe: IO[bytes] = self._proc.stdin

    @property
    def pid(self) -> int:
        return self._proc.pid

    def _send(self, *words: str) -> None:
        self._pipe.write((" ".join(words) + "\n").encode("utf-8", "surrogateescape"))
        self._pipe.flush()

    def remove_folder(self, path: Path) -> None:
        """Remove this folder (the sockets) if the runner dies."""
        self._send("folder", os.fsdecode(path).replace("\n", ""))

    def remove_file(self, path: Path) -> None:
        """Remove this file (the lock) if the runner dies, after the process groups are gone."""
        self._send("file", os.fsdecode(path).replace("\n", ""))

    def stop_group(self, p: subprocess.Popen[bytes]) -> None:
        """Stop the process group of p (a session leader) if the runner dies."""
        self._send("group", str(p.pid), _start_time(p.pid) or "-")

    def close(self) -> None:
        """The runner has cleaned up itself: the watcher leaves without doing anything."""
        try:
            self._send("done")
            self._pipe.close()
        except (BrokenPipeError, ValueError):
            pass
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


class FolderLockedError(RuntimeError):
    """Another runner works in the folder."""


class FolderLock:
    """``<folder>/.bgkcfd.lock``, held with ``flock`` while a runner works in the folder.

    Parameters
    ----------
    folder
        The run folder.
    notice
        Called with a message when a stale lock file of a dead runner is taken over.

    Raises
    ------
    FolderLockedError
        Another live runner (or the watcher cleaning up after a killed one) holds it; the message names
        the folder and the PID in the file.
    """

    def __init__(self, folder: Path, notice: Callable[[str], None]) -> None:
        import fcntl

        self.path = folder / LOCK_NAME
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                pid = _read_pid(self.path)
                who = f"PID {pid}" if pid is not None else "another process"
                state = "" if pid is None or _alive(pid) else (
                    f" (PID {pid} has ended; the codes it started are being stopped: retry in a few seconds)")
                raise FolderLockedError(f"{folder} is in use by another bgkcfd runner, {who}{state}: lock file "
                                        f"{self.path}") from None
            # the file may have been removed (and another created) between open and flock
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        old = _read_pid(self.path)
        if old is not None and old != os.getpid():
            notice(f"{folder}: taking over the lock file {self.path} left by PID {old}, which "
                   + ("has ended" if not _alive(old) else "no longer holds it"))
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)
        self.fd = fd

    def release(self) -> None:
        """Remove the lock file and release the lock."""
        if self.fd < 0:
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)
        os.close(self.fd)
        self.fd = -1


def _read_pid(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# ---------------------------------------------------------------------------------------------------------------
# The watcher (this file run as a script): standard library only.


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _watch_main(stdin: IO[bytes]) -> int:
    folders: list[str] = []
    files: list[str] = []
    groups: list[tuple[int, str]] = []
    for raw in stdin:
        words = raw.decode("utf-8", "surrogateescape").rstrip("\n").split(" ", 2)
        if words[0] == "done":
            return 0
        if words[0] == "folder":
            folders.append(" ".join(words[1:]))
        elif words[0] == "file":
            files.append(" ".join(words[1:]))
        elif words[0] == "group":
            groups.append((int(words[1]), words[2]))
    # the runner died: stop what it started, then clean up
    live = [pgid for pgid, started in groups
            if _group_alive(pgid) and (started == "-" or _start_time(pgid) in ("", started))]
    for sig, wait in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        for pgid in live:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pgid, sig)
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline and any(_group_alive(g) for g in live):
            time.sleep(0.05)
        live = [g for g in live if _group_alive(g)]
        if not live:
            break
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    for file in files:
        with contextlib.suppress(OSError):
            os.unlink(file)
    return 0


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    sys.exit(_watch_main(sys.stdin.buffer))
