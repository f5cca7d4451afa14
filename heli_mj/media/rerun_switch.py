"""Whether rerun records in this process: ``RERUN=off`` in the environment switches it off.

A command that writes a recording (``simulate --rrd``, ``run`` without ``--no-rrd``) asks :func:`rerun_enabled`
before any work and refuses with :data:`RERUN_OFF`; :func:`heli_mj.media.recording.record` and
:func:`heli_mj.media.recording_set.recording_set` raise it as a ``RuntimeError`` for a caller that did not ask.
"""

from __future__ import annotations

import os

__all__ = ["RERUN_OFF", "rerun_enabled"]

#: Why nothing can be recorded: rerun switched off for the process.
RERUN_OFF = "rerun logging is disabled (environment variable RERUN=off); unset it to record"


def rerun_enabled() -> bool:
    """Whether rerun records in this process (a stream with no sink is made and asked; nothing is written)."""
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    import rerun as rr

    return bool(rr.is_enabled(rr.RecordingStream("heli_mj", send_properties=False)))
