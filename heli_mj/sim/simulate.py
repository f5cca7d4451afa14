"""The closed loop in MuJoCo: a scenario flown by the report's controllers.

The run is one call of the compiled kernel (:mod:`heli_mj.sim.kernel`), with each axis's
controller handed over as a :class:`~controllers.compensator.Compensator` record. Per
physics step ``h`` (the model timestep, 1 ms):

1. the K_v actuator's control is set to the travel rate (:func:`heli_mj.plant.model.set_travel_rate_loss`);
2. ``mj_step1`` computes the position and velocity stages, including the
   jointpos sensors at the current state;
3. every control period ``T`` (a multiple of ``h``; default ``h``) the
   controllers sample the sensors (optionally quantised to the encoders' counts
   and with seeded Gaussian noise), compute the deviation inputs
   ``u_roll = V_cyc`` and ``u_pitch = V_coll - V_coll0`` (the level-hover trim is
   the design point, added as feed-forward), the mixer maps them to the rotors,
   each rotor is saturated at the amplifier's +-24 V, and the controllers advance
   with the *applied* inputs (integrators frozen while saturated); the rotor
   voltages are then held for ``T`` (zero-order hold);
4. ``mj_step2`` integrates.

Roll and pitch each have their own SISO design, as in the report, on the
roll and pitch subsystems of the rig's own linearisation
(:func:`heli_mj.linear.linearize.linearize`, the rig being flown: free or locked).
Full-state designs (``lqr``, ``lqservo``) read the true axis state
``(angle, rate, omega)`` as a deviation from the design point; ``dofb`` reads
only the measured angle.

The run is the one-plant case of the batch path (:func:`heli_mj.sim.batch.simulate_batch`): the
options resolved once there, then the same preparation, kernel and result as a batch's.

Every run starts in steady trimmed hover at the scenario's initial angles
(:func:`heli_mj.plant.trim.hover_trim`) with the compensators initialised without a
bump (the LQ servo and the DOFB; LQR with N-bar has no state, so it starts
bumplessly only where ``N r0 - K x0`` is the trim's input, as at level hover). A
run whose state or controller output turns non-finite, or whose travel rate
passes ``MAX_TRAVEL_RATE``, stops early (the model disables MuJoCo's automatic
reset, so a diverging state shows as NaN); the
:class:`~heli_mj.sim.result.Result` then holds the samples before the stop and its
``status`` says why.
"""

from __future__ import annotations

from typing import Any

from controllers.tuning import Tuning
from heli_mj.plant.model import Travel
from heli_mj.plant.params import Params
from heli_mj.sim.arguments import check_plant, check_seed
from heli_mj.sim.batch import simulate_batch, simulate_resolved
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import Scenario
from heli_mj.sim.setup import RunOptions

__all__ = ["simulate", "simulate_options"]


def simulate(
    *,
    scenario: Scenario | str,
    travel: Travel | None = None,
    tuning: Tuning | str | None = None,
    params: Params | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
    design_params: Params | None = None,
    controller: str | None = None,
    gains: Any = None,
) -> Result:
    """Fly ``scenario`` on the MuJoCo rig in closed loop.

    Parameters
    ----------
    scenario
        A :class:`~heli_mj.sim.scenario.Scenario`, a shipped name or a TOML path.
    travel
        ``"free"`` or ``"locked"``; default the scenario's.
    tuning
        A :class:`~controllers.tuning.Tuning`, a shipped name or a path; default the scenario's.
    params
        The plant's physical parameters (default nominal).
    duration
        Seconds; default the scenario's.
    control_period
        Controller period, s, a multiple of the model timestep; default the scenario's or the timestep.
    quantize, noise_deg, seed
        Override the scenario's measurement settings.
    design_params
        Parameters the controllers are designed for (default ``params``); differ
        from ``params`` to test robustness to model error.
    controller
        Fly with this design instead of the scenario's (:data:`heli_mj.sim.scenario.CONTROLLERS`).
    gains
        Or fly your own controller: a gains file, designs or records (:func:`heli_mj.sim.given.given_controller`).

    Returns
    -------
    Result
        See :mod:`heli_mj.sim.result` for the signals.
    """
    p = check_plant(params, name="params") if params is not None else Params()
    return simulate_batch(  # the one-run case of the batch path: one thread, the trajectory kept
        scenario=scenario,
        params=[p],
        travel=travel,
        tuning=tuning,
        design_params=design_params if design_params is not None else p,
        seeds=None if seed is None else [check_seed(seed)],
        duration=duration,
        control_period=control_period,
        quantize=quantize,
        noise_deg=noise_deg,
        nthread=1,
        keep_qpos=True,
        controller=controller,
        gains=gains,
    )[0]


def simulate_options(
    *, options: RunOptions, params: Params | None = None, design_params: Params | None = None
) -> Result:
    """Fly one run whose options are resolved already (:func:`~heli_mj.sim.setup.resolve_options`).

    For a caller that resolved them to refuse bad input before any work (the command line): the
    scenario, tuning and overrides are not loaded or checked again. :func:`simulate` is
    ``resolve_options`` then this.

    Parameters
    ----------
    options
        The run's options, resolved with ``timestep=timestep_of(params)``.
    params
        The plant's physical parameters (default nominal).
    design_params
        Parameters the controllers are designed for (default ``params``).

    Returns
    -------
    Result
        See :mod:`heli_mj.sim.result` for the signals.
    """
    p = check_plant(params, name="params") if params is not None else Params()
    dp = check_plant(design_params, name="design_params") if design_params is not None else p
    return simulate_resolved(
        opts=options, params=[p], design_params=dp, seeds=[options.seed], nthread=1, keep_qpos=True
    )[0]
