"""Declaring a system: :class:`Plant`, :class:`Controller`, :class:`State`, :class:`Input`,
:class:`Param`, and the registry that finds declarations (built-in, entry points, files).

See ``docs/systems.md`` for the worked example and the formula rules.
"""

from ..errors import DeclarationError as DeclarationError
from .base import Controller as Controller
from .base import Plant as Plant
from .fields import Input as Input
from .fields import Param as Param
from .fields import State as State
