"""Sweep chunks on a Dask distributed cluster: :func:`dask_executor`, checked before any chunk is sent.

:func:`heli_mj.sim.sweep.sweep` maps its chunks (:func:`heli_mj.sim.sweep.run_chunk` calls) through any
``concurrent.futures.Executor``; with ``scheduler=ADDRESS`` it enters :func:`dask_executor`, whose
executor runs them on the cluster's workers (the ``distributed`` extra, ``pip install
"heli-mj[distributed]"``, here and on every worker).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import math
import numbers
from collections.abc import Iterator

from heli_mj._version import __version__
from heli_mj.errors import InputError

__all__ = ["SCHEDULER_TIMEOUT_S", "dask_executor"]

#: How long :func:`dask_executor` waits for the scheduler to answer and for a first worker, s.
SCHEDULER_TIMEOUT_S = 10.0


@contextlib.contextmanager
def dask_executor(*, address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> Iterator[concurrent.futures.Executor]:
    """An ``Executor`` on the Dask distributed cluster at ``address``, checked before any chunk is sent.

    Connects a ``distributed.Client`` to the scheduler, waits for at least one worker and
    asks every worker which heli-mj is installed there (each must have this process's
    version: the chunks are :func:`run_chunk` calls, pickled by reference). Yields
    ``client.get_executor()``; the client is closed on leaving the block.

    Parameters
    ----------
    address
        The scheduler, as ``dask scheduler`` prints it (``tcp://HOST:8786``; ``HOST:PORT``
        means tcp).
    timeout
        Seconds to wait for the scheduler to answer and for a first worker (> 0).

    Raises
    ------
    InputError
        Distributed is not installed, or the address is malformed, unreachable, has no
        workers, or has workers without this heli-mj; the message names the address.
    """
    if not isinstance(address, str) or not address.strip():
        raise InputError(f"scheduler={address!r} is not an address; give the scheduler's, e.g. tcp://10.0.0.5:8786")
    if isinstance(timeout, bool) or not isinstance(timeout, numbers.Real) or not 0 < float(timeout) < math.inf:
        raise InputError(f"scheduler timeout={timeout!r} must be a finite number of seconds > 0")
    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            f"scheduler={address!r}: Dask distributed is not installed; install it with "
            f"pip install 'heli-mj[distributed]'"
        ) from None
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:  # the address's form first: a Client half-built on a malformed one hangs in its finaliser
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except ValueError as exc:
        raise InputError(
            f"scheduler={address!r} is not a scheduler address ({exc}); give the address `dask scheduler` prints, "
            f"e.g. tcp://10.0.0.5:8786"
        ) from None
    try:
        client = Client(address, timeout=float(timeout), set_as_default=False)
    except (OSError, ValueError, TypeError) as exc:  # unreachable (OSError / TimeoutError) or malformed
        raise InputError(
            f"scheduler={address!r}: no Dask scheduler answers there ({exc}); give the address "
            f"`dask scheduler` prints, e.g. tcp://10.0.0.5:8786"
        ) from None
    with client:
        try:
            client.wait_for_workers(1, timeout=float(timeout))
        except TimeoutError:
            raise InputError(
                f"scheduler={address!r} has no workers after {float(timeout):g} s; start one with `dask worker {address}`"
            ) from None
        from importlib.metadata import version

        found = client.run(version, "heli-mj", on_error="return")
        wrong = {w: v for w, v in found.items() if v != __version__}
        if wrong:
            shown = "; ".join(f"{w}: {v if isinstance(v, str) else 'none'}" for w, v in sorted(wrong.items()))
            raise InputError(
                f"scheduler={address!r}: workers must import heli-mj {__version__} (install it where they run); {shown}"
            )
        yield client.get_executor()
