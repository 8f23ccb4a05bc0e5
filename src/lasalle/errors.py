"""Exceptions raised by lasalle.

Every error a user can trigger names the argument, what was expected, what was received and,
where there is one, the fix.  They subclass the matching builtin so that ``except ValueError``
keeps working for callers who do not know lasalle.
"""

from __future__ import annotations


class LasalleError(Exception):
    """Base class of every exception raised on purpose by lasalle."""


class ParameterError(LasalleError, ValueError):
    """A model, controller or solver parameter is out of its valid range."""


class ShapeError(LasalleError, ValueError):
    """An array argument has the wrong shape."""


class IncompatibleSystemError(LasalleError, TypeError):
    """A controller was paired with a plant it was not designed for."""
