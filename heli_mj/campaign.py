"""The campaign ``heli-mj run`` flies: every Table 2 case on each rig, written to one folder as one set.

:func:`campaign_runs` lists the cases (Table 2 on each rig, then the coupled design's travel cases on the
free rig); :func:`run_campaign` flies them one after another, writes each case's files (CSV, NPZ, JSON and a
rerun recording, or its recording in one file for all, :data:`RUN_RECORDING`) into the folder's staging area, films the cases asked for (:mod:`heli_mj.media.pool`: on all
cores) and moves the whole set in with ``summary.json`` at the end (:func:`heli_mj.files.output_set`): an
interrupted campaign leaves the folder as it was. It sits above :mod:`heli_mj.sim` and :mod:`heli_mj.media`,
as it uses both.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heli_mj.files import FolderLock, output_set
from heli_mj.media.pool import VideoJob, render_videos
from heli_mj.media.recording import record
from heli_mj.media.recording_set import RecordingSet, recording_set
from heli_mj.plant.model import build_model
from heli_mj.progress import task as progress_task
from heli_mj.sim.cases import Case, fly, json_default, write_outputs
from heli_mj.sim.scenario import table2_names, travel_names
from heli_mj.tables import not_applicable

__all__ = [
    "DEFAULT_VIDEO_CASE",
    "LOCKED_VIDEO_CASE",
    "RECORDING_PLOT_HZ",
    "RUN_RECORDING",
    "CampaignResult",
    "campaign_runs",
    "run_campaign",
    "video_cases",
]

#: The case a campaign films by default (``all_videos``: every case): the coupled design's 30-deg travel
#: step on the free rig, the flight a newcomer wants to watch first: the rig banks, turns 30 deg and
#: levels out in 10 s, every joint moving and every spec met (20 s of video).
DEFAULT_VIDEO_CASE = ("travel+30", "free")
#: The case filmed when the free rig is not flown (``--travel locked``): the pitch step with roll held at 20 deg.
LOCKED_VIDEO_CASE = ("pitch+15-roll20", "locked")
#: Samples per second of a campaign's recordings' plots (every sample stays in its NPZ).
RECORDING_PLOT_HZ = 100.0
#: The one recording file of a campaign flown with ``one_rrd`` (every case its own recording in it).
RUN_RECORDING = "run.rrd"


@dataclass(frozen=True)
class CampaignResult:
    """A flown campaign: its cases in flying order, the ones filmed, and the set's summary (``summary.json``)."""

    cases: list[Case]
    filmed: list[Case]
    summary: dict[str, Any]

    @property
    def passed(self) -> bool:
        """Whether every case met its specs."""
        return all(c.metrics.passed for c in self.cases)


def campaign_runs(*, travels: Sequence[str]) -> list[tuple[str, str]]:
    """The campaign's ``(scenario, travel)`` cases: Table 2 on each rig of ``travels``, then (free rig) the
    coupled design's travel cases."""
    runs = [(name, travel) for travel in travels for name in table2_names()]
    runs += [(name, "free") for name in travel_names() if "free" in travels]
    return runs


def video_cases(*, cases: Sequence[Case], travels: Sequence[str], all_videos: bool = False) -> list[Case]:
    """The cases to film: all with ``all_videos``, else :data:`DEFAULT_VIDEO_CASE`, or
    :data:`LOCKED_VIDEO_CASE` when the free rig is not flown, or else the first case."""
    if all_videos:
        return list(cases)
    for name, travel in (DEFAULT_VIDEO_CASE, LOCKED_VIDEO_CASE):
        chosen = [c for c in cases if c.scenario.name == name and c.travel == travel and travel in travels]
        if chosen:
            return chosen
    return list(cases[:1])


def run_campaign(
    *,
    out: Path,
    travels: Sequence[str],
    options: Mapping[str, Any],
    rig: str,
    holder: str,
    rrds: bool = True,
    one_rrd: bool = False,
    csv: bool = False,
    videos: bool = True,
    all_videos: bool = False,
    video_options: Mapping[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    on_lock: Callable[[FolderLock], None] | None = None,
) -> CampaignResult:
    """Fly :func:`campaign_runs` and write the set into ``out``.

    Parameters
    ----------
    out
        The output folder (created if missing; locked against a second writer before any work).
    travels
        The rigs to fly Table 2 on, ``"free"`` and/or ``"locked"``, in order.
    options
        :func:`heli_mj.sim.cases.fly`'s options for every case (``params``, ``tuning``, ``duration``, ...),
        checked by the caller.
    rig
        The rig's name or file as given, for the summary.
    holder
        How the folder's lock names this writer (:func:`heli_mj.files.folder_lock`).
    rrds
        Write each case's rerun recording (``<scenario>-<travel>.rrd``), its plots at
        :data:`RECORDING_PLOT_HZ` and its poses at 60 Hz, every alarm kept.
    one_rrd
        With ``rrds``: one file, :data:`RUN_RECORDING`, instead, each case its own recording in it (named by
        its stem, with its own layout: :mod:`heli_mj.media.recording_set`).
    csv
        Also write each case's every sample as CSV (``<scenario>-<travel>.csv``,
        :data:`heli_mj.sim.cases.CSV_COLUMNS`). The NPZ holds every signal at every sample either way,
        in single precision (:meth:`heli_mj.sim.result.Result.save_npz`: 7 significant digits).
    videos, all_videos
        Film :data:`DEFAULT_VIDEO_CASE` (``all_videos``: every case) once every case has flown.
    video_options
        :func:`heli_mj.media.video.render_video`'s options (``fps``, ``width``, ``height``, ``camera``,
        ``overlay``, ``quality``).
    progress
        Called with progress text as it goes (a case's line is ended when it has flown).
    on_lock
        Called with the folder's lock once it is held (e.g. to say that a dead holder's lock was taken over).

    Returns
    -------
    CampaignResult
    """
    say = progress or (lambda text: None)
    runs = campaign_runs(travels=travels)
    start = time.perf_counter()
    cases: list[Case] = []
    with output_set(out, command=holder) as outset:
        if on_lock is not None:
            on_lock(outset.lock)
        with progress_task("flying the cases", total=len(runs), unit="cases") as bar, contextlib.ExitStack() as files:
            one = files.enter_context(recording_set(outset.staging / RUN_RECORDING)) if rrds and one_rrd else None
            for name, travel in runs:
                say(f"[{len(cases) + 1}/{len(runs)}] {name} ({travel} travel) ...")
                bar.update(note=f"{name} ({travel} travel) ...")  # the case in flight (its line ends when flown)
                t0 = time.perf_counter()
                case = fly(scenario=name, travel=travel, **options)
                write_outputs(case=case, out_dir=outset.staging, with_csv=csv, precision="single")
                if rrds:
                    _record(case=case, folder=outset.staging, into=one)
                cases.append(case)
                verdict = "pass" if case.metrics.passed else ("n/a" if not_applicable(case) else "FAIL")
                say(f" {verdict} ({time.perf_counter() - t0:.1f} s)\n")
                bar.advance(note=f"{case.stem}: {verdict}")
        filmed = video_cases(cases=cases, travels=travels, all_videos=all_videos) if videos else []
        if filmed:
            jobs = [
                VideoJob(c.result, c.info.params, c.travel, outset.staging / f"{c.stem}.mp4", video_options or {})
                for c in filmed
            ]
            with progress_task(f"rendering {len(jobs)} video{'s' if len(jobs) > 1 else ''}"):
                render_videos(jobs=jobs, progress=say)
        summary = {
            "rig": rig,
            "cases": [{"scenario": c.scenario.name, "travel": c.travel, **c.metrics.as_dict()} for c in cases],
            "passed": {travel: all(c.metrics.passed for c in cases if c.travel == travel) for travel in travels},
            "videos": [f"{c.stem}.mp4" for c in filmed],
            "contents": {  # what each kind of file holds ("files", the list, is the set's own)
                "npz": "every signal at every sample, single precision (Result.load_npz)",
                "rrd": None
                if not rrds
                else f"plots at {RECORDING_PLOT_HZ:g} Hz, poses at 60 Hz, every alarm"
                + (f"; one file, {RUN_RECORDING}, each case its own recording" if one_rrd else ""),
                "csv": "every sample" if csv else None,
            },
            "wall_time_s": time.perf_counter() - start,
        }
        outset.commit(summary=summary, summary_name="summary.json", json_default=json_default)
    return CampaignResult(cases=cases, filmed=filmed, summary=summary)


def _record(*, case: Case, folder: Path, into: RecordingSet | None) -> None:
    """A case's recording: ``<stem>.rrd`` in ``folder``, or its own recording in the set ``into``."""
    scene = build_model(params=case.info.params, travel=case.travel)
    options: dict[str, Any] = {"model": scene, "specs": case.metrics.specs, "rate_plot_hz": RECORDING_PLOT_HZ}
    if into is None:
        record(result=case.result, path=folder / f"{case.stem}.rrd", **options)
    else:
        into.add(result=case.result, name=case.stem, **options)
