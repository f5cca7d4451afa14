"""Property-based tests (Hypothesis) over the CLI's and the API's numeric inputs (issue 11).

The property: a call with any numbers either runs (exit 0) or is refused with exit 2 and the
bad value named on stderr (``InputError`` naming it, for the API) -- never a traceback, never
exit 1 for bad input. Each test draws valid and invalid values for every numeric flag of a
command, decides with its own oracle (the documented valid ranges, written out here
independently of the code) which are bad, and checks the command's verdict against it.

Kept fast (the whole file well under a minute): valid runs are tiny (a scenario without steps
lasting at most 50 ms, sweeps of at most 3 samples), valid-but-expensive values (a thousand
sweep samples, an hour-long run) are not drawn, and every example runs in-process through
:func:`heli_mj.cli.main`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.plant.params import Params, describe_fields

TIMESTEP = 0.001
SETTINGS = settings(
    max_examples=50,
    deadline=None,
    derandomize=True,  # the same examples on every run: a failure is reproducible, the suite's time stable
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

# ----- value strategies: the text a person types, and the number it means -------------------------

_SPECIAL = st.sampled_from(["nan", "inf", "-inf", "1e309", "-1e309", "abc", "1,5", "0x10", "", " "])


def _mostly(valid: st.SearchStrategy[str], *bad: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """``valid`` 3 times in 4, else one of ``bad``: with several flags per call, some calls have no bad value."""
    return st.integers(0, 7).flatmap(lambda k: valid if k < 6 else st.one_of(*bad))


def _float_text(valid: st.SearchStrategy[float], *, bad_numbers: st.SearchStrategy[float]) -> st.SearchStrategy[str]:
    """Text of a float: mostly ``repr`` of a valid number, else of an invalid one, garbage or non-finite."""
    return _mostly(valid.map(repr), bad_numbers.map(repr), _SPECIAL)


def _int_text(valid: st.SearchStrategy[int], *, bad: st.SearchStrategy[int]) -> st.SearchStrategy[str]:
    return _mostly(valid.map(str), bad.map(str), st.sampled_from(["1.5", "2e3", "x", "", "-0.5"]))


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _whole(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def _steps(seconds: float) -> bool:
    """Whether ``seconds`` is a whole number (>= 1) of 1 ms timesteps."""
    k = seconds / TIMESTEP
    return abs(k - round(k)) <= 1e-6 and round(k) >= 1


def _named(err: str, text: str) -> bool:
    """Whether ``err`` quotes the value typed as ``text`` (as typed, as Python prints it, or as ``%g``)."""
    forms = {repr(text), text}
    value = _number(text)
    if value is not None:
        forms |= {repr(value), f"{value:g}"}
        if value == int(value) if math.isfinite(value) else False:
            forms.add(str(int(value)))
    return any(f and f in err for f in forms)


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's refusals exit 2 from parse_args
        code = int(exc.code or 0)
    _, err = capsys.readouterr()
    return code, err


def _outcome(call: Any) -> tuple[Any, str | None]:
    """``(call(), None)``, or ``(None, message)`` if it raised :class:`InputError` (any other exception propagates)."""
    try:
        return call(), None
    except InputError as exc:
        return None, str(exc)


def _check_verdict(code: int, err: str, bad: list[str]) -> None:
    event("refused" if bad else "ran")  # --hypothesis-show-statistics shows the mix
    assert "Traceback" not in err, err
    if bad:
        assert code == 2, (bad, code, err)
        assert any(_named(err, text) for text in bad), (bad, err)
    else:
        assert code == 0, err


@pytest.fixture(scope="module")
def still(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A scenario without steps (hover at level, DOFB): any duration is a valid one."""
    path = tmp_path_factory.mktemp("scenarios") / "still.toml"
    path.write_text('duration_s = 0.05\ncontroller = "dofb"\n')
    return path


# ----- simulate: durations, control periods, noise, seeds, damping ----------------------------------

_DURATION = _float_text(
    st.integers(1, 50).map(lambda k: round(k * TIMESTEP, 3)),
    bad_numbers=st.one_of(
        st.floats(-10.0, 0.0), st.floats(3600.5, 1e300), st.floats(0.0001, 0.05).filter(lambda x: not _steps(x))
    ),
)
_PERIOD = _float_text(
    st.integers(1, 5).map(lambda k: round(k * TIMESTEP, 3)),
    bad_numbers=st.one_of(st.floats(-1.0, 0.0), st.floats(1e-6, 0.01).filter(lambda x: not _steps(x))),
)
_NOISE = _float_text(st.floats(0.0, 5.0), bad_numbers=st.floats(-1e300, -1e-9))
_SEED = _int_text(st.integers(0, 2**64), bad=st.integers(-(2**64), -1))
_LP = _float_text(st.floats(0.02, 0.2), bad_numbers=st.one_of(st.floats(-1e300, 0.0199), st.floats(0.2001, 1e300)))
_MQ = _float_text(st.floats(0.1, 0.9), bad_numbers=st.one_of(st.floats(-1e300, 0.0999), st.floats(0.9001, 1e300)))


@SETTINGS
@given(
    duration=_DURATION,
    period=st.none() | _PERIOD,
    noise=st.none() | _NOISE,
    seed=st.none() | _SEED,
    lp=st.none() | _LP,
    mq=st.none() | _MQ,
    quantize=st.booleans(),
)
def test_simulate_numbers_run_or_exit_2_naming_the_value(
    capsys, still, duration, period, noise, seed, lp, mq, quantize
):
    argv = ["simulate", str(still), "--duration", duration]
    bad: list[str] = []
    d = _number(duration)
    if d is None or not (math.isfinite(d) and 0 < d <= 3600 and _steps(d)):
        bad.append(duration)
    for flag, text, ok in (
        ("--control-period", period, lambda v: 0 < v and _steps(v) and (d is None or v <= d)),
        ("--noise-deg", noise, lambda v: v >= 0),
        ("--lp", lp, lambda v: 0.02 <= v <= 0.2),
        ("--mq", mq, lambda v: 0.1 <= v <= 0.9),
    ):
        if text is None:
            continue
        argv += [flag, text]
        v = _number(text)
        if v is None or not math.isfinite(v) or not ok(v):
            bad.append(text)
    if seed is not None:
        argv += ["--seed", seed]
        s = _whole(seed)
        if s is None or s < 0:
            bad.append(seed)
    if quantize:
        argv.append("--quantize")
    code, err = _cli(argv, capsys)
    _check_verdict(code, err, bad)


# ----- trim angles ----------------------------------------------------------------------------------

_PITCH = _float_text(st.floats(-27.4, 35.9), bad_numbers=st.one_of(st.floats(-1e300, -27.5), st.floats(36.0, 1e300)))
_ROLL = _float_text(st.floats(-31.9, 31.9), bad_numbers=st.one_of(st.floats(-1e300, -32.0), st.floats(32.0, 1e300)))


@SETTINGS
@given(pitch=_PITCH, roll=_ROLL, travel=st.sampled_from(["free", "locked"]))
def test_trim_angles_run_or_exit_2_naming_the_value(capsys, pitch, roll, travel):
    code, err = _cli(["trim", "--pitch-deg", pitch, "--roll-deg", roll, "--travel", travel, "--json"], capsys)
    bad = []
    for text, (lo, hi) in ((pitch, (-27.5, 36.0)), (roll, (-32.0, 32.0))):
        v = _number(text)
        if v is None or not (math.isfinite(v) and lo < v < hi):
            bad.append(text)
    if not bad and code == 2 and "amplifier" in err:
        return  # a valid attitude whose trim needs more than the amplifier gives: refused, and says so
    _check_verdict(code, err, bad)


# ----- video flags (fps, size) ------------------------------------------------------------------------

_FPS = _float_text(st.floats(1.0, 240.0), bad_numbers=st.one_of(st.floats(-1e300, 0.999), st.floats(240.01, 1e300)))
_SIZE = _int_text(
    st.integers(8, 320).map(lambda k: 2 * k), bad=st.one_of(st.integers(-(10**9), 15), st.integers(10**5, 10**12))
)


@settings(SETTINGS, max_examples=20)
@given(fps=_FPS, width=_SIZE, height=_SIZE)
def test_video_flags_run_or_exit_2_naming_the_value(capsys, still, tmp_path_factory, fps, width, height):
    video = tmp_path_factory.mktemp("video") / "v.mp4"
    argv = ["simulate", str(still), "--duration", "0.02", "--video", str(video), "--fps", fps]
    argv += ["--width", width, "--height", height]
    bad = []
    f = _number(fps)
    if f is None or not (math.isfinite(f) and 1.0 <= f <= 240.0):
        bad.append(fps)
    for text in (width, height):
        v = _whole(text)
        if v is None or not (16 <= v <= 640 and v % 2 == 0):
            bad.append(text)
    code, err = _cli(argv, capsys)
    _check_verdict(code, err, bad)
    if not bad:
        assert video.stat().st_size > 0


# ----- sweep: ranges, samples, chunk sizes, seeds, duration ------------------------------------------

_AXIS_LP = st.tuples(st.floats(0.02, 0.2), st.floats(0.02, 0.2), st.integers(1, 2))
_AXIS_MQ = st.tuples(st.floats(0.1, 0.9), st.floats(0.1, 0.9), st.integers(1, 2))
_BAD_AXIS = st.tuples(
    st.floats(-1.0, 2.0) | st.sampled_from([math.nan, math.inf, -math.inf]),
    st.floats(-1.0, 2.0),
    st.integers(-5, 10**6) | st.sampled_from([10**5 + 1, 10**10]),
)


# Sweeps fly a shipped scenario (roll+15: its step is at 1 s, so a valid duration is past it): a sweep
# of a scenario *file* fails after flying in SweepResult.axis(), which reloads the scenario by name.
_SWEEP_DURATION = _float_text(
    st.integers(1001, 1020).map(lambda k: round(k * TIMESTEP, 3)),
    bad_numbers=st.one_of(
        st.floats(-10.0, 0.0), st.floats(3600.5, 1e300), st.floats(1.0001, 1.05).filter(lambda x: not _steps(x))
    ),
)


def _axis_text(axis: tuple[float, float, int]) -> str:
    return f"{axis[0]!r}:{axis[1]!r}:{axis[2]}"


def _axis_ok(axis: tuple[float, float, int], lo: float, hi: float) -> bool:
    a, b, n = axis
    finite = math.isfinite(a) and math.isfinite(b)
    return finite and lo <= a <= b <= hi and 1 <= n <= 100_000 and not (n > 1 and a == b)


@settings(SETTINGS, max_examples=40)
@given(
    grid=st.booleans(),
    lp=st.none() | _AXIS_LP | _BAD_AXIS,
    mq=st.none() | _AXIS_MQ | _BAD_AXIS,
    samples=_int_text(st.integers(1, 2), bad=st.integers(-(10**6), 0) | st.integers(100_001, 10**12)),
    chunk=st.none() | _int_text(st.integers(1, 10**6), bad=st.integers(-(10**6), 0)),
    seed=st.none() | _SEED,
    duration=_SWEEP_DURATION,
)
def test_sweep_numbers_run_or_exit_2_naming_the_value(capsys, grid, lp, mq, samples, chunk, seed, duration):
    argv = ["sweep", "roll+15"]
    bad: list[str] = []
    if grid:
        assume(lp is not None or mq is not None)
        for flag, axis, (lo, hi) in (("--lp", lp, (0.02, 0.2)), ("--mq", mq, (0.1, 0.9))):
            if axis is not None:
                argv += [flag, _axis_text(axis)]
                if not _axis_ok(axis, lo, hi):
                    bad.append(_axis_text(axis))
        n = (lp[2] if lp is not None else 1) * (mq[2] if mq is not None else 1)
        assume(bool(bad) or n <= 2)  # keep valid sweeps tiny
    else:
        argv += ["--samples", samples]
        s = _whole(samples)
        if s is None or not 1 <= s <= 100_000:
            bad.append(samples)
    for flag, text, ok in (
        ("--chunk-size", chunk, lambda v: v >= 1),
        ("--seed", seed, lambda v: v >= 0),
    ):
        if text is not None:
            argv += [flag, text]
            v = _whole(text)
            if v is None or not ok(v):
                bad.append(text)
    argv += ["--duration", duration]
    d = _number(duration)
    if d is None or not (math.isfinite(d) and 1.0 < d <= 3600 and _steps(d)):
        bad.append(duration)
    code, err = _cli(argv, capsys)
    _check_verdict(code, err, bad)


# ----- the API: Params fields, sweep and run options ---------------------------------------------------

_FIELDS = [row["name"] for row in describe_fields()]
_ANY_NUMBER = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.sampled_from([True, None, "1.0", [1.0]]),
)


@SETTINGS
@given(field=st.sampled_from(_FIELDS), value=_ANY_NUMBER)
def test_params_field_accepted_or_refused_by_name(field, value):
    p, refused = _outcome(lambda: Params(**{field: value}))
    if refused is not None:
        assert f"{field}=" in refused
        return
    got = getattr(p, field)
    assert isinstance(got, int | float)
    assert math.isfinite(got)
    meta = next(f.metadata for f in __import__("dataclasses").fields(Params) if f.name == field)
    assert meta["lo"] is None or got >= meta["lo"]
    assert meta["hi"] is not None
    assert got <= meta["hi"]


@SETTINGS
@given(
    duration=st.none() | st.floats(allow_nan=True, allow_infinity=True) | st.integers(-5, 5),
    control_period=st.none() | st.floats(allow_nan=True, allow_infinity=True),
    noise_deg=st.none() | st.floats(allow_nan=True, allow_infinity=True),
    seed=st.none() | st.integers(-(2**70), 2**70) | st.floats(-5, 5),
)
def test_run_options_accepted_or_refused_by_name(still, duration, control_period, noise_deg, seed):
    from heli_mj.sim.setup import resolve_options

    kwargs = {"duration": duration, "control_period": control_period, "noise_deg": noise_deg, "seed": seed}
    opts, refused = _outcome(lambda: resolve_options(scenario=str(still), **kwargs))
    if refused is not None:
        assert any(f"{k}=" in refused for k, v in kwargs.items() if v is not None), refused
        return
    assert 1 <= opts.n <= 3_600_000
    assert opts.every >= 1
    assert math.isfinite(opts.noise)
    assert opts.noise >= 0
    assert isinstance(opts.seed, int)
    assert opts.seed >= 0


@settings(SETTINGS, max_examples=40)
@given(
    samples=st.none() | st.integers(-3, 3) | st.floats(-3, 3) | st.integers(10**5 + 1, 10**12),
    chunk_size=st.integers(-3, 10**9) | st.floats(0, 100),
    seed=st.integers(-(10**3), 10**3),
    lp=st.none() | _AXIS_LP | _BAD_AXIS,
    duration=st.none() | st.floats(-1, 0.05) | st.floats(3600, 1e300) | st.sampled_from([0.01, 0.02, math.nan]),
)
def test_sweep_api_runs_or_refuses_by_name(still, samples, chunk_size, seed, lp, duration):
    from heli_mj.sim.sweep import sweep

    assume(samples is None or lp is None)
    assume(samples is not None or lp is not None)
    if lp is not None and _axis_ok(lp, 0.02, 0.2):
        assume(lp[2] <= 3)
    kwargs = {"samples": samples, "chunk_size": chunk_size, "seed": seed, "lp": lp, "duration": duration}
    given_kwargs = {k: v for k, v in kwargs.items() if v is not None or k == "samples"}
    res, refused = _outcome(lambda: sweep(scenario=str(still), **given_kwargs))
    if refused is not None:
        named = [f"{k}=" for k, v in kwargs.items() if v is not None] + ["lp x mq"]
        assert any(n in refused for n in named), refused
        return
    assert 1 <= res.n_samples <= 3
