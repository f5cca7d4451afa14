"""heli-mj's own input errors: what the CLI turns into exit code 2.

Every check of a user's value (a parameter, a scenario key, a flag, a path) raises
:class:`InputError` (or, inside the MuJoCo-free :mod:`controllers` package,
:class:`~controllers.errors.DesignInputError`), with a message that quotes the bad value and
says what would be valid. Both are ``ValueError`` subclasses, so callers that catch
``ValueError`` keep working; the CLI catches only :data:`INPUT_ERRORS`, so a bug (any other
exception) surfaces as a traceback instead of posing as bad input.
"""

from __future__ import annotations

from controllers.errors import DesignInputError

__all__ = ["INPUT_ERRORS", "InputError", "RigError", "ScenarioError"]


class InputError(ValueError):
    """A value given to heli-mj is not valid: the message names it and what is valid."""


class ScenarioError(InputError):
    """A scenario file or name is invalid (names the field, the value and what is valid).

    Also :mod:`heli_mj.sim.scenario`'s (and the faults' and disturbances' of :mod:`heli_mj.sim.faults`).
    """


class RigError(InputError):
    """A rig file or rig name is not valid (names the file, the key, the value and what is valid).

    Raised by :mod:`heli_mj.plant.rig_schema`; :mod:`heli_mj.plant.rig` is to import it from here.
    """


#: The exception types that mean "bad input" (exit code 2 on the command line).
INPUT_ERRORS: tuple[type[ValueError], ...] = (InputError, DesignInputError)
