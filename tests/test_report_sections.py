"""The report's envelope, schedule and score sections, each built on a tiny grid (not the whole report)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from heli_mj.envelope.grid import PLAN_FROM_DEG
from heli_mj.errors import InputError
from heli_mj.report.envelope import envelope_experiment, envelope_figures, envelope_section, schedule_experiment
from heli_mj.report.html import render_html
from heli_mj.report.scores import CONTENDERS, QUICK_CONTENDERS, score_experiment, score_section
from heli_mj.score.suite import Case, Group, Suite
from heli_mj.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def envelope_runs():
    """Level and +15 deg pitch, a 30-deg travel step, both designs (10 runs a design: nominal and 4 corners)."""
    return envelope_experiment(pitches_deg=(0.0, 15.0), travels_deg=(30.0,))


@pytest.fixture(scope="module")
def schedule():
    return schedule_experiment()


def test_the_envelope_section_shows_both_designs_tables_and_figures(envelope_runs, schedule, tmp_path: Path) -> None:
    level, scheduled = envelope_runs
    assert (level.controller, scheduled.controller) == ("travel-dofb", "travel-dofb-scheduled")
    assert scheduled.plan_from_deg == level.plan_from_deg == PLAN_FROM_DEG  # both plan the large steps
    figs = envelope_figures(runs=envelope_runs, out=tmp_path)
    text = envelope_section(runs=envelope_runs, schedule=schedule, figs=figs, quick=False)
    # issue 22's table: the level design passes at level and not at +15 deg; the scheduled one passes both
    assert "| +0° | ✅ 9.2 s, 0.7 % |" in text
    assert "| +15° | ❌ never, 18.2 %; fails settling, overshoot" in text
    assert "| +15° | ✅ 9.3 s, 0.8 % |" in text  # blended at the expected pitch (0.9 % on the raw reference)
    assert "1 of 2 cases pass" in text
    assert "2 of 2 cases pass" in text
    assert "This run flies pitch +0, +15° × travel 30° (nothing planned)." in text
    for name in ("envelope-travel-dofb.png", "envelope-travel-dofb-scheduled.png"):
        assert (tmp_path / name).stat().st_size > 10_000
        assert f"]({name})" in text
    # the page shows both envelope tables, the schedule's table and both figures
    page = render_html(markdown=text, folder=tmp_path, title="t")
    assert page.count("<table>") == 3
    assert len(re.findall(r'<img src="data:image/png;base64,', page)) == 2
    assert page.count('<td class="holds">✅') == 3  # the passing cells coloured, the failing one too
    assert page.count('<td class="fails">❌') == 1


def test_the_schedule_table_has_every_trim_point_and_the_level_design_there(schedule) -> None:
    assert len(schedule.points) == len(schedule.grid_deg) == 11
    at = {round(r["pitch_deg"]): r for r in schedule.points}
    assert at[0]["slowest_zeta"] == pytest.approx(0.601, abs=1e-3)
    assert min(r["slowest_zeta"] for r in schedule.points if r["pitch_deg"] >= -5) > 0.6
    # the level design closed around the +20 deg plant is unstable (issue 22: +0.044 ± 0.834j)
    assert at[20]["level_slowest_re"] == pytest.approx(0.044, abs=1e-3)
    assert at[20]["level_slowest_im"] == pytest.approx(0.834, abs=1e-3)


def test_quick_mode_flies_the_quick_grid_and_says_so(tmp_path: Path, schedule) -> None:
    (run,) = envelope_experiment(quick=True, travels_deg=(15.0,), designs=(("travel-dofb-scheduled", 1000.0),))
    assert sorted({c.pitch_deg for c in run.cases}) == [-10.0, 0.0, 20.0]
    text = envelope_section(runs=[run], schedule=schedule, figs=envelope_figures(runs=[run], out=tmp_path), quick=True)
    assert "`--quick`'s grid; the full report flies pitch -10, -5, +0, +5, +10, +15, +20° × travel 15, 30, 45" in text


def _tiny_suite() -> Suite:
    sc = load_scenario("travel+30")
    return Suite(name="tiny", description="one travel step", groups=(Group("travel", (Case(sc, travel="free"),)),))


def test_the_score_section_puts_the_contenders_side_by_side() -> None:
    cards = score_experiment(
        contenders=[("travel-dofb", "table3"), ("controllers.examples.pid:PidCascade", None)], suite=_tiny_suite()
    )
    assert [c.controller for c in cards] == ["travel-dofb (table3)", "controllers.examples.pid:PidCascade"]
    text = score_section(cards=cards, quick=False)
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(rows) == 4  # the side-by-side table and the worst runs
    for card in cards:
        line = next(r for r in rows if r.startswith(f"| `{card.controller}` | "))
        passed = sum(r.passed for r in card.runs)
        assert f"| {passed}/1 | {passed}/1 | {card.score:.1f} |" in line
    assert cards[0].score > 0  # the coupled design flies its own travel step within its specs


def test_the_score_contenders_are_the_shipped_ones_and_a_bad_one_is_refused_before_flying() -> None:
    assert set(QUICK_CONTENDERS) <= set(CONTENDERS)
    assert ("travel-dofb-scheduled", "table3") in CONTENDERS
    assert ("controllers.examples.feedback_linearising:FeedbackLinearisingTravel", None) in CONTENDERS
    with pytest.raises(InputError, match="no-such-design"):
        score_experiment(contenders=[("dofb", "table3"), ("no-such-design", None)], suite=_tiny_suite())
