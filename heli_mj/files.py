"""Writing files so that nothing half-written or stale is left behind, one writer per folder.

- :func:`atomic_path`: write beside the target under a temporary name, rename on success.
  Every live temporary file is kept in a process-wide registry and removed when its
  ``with`` block unwinds, and at exit (:func:`remove_live_temps`) whatever is left.
- :func:`raise_on_signals`: SIGINT and SIGTERM are recorded by the handler and raised as
  :class:`Interrupted` at the next safe point (:func:`check_stop`; :func:`wait_results` is a
  blocking wait made of safe points), so ``with`` blocks unwind (and remove their temporary
  files) instead of the process dying where it stands; :func:`signals_deferred` holds both
  back over a short critical section.
- :func:`folder_lock`: one writer per output folder, through a lock file
  (:data:`LOCK_NAME`) that names its holder; a lock whose holder died is taken over.
- :func:`output_set`: a folder written as one set: files are staged in a hidden
  sub-folder and moved into place together with the set's summary.
- :func:`init_worker`, :func:`worker_job`, :func:`stop_processes`: worker processes die
  with their parent and leave no temporary file behind.
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import ctypes
import datetime as _dt
import json
import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from heli_mj.errors import InputError

__all__ = [
    "LOCK_NAME",
    "STAGING_PREFIX",
    "FolderBusyError",
    "FolderLock",
    "Interrupted",
    "OutputSet",
    "atomic_path",
    "check_stop",
    "check_writable",
    "ensure_folder",
    "folder_lock",
    "folder_path",
    "init_worker",
    "output_set",
    "raise_on_signals",
    "remove_live_temps",
    "signals_deferred",
    "stop_processes",
    "wait_results",
    "worker_job",
]

T = TypeVar("T")

#: Name of the lock file a writer holds in its output folder.
LOCK_NAME = ".heli-mj.lock"

#: Prefix of the hidden folder :func:`output_set` stages a set's files in.
STAGING_PREFIX = ".heli-mj-staging."

#: The signals that end a command cleanly (exit code 128 + the signal's number).
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)

# Live temporary files and staging folders of this process: path -> the pid that made it
# (a forked child must not remove its parent's files at its own exit).
_LIVE_FILES: dict[Path, int] = {}
_LIVE_DIRS: dict[Path, int] = {}


def check_writable(path: Path) -> None:
    """Raise ``InputError`` (a ``ValueError``) naming ``path`` unless a file can be created beside it.

    Probes by creating (and removing) a temporary file in the folder: ``os.access``
    is wrong for root and for special filesystems.
    """
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {str(path)!r}: folder {str(folder)!r} does not exist")
    if path.is_dir():
        raise InputError(f"cannot write {str(path)!r}: it is a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)


def folder_path(text: str, *, label: str) -> Path:
    """An output folder's path as given, not created yet: not blank (``""`` would be the current folder), not a
    file; else ``InputError`` opening with ``label`` (how the caller names the value: ``--out 'x'``, ``out='x'``)."""
    if not text.strip():
        raise InputError(f"{label} is not a folder name; give a folder (it is created if missing)")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise InputError(f"{label} is a file, not a folder; give a folder (it is created if missing)")
    return path


def ensure_folder(path: Path) -> Path:
    """Create ``path`` (and parents) as a writable folder; ``InputError`` naming it if that fails."""
    if path.exists() and not path.is_dir():
        raise InputError(f"{str(path)!r} is a file, not a folder; give a folder (it is created if missing)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create folder {str(path)!r}: {exc.strerror or exc}") from None
    check_writable(path / "probe")
    return path


# ----- signals -----------------------------------------------------------------------------------


class Interrupted(KeyboardInterrupt):
    """A stop signal (SIGINT or SIGTERM) arrived; raised at the next safe point (:func:`check_stop`).

    A ``KeyboardInterrupt``, so code that already treats Ctrl-C as "stop now" does the same for
    SIGTERM. ``note`` may be set on the way out (e.g. what a sweep kept).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = int(signum)
        self.note = ""

    @property
    def signame(self) -> str:
        """The signal's name, e.g. ``"SIGTERM"``."""
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """The shell's convention for death by this signal: ``128 + signum`` (130 SIGINT, 143 SIGTERM)."""
        return 128 + self.signum


@dataclass
class _Stop:
    """This process's stop: the first signal recorded (0: none), whether it was raised, the depth of
    :func:`signals_deferred`, whether a block records stops (:func:`raise_on_signals`, :func:`worker_job`)."""

    signum: int = 0
    raised: bool = False
    deferred: int = 0
    active: bool = False


_STOP = _Stop()

#: How long a wait of :func:`wait_results` blocks between two safe points, s.
POLL_S = 0.05


def _record(signum: int, frame: Any) -> None:
    """The stop signals' handler: record the first one, raise nothing (a handler's exception can be lost)."""
    if not _STOP.signum:
        _STOP.signum = int(signum)


def check_stop() -> None:
    """A safe point: raise :class:`Interrupted` if a stop signal was recorded and not raised yet.

    Long work calls this where stopping leaves nothing half-done (between kernel runs, frames,
    sweep chunks, tune evaluations; :func:`atomic_path` before its rename, :meth:`OutputSet.commit`
    before its moves). The stop is raised once: the clean-up it starts runs to its end. Does
    nothing inside :func:`signals_deferred` and outside the main thread (the main thread sees
    the stop at its next safe point).
    """
    stop = _STOP
    if stop.signum and not stop.raised and not stop.deferred and threading.current_thread() is threading.main_thread():
        stop.raised = True
        raise Interrupted(stop.signum)


def wait_results(futures: Iterable[concurrent.futures.Future[T]]) -> Generator[T, None, None]:
    """Yield the futures' results in order, waiting in steps of :data:`POLL_S` that are safe points.

    A blocking wait that a stop signal ends (see :func:`check_stop`). When the iteration ends early (a
    stop, a failed future, the caller closing it) the futures not yet started are cancelled.
    """
    pending = list(futures)
    try:
        for future in pending:
            check_stop()
            while concurrent.futures.wait([future], timeout=POLL_S).not_done:
                check_stop()
            yield future.result()
    finally:
        for future in pending:
            future.cancel()


@contextlib.contextmanager
def raise_on_signals() -> Iterator[None]:
    """Record SIGINT and SIGTERM while the block runs; raise :class:`Interrupted` at the next safe point.

    The handler only records the first stop signal; :func:`check_stop` (the safe points) raises
    it, and so does the block's end if no safe point came after it, so a stop is never lost and
    never raised twice; later signals are ignored, so the clean-up the first one started runs to
    its end. A signal that is ignored when the block starts stays ignored. The previous handlers
    are put back on exit. Outside the main thread, or inside another such block, this does nothing.
    """
    if threading.current_thread() is not threading.main_thread() or _STOP.active:
        yield
        return
    # A signal the process was started ignoring (``nohup``, a shell's background job) stays ignored.
    _STOP.signum, _STOP.raised, _STOP.active = 0, False, True  # before the handlers: a stop at once is kept
    previous: dict[signal.Signals, Any] = {}
    try:
        for s in STOP_SIGNALS:
            if signal.getsignal(s) is not signal.SIG_IGN:
                previous[s] = signal.signal(s, _record)
        yield
        check_stop()
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        _STOP.signum, _STOP.raised, _STOP.active = 0, False, False


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back over a short critical section; no safe point inside it raises.

    Child processes started inside the block inherit the blocked mask (see :func:`init_worker`).
    The mask is left alone where ``pthread_sigmask`` does not exist.
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS) if hasattr(signal, "pthread_sigmask") else None
    _STOP.deferred += 1
    try:
        yield
    finally:
        _STOP.deferred -= 1
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


# ----- temporary files -----------------------------------------------------------------------------


def remove_live_temps() -> list[Path]:
    """Remove every temporary file and staging folder this process made and still holds; return them.

    Registered with ``atexit``; :func:`init_worker`'s processes call it before they exit on SIGTERM.
    """
    me = os.getpid()
    removed = []
    for path, owner in list(_LIVE_FILES.items()):
        if owner == me:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
            _LIVE_FILES.pop(path, None)
            removed.append(path)
    for path, owner in list(_LIVE_DIRS.items()):
        if owner == me:
            shutil.rmtree(path, ignore_errors=True)
            _LIVE_DIRS.pop(path, None)
            removed.append(path)
    return removed


atexit.register(remove_live_temps)


def _discard(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    _LIVE_FILES.pop(path, None)


@contextlib.contextmanager
def atomic_path(path: Path, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    On any exception (a stop signal under :func:`raise_on_signals` included, also one
    recorded while the block ran) the temporary file is removed and ``path`` is untouched;
    a temporary file still alive at exit is removed then. ``suffix`` (default: ``path``'s
    own) lets writers that infer the format from the extension (video encoders) see the right one.
    """
    check_writable(path)
    with signals_deferred():  # no signal between creating the file and registering it
        try:
            fd, tmp_name = tempfile.mkstemp(
                prefix=f".{path.name}.",
                suffix=suffix if suffix is not None else path.suffix,
                dir=path.parent if str(path.parent) else ".",
            )
        except OSError as exc:
            raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
        tmp = Path(tmp_name)
        _LIVE_FILES[tmp] = os.getpid()
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        tmp.chmod(0o666 & ~umask)  # mkstemp makes owner-only files; give the result ordinary permissions
        yield tmp
        check_stop()  # a stop while the file was written: the target stays as it was
        with signals_deferred():
            os.replace(tmp, path)
            _LIVE_FILES.pop(tmp, None)
    except OSError as exc:
        _discard(tmp)
        check_stop()  # a write a stop broke (ffmpeg's pipe, say) is the stop, not bad input
        raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
    except BaseException:
        _discard(tmp)
        raise


# ----- one writer per folder -------------------------------------------------------------------------


class FolderBusyError(InputError):
    """Another live process holds the output folder's lock (the message names it)."""


@dataclass(frozen=True)
class FolderLock:
    """A held folder lock.

    Attributes
    ----------
    folder : pathlib.Path
        The locked folder.
    path : pathlib.Path
        The lock file, ``folder / LOCK_NAME``.
    holder : dict
        What the lock file says: ``pid``, ``command``, ``started`` (UTC, ISO 8601), ``host``.
    took_over : dict or None
        The holder record of a stale lock (its process had died) this one replaced.
    """

    folder: Path
    path: Path
    holder: dict[str, Any]
    took_over: dict[str, Any] | None = None


# Folders this process holds: resolved path -> (lock, depth); a nested folder_lock on the same
# folder (a command calling an API that locks too) is re-entrant.
_HELD: dict[Path, list[Any]] = {}


def _describe(holder: Mapping[str, Any] | None) -> str:
    if not holder:
        return "a process that left no record"
    where = f" on {holder['host']}" if holder.get("host") and holder.get("host") != socket.gethostname() else ""
    return f"pid {holder.get('pid')}{where}, {holder.get('command', '?')!r}, started {holder.get('started', '?')}"


def _read_holder(fd: int) -> dict[str, Any] | None:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        data = os.read(fd, 65536)
        holder = json.loads(data.decode()) if data.strip() else None
    except (OSError, ValueError):
        return None
    return holder if isinstance(holder, dict) else None


def _pid_alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _acquire(folder: Path, holder: dict[str, Any]) -> tuple[int, dict[str, Any] | None]:
    """Take ``folder``'s lock file; return its descriptor and the stale holder it replaced."""
    path = folder / LOCK_NAME
    fcntl: Any
    try:
        import fcntl
    except ImportError:  # no flock here: exclusive creation, staleness by the holder's pid
        fcntl = None
    for _ in range(20):
        if fcntl is None:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                with open(path, "rb") as fh:
                    old = _read_holder(fh.fileno())
                if old is not None and _pid_alive(old.get("pid")):
                    raise FolderBusyError(
                        f"folder {str(folder)!r} is being written by {_describe(old)}; "
                        f"wait for it to end or give another folder"
                    ) from None
                with contextlib.suppress(FileNotFoundError):
                    path.unlink()
                continue
            stale = None
        else:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                old = _read_holder(fd)
                os.close(fd)
                raise FolderBusyError(
                    f"folder {str(folder)!r} is being written by {_describe(old)}; "
                    f"wait for it to end or give another folder"
                ) from None
            try:  # the file may have been released (unlinked) between our open and our flock
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            stale = _read_holder(fd)  # a record in an unlocked file: its holder died without releasing
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(holder) + "\n").encode())
        return fd, stale
    raise FolderBusyError(f"folder {str(folder)!r}: could not take the lock {str(path)!r} (it kept changing)")


@contextlib.contextmanager
def folder_lock(folder: Path, *, command: str) -> Iterator[FolderLock]:
    """Hold ``folder``'s lock while the block runs: one writer per output folder.

    The lock file ``folder / LOCK_NAME`` (``fcntl.flock`` where it exists, else exclusive
    creation) records the holder: ``pid``, ``command``, ``started`` (UTC), ``host``. A
    second writer gets :class:`FolderBusyError` (an ``InputError``: exit 2 on the command
    line) naming the holder. A lock left by a process that died is taken over (the kernel
    drops a dead process's ``flock``; without ``flock``, by the recorded pid). Re-entrant
    within one process. The lock file is removed on release.

    Parameters
    ----------
    folder
        An existing folder (see :func:`ensure_folder`).
    command
        What the holder is doing, as a person would read it (e.g. the command line).
    """
    key = folder.resolve()
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield _HELD[key][0]
        finally:
            _HELD[key][1] -= 1
        return
    holder = {
        "pid": os.getpid(),
        "command": command,
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "host": socket.gethostname(),
    }
    with signals_deferred():  # taken and recorded, or not at all
        try:
            fd, stale = _acquire(folder, holder)
        except OSError as exc:  # a missing or read-only folder
            raise InputError(f"cannot lock folder {str(folder)!r}: {exc.strerror or exc}") from None
        lock = FolderLock(folder=folder, path=folder / LOCK_NAME, holder=holder, took_over=stale)
        _HELD[key] = [lock, 1]
    try:
        yield lock
    finally:
        with signals_deferred():
            del _HELD[key]
            with contextlib.suppress(FileNotFoundError):
                lock.path.unlink()  # unlink before unlocking: a waiter that opened this file retries
            os.close(fd)


# ----- a folder written as one set -------------------------------------------------------------------


@dataclass
class OutputSet:
    """A folder being written as one set (see :func:`output_set`).

    Attributes
    ----------
    folder : pathlib.Path
        Where the set goes.
    staging : pathlib.Path
        The hidden folder to write the set's files into (same filesystem, so moving is a rename).
    lock : FolderLock
        The folder's lock, held until the ``with`` block ends.
    committed : list of pathlib.Path
        The files :meth:`commit` moved into place (empty before).
    """

    folder: Path
    staging: Path
    lock: FolderLock
    committed: list[Path] = field(default_factory=list)

    def commit(
        self,
        *,
        summary: Mapping[str, Any] | None = None,
        summary_name: str = "summary.json",
        json_default: Callable[[Any], Any] | None = None,
    ) -> list[Path]:
        """Move every staged file into :attr:`folder`, with ``summary`` as the set's record.

        With a ``summary``: first ``summary_name`` is rewritten as ``{"status": "incomplete",
        "files": [...]}`` (so no summary ever describes files that were overwritten since), then
        the files are moved in, the files of the previous set (the old summary's ``files``) that
        this set does not rewrite are removed, and last ``summary_name`` is written as
        ``summary`` plus ``"status": "complete"`` and ``"files"`` (every file of the set,
        by name). A stop signal recorded before raises :class:`Interrupted` instead (nothing
        moved); one arriving later is held back until it is done (a few renames). Returns the
        files, the summary last.
        """
        check_stop()
        names = sorted(p.name for p in self.staging.iterdir() if not p.name.startswith("."))
        if summary is not None and summary_name in names:
            raise ValueError(f"the staged files already hold a {summary_name!r}")
        with signals_deferred():
            moved = []
            if summary is not None:
                target = self.folder / summary_name
                previous = _previous_set(target)
                _write_json_atomic(target, {"status": "incomplete", "files": names}, json_default)
            for name in names:
                os.replace(self.staging / name, self.folder / name)
                moved.append(self.folder / name)
            if summary is not None:
                for name in previous - {*names, summary_name}:
                    with contextlib.suppress(FileNotFoundError):
                        (self.folder / name).unlink()
                record = {**summary, "status": "complete", "files": [*names, summary_name]}
                _write_json_atomic(target, record, json_default)
                moved.append(target)
        self.committed = moved
        return moved


def _write_json_atomic(path: Path, obj: Any, default: Callable[[Any], Any] | None) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, default=default)
        fh.write("\n")


def _previous_set(summary: Path) -> set[str]:
    """The file names a previous set's summary lists (plain names in its folder only)."""
    try:
        old = json.loads(summary.read_text())
    except (OSError, ValueError):
        return set()
    files = old.get("files") if isinstance(old, dict) else None
    if not isinstance(files, list):
        return set()
    return {f for f in files if isinstance(f, str) and f and f == Path(f).name and not f.startswith(".")}


@contextlib.contextmanager
def output_set(folder: Path, *, command: str) -> Iterator[OutputSet]:
    """Lock ``folder`` and stage a set of files for it; :meth:`OutputSet.commit` moves them in.

    Write the set's files into ``out.staging`` and call ``out.commit(...)`` at the end. If
    the block ends without committing (an error, a stop signal), the staging folder and
    everything in it is removed and ``folder`` holds exactly what it held before. Staging
    folders left behind by a killed writer are removed when the lock is next taken.

    Parameters
    ----------
    folder
        The output folder (created if missing).
    command
        The holder's description for the lock (see :func:`folder_lock`).
    """
    ensure_folder(folder)
    with folder_lock(folder, command=command) as lock:
        for old in folder.glob(f"{STAGING_PREFIX}*"):  # we hold the lock: nobody else is staging here
            if old.is_dir():
                shutil.rmtree(old, ignore_errors=True)
        with signals_deferred():
            staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=folder))
            _LIVE_DIRS[staging] = os.getpid()
        try:
            yield OutputSet(folder=folder, staging=staging, lock=lock)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
            _LIVE_DIRS.pop(staging, None)


# ----- worker processes ------------------------------------------------------------------------------


def _worker_sigterm(signum: int, frame: Any) -> None:
    if _STOP.active:  # in a job: it stops at its next safe point (see worker_job)
        _record(signum, frame)
        return
    remove_live_temps()
    os._exit(128 + signum)


def init_worker(*, parent_pid: int) -> None:
    """Initializer of a worker process (``ProcessPoolExecutor(initializer=partial(init_worker, parent_pid=...))``).

    - On Linux the kernel sends the worker SIGTERM when its parent dies
      (``prctl(PR_SET_PDEATHSIG)``); if the parent is already gone the worker ends now.
    - SIGINT is ignored: Ctrl-C reaches the whole process group, and the parent stops its
      workers itself (:func:`stop_processes`).
    - SIGTERM inside :func:`worker_job` is recorded: the job stops at its next safe point
      (:func:`check_stop`), unwinds (removing its temporary files) and the process ends;
      outside a job it ends the process at once. Exit code 143.

    Start the workers inside :func:`signals_deferred` so that no signal reaches one before
    this has run (the blocked mask is inherited; it is lifted here).

    Parameters
    ----------
    parent_pid
        ``os.getpid()`` of the parent, to detect a parent that died before ``prctl``.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1  # <linux/prctl.h>
            libc.prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if os.getppid() != parent_pid:
        os._exit(128 + signal.SIGTERM)


@contextlib.contextmanager
def worker_job() -> Iterator[None]:
    """Run a worker's job so that SIGTERM stops it at a safe point, unwinds it and ends the process (exit 143).

    Use inside the function a worker set up by :func:`init_worker` runs; the job's
    ``with`` blocks (temporary files, encoders) close on the way out. A SIGTERM recorded
    after the job's last safe point ends the process when the job returns.
    """
    _STOP.signum, _STOP.raised, _STOP.active = 0, False, True
    try:
        yield
    finally:
        _STOP.active = False
        if _STOP.signum:
            remove_live_temps()
            os._exit(128 + _STOP.signum)


def stop_processes(processes: Sequence[Any], *, timeout: float = 5.0) -> None:
    """SIGTERM each ``multiprocessing`` process still alive, wait ``timeout`` s in all, then SIGKILL the rest."""
    import time

    alive = [p for p in processes if p.is_alive()]
    for p in alive:
        with contextlib.suppress(OSError, ValueError):
            p.terminate()
    deadline = time.monotonic() + timeout
    for p in alive:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in alive:
        if p.is_alive():
            with contextlib.suppress(OSError, ValueError):
                p.kill()
            p.join(1.0)
