"""CLI: info, trim, linearize; bad input gives exit code 2 and a message naming the value."""

import json

import pytest

from heli_mj.cli import main


def exit_code(argv):
    """main()'s return value, or the code argparse exits with on a usage error."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_trim_json_level(capsys):
    code, out, _ = run(capsys, "trim", "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) >= {"V_cyc", "V_coll", "V_front", "V_back", "omega_coll0", "pitch_deg", "roll_deg", "residual_qacc"}
    assert d["V_coll"] == pytest.approx(0.82080, rel=2e-3)
    assert d["residual_qacc"] < 1e-9


def test_trim_text_and_attitude(capsys):
    code, out, _ = run(capsys, "trim", "--pitch-deg", "10", "--roll-deg", "20", "--preset", "worst")
    assert code == 0
    assert "V_coll" in out
    assert "pitch 10 deg" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["trim", "--pitch-deg", "50"], "pitch_deg=50"),
        (["trim", "--roll-deg", "abc"], "'abc' is not a number"),
        (["trim", "--roll-deg", "nan"], "'nan' is not a finite number"),
        (["trim", "--preset", "best"], "invalid choice: 'best'"),
        (["linearize", "--lp", "0.5"], "L_p=0.5"),
        (["linearize", "--mq", "-1"], "M_q=-1"),
        (["info", "--lp", "0"], "L_p=0"),
    ],
)
def test_bad_input_exit_code_2(capsys, argv, needle):
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert needle in err


def test_info(capsys):
    code, out, _ = run(capsys, "info")
    assert code == 0
    assert "V_coll0" in out
    assert "0.820802" in out
    assert "nq=3" in out
    code, out, _ = run(capsys, "info", "--json")
    d = json.loads(out)
    assert d["derived"]["omega_coll0"] == pytest.approx(73.872, abs=1e-3)
    assert d["model"]["joints"] == ["travel", "pitch", "roll"]


def test_linearize_json_keys_and_reference_values(capsys):
    code, out, _ = run(capsys, "linearize", "--json")
    assert code == 0
    d = json.loads(out)
    for key in (
        "states",
        "inputs",
        "A",
        "B",
        "A_analytic",
        "B_analytic",
        "dt",
        "A_discrete",
        "B_discrete",
        "eigenvalues",
        "analysis",
    ):
        assert key in d
    assert d["states"] == ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "omega_cyc", "omega_coll"]
    assert d["inputs"] == ["V_cyc", "V_coll"]
    s = {n: i for i, n in enumerate(d["states"])}
    A = d["A"]
    guide = {
        ("phi_dot", "phi"): -1.2535,
        ("phi_dot", "phi_dot"): -3.0556,
        ("phi_dot", "psi_dot"): -0.012735,
        ("phi_dot", "omega_cyc"): 0.020896,
        ("theta_dot", "theta"): -0.47781,
        ("theta_dot", "theta_dot"): -0.53763,
        ("theta_dot", "psi_dot"): -0.0018382,
        ("theta_dot", "omega_coll"): 0.0030161,
    }
    for (r, c), v in guide.items():
        assert A[s[r]][s[c]] == pytest.approx(v, rel=0.03)
    assert len(d["A_discrete"]) == 8
    assert d["dt"] == 0.001
    for sub in ("full", "roll", "pitch", "travel"):
        assert set(d["analysis"][sub]) >= {"stable", "controllable", "observable", "stabilizable", "detectable"}
    assert d["analysis"]["full"]["stable"] is False
    assert d["analysis"]["roll"]["stable"] is True


def test_linearize_text(capsys):
    code, out, _ = run(capsys, "linearize", "--preset", "worst")
    assert code == 0
    assert "A[phi_dot, phi]" in out
    assert "rel. diff" in out
    assert "controllable" in out


def test_a_closed_pipe_ends_quietly():
    """``heli-mj info | head -0``: the reader is gone before the first write; no traceback."""
    import os
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)  # nobody will ever read
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-m", "heli_mj.cli", "info"],
        stdout=w,
        stderr=subprocess.PIPE,
        env=env,
        timeout=120,
        check=False,
    )
    os.close(w)
    assert "Traceback" not in proc.stderr.decode(), proc.stderr.decode()
    assert proc.returncode == 141
