r"""The scalar arm with an actuator integrator (the course report, section II) and backstepping.

.. math:: m(q)\ddot q + c(q,\dot q)\dot q = \xi, \qquad \dot\xi = \tau

with :math:`m(q) = p_1 + 2 p_3 \cos q` and :math:`c(q,\dot q) = -p_3 \sin(q)\,\dot q`.
State ``x = [q, dq, xi]`` ([rad], [rad/s], [N m]); input ``tau`` = d(xi)/dt [N m/s]: the
integrator makes the control a torque *rate*, although the report calls it a torque in N m.

Virtual control (report): ``k0(q, dq) = c(q, dq) dq + m(q) (q_r - q - dq)``, which makes
``V0 = e^2/2 + dq^2/2`` decrease as ``-dq^2`` when ``xi = k0``.  With ``z = xi - k0`` and
``V1 = V0 + z^2/2`` the exact rate along the plant is

.. math:: \dot V_1 = -\dot q^2 + z\,(\dot q/m(q) + \tau - \dot k_0),

so ``tau = k0_dot - dq/m - k z`` gives ``V1_dot = -dq^2 - k z^2`` (``BacksteppingLaw.LYAPUNOV``),
while the report's printed result is
``tau = k0_dot - 2 dq/m^2 - xi/m^2 + c dq/m^2 + (q_r - q)/m^2`` (``BacksteppingLaw.REPORT``).
``k0_dot`` is the exact time derivative of ``k0`` along the plant in both laws.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..declare import Controller, Input, Param, Plant, State
from ..errors import ParameterError

# ---------------------------------------------------------------------------------------------
# The plant's physics (p: ScalarArm's parameters by name)
# ---------------------------------------------------------------------------------------------


def mass(p, q):
    """Inertia ``m(q) = p1 + 2 p3 cos q`` [kg m^2]."""
    return p.p1 + 2.0 * p.p3 * np.cos(q)


def coriolis(p, q, dq):
    """Coefficient ``c(q, dq) = -p3 sin(q) dq`` [kg m^2/s]."""
    return -p.p3 * np.sin(q) * dq


def kinetic_energy(p, q, dq):
    """``1/2 m(q) dq^2`` [J]."""
    return 0.5 * mass(p, q) * dq * dq


def acceleration(p, q, dq, xi):
    """``ddq = (xi - c(q, dq) dq) / m(q)`` [rad/s^2]."""
    return (xi - coriolis(p, q, dq) * dq) / mass(p, q)


def _energy(p, x):
    """Kinetic energy ``1/2 m(q) dq^2`` [J] (the model has no potential)."""
    return kinetic_energy(p, x[0], x[1])


class ScalarArm(Plant):
    """One-joint arm with an actuator integrator.

    Parameters
    ----------
    p1, p3 : float
        Inertia coefficients [kg m^2]; ``p1 > 2|p3|`` so that ``m(q) > 0`` for every ``q``.
        Defaults 3.473 and 0.242 (the classic two-link values of Spong's book; the report
        gives none).

    Raises
    ------
    ParameterError
        If ``p1 <= 2|p3|`` (m(q) would vanish) or a value is not finite.
    """

    title = "Scalar arm with integrator"
    states = (
        State("q", "rad", range=(-np.pi, np.pi), step=0.01, label="q", doc="joint angle"),
        State("dq", "rad/s", range=(-2.0, 2.0), step=0.05, label="$\\dot q$", doc="joint rate"),
        State("xi", "N m", range=(-8.0, 8.0), step=0.05, label="$\\xi$", doc="actuator torque"),
    )
    inputs = (Input("tau", "N m/s", label="$\\tau$", doc="torque rate d(xi)/dt"),)
    panel_labels = {"q": "angle q", "dq": "rate $\\dot q$", "xi": "actuator torque $\\xi$",
                    "tau": "torque rate $\\tau = \\dot\\xi$"}

    p1 = Param(3.473, "kg m^2", soft=(0.5, 10.0), step=0.01, doc="inertia coefficient p1")
    p3 = Param(0.242, "kg m^2", soft=(0.0, 1.0), step=0.001, doc="inertia coefficient p3")

    def check(self) -> None:
        """``p1 > 2|p3|``, so that ``m(q) > 0`` for every ``q``."""
        if not self.p1 > 2.0 * abs(self.p3):
            raise ParameterError(
                f"p1 must exceed 2|p3| so that m(q) = p1 + 2 p3 cos q > 0 for all q; "
                f"got p1 = {self.p1}, p3 = {self.p3} (m(q) reaches {self.p1 - 2 * abs(self.p3)})",
                owner="ScalarArm", fields=("p1", "p3"),
            )

    @staticmethod
    def f(p, x, u):
        q, dq, xi = x
        return dq, acceleration(p, q, dq, xi), u[0]

    @staticmethod
    def supply(p, x, u):
        """``xi dq``: the kinetic energy obeys ``E_dot = xi dq``."""
        return x[2] * x[1]

    __formula_members__ = {"energy": _energy}

    def mass(self, q: ArrayLike) -> NDArray[np.float64]:
        """``m(q)``: ``(...) -> (...)`` [kg m^2]."""
        return np.asarray(mass(self.values(), np.asarray(q, dtype=np.float64)), dtype=np.float64)

    def coriolis(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """``c(q, dq)``: ``(...), (...) -> (...)`` [kg m^2/s]."""
        return np.asarray(coriolis(self.values(), np.asarray(q, dtype=np.float64),
                                   np.asarray(dq, dtype=np.float64)), dtype=np.float64)

    def energy(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Kinetic energy ``1/2 m(q) dq^2`` [J] (the model has no potential)."""
        return np.asarray(kinetic_energy(self.values(), np.asarray(q, dtype=np.float64),
                                         np.asarray(dq, dtype=np.float64)), dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# Backstepping (c: BacksteppingScalarArm's parameters by name)
# ---------------------------------------------------------------------------------------------
class BacksteppingLaw(enum.StrEnum):
    """Which torque-rate law ``BacksteppingScalarArm`` applies."""

    #: The report's final formula for tau, exactly as printed.
    REPORT = "report"
    #: ``tau = k0_dot - dq/m - k z``, derived so that ``V1_dot = -dq^2 - k z^2``.
    LYAPUNOV = "lyapunov"


#: The codes formulas compare ``c.law`` with (the laws' positions in :class:`BacksteppingLaw`).
REPORT_LAW, LYAPUNOV_LAW = 0, 1


def virtual_control(p, c, q, dq):
    """``k0 = c(q, dq) dq + m(q) (q_r - q - dq)`` [N m]."""
    return coriolis(p, q, dq) * dq + mass(p, q) * (c.q_ref - q - dq)


def virtual_control_rate(p, c, q, dq, xi):
    """``k0_dot = dk0/dq dq + dk0/ddq ddq`` along the plant [N m/s]."""
    p3 = p.p3
    m = mass(p, q)
    dm = -2.0 * p3 * np.sin(q)
    dk0_dq = -p3 * np.cos(q) * dq * dq + dm * (c.q_ref - q - dq) - m
    dk0_ddq = -2.0 * p3 * np.sin(q) * dq - m
    return dk0_dq * dq + dk0_ddq * acceleration(p, q, dq, xi)


def backstepping_control(p, c, q, dq, xi):
    """Torque rate ``tau`` [N m/s] of the chosen law."""
    m = mass(p, q)
    k0_dot = virtual_control_rate(p, c, q, dq, xi)
    if c.law == REPORT_LAW:
        c_dq = coriolis(p, q, dq) * dq
        m2 = m * m
        return k0_dot - 2.0 * dq / m2 - xi / m2 + c_dq / m2 + (c.q_ref - q) / m2
    z = xi - virtual_control(p, c, q, dq)
    return k0_dot - dq / m - c.k * z


class BacksteppingScalarArm(Controller):
    """Backstepping set-point law for :class:`ScalarArm`.

    Parameters
    ----------
    law : BacksteppingLaw
        ``REPORT`` (default: the report's formula as printed) or ``LYAPUNOV``.
    k : float
        Gain on ``z = xi - k0`` in the Lyapunov law [1/s], > 0 (unused by ``REPORT``).
    q_ref : float
        Constant reference [rad].

    Raises
    ------
    ParameterError
        If ``k <= 0``, a value is not finite, or ``law`` is not a :class:`BacksteppingLaw`.
    """

    plant = ScalarArm
    name = "scalar-arm"
    x0 = (1.0, 0.0, 0.0)  # q(0) = 1 rad (report, II.C), at rest, no actuator torque
    t_final = 60.0  # long enough for the report's much slower law to show its trend
    storage_unit = "mixed"
    storage_label = "$V_1$"
    region_slice = ("q", "xi")

    law = Param(BacksteppingLaw.REPORT, choices=BacksteppingLaw, doc="torque-rate law")
    k = Param(1.0, "1/s", gt=0, soft=(0.05, 20.0), step=0.05, requires={"law": "lyapunov"}, role="the z gain",
              doc="gain on z = xi - k0 of the Lyapunov law")
    q_ref = Param(0.3, "rad", set_point="q", soft=(-3.14, 3.14), step=0.01, doc="set point")

    def describe(self) -> str:
        """The law in words: ``backstepping law 'report'``."""
        return f"backstepping law '{self.law.value}'"

    @staticmethod
    def control(p, c, x):
        q, dq, xi = x
        return (backstepping_control(p, c, q, dq, xi),)

    @staticmethod
    def storage(p, c, x):
        """``V1 = e^2/2 + dq^2/2 + (xi - k0)^2/2``."""
        q, dq, xi = x
        e = q - c.q_ref
        z = xi - virtual_control(p, c, q, dq)
        return 0.5 * (e * e + dq * dq + z * z)

    @staticmethod
    def coordinates(p, c, x):
        """Backstepping coordinates: ``z = xi - k0(q, dq)``, ``k0`` the virtual control."""
        q, dq, xi = x
        return {"z": ("xi", xi - virtual_control(p, c, q, dq))}

    def k0(self, plant: ScalarArm, x: ArrayLike) -> NDArray[np.float64]:
        """Virtual control ``k0(q, dq)``: ``x (..., 3) -> (...)`` [N m]."""
        self.check_plant(plant)
        x = np.asarray(x, dtype=np.float64)
        return np.asarray(virtual_control(plant.values(), self.values(), x[..., 0], x[..., 1]))
