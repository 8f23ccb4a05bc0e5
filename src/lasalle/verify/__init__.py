"""Symbolic stability and passivity certificates (``lasalle.verify``).

``verify(plant, controller)`` builds V_dot along the closed loop with SymPy from the same
formulas the simulator compiles, and returns a :class:`Certificate`: ``proven``, ``refuted``
(with a state where V_dot > 0) or ``unknown``.  See ``docs/verify.md``.
SymPy and SciPy load on the first call, not with ``import lasalle``.
"""

from .certificate import Box as Box
from .certificate import Certificate as Certificate
from .certificate import Counterexample as Counterexample
from .certificate import Evidence as Evidence
from .certificate import RegionEstimate as RegionEstimate
from .certificate import RegionOptions as RegionOptions
from .certificate import Search as Search
from .certificate import Term as Term
from .certificate import Verdict as Verdict
from .symbolic import verify as verify
