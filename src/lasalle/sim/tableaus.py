"""Explicit Runge-Kutta methods as data: one tableau each, run by one generic stepper.

A :class:`ButcherTableau` holds ``c, A, b`` for ``s`` stages.  Every step also evaluates
``f(t + h, y_new)``, the "stage ``s``" used first-same-as-last as the next step's first stage,
so ``b_err`` (error weights) and ``dense`` (continuous-extension coefficients) have ``s + 1``
rows.  Sources: Hairer, Norsett & Wanner, *Solving ODEs I*, Table 5.2 (Dormand-Prince 5(4));
dense output of Shampine (1986) as used by ``scipy.integrate.RK45``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction as F

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError


def _arr(rows) -> NDArray[np.float64]:
    a = np.array([[float(v) for v in r] for r in rows]) if np.ndim(rows[0]) else np.array([float(v) for v in rows])
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class ButcherTableau:
    """An explicit Runge-Kutta method.

    Parameters
    ----------
    name : str
        Display name.
    order : int
        Order of the propagated solution.
    c, A, b : arrays ``(s,)``, ``(s, s)``, ``(s,)``
        Nodes, strictly lower-triangular coefficients and weights.
    b_err : array ``(s + 1,)`` or None
        Weights of the error estimate ``h * sum_i b_err[i] k_i`` (last entry: FSAL stage).
    error_order : int
        Order ``p_hat`` of the embedded estimate; steps scale with ``err**(-1/(p_hat+1))``.
    dense : array ``(s + 1, d)`` or None
        ``y(t + theta h) = y + h sum_i k_i (dense[i] @ [theta, ..., theta**d])``; None means
        cubic Hermite interpolation between the step's ends.

    Raises
    ------
    ParameterError
        If the shapes disagree, ``A`` is not strictly lower triangular, or ``sum(b) != 1``.
    """

    name: str
    order: int
    c: NDArray[np.float64]
    A: NDArray[np.float64]
    b: NDArray[np.float64]
    b_err: NDArray[np.float64] | None = None
    error_order: int = 0
    dense: NDArray[np.float64] | None = field(default=None)

    def __post_init__(self) -> None:
        s = self.b.shape[0]
        if self.c.shape != (s,) or self.A.shape != (s, s):
            raise ParameterError(f"tableau {self.name}: c {self.c.shape}, A {self.A.shape}, b {self.b.shape} disagree")
        if np.any(np.triu(self.A) != 0):
            raise ParameterError(f"tableau {self.name}: A must be strictly lower triangular (explicit method)")
        if abs(float(np.sum(self.b)) - 1.0) > 1e-14:
            raise ParameterError(f"tableau {self.name}: weights b must sum to 1; they sum to {np.sum(self.b)}")
        if not np.allclose(self.A.sum(axis=1), self.c, atol=1e-14):
            raise ParameterError(f"tableau {self.name}: row sums of A must equal c")
        if self.b_err is not None and self.b_err.shape != (s + 1,):
            raise ParameterError(f"tableau {self.name}: b_err must have shape ({s + 1},)")
        if self.dense is not None and self.dense.shape[0] != s + 1:
            raise ParameterError(f"tableau {self.name}: dense must have {s + 1} rows")

    @property
    def stages(self) -> int:
        """Number of stages ``s`` (excluding the FSAL evaluation)."""
        return int(self.b.shape[0])

    @property
    def adaptive(self) -> bool:
        """Whether the tableau carries an embedded error estimate."""
        return self.b_err is not None


EULER = ButcherTableau(name="Euler", order=1, c=_arr([0]), A=_arr([[0]]), b=_arr([1]))

RK4 = ButcherTableau(
    name="RK4",
    order=4,
    c=_arr([0, F(1, 2), F(1, 2), 1]),
    A=_arr([[0, 0, 0, 0], [F(1, 2), 0, 0, 0], [0, F(1, 2), 0, 0], [0, 0, 1, 0]]),
    b=_arr([F(1, 6), F(1, 3), F(1, 3), F(1, 6)]),
)

DOPRI5 = ButcherTableau(
    name="Dormand-Prince 5(4)",
    order=5,
    c=_arr([0, F(1, 5), F(3, 10), F(4, 5), F(8, 9), 1]),
    A=_arr(
        [
            [0, 0, 0, 0, 0, 0],
            [F(1, 5), 0, 0, 0, 0, 0],
            [F(3, 40), F(9, 40), 0, 0, 0, 0],
            [F(44, 45), F(-56, 15), F(32, 9), 0, 0, 0],
            [F(19372, 6561), F(-25360, 2187), F(64448, 6561), F(-212, 729), 0, 0],
            [F(9017, 3168), F(-355, 33), F(46732, 5247), F(49, 176), F(-5103, 18656), 0],
        ]
    ),
    b=_arr([F(35, 384), 0, F(500, 1113), F(125, 192), F(-2187, 6784), F(11, 84)]),
    b_err=_arr([F(-71, 57600), 0, F(71, 16695), F(-71, 1920), F(17253, 339200), F(-22, 525), F(1, 40)]),
    error_order=4,
    dense=_arr(
        [
            [1, F(-8048581381, 2820520608), F(8663915743, 2820520608), F(-12715105075, 11282082432)],
            [0, 0, 0, 0],
            [0, F(131558114200, 32700410799), F(-68118460800, 10900136933), F(87487479700, 32700410799)],
            [0, F(-1754552775, 470086768), F(14199869525, 1410260304), F(-10690763975, 1880347072)],
            [0, F(127303824393, 49829197408), F(-318862633887, 49829197408), F(701980252875, 199316789632)],
            [0, F(-282668133, 205662961), F(2019193451, 616988883), F(-1453857185, 822651844)],
            [0, F(40617522, 29380423), F(-110615467, 29380423), F(69997945, 29380423)],
        ]
    ),
)
