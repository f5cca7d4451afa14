"""controllers.schema: the one file-schema mechanism (reading, checking, the messages, the CLI's field checks)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Annotated, Literal

import pytest
from pydantic import Field, model_validator

from controllers.schema import (
    Choice,
    Number,
    Schema,
    Valid,
    argument_type,
    check_field,
    field_error,
    read_toml,
    validate,
)


class _Bad(ValueError):
    pass


class _Step(Schema):
    time_s: Annotated[float, Number(ge=0.0, unit="s")]
    """When, s."""


class _Loss(Schema):
    kind: Literal["loss"]
    fraction: Annotated[float, Number(gt=0.0, le=1.0)]
    """Thrust lost, 1."""


class _Frozen(Schema):
    kind: Literal["frozen"]
    axis: Annotated[str, Choice("roll", "pitch")]
    """The frozen encoder's axis."""


class _Doc(Schema):
    duration_s: Annotated[float, Number(gt=0.0, unit="s")]
    """Run length, s."""
    count: Annotated[int, Number(ge=1, integer=True, unit="counts/rev")] = 1
    """Encoder counts per revolution."""
    label: Annotated[str, Valid("a label (a string)")] = ""
    """Free text."""
    steps: list[_Step] = Field(default_factory=list)
    """Reference steps."""
    faults: list[Annotated[_Loss | _Frozen, Field(discriminator="kind")]] = Field(default_factory=list)
    """Faults, by kind."""
    parts: dict[str, _Step] = Field(default_factory=dict)
    """Named parts."""

    @model_validator(mode="after")
    def _before_the_end(self) -> _Doc:
        for i, st in enumerate(self.steps):
            if st.time_s >= self.duration_s:
                raise field_error(f"steps[{i}].time_s", f"={st.time_s!r} is not before duration_s={self.duration_s!r}")
        return self


def _message(data: object) -> str:
    with pytest.raises(_Bad) as info:
        validate(_Doc, data, source="f.toml", error=_Bad)
    return str(info.value)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, "f.toml: duration_s is missing; valid: a finite number > 0 s"),
        ({"duration_s": -1}, "f.toml: duration_s=-1 s is negative; valid: a finite number > 0 s"),
        ({"duration_s": True}, "f.toml: duration_s=True is not a number; valid: a finite number > 0 s"),
        ({"duration_s": "2"}, "f.toml: duration_s='2' is not a number; valid: a finite number > 0 s"),
        ({"duration_s": float("nan")}, "f.toml: duration_s=nan is not finite; valid: a finite number > 0 s"),
        ({"duration_s": 1, "count": 2.5}, "f.toml: count=2.5 is not an integer; valid: an integer >= 1 counts/rev"),
        ({"duration_s": 1, "label": 3}, "f.toml: label=3 is not valid; valid: a label (a string)"),
        ({"duration_s": 1, "bogus": 1}, "f.toml: bogus is not a known key; valid: duration_s, count, label, steps"),
        ({"duration_s": 1, "steps": 3}, "f.toml: steps=3 is not valid; valid: an array of tables [[steps]]"),
        ({"duration_s": 1, "steps": [3]}, "f.toml: steps[0]=3 is not valid; valid: a table"),
        ({"duration_s": 1, "steps": [{}]}, "f.toml: steps[0].time_s is missing; valid: a finite number >= 0 s"),
        ({"duration_s": 1, "steps": [{"time_s": 2}]}, "f.toml: steps[0].time_s=2.0 is not before duration_s=1.0"),
        ({"duration_s": 1, "faults": [{}]}, "f.toml: faults[0].kind is missing; valid: loss, frozen"),
        ({"duration_s": 1, "faults": [{"kind": "x"}]}, "f.toml: faults[0].kind='x' is not valid; valid: loss, frozen"),
        (
            {"duration_s": 1, "faults": [{"kind": "loss", "fraction": 2}]},
            "f.toml: faults[0].fraction=2 is outside its valid range; valid: (0, 1]",
        ),
        (
            {"duration_s": 1, "faults": [{"kind": "frozen", "axis": "yaw"}]},
            "f.toml: faults[0].axis='yaw' is not valid; valid: roll, pitch",
        ),
        (
            {"duration_s": 1, "faults": [{"kind": "frozen", "axis": "roll", "fraction": 1}]},
            "f.toml: faults[0].fraction is not a known key; valid: kind, axis",
        ),
        ({"duration_s": 1, "parts": {"p": {"time_s": []}}}, "f.toml: parts.p.time_s=[] is not a number"),
        (3, "f.toml: 3 is not valid; valid: a table (a TOML document)"),
    ],
)
def test_every_message_names_the_file_the_key_the_value_and_what_is_valid(data: object, message: str) -> None:
    assert _message(data).startswith(message)


def test_a_valid_document_gives_typed_values() -> None:
    doc = validate(
        _Doc, {"duration_s": 2, "count": 3, "faults": [{"kind": "loss", "fraction": 1}]}, source="", error=_Bad
    )
    assert doc.duration_s == 2.0
    assert isinstance(doc.duration_s, float)
    assert doc.count == 3
    assert isinstance(doc.count, int)
    assert isinstance(doc.faults[0], _Loss)
    assert _Doc.model_fields["duration_s"].description == "Run length, s."


def test_check_field_is_the_files_check_without_a_file() -> None:
    assert check_field(_Doc, "duration_s", 2, error=_Bad) == 2.0
    with pytest.raises(_Bad, match=r"^duration_s=-2\.0 s is negative; valid: a finite number > 0 s$"):
        check_field(_Doc, "duration_s", -2.0, error=_Bad)
    with pytest.raises(
        _Bad, match=r"^count=0 counts/rev is outside its valid range; valid: an integer >= 1 counts/rev$"
    ):
        check_field(_Doc, "count", 0, error=_Bad)


def test_the_command_line_checks_a_number_as_the_file_key(capsys: pytest.CaptureFixture[str]) -> None:
    """argument_type: the CLI's option reads a number and checks it with the scenario file's field."""
    from heli_mj.sim.scenario import ScenarioFile

    parser = argparse.ArgumentParser(prog="p")
    parser.add_argument("--duration", type=argument_type(ScenarioFile, "duration_s", name="duration"))
    parser.add_argument("--noise-deg", type=argument_type(ScenarioFile, "measurement.noise_deg"))
    parser.add_argument("--seed", type=argument_type(ScenarioFile, "measurement.seed", name="seed"))
    args = parser.parse_args(["--duration", "2", "--noise-deg", "0.5", "--seed", "3"])
    assert (args.duration, args.noise_deg, args.seed) == (2.0, 0.5, 3)
    assert isinstance(args.duration, float)
    for argv, message in (
        (
            ["--duration", "0"],
            "argument --duration: duration=0 s is outside its valid range; valid: a finite number > 0 s",
        ),
        (["--duration", "nan"], "argument --duration: duration=nan is not finite"),
        (["--duration", "soon"], "argument --duration: duration='soon' is not a number"),
        (
            ["--noise-deg", "-1"],
            "argument --noise-deg: measurement.noise_deg=-1 deg is negative; valid: [0, 180] deg",
        ),
        (["--seed", "1.5"], "argument --seed: seed=1.5 is not an integer; valid: an integer >= 0"),
    ):
        with pytest.raises(SystemExit):
            parser.parse_args(argv)
        assert message in capsys.readouterr().err


def test_number_ranges_read_as_intervals_or_bounds() -> None:
    assert Number(gt=0.0, le=50.0, unit="kg").valid == "(0, 50] kg"
    assert Number(ge=-180.0, le=180.0, unit="deg").valid == "[-180, 180] deg"
    assert Number(ge=0.0).valid == "a finite number >= 0"
    assert Number().valid == "a finite number"
    assert Number(check=bool, valid="non-zero").valid == "non-zero"


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", r"x\.toml: the scenario file is not UTF-8 text \(byte 0x89"),
        ("roll = 'café'".encode("latin-1"), r"x\.toml: the scenario file is not UTF-8 text"),
        (b"[roll\n", r"x\.toml: the scenario file is not valid TOML: "),
    ],
)
def test_bad_bytes_and_bad_toml_are_input_errors(tmp_path: Path, content: bytes, needle: str) -> None:
    path = tmp_path / "x.toml"
    path.write_bytes(content)
    with pytest.raises(_Bad, match=needle):
        read_toml(path, what="scenario", error=_Bad)


def test_unreadable_files_are_input_errors(tmp_path: Path) -> None:
    with pytest.raises(_Bad, match=r"missing\.toml: cannot read the rig file: No such file"):
        read_toml(tmp_path / "missing.toml", what="rig", error=_Bad)
    with pytest.raises(_Bad, match=r"cannot read the rig file"):
        read_toml(tmp_path, what="rig", error=_Bad)
    locked = tmp_path / "locked.toml"
    locked.write_text("a = 1\n")
    assert read_toml(locked, what="rig", error=_Bad, label="mine") == {"a": 1}


def _refused(self: Path) -> bytes:
    raise PermissionError(13, "Permission denied")


def test_a_file_without_read_permission_is_an_input_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    locked = tmp_path / "locked.toml"
    locked.write_text("a = 1\n")
    locked.chmod(0)
    if os.access(locked, os.R_OK):  # root reads a mode-000 file: refuse the read as the kernel does for others
        monkeypatch.setattr(Path, "read_bytes", _refused)
    with pytest.raises(_Bad, match=r"locked\.toml: cannot read the rig file: Permission denied"):
        read_toml(locked, what="rig", error=_Bad)
