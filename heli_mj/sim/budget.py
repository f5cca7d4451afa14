"""How much memory a run's record takes, and the most a run or a sweep's chunk may take.

A closed-loop run records every physics step (:mod:`heli_mj.sim.kernel`): while it
derives its signals, the raw record (``qpos``, ``qvel``, ``act``, time), the
per-tick values (measurements, references, voltages, estimates) and the derived
signals of :data:`heli_mj.sim.setup.SIGNALS` are alive together. Measured with
``tracemalloc`` (peak over a 3 s run, NumPy's allocations included) that is 319
bytes per step for :func:`heli_mj.sim.simulate.simulate` (trajectory kept) and 269
bytes per step and simulation for :func:`heli_mj.sim.batch.simulate_batch` (8 runs);
:data:`RECORD_FLOATS_PER_STEP` rounds it up with a margin (``tests/test_validation.py``
checks that it still bounds the measured peak). A run of ``n`` steps of ``nsim``
simulations therefore needs about ``nsim x (n + 1) x floats x 8`` bytes, plus the
kept trajectory (``qpos``: one float per joint and step) where it is kept.

Callers check this *before* allocating anything (:func:`check_record`) and refuse
with :class:`~heli_mj.errors.InputError` naming the value and the limit, rather
than let NumPy or MuJoCo fail (or the kernel kill the process) part way.
"""

from __future__ import annotations

import math

from heli_mj.errors import InputError
from heli_mj.plant import names

__all__ = ["MAX_RECORD_BYTES", "RECORD_FLOATS_PER_STEP", "check_record", "largest_nsim", "record_bytes"]

#: The most memory one run's record (or one sweep chunk's records together) may take, bytes (4 GiB).
#: A one-hour run (:data:`heli_mj.sim.setup.MAX_DURATION`) of one simulation fits (about 1.4 GB).
MAX_RECORD_BYTES = 4 * 1024**3
#: Recorded floats per physics step and simulation, trajectory excluded (measured peak, rounded up).
RECORD_FLOATS_PER_STEP = 45
_FLOAT_BYTES = 8


def record_bytes(*, duration: float, timestep: float, nsim: int = 1, keep_qpos: bool = False) -> int:
    """Bytes of the record of ``nsim`` runs of ``duration`` s at ``timestep`` s per step.

    Parameters
    ----------
    duration
        Run length, s.
    timestep
        Physics timestep, s (the model's, 0.001).
    nsim
        Simulations recorded together (a batch, a sweep chunk).
    keep_qpos
        Whether each run's ``(n + 1, nq)`` trajectory is kept too (one float per joint and step).
    """
    steps = round(duration / timestep) + 1
    floats = RECORD_FLOATS_PER_STEP + (len(names.JOINTS) if keep_qpos else 0)
    return int(nsim) * steps * floats * _FLOAT_BYTES


def largest_nsim(*, duration: float, timestep: float, keep_qpos: bool = False) -> int:
    """The most simulations of ``duration`` s whose records fit in :data:`MAX_RECORD_BYTES` (0 if none)."""
    return MAX_RECORD_BYTES // record_bytes(duration=duration, timestep=timestep, nsim=1, keep_qpos=keep_qpos)


def check_record(*, duration: float, timestep: float, nsim: int = 1, keep_qpos: bool = False, what: str) -> None:
    """Raise :class:`~heli_mj.errors.InputError` if the record would exceed :data:`MAX_RECORD_BYTES`.

    ``what`` names the value to change (e.g. ``"chunk_size=3000"``); the message gives the
    estimate, the limit and the largest count that fits.
    """
    need = record_bytes(duration=duration, timestep=timestep, nsim=nsim, keep_qpos=keep_qpos)
    if need <= MAX_RECORD_BYTES:
        return
    fit = largest_nsim(duration=duration, timestep=timestep, keep_qpos=keep_qpos)
    advice = (
        f"at most {fit} simulation(s) of {duration:g} s fit"
        if fit >= 1
        else f"even one run of {duration:g} s does not fit; shorten the duration"
    )
    raise InputError(
        f"{what}: {nsim} simulation(s) of {duration:g} s ({math.ceil(duration / timestep)} steps each) would record "
        f"about {need / 2**30:.3g} GiB, more than the {MAX_RECORD_BYTES / 2**30:g} GiB limit; {advice}"
    )
