"""Exceptions raised by lasalle.

Every error a user can trigger names the argument, what was expected, what was received and,
where there is one, the fix.  They subclass the matching builtin so that ``except ValueError``
keeps working for callers who do not know lasalle.
"""

from __future__ import annotations


class LasalleError(Exception):
    """Base class of every exception raised on purpose by lasalle."""


class ParameterError(LasalleError, ValueError):
    """A model, controller or solver parameter is out of its valid range.

    Parameters
    ----------
    message : str
        One line naming the parameter, the rule and the value.
    owner : str, optional
        The class the parameters belong to (``"PassivityArm"``), when known.
    fields : tuple of str
        The parameters the error is about (``("k1",)``; ``("p1", "p3")`` for a rule between
        several), so that the command line can name ``--k1`` and the API ``params.k1``
        without parsing the message.
    """

    def __init__(self, message: str, *, owner: str | None = None, fields: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.owner = owner
        self.fields = tuple(fields)


class ShapeError(LasalleError, ValueError):
    """An array argument has the wrong shape."""


class IncompatibleSystemError(LasalleError, TypeError):
    """A controller was paired with a plant it was not designed for."""


class DeclarationError(LasalleError, TypeError):
    """A :class:`~lasalle.Plant` or :class:`~lasalle.Controller` declaration is malformed.

    Raised when the class is made or first used, naming the class and the member (and, for a
    formula, its file and line).
    """
