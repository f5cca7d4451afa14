"""The error a design function raises for bad input (``controllers`` imports nothing of heli-mj).

A :class:`DesignInputError` is a ``ValueError`` whose message quotes the bad value and says
what would be valid; anything else that escapes a design function is a bug.
"""

from __future__ import annotations

__all__ = ["DesignInputError"]


class DesignInputError(ValueError):
    """Bad input to a controller design or implementation: the message names the value and what is valid."""
