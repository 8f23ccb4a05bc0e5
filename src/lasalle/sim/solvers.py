"""Solver objects: a tableau plus its step or tolerance settings (options are objects)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from .._validate import finite_scalar
from ..errors import ParameterError
from .tableaus import DOPRI5, EULER, RK4, ButcherTableau


@dataclass(frozen=True, kw_only=True)
class _FixedStep:
    dt: float  # [s]
    tableau: ClassVar[ButcherTableau]

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", finite_scalar("dt", self.dt, positive=True))

    def describe(self) -> str:
        """One line for figure captions: method and step."""
        return f"{self.tableau.name}, fixed step dt = {self.dt:g} s"


@dataclass(frozen=True, kw_only=True)
class Euler(_FixedStep):
    """Explicit (forward) Euler with a fixed step ``dt`` [s]: the report's integration loop."""

    tableau: ClassVar[ButcherTableau] = EULER


@dataclass(frozen=True, kw_only=True)
class RK4(_FixedStep):
    """The classical fourth-order Runge-Kutta method with a fixed step ``dt`` [s]."""

    tableau: ClassVar[ButcherTableau] = RK4


@dataclass(frozen=True, kw_only=True)
class Dopri5:
    """Adaptive Dormand-Prince 5(4) with error control and 4th-order dense output.

    Parameters
    ----------
    rtol, atol : float
        Relative and absolute tolerances (> 0); the error norm is the RMS of
        ``err / (atol + rtol * max(|y|, |y_new|))``, as in ``scipy.integrate.RK45``.
    max_steps : int
        Accepted plus rejected steps allowed per run before it stops with ``MAX_STEPS``.
    first_step : float or None
        Initial step [s]; None selects it (Hairer, Norsett & Wanner, sec. II.4).
    max_step : float
        Largest step allowed [s] (default: unbounded).

    Raises
    ------
    ParameterError
        If a tolerance is not > 0, or a step setting is out of range.
    """

    rtol: float = 1e-6
    atol: float = 1e-9
    max_steps: int = 1_000_000
    first_step: float | None = None
    max_step: float = float("inf")
    tableau: ClassVar[ButcherTableau] = DOPRI5

    def __post_init__(self) -> None:
        object.__setattr__(self, "rtol", finite_scalar("rtol", self.rtol, positive=True))
        object.__setattr__(self, "atol", finite_scalar("atol", self.atol, positive=True))
        if self.rtol < 1e-14:
            raise ParameterError(f"rtol must be >= 1e-14 (double precision); got {self.rtol}")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ParameterError(f"max_steps must be a positive integer; got {self.max_steps!r}")
        if self.first_step is not None:
            object.__setattr__(self, "first_step", finite_scalar("first_step", self.first_step, positive=True))
        if not (self.max_step > 0):
            raise ParameterError(f"max_step must be > 0; got {self.max_step}")

    def describe(self) -> str:
        """One line for figure captions: method and tolerances."""
        return f"{self.tableau.name}, rtol = {self.rtol:g}, atol = {self.atol:g}"


Solver = Euler | RK4 | Dopri5
