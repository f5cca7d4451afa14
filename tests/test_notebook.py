"""The tutorial notebook (examples/tutorial.ipynb) runs clean, start to finish, and makes what it says.

Executed with nbclient on a fresh ipykernel in a temporary directory (the notebook writes its
figure, video and recording there), with offscreen rendering and no rerun analytics.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tutorial.ipynb"
#: Per-cell and whole-notebook limits, s (it takes about 7 s here; the budget leaves room for a loaded machine).
CELL_TIMEOUT = 180
BUDGET_S = 40.0


@pytest.fixture(scope="module")
def executed(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path, float]:
    """The notebook after running every cell, the folder it ran in, and how long it took (s)."""
    work = tmp_path_factory.mktemp("notebook")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    env = {"MUJOCO_GL": "egl", "RERUN_ANALYTICS": "0", "OPENBLAS_NUM_THREADS": "1"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # the kernel process inherits them
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(work)}}
    )
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # jupyter_client / zmq warn about the kernel's transport: theirs, not the tutorial's.
            warnings.simplefilter("ignore")
            client.execute()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return nb, work, time.perf_counter() - t0


def test_committed_without_outputs() -> None:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "the tutorial has no code"
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code)


def test_uses_the_public_api() -> None:
    nb = nbformat.read(NOTEBOOK, as_version=4)
    source = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "from heli_mj import " in source
    assert "from heli_mj." not in source, "the tutorial reaches past the public API"
    for name in ("build_model", "hover_trim", "linearize", "fly", "render_video", "record", "mediapy.show_video"):
        assert name in source


def test_no_cell_errored(executed: tuple[object, Path, float]) -> None:
    nb, _, _ = executed
    for i, cell in enumerate(nb.cells):  # type: ignore[attr-defined]
        for out in cell.get("outputs", []):
            assert out.output_type != "error", f"cell {i}: {out.get('ename')}: {out.get('evalue')}"


def test_runs_within_budget(executed: tuple[object, Path, float]) -> None:
    _, _, seconds = executed
    assert seconds < BUDGET_S, f"the tutorial took {seconds:.1f} s (budget {BUDGET_S:g} s)"


def test_key_outputs_exist(executed: tuple[object, Path, float]) -> None:
    nb, work, _ = executed
    png, mp4, rrd = work / "roll_step.png", work / "roll_step_free.mp4", work / "roll_step_free.rrd"
    assert png.stat().st_size > 10_000
    assert mp4.stat().st_size > 10_000
    assert rrd.stat().st_size > 100_000
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]  # type: ignore[attr-defined]
    kinds = {k for o in outputs for k in o.get("data", {})}
    assert "image/png" in kinds, "no inline figure"
    assert "text/html" in kinds, "no inline video (mediapy.show_video renders HTML)"
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    # What the tutorial prints is the project's physics: the corrected hover voltage and a settled roll step.
    assert "V_coll0 = 0.8208 V" in text
    assert "locked roll: final 15.000 deg" in text
    assert "121 frames of 320 x 240" in text
