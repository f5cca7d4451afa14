"""The MATLAB / Octave script written beside an exported ``FILE.mat``: load it, build each block as ``ss``, run a step.

:func:`matlab_script` is the text of ``FILE.m`` for the document :mod:`heli_mj.sim.gains_file` wrote to ``FILE.mat``.
The script names every numeric field the ``.mat`` holds (its path, ``S.<block>.Phi``, and size), loads the file,
builds each compensator block as a discrete state-space object at the file's sample time, and simulates it
(``lsim``) for one second of a 1-degree step of the block's first reference, the measurements held at the
operating point, printing the output voltages it commands. Each block, closed on its own outputs as applied
(no saturation, so ``u_a = u``), is

.. math::

    z_{k+1} = (\\Phi + G_u H) z_k + (G_w + G_u D) w_k, \\qquad u_k = H z_k + D w_k, \\qquad
    w = [\\text{references}; \\text{measures}], \\quad G = [G_w \\; G_u].

The anti-windup (``freeze``) and the amplifier limit are not in an ``ss`` object: the file's ``algorithm`` is
the whole loop. It runs in MATLAB (Control System Toolbox) and in Octave (``pkg load control``).
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from heli_mj._version import __version__

__all__ = ["matlab_script", "numeric_fields"]

#: What each block matrix is (the record's fields, :class:`controllers.compensator.Compensator`).
_BLOCK_FIELDS = {
    "Phi": "state transition, z(k+1) = Phi z(k) + G [w(k); u_applied(k)] + update_offset",
    "G": "state update from w = [references; measures] and the outputs as applied",
    "H": "output from the state, u = H z + D w + output_offset",
    "D": "output from w = [references; measures]",
    "Z0": "bumpless start, z(0) = Z0 [r0; y0; u0] + start_offset",
    "freeze": "anti-windup: state i holds while output c saturates where freeze(i, c)",
}


def numeric_fields(value: Any, path: str = "S") -> list[tuple[str, tuple[int, ...]]]:
    """Every numeric field of a document as :func:`scipy.io.savemat` stores it: its MATLAB path and size.

    Name lists (strings) are cells of text, not numbers; a list of tables (a schedule's points) is a cell of
    structs, indexed ``{i}`` from 1.
    """
    out: list[tuple[str, tuple[int, ...]]] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if item is not None:
                out += numeric_fields(item, f"{path}.{key}")
    elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        for i, item in enumerate(value, start=1):
            out += numeric_fields(item, f"{path}{{{i}}}")
    elif isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        pass
    elif isinstance(value, list):
        arr = np.asarray(value)
        shape = (0, 0) if arr.size == 0 else ((1, arr.size) if arr.ndim == 1 else arr.shape)
        out.append((path, tuple(int(d) for d in shape)))
    elif isinstance(value, numbers.Number):
        out.append((path, (1, 1)))
    return out


def _size(shape: tuple[int, ...]) -> str:
    return " x ".join(str(d) for d in shape)


def matlab_script(*, doc: dict[str, Any], mat_name: str) -> str:
    """The text of the ``.m`` script for ``doc`` written as ``mat_name`` (the ``.mat`` file's name, beside it)."""
    blocks = list(doc["blocks"])
    lines = [
        f"% {mat_name[:-4]}.m: the compensator in {mat_name}, as heli-mj {__version__} exported it",
        (
            f"% (controller {doc['controller']}, tuning {doc.get('tuning') or '-'}, rig {_rig(doc)}, "
            f"{doc['rate_hz']:g} Hz, naming {doc.get('naming', 'heli-mj')})."
        ),
        f"% Run it in the folder of {mat_name}: run('{mat_name[:-4]}.m') in MATLAB (Control System Toolbox) or",
        "% Octave (the control package). It builds each block as a discrete ss object at the file's sample time",
        "% and simulates 1 s of a 1-deg step of the block's first reference, the measurements held at the",
        "% operating point (no plant: the compensator's own response). Closed on its own outputs as applied",
        "% (no saturation, u_a = u): z(k+1) = (Phi + Gu H) z(k) + (Gw + Gu D) w(k), u = H z + D w, G = [Gw Gu].",
        "% The anti-windup (freeze) and the amplifier limit are the file's S.algorithm, not part of an ss object.",
        "%",
        "% The blocks' matrices:",
    ]
    for name in blocks:
        block = doc[name]
        for key, what in _BLOCK_FIELDS.items():
            shape = tuple(block["shapes"][key])
            lines.append(f"%   S.{name}.{key} ({_size(shape)}): {what}")
    if "state_feedback" in doc:
        sf = doc["state_feedback"]
        lines.append(
            f"%   S.state_feedback.K ({_size(np.asarray(sf['K']).shape)}): the plain state feedback, "
            f"rows {', '.join(sf['inputs'])}; columns {', '.join(sf['states'])}"
        )
        lines.append(f"%     {sf['law']}")
    lines.append("%   S.mixer (2 x 2): the motor voltages from the two channels; S.unmixer its inverse")
    lines.append("% Every numeric field of the file (path, size):")
    for path, shape in numeric_fields({k: v for k, v in doc.items()}):
        lines.append(f"%   {path} ({_size(shape)})")
    lines += [
        "",
        "if exist('OCTAVE_VERSION', 'builtin')",
        "  pkg load control",
        "end",
        f"S = load('{mat_name}');",
        "T = S.period_s;",
        "blocks = cellstr(S.blocks);",
        "for k = 1:numel(blocks)",
        "  blk = S.(blocks{k});",
        "  refs = blk.references; if isempty(refs), refs = {}; end; refs = cellstr(refs);",
        "  meas = cellstr(blk.measures);",
        "  outs = cellstr(blk.outputs);",
        "  nw = numel(refs) + numel(meas);",
        "  if isempty(blk.Phi)",
        "    sys = ss(zeros(0, 0), zeros(0, nw), zeros(size(blk.D, 1), 0), blk.D, T);  % a static gain (LQR, N-bar)",
        "  else",
        "    Gw = blk.G(:, 1:nw);",
        "    Gu = blk.G(:, nw + 1:end);",
        "    sys = ss(blk.Phi + Gu * blk.H, Gw + Gu * blk.D, blk.H, blk.D, T);",
        "  end",
        "  sys.InputName = [refs(:); meas(:)];",
        "  sys.OutputName = outs(:);",
        "  t = (0:round(1 / T))' * T;",
        "  w = zeros(numel(t), nw);",
        "  w(:, 1) = pi / 180;  % 1 deg on the first input",
        "  if isempty(blk.Phi)",
        "    y = w * blk.D.';  % a static gain: u = D w (Octave's lsim refuses a discrete static gain)",
        "  else",
        "    y = lsim(sys, w, t);",
        "  end",
        "  inputs = [refs(:); meas(:)];",
        "  for j = 1:numel(outs)",
        "    fprintf('%s: %s after 1 s of a 1-deg step of %s: %+.6g V\\n', blocks{k}, outs{j}, inputs{1}, y(end, j));",
        "  end",
        "end",
    ]
    if "state_feedback" in doc:
        lines += [
            "K = S.state_feedback.K;",
            (
                "fprintf('state feedback K (%d x %d), rows %s\\n', size(K, 1), size(K, 2), "
                "strjoin(cellstr(S.state_feedback.inputs), ', '));"
            ),
            "disp(K);",
        ]
    return "\n".join(lines) + "\n"


def _rig(doc: dict[str, Any]) -> str:
    rig = doc.get("design_params", {}).get("rig")
    return str(rig.get("name", "?")) if isinstance(rig, dict) else "report"
