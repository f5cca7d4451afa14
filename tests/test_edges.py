"""Every design at the edges of the parameter box designs and flies (issue 11, item 1).

The free rig's DOFB crashed at the box's edges (``QN must be a symmetric matrix``: B R_ww B^T
came out asymmetric by ~1e-15 and python-control refused it); nothing flew the corners.
Here every design family (lqr, lqservo, dofb) on both rigs with every shipped tuning is
designed at, and flown on, each corner and edge midpoint of the report's damping box
(L_p in [0.02, 0.2], M_q in [0.1, 0.9]), with a step on each axis, for 2 s.
"""

from __future__ import annotations

import math
from importlib.resources import files

import numpy as np
import pytest

from heli_mj.cli import main
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, Params
from heli_mj.sim.cases import fly
from heli_mj.sim.scenario import parse_scenario
from heli_mj.sim.setup import design_controllers

FAMILIES = ("lqr", "lqservo", "dofb")
RIGS = ("free", "locked")
TUNINGS = tuple(sorted(p.name.removesuffix(".toml") for p in files("controllers").joinpath("tunings").iterdir()))
LP_LO, LP_HI = L_P_RANGE
MQ_LO, MQ_HI = M_Q_RANGE
#: The box's 4 corners and 4 edge midpoints (L_p, M_q), N m s/rad.
EDGE_POINTS = tuple(
    (lp, mq)
    for lp in (LP_LO, (LP_LO + LP_HI) / 2, LP_HI)
    for mq in (MQ_LO, (MQ_LO + MQ_HI) / 2, MQ_HI)
    if not (lp == (LP_LO + LP_HI) / 2 and mq == (MQ_LO + MQ_HI) / 2)
)
DURATION_S = 2.0


def _scenario(controller: str):
    """A step on each axis (roll +10 deg at 0.2 s, pitch +10 deg at 0.4 s) for ``controller``."""
    return parse_scenario(
        {
            "duration_s": DURATION_S,
            "controller": controller,
            "steps": [
                {"axis": "roll", "size_deg": 10.0, "time_s": 0.2},
                {"axis": "pitch", "size_deg": 10.0, "time_s": 0.4},
            ],
        },
        name=f"edges-{controller}",
    )


def test_the_box_and_the_shipped_tunings():
    assert len(EDGE_POINTS) == 8
    assert {(LP_LO, MQ_LO), (LP_LO, MQ_HI), (LP_HI, MQ_LO), (LP_HI, MQ_HI)} <= set(EDGE_POINTS)
    assert len(TUNINGS) >= 5
    assert "table3" in TUNINGS


@pytest.mark.parametrize("tuning", TUNINGS)
@pytest.mark.parametrize("rig", RIGS)
@pytest.mark.parametrize("family", FAMILIES)
def test_every_design_at_the_box_edges_designs_and_flies(family, rig, tuning):
    sc = _scenario(family)
    for lp, mq in EDGE_POINTS:
        params = Params(L_p=lp, M_q=mq)
        designs = design_controllers(controller=family, tuning=_load(tuning), params=params, travel=rig)
        for axis, design in designs.items():
            gains = np.asarray(design.K, dtype=float)
            assert np.all(np.isfinite(gains)), (family, rig, tuning, lp, mq, axis)
        case = fly(scenario=sc, travel=rig, tuning=tuning, params=params)
        assert case.result.status == "ok", (family, rig, tuning, lp, mq, case.result.status)
        n = round(DURATION_S / 0.001) + 1
        assert case.result.n == n
        for sig in ("phi", "theta", "V_front", "V_back"):
            assert np.all(np.isfinite(case.result[sig])), (family, rig, tuning, lp, mq, sig)
        # It flew the steps (moved towards each reference), not merely ran without raising.
        assert case.result["phi"][-1] > math.radians(2.0), (family, rig, tuning, lp, mq)
        assert case.result["theta"][-1] > math.radians(2.0), (family, rig, tuning, lp, mq)


def _load(name: str):
    from controllers.tuning import load_tuning

    return load_tuning(name)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "roll+15", "--lp", "0.02", "--duration", "3"],
        ["simulate", "pitch+15", "--mq", "0.9", "--duration", "3"],
        ["simulate", "roll+15", "--lp", "0.02", "--mq", "0.9", "--travel", "free", "--duration", "3"],
    ],
)
def test_cli_simulate_at_the_box_edges_exits_0(argv, capsys):
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert "roll+15" in out or "pitch+15" in out
