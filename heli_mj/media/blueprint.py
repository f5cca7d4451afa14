"""The rerun viewer's layout (blueprint) of a heli-mj recording: which views, and where each legend goes.

The 3-D rig and the run's text documents on the left; on the right one time-series view per axis
(roll, pitch, travel) and the inputs (V_cyc, V_coll), and tabs for the rotor voltages, the rotor
speeds and the estimator errors (one per axis). :func:`rig_blueprint` is given what was logged (``series``: entity path to its times and
values) and keeps only the views that have data: an LQR run has no estimator, a locked rig no travel,
a static-thrust rig no rotor lag. Each kept view's legend sits in a corner its curves leave clear,
its value range widened where needed so that the legend covers none of them (:func:`legend_corner`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from heli_mj.plant import names
from heli_mj.plant.model import named

__all__ = ["CORNERS", "TIME_SERIES_VIEWS", "Legend", "legend_corner", "rig_blueprint"]

#: The time-series views: (name, the entity paths (prefixes) it shows, its place: ``"column"`` or ``"tabs"``).
#: Each shows at most three series, so its legend is short enough to sit beside the curves.
TIME_SERIES_VIEWS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("roll phi (deg)", ("signals/roll",), "column"),
    ("pitch theta (deg)", ("signals/pitch",), "column"),
    ("travel psi (deg)", ("signals/travel",), "column"),
    ("inputs V_cyc, V_coll (V)", ("inputs/V_cyc", "inputs/V_coll"), "column"),
    ("rotor voltages (V)", ("inputs/V_front", "inputs/V_back"), "tabs"),
    ("rotor speeds (rad/s)", ("rotors",), "tabs"),
    (
        "roll estimator error (true - estimate)",
        ("estimator/error/phi", "estimator/error/phi_dot", "estimator/error/omega_cyc"),
        "tabs",
    ),
    (
        "pitch estimator error (true - estimate)",
        ("estimator/error/theta", "estimator/error/theta_dot", "estimator/error/omega_coll"),
        "tabs",
    ),
)
#: The legend corners, in the order a tie is broken.
CORNERS = ("RightBottom", "RightTop", "LeftTop", "LeftBottom")
#: The share of a plot's width its legend covers, and of its height per legend line (plus the box's
#: margin), in a 1600 x 900 window's plot (as the viewer draws them).
_LEGEND_W, _LEGEND_LINE_H, _LEGEND_PAD_H = 0.3, 0.16, 0.08
#: The margin above and below the curves, as a share of their span (the viewer's own fit adds about this).
_MARGIN = 0.05

Series = Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]]


@dataclass(frozen=True)
class Legend:
    """Where a view's legend goes (one of :data:`CORNERS`) and the value range that keeps it clear, ``(lo, hi)``."""

    corner: str
    range: tuple[float, float]


def _matches(entity: str, prefixes: tuple[str, ...]) -> bool:
    return any(entity == p or entity.startswith(p + "/") for p in prefixes)


def _has_data(values: NDArray[np.float64]) -> bool:
    """A series worth a view: finite somewhere and not zero throughout (a locked rig's travel, no rotor lag)."""
    finite = values[np.isfinite(values)]
    return finite.size > 0 and bool(np.any(finite != 0.0))


def legend_corner(curves: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> Legend:
    """The legend's corner and the value range that leaves it clear of ``curves`` (each ``(times, values)``).

    The legend covers :data:`_LEGEND_W` of the plot's width and ``h = lines * _LEGEND_LINE_H +
    _LEGEND_PAD_H`` of its height (a line per curve). For a corner on the top, the curves under the
    legend's width reach at most ``m``; the range's top ``hi`` leaves the band clear when
    ``hi - m >= h (hi - lo)``, i.e. ``hi = max(top, (m - h lo) / (1 - h))`` (a bottom corner: the mirror).
    The corner that needs the least extra range wins (ties: the earlier of :data:`CORNERS`), so a
    response that leaves a corner empty keeps its full height.
    """
    t_all = np.concatenate([np.asarray(t, dtype=np.float64) for t, _ in curves])
    v_all = np.concatenate([np.asarray(v, dtype=np.float64) for _, v in curves])
    keep = np.isfinite(v_all)
    t_all, v_all = t_all[keep], v_all[keep]
    if v_all.size == 0:
        return Legend(corner=CORNERS[0], range=(-1.0, 1.0))
    span = max(float(np.ptp(v_all)), 1e-9 * max(1.0, float(np.max(np.abs(v_all)))), 1e-12)
    lo, hi = float(v_all.min()) - _MARGIN * span, float(v_all.max()) + _MARGIN * span
    h = min(len(curves) * _LEGEND_LINE_H + _LEGEND_PAD_H, 0.6)
    x = (t_all - t_all.min()) / max(float(np.ptp(t_all)), 1e-12)
    best: tuple[float, int, Legend] | None = None
    for rank, corner in enumerate(CORNERS):
        under = v_all[x >= 1 - _LEGEND_W] if corner.startswith("Right") else v_all[x <= _LEGEND_W]
        if corner.endswith("Top"):
            m = float(under.max()) + _MARGIN * span if under.size else lo
            top = max(hi, (m - h * lo) / (1 - h))
            option, extra = (lo, top), top - hi
        else:
            m = float(under.min()) - _MARGIN * span if under.size else hi
            bottom = min(lo, (m - h * hi) / (1 - h))
            option, extra = (bottom, hi), lo - bottom
        if best is None or (extra, rank) < best[:2]:
            best = (extra, rank, Legend(corner=corner, range=option))
    assert best is not None
    return best[2]


def rig_blueprint(
    model: mujoco.MjModel, *, timeline: str, series: Series | None = None, recordings_panel: bool = False
) -> Any:
    """The viewer layout: the 3-D rig and the text beside the time-series views that have data.

    Parameters
    ----------
    model
        The rig recorded (its overview camera places the 3-D view's eye).
    timeline
        The timeline the time panel shows (:data:`heli_mj.media.recording.TIMELINE`).
    series
        What was logged: entity path to ``(times, values)``. A view with no series of data is left
        out, and each view's legend goes where its curves are not (:func:`legend_corner`).
        ``None`` (a live flight, logged as it flies): every view, legends at the right bottom.
    recordings_panel
        Open the left panel (the recordings and this layout's tree), for a file of many recordings;
        ``False``: collapsed, like the selection panel.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    import rerun.blueprint as rrb

    eye = None
    cam = named(model.camera, names.CAMERA_OVERVIEW)
    if cam is not None and int(cam.bodyid[0]) == 0:
        eye = rrb.EyeControls3D(position=cam.pos, look_target=model.stat.center, eye_up=[0.0, 0.0, 1.0])
    rig = rrb.Spatial3DView(origin="rig", name="rig", eye_controls=eye, line_grid=True)
    text = rrb.Tabs(*(rrb.TextDocumentView(origin=f"info/{k}", name=k) for k in ("scenario", "tuning", "specs")))
    places: dict[str, list[Any]] = {"column": [], "tabs": []}
    for name, prefixes, place in TIME_SERIES_VIEWS:
        axis = None
        if series is None:
            corner = CORNERS[0]
        else:
            curves = [tv for e, tv in series.items() if _matches(e, prefixes)]
            if not any(_has_data(v) for _, v in curves):
                continue  # no data: no view
            legend = legend_corner(curves)  # every curve drawn counts, a held reference at zero too
            corner, axis = legend.corner, rrb.ScalarAxis(range=legend.range, zoom_lock=False)
        places[place].append(
            rrb.TimeSeriesView(
                origin=prefixes[0] if len(prefixes) == 1 else prefixes[0].rsplit("/", 1)[0],
                contents=[f"+ /{p}/**" for p in prefixes] + [f"+ /{p}" for p in prefixes],
                name=name,
                axis_y=axis,
                plot_legend=rrb.PlotLegend(corner=getattr(rrb.Corner2D, corner), visible=True),
            )
        )
    column = places["column"] + ([rrb.Tabs(*places["tabs"])] if places["tabs"] else [])
    left = rrb.Vertical(rig, text, row_shares=[3, 2])
    # The side panels collapsed and the time panel to its play bar: the plots get the window's height, so a
    # legend of three lines takes about half of a plot (the panels open with a click).
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*column), column_shares=[2, 3]),
        rrb.BlueprintPanel(state="expanded" if recordings_panel else "collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=timeline),
    )
