"""Controller design on linear models: LQR with N-bar, LQ servo, LQE, DOFB (never imports MuJoCo).

Pure design code on continuous SISO ``control.StateSpace`` plants (one axis at a
time, as the report's q4.m-q9.m do), using NumPy, SciPy and python-control only.

Modules
-------
:mod:`controllers.lq`
    The one layer every design is made on (:class:`~controllers.lq.Design`, the protocol every
    design satisfies; the MIMO LQ servo, Kalman filter, DOFB and discretisation).
:mod:`controllers.regulator`
    :func:`lqr` (q4.m) and :func:`lq_servo` (q5.m).
:mod:`controllers.estimator`
    :func:`lqe` (q6.m).
:mod:`controllers.output_feedback`
    :func:`dofb` (q7.m, q9.m).
:mod:`controllers.discrete`
    The LQE at a sampling period, batched (:class:`DiscreteEstimator`), and any design's
    discrete record (:func:`compensator`).
:mod:`controllers.tuning`
    Tunings as TOML data (:func:`load_tuning`).
:mod:`controllers.coupled`
    The free rig's coupled MIMO design on the 8-state model (:func:`coupled_dofb`: LQ servo
    on pitch and travel plus Kalman filter), tuned by a tuning's ``[travel]`` table.
:mod:`controllers.weights`
    Tuning rules: Bryson's rule on the ``[travel]`` table (or its full ``Q``, ``R``), encoder noise intensities.
:mod:`controllers.given`
    Your own gains (``K``, ``N-bar``, ``L``; :func:`given_gains`) or a whole discrete compensator
    (:func:`given_compensator`), flown through the same discretisation and record as a shipped design.
:mod:`controllers.analysis`
    :func:`design_axis`: poles, step information, margins, Bode data.

Vectors on the report's axes
----------------------------
Roll plant (``analytic_model().subsystem("roll").ss()``); pitch is the same
with ``theta, theta_dot, omega_coll`` and ``V_coll``:

=====  ==============  =========  ===========================================
index  name            unit       gain units (``K[i]``; ``L[i]``)
=====  ==============  =========  ===========================================
0      ``phi``         rad        V/rad; 1/s
1      ``phi_dot``     rad/s      V/(rad/s); 1/s^2
2      ``omega_cyc``   rad/s      V/(rad/s); 1/s^2
3      ``xi``          rad s      V/(rad s) (LQ servo, DOFB: integrator gain)
=====  ==============  =========  ===========================================

Input ``u = V_cyc`` (V), output ``y = phi`` (rad), reference ``r`` (rad),
``xi' = r - y``. The DOFB compensator's state is ``[phi_hat, phi_dot_hat,
omega_cyc_hat, xi]`` and its closed loop's ``[x, x_hat, xi]`` (7 states).
Poles are in rad/s.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from controllers.analysis import (
        CONTROLLERS,
        DEFAULT_STEP_SIZE,
        AxisDesign,
        BodeData,
        Margins,
        StepMetrics,
        TravelStepMetrics,
        bode_data,
        design_axis,
        loop_margins,
        step_metrics,
    )
    from controllers.coupled import (
        CoupledAnalysis,
        CoupledLqeDesign,
        analyse_coupled,
        coupled_closed_loop,
        coupled_dofb,
        coupled_lq_servo,
        coupled_lqe,
    )
    from controllers.discrete import (
        DiscreteEstimator,
        zoh,
    )
    from controllers.estimator import LqeDesign, lqe
    from controllers.given import GivenGains, given_compensator, given_gains
    from controllers.lq import Design, Gains, Plant
    from controllers.output_feedback import DofbDesign, dofb
    from controllers.regulator import LqrDesign, LqServoDesign, lq_servo, lqr
    from controllers.tuning import (
        DEFAULT_TUNING,
        AxisTuning,
        TravelTuning,
        Tuning,
        TuningError,
        load_tuning,
        parse_tuning,
        tuning_names,
    )
    from controllers.weights import bryson_weights, encoder_noise_intensity

#: Public name -> the module that defines it. Each is imported on first use (module ``__getattr__``), so
#: ``import controllers.errors`` (what heli-mj's error types need) loads neither python-control nor SciPy.
_PUBLIC: dict[str, str] = {
    "Design": "controllers.lq",
    "Gains": "controllers.lq",
    "Plant": "controllers.lq",
    "CONTROLLERS": "controllers.analysis",
    "DEFAULT_STEP_SIZE": "controllers.analysis",
    "AxisDesign": "controllers.analysis",
    "BodeData": "controllers.analysis",
    "Margins": "controllers.analysis",
    "StepMetrics": "controllers.analysis",
    "bode_data": "controllers.analysis",
    "design_axis": "controllers.analysis",
    "loop_margins": "controllers.analysis",
    "step_metrics": "controllers.analysis",
    "CoupledAnalysis": "controllers.coupled",
    "CoupledLqeDesign": "controllers.estimator",
    "TravelStepMetrics": "controllers.analysis",
    "analyse_coupled": "controllers.coupled",
    "bryson_weights": "controllers.weights",
    "coupled_closed_loop": "controllers.coupled",
    "coupled_dofb": "controllers.coupled",
    "coupled_lq_servo": "controllers.coupled",
    "coupled_lqe": "controllers.coupled",
    "encoder_noise_intensity": "controllers.weights",
    "DiscreteEstimator": "controllers.discrete",
    "GivenGains": "controllers.given",
    "given_compensator": "controllers.given",
    "given_gains": "controllers.given",
    "zoh": "controllers.discrete",
    "LqeDesign": "controllers.estimator",
    "lqe": "controllers.estimator",
    "DofbDesign": "controllers.output_feedback",
    "dofb": "controllers.output_feedback",
    "LqrDesign": "controllers.regulator",
    "LqServoDesign": "controllers.regulator",
    "lq_servo": "controllers.regulator",
    "lqr": "controllers.regulator",
    "DEFAULT_TUNING": "controllers.tuning",
    "AxisTuning": "controllers.tuning",
    "TravelTuning": "controllers.tuning",
    "Tuning": "controllers.tuning",
    "TuningError": "controllers.tuning",
    "load_tuning": "controllers.tuning",
    "parse_tuning": "controllers.tuning",
    "tuning_names": "controllers.tuning",
}

__all__ = [
    "CONTROLLERS",
    "DEFAULT_STEP_SIZE",
    "DEFAULT_TUNING",
    "AxisDesign",
    "AxisTuning",
    "BodeData",
    "CoupledAnalysis",
    "CoupledLqeDesign",
    "Design",
    "DiscreteEstimator",
    "DofbDesign",
    "Gains",
    "GivenGains",
    "LqServoDesign",
    "LqeDesign",
    "LqrDesign",
    "Margins",
    "Plant",
    "StepMetrics",
    "TravelStepMetrics",
    "TravelTuning",
    "Tuning",
    "TuningError",
    "analyse_coupled",
    "bode_data",
    "bryson_weights",
    "coupled_closed_loop",
    "coupled_dofb",
    "coupled_lq_servo",
    "coupled_lqe",
    "design_axis",
    "dofb",
    "encoder_noise_intensity",
    "given_compensator",
    "given_gains",
    "load_tuning",
    "loop_margins",
    "lq_servo",
    "lqe",
    "lqr",
    "parse_tuning",
    "step_metrics",
    "tuning_names",
    "zoh",
]


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'controllers' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
