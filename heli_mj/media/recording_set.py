"""Many runs in one ``.rrd`` file, each its own recording: its own recording id, application id, name and layout.

``heli-mj run --one-rrd`` writes its cases this way (``run.rrd``) instead of one file per case::

    with recording_set("out/run.rrd") as rrd:
        for case in cases:
            rrd.add(result=case.result, name=case.stem, specs=case.metrics.specs)

How it is written
-----------------
Each run is recorded by :func:`heli_mj.media.recording.record`, as a file of its own would be (the same
entities, rates and layout), into a part file beside the target. A collecting ``RecordingStream``, whose sink
is the one file, forwards the part with ``log_file_from_path``: rerun's importer passes an ``.rrd``'s stores
on as they are, ids and layout included. The collector logs nothing itself and takes the first run's ids
(its store is that run's), so the file holds exactly the runs' recordings and their layouts: no empty
extra recording in the viewer's list. ``flush`` waits for the importer, then the part is removed. The file is
written atomically (:func:`heli_mj.files.atomic_path`): an interrupted set leaves no file and no part behind.

Why an application id per run
-----------------------------
The viewer keeps one layout (blueprint) per *application id*: recordings that share one share the layout
of whichever was loaded last. A run's layout shows only the views that have data (an LQR run has no
estimator view, a locked rig no travel view), so each run is its own application, :func:`application_id`
(``heli_mj:roll_15-locked``: rerun's names allow letters, digits and ``_-.:[]`` and spaces), and its
recording carries the run's name as given (``roll+15-locked``). Each layout opens the viewer's left panel,
where the recordings are listed.

Opening it
----------
Streamed to the viewer (``heli-mj view run.rrd``, which runs ``rerun -`` with the file on its standard input),
every run is listed under *Live* as its own recording, each with its own layout. A local ``.rrd`` named on
``rerun``'s command line instead goes through rerun 0.47's *Viewer catalog* (on by default, Settings →
Viewer catalog → "Load files via Viewer catalog"): the catalog registers every run of the file as a segment
of one dataset, named after the file's first application id, but opens only the first and keeps one layout
for the dataset. With that setting off, ``rerun run.rrd`` lists every run, as the stream does.
"""

from __future__ import annotations

import contextlib
import os
import re
import uuid
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import mujoco

from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_writable
from heli_mj.media.recording import APPLICATION_ID, PLOT_RATE_HZ, Recording, open_rrd, read_store, record
from heli_mj.media.rerun_switch import RERUN_OFF, rerun_enabled
from heli_mj.sim.result import Result

__all__ = ["RecordingSet", "application_id", "read_recordings", "recording_count", "recording_set"]

#: What rerun's names do not allow (each becomes ``_`` in :func:`application_id`).
_NOT_IN_A_NAME = re.compile(r"[^A-Za-z0-9_.\[\] -]")


def application_id(name: str) -> str:
    """The application id of the run ``name`` in a set: ``heli_mj:<name>``, characters rerun's names lack as ``_``."""
    return f"{APPLICATION_ID}:{_NOT_IN_A_NAME.sub('_', name)}"


class RecordingSet:
    """An open :func:`recording_set`: :meth:`add` records one run into the file as its own recording."""

    def __init__(self, *, path: Path, sink: Path, timeout_s: float) -> None:
        self.path = path
        self._sink = sink  # the temporary file the collector writes (renamed to ``path`` at the end)
        self._collector: Any = None  # made by the first add(), with the first run's ids
        self._timeout_s = timeout_s
        self._ids: dict[str, str] = {}  # application id -> name

    @property
    def names(self) -> list[str]:
        """The runs added so far, in order."""
        return list(self._ids.values())

    def add(
        self,
        *,
        result: Result,
        name: str,
        model: mujoco.MjModel | None = None,
        specs: Mapping[str, Any] | None = None,
        rate_plot_hz: float | None = PLOT_RATE_HZ,
        rate_3d_hz: float = 60.0,
    ) -> str:
        """Record ``result`` as the recording ``name`` (:func:`heli_mj.media.recording.record`'s options).

        Returns
        -------
        str
            Its application id (:func:`application_id`).

        Raises
        ------
        InputError
            ``name`` is empty, or it (or a name that maps to the same application id) is in the set already;
            or :func:`~heli_mj.media.recording.record` refuses the run.
        """
        if not (isinstance(name, str) and name.strip()):
            raise InputError(f"name={name!r} must be a non-empty string: the recording's name in the viewer")
        app = application_id(name)
        if app in self._ids:
            raise InputError(
                f"name={name!r} is in {str(self.path)!r} already (as {self._ids[app]!r}, application id {app!r}); "
                "each recording of a set needs its own name"
            )
        part = self.path.with_name(f".{self.path.stem}.{uuid.uuid4().hex[:12]}.part.rrd")
        try:
            record(
                result=result,
                path=part,
                model=model,
                specs=specs,
                rate_plot_hz=rate_plot_hz,
                rate_3d_hz=rate_3d_hz,
                application_id=app,
                name=name,
                recordings_panel=True,
            )
            collector = self._collector or self._open(first=part)
            collector.log_file_from_path(part)
            collector.flush(timeout_sec=self._timeout_s)  # waits for the importer: the part is read
        finally:
            part.unlink(missing_ok=True)
        self._ids[app] = name
        return app

    def _open(self, *, first: Path | None) -> Any:
        """The collecting stream, writing the file. It takes the first run's ids (read from its part), so its
        own store is that run's and the viewer lists no extra, empty recording."""
        import rerun as rr

        store = open_rrd(first).recordings()[0] if first is not None else None
        self._collector = rr.RecordingStream(
            APPLICATION_ID if store is None else store.application_id,
            recording_id=uuid.uuid4().hex if store is None else store.recording_id,
            send_properties=False,
        )
        self._collector.set_sinks(rr.FileSink(self._sink))
        return self._collector

    def _close(self) -> None:
        """Flush and end the file (its footer): a set with no run is a file with no recording."""
        collector = self._collector or self._open(first=None)
        try:
            collector.flush(timeout_sec=self._timeout_s)
        finally:
            collector.disconnect()

    def _abandon(self) -> None:
        """Stop writing (the file is then dropped)."""
        if self._collector is not None:
            self._collector.disconnect()


@contextlib.contextmanager
def recording_set(path: str | Path, *, timeout_s: float = 30.0) -> Iterator[RecordingSet]:
    """Open ``path`` (an ``.rrd``) for runs added one by one; the file appears, whole, when the block ends.

    Parameters
    ----------
    path
        The file to write (atomically; a folder that exists and is writable).
    timeout_s
        How long to wait for each run's data to reach the file, s.

    Yields
    ------
    RecordingSet

    Raises
    ------
    InputError
        ``path`` does not end in ``.rrd``, its folder is missing or unwritable, or ``timeout_s`` is not positive.
    RuntimeError
        rerun logging is disabled (``RERUN=off``).
    """
    target = Path(path)
    if target.suffix != ".rrd":
        raise InputError(f"path={str(target)!r} must end in .rrd")
    if not (isinstance(timeout_s, int | float) and not isinstance(timeout_s, bool) and timeout_s > 0):
        raise InputError(f"timeout_s={timeout_s!r} must be a positive number of seconds")
    check_writable(target)
    if not rerun_enabled():
        raise RuntimeError(RERUN_OFF)
    with atomic_path(target, suffix=".rrd") as tmp:
        rrd = RecordingSet(path=target, sink=Path(tmp), timeout_s=float(timeout_s))
        try:
            yield rrd
        except BaseException:
            rrd._abandon()  # atomic_path drops the file
            raise
        rrd._close()


def read_recordings(path: str | Path) -> list[Recording]:
    """Every recording of an ``.rrd`` file (a set, or a file of one), each with its own layout's views."""
    reader = open_rrd(path)
    return [read_store(reader, store) for store in reader.recordings()]


def recording_count(path: str | Path) -> int:
    """How many recordings an ``.rrd`` file holds (its footer's stores: the data is not read).

    Raises
    ------
    InputError
        ``path`` is not a file, or not one rerun can read.
    """
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise InputError(f"no recording at {str(p)!r}")
    try:
        return len(RrdReader(p).recordings())
    except Exception as err:  # rerun's reader raises its own kinds for a file it cannot decode
        raise InputError(f"{str(p)!r} is not a rerun recording rerun {_rerun_version()} can read: {err}") from err


def _rerun_version() -> str:
    import rerun as rr

    return str(rr.__version__)
