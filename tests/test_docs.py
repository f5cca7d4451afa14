"""The documentation stands alone and says what the code computes.

* No file of the repository refers to a path outside it (the material the project was
  first built from is cited by title, never by a path).
* Every relative link of ``README.md``, ``docs/*.md`` and the model README resolves to a
  file of the repository (and a ``#section`` to a heading there).
* Every generated block of ``docs/*.md`` (between ``<!-- NAME:start -->`` and
  ``<!-- NAME:end -->``) equals what the code computes now: the parameter table from
  :func:`heli_mj.plant.params.describe_fields`, the derived values, the linear models, the
  vectors, the designs. After changing the code, rewrite the blocks with
  ``python tools/docs.py`` (from the repository's root) and read the diff.
* The claims the docs make in prose that no block carries are checked here too: the 3-D
  rig's thrust torques, the LQE/LQR pole identity of docs/controllers.md, and the model
  README's bare-MJCF loop.
"""

from __future__ import annotations

import cmath
import importlib.util
import math
import re
import subprocess
from pathlib import Path

import mujoco
import numpy as np
import pytest

from heli_mj.linear.linearize import linearize
from heli_mj.plant import names
from heli_mj.plant.model import build_model, indices, model_dir, step
from heli_mj.plant.params import Params, describe_fields


def _load_tool():
    path = Path(__file__).resolve().parents[1] / "tools" / "docs.py"
    spec = importlib.util.spec_from_file_location("docs_tool", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


docs = _load_tool()

# --------------------------------------------------------------------------------------
# the tests


def _repository_files() -> list[Path]:
    """Tracked files and new files not ignored (``git ls-files``), that exist in the work tree."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=docs.ROOT,
            capture_output=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"not a git checkout ({exc}): nothing to walk")
    files = [docs.ROOT / p for p in out.decode().split("\0") if p]
    # A virtual environment made in the checkout under another name than .gitignore's is not the repository.
    venvs = {f.parent for f in files if f.name == "pyvenv.cfg"}
    return [f for f in files if f.is_file() and not any(v in f.parents for v in venvs)]


def test_no_file_refers_outside_the_repository():
    files = _repository_files()
    assert len(files) > 50, files  # the walk found the repository
    bad = []
    for f in files:
        data = f.read_bytes()
        if b"\0" in data:  # binary (pictures)
            continue
        text = data.decode("utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), start=1):
            hits = [s for s in docs.FORBIDDEN if s in line] + docs.FORBIDDEN_WORD.findall(line)
            if hits:
                bad.append(f"{f.relative_to(docs.ROOT)}:{n}: {', '.join(hits)}: {line.strip()[:120]}")
    assert not bad, "references to material outside the repository:\n" + "\n".join(bad)


def test_forbidden_patterns_are_found():
    """The walk above can fail: each pattern is caught in a line that has it."""
    for s in docs.FORBIDDEN:
        assert any(x in f"see {s}/x" for x in docs.FORBIDDEN)
    assert docs.FORBIDDEN_WORD.findall("as the " + "GUI" + "DE says")
    assert not docs.FORBIDDEN_WORD.findall("a guide")


def _markdown_files() -> list[Path]:
    return [docs.ROOT / f for f in docs.LINKED] + sorted(docs.DOCS.glob("*.md"))


def _strip_code(text: str) -> str:
    """Markdown without fenced code blocks and inline code (links there are not links)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)
    return re.sub(r"`[^`\n]*`", "", text)


_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"[`*]", "", heading.strip().lower())
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.DOTALL | re.MULTILINE)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, flags=re.MULTILINE)}


def relative_links(path: Path) -> list[str]:
    """The relative link targets of a Markdown file (no scheme, not a bare ``#anchor``)."""
    targets = _LINK.findall(_strip_code(path.read_text(encoding="utf-8")))
    return [t for t in targets if not re.match(r"[a-zA-Z][a-zA-Z0-9+.-]*:", t)]


@pytest.mark.parametrize("rel", [*docs.LINKED, "docs/*.md"])
def test_relative_links_resolve(rel):
    files = sorted(docs.DOCS.glob("*.md")) if rel == "docs/*.md" else [docs.ROOT / rel]
    assert files, rel
    assert all(f.is_file() for f in files), rel
    bad = []
    n_links = 0
    for f in files:
        for target in relative_links(f):
            n_links += 1
            path_part, _, anchor = target.partition("#")
            dest = (f.parent / path_part).resolve() if path_part else f
            if not dest.is_relative_to(docs.ROOT):
                bad.append(f"{f.relative_to(docs.ROOT)}: {target} leaves the repository")
            elif not dest.exists():
                bad.append(f"{f.relative_to(docs.ROOT)}: {target} does not exist")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                bad.append(f"{f.relative_to(docs.ROOT)}: {target}: no heading with anchor #{anchor}")
    assert n_links > 0, f"{rel} has no relative link to check"
    assert not bad, "\n".join(bad)


def test_link_checker_catches_a_dead_link(tmp_path):
    md = tmp_path / "x.md"
    md.write_text("[a](missing.md) `[b](code.md)` [c](https://example.org) [d](#here)\n\n# Here\n")
    assert relative_links(md) == ["missing.md", "#here"]
    assert _anchors(md) == {"here"}
    assert _slug("The K_v actuator: why, and how") == "the-k_v-actuator-why-and-how"


def test_docs_index_lists_every_doc():
    index = (docs.DOCS / "README.md").read_text(encoding="utf-8")
    linked = {t.partition("#")[0] for t in relative_links(docs.DOCS / "README.md")}
    for f in docs.DOCS.glob("*.md"):
        if f.name != "README.md":
            assert f.name in linked, f"docs/README.md does not link {f.name}"
    assert "MECH-7672 Flight Dynamics and Control of UAVs Course Project" in " ".join(index.split())


@pytest.mark.parametrize("name", list(docs.BLOCKS))
def test_generated_block_equals_the_code(name):
    fname, render = docs.BLOCKS[name]
    text = (docs.DOCS / fname).read_text(encoding="utf-8")
    assert docs.block_body(text, name) == render(), (
        f"docs/{fname} block {name!r} is stale: run `python tools/docs.py` and read the diff"
    )


def test_no_unknown_block_markers():
    for f in docs.DOCS.glob("*.md"):
        for name, _ in docs._MARK.findall(f.read_text(encoding="utf-8")):
            assert name in docs.BLOCKS, f"{f.name}: unknown block {name!r}"
            assert docs.BLOCKS[name][0] == f.name, f"{f.name}: block {name!r} belongs in {docs.BLOCKS[name][0]}"


def test_parameter_table_has_every_field_with_its_value():
    """The model's parameter table, read back docs.cell by docs.cell, is :func:`describe_fields`."""
    body = docs.block_body((docs.DOCS / "model.md").read_text(encoding="utf-8"), "params")
    rows = [line.split(" | ") for line in body.splitlines()[2:]]
    by_name = {r[0].strip("| `"): r for r in rows}
    fields = describe_fields()
    assert list(by_name) == [r["name"] for r in fields]
    for r in fields:
        cells = by_name[r["name"]]
        if isinstance(r["default"], str):  # a name (thrust_model)
            assert cells[2] == f"`{r['default']!r}`"
            continue
        assert float(cells[2].split(" ")[0]) == pytest.approx(r["default"], rel=1e-6)
        assert cells[3] == r["unit"]
        assert cells[4] == docs.cell(r["source"])
        assert cells[5].startswith(r["range"])


def test_travel_torque_of_the_thrust_in_3d():
    """docs/model.md: tau_travel = tau_coll l_boom cos(theta) sin(phi) - tau_cyc l_h sin(theta)."""
    p = Params()
    model = build_model(params=p, scene=False)
    data = mujoco.MjData(model)
    idx = indices(model)
    rng = np.random.default_rng(docs.RNG_SEED)
    w = p.rotor_speed_per_volt
    for _ in range(30):
        theta, phi = math.radians(rng.uniform(-25, 30)), math.radians(rng.uniform(-30, 30))
        mujoco.mj_resetData(model, data)
        data.qpos[idx.qpos["pitch"]], data.qpos[idx.qpos["roll"]] = theta, phi
        vf, vb = rng.uniform(-5, 5, size=2)
        data.act[idx.rotor_act[0]], data.act[idx.rotor_act[1]] = vf, vb
        mujoco.mj_forward(model, data)
        tau_coll, tau_cyc = p.K_tau * w * (vf + vb), p.K_tau * w * (vf - vb)
        expected = tau_coll * p.l_boom * math.cos(theta) * math.sin(phi) - tau_cyc * p.l_h * math.sin(theta)
        assert data.qfrc_actuator[idx.dof["travel"]] == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert data.qfrc_actuator[idx.dof["pitch"]] == pytest.approx(tau_coll * p.l_boom * math.cos(phi), rel=1e-9)
        assert data.qfrc_actuator[idx.dof["roll"]] == pytest.approx(tau_cyc * p.l_h, rel=1e-9)


@pytest.mark.parametrize("axis", names.AXES)
def test_estimator_poles_are_the_lqr_poles_at_the_noise_ratio(axis):
    """docs/controllers.md: on a SISO plant, LQE(R_ww, R_vv) has the poles of LQR(rho = R_vv / R_ww)."""
    from controllers import lqe, lqr

    plant = linearize().model.subsystem(axis).ss()
    for r_ww, r_vv in ((10.0, 0.2), (1.0, 0.01), (0.1, 0.4)):
        est = lqe(plant=plant, r_ww=r_ww, r_vv=r_vv)
        reg = lqr(plant=plant, rho=r_vv / r_ww)
        np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(reg.poles), rtol=1e-8)
    other = lqr(plant=plant, rho=2 * 0.2 / 10.0)
    assert (
        np.abs(np.sort_complex(other.poles) - np.sort_complex(lqe(plant=plant, r_ww=10.0, r_vv=0.2).poles)).max() > 1e-3
    )


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", path.read_text(encoding="utf-8"), flags=re.DOTALL | re.MULTILINE)


def test_model_readme_bare_mjcf_loop_is_heli_mj_step(monkeypatch):
    """The model README's loop (K_v control set before every mj_step) is heli-mj's plant step."""
    readme = model_dir() / "README.md"
    blocks = _python_blocks(readme)
    assert blocks, "the model README has no python example"
    monkeypatch.chdir(model_dir())
    ns: dict[str, object] = {}
    exec(compile(blocks[0], str(readme), "exec"), ns)  # noqa: S102 - the README's own example, as a user runs it
    model, data = ns["model"], ns["data"]
    nstep = int(ns["nstep"])
    assert data.time == pytest.approx(nstep * model.opt.timestep)

    ref = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, ref, model.key(names.KEY_HOVER).id)
    ref.qvel[:] = ns["qvel0"]
    step(model=model, data=ref, idx=indices(model), nstep=nstep)
    np.testing.assert_allclose(data.qpos, ref.qpos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data.qvel, ref.qvel, rtol=0, atol=1e-12)

    # Without the K_v control the run differs (the check above can fail).
    bare = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, bare, model.key(names.KEY_HOVER).id)
    bare.qvel[:] = ns["qvel0"]
    mujoco.mj_step(model, bare, nstep)
    assert np.abs(bare.qvel - ref.qvel).max() > 1e-6


def test_model_readme_names_the_real_actuator():
    text = (model_dir() / "README.md").read_text(encoding="utf-8")
    xml = (model_dir() / "quanser_3dof.xml").read_text(encoding="utf-8")
    assert f'name="{names.TRAVEL_RATE_LOSS}"' in xml
    assert f"`{names.TRAVEL_RATE_LOSS}`" in text
    assert "mj_step" in text


def test_report_title_is_quoted_the_same_everywhere():
    title = "MECH-7672 Flight Dynamics and Control of UAVs Course Project"
    for rel in ("README.md", "docs/README.md", "docs/model.md", "models/quanser_3dof/README.md"):
        assert title in " ".join((docs.ROOT / rel).read_text(encoding="utf-8").split()), rel


def test_eigenvalue_text_shows_pairs_once():
    assert docs.eig_text(np.array([-1 + 2j, -1 - 2j, 0.0, -3.0])) == "-3.000, -1.000 ± 2.000j, 0"
    assert docs.cnum(cmath.rect(1.0, 0.0)) == "1.000"
