r"""The two-link arm (the course report, section I): the plant and its passivity-based law.

.. math:: M(q)\ddot q + C(q,\dot q)\dot q + D\dot q + g(q) = u

Point masses ``m1``, ``m2`` at the ends of links ``l1``, ``l2``; ``q1`` is link 1's angle from
the horizontal, ``q2`` link 2's angle relative to link 1 (both [rad]); gravity acts along -y.
State ``x = [q1, q2, dq1, dq2]``, input ``u = [u1, u2]`` [N m].  Derivation: Spong, Hutchinson
& Vidyasagar, *Robot Modeling and Control*, sec. 7.4, with the link inertias about their
centres set to zero and the centres of mass at the link ends.

The law (report, I.B): ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)`` with the storage
``V = 1/2 dq^T M(q) dq + 1/2 e^T Kp e``, ``e = q - q_ref``; along the closed loop
``V_dot = -dq^T D dq - k1 dq^T tanh(dq)`` (``Mdot - 2C`` is skew-symmetric).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..declare import Controller, Input, Param, Plant, State

# ---------------------------------------------------------------------------------------------
# The physics, once (p: TwoLinkArm's parameters by name)
# ---------------------------------------------------------------------------------------------


def mass_matrix_entries(p, q2):
    """Entries ``(M11, M12, M22)`` of the symmetric inertia matrix [kg m^2]."""
    c2 = np.cos(q2)
    m22 = p.m2 * p.l2 * p.l2
    m12 = m22 + p.m2 * p.l1 * p.l2 * c2
    m11 = (p.m1 + p.m2) * p.l1 * p.l1 + m22 + 2.0 * p.m2 * p.l1 * p.l2 * c2
    return m11, m12, m22


def coriolis_entries(p, q2, dq1, dq2):
    """Entries ``(C11, C12, C21, C22)`` of the Christoffel-symbol matrix [kg m^2/s]."""
    h = p.m2 * p.l1 * p.l2 * np.sin(q2)
    return -h * dq2, -h * (dq1 + dq2), h * dq1, 0.0 * h


def gravity_entries(p, q1, q2):
    """Gravity torques ``(g1, g2)`` = dP/dq [N m]."""
    c1 = np.cos(q1)
    c12 = np.cos(q1 + q2)
    g2 = p.m2 * p.g * p.l2 * c12
    g1 = (p.m1 + p.m2) * p.g * p.l1 * c1 + g2
    return g1, g2


def potential(p, q1, q2):
    """Potential energy [J], zero with both links horizontal at the base's height."""
    y1 = p.l1 * np.sin(q1)
    y2 = y1 + p.l2 * np.sin(q1 + q2)
    return p.g * (p.m1 * y1 + p.m2 * y2)


def total_energy(p, q1, q2, dq1, dq2):
    """``1/2 dq^T M(q) dq + P(q)`` [J]."""
    m11, m12, m22 = mass_matrix_entries(p, q2)
    kinetic = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
    return kinetic + potential(p, q1, q2)


def acceleration(p, q1, q2, dq1, dq2, u1, u2):
    """Joint accelerations ``(ddq1, ddq2)`` [rad/s^2] from ``M ddq = u - C dq - D dq - g``."""
    m11, m12, m22 = mass_matrix_entries(p, q2)
    c11, c12, c21, c22 = coriolis_entries(p, q2, dq1, dq2)
    g1, g2 = gravity_entries(p, q1, q2)
    D = p.D
    r1 = u1 - (c11 * dq1 + c12 * dq2) - (D[0][0] * dq1 + D[0][1] * dq2) - g1
    r2 = u2 - (c21 * dq1 + c22 * dq2) - (D[1][0] * dq1 + D[1][1] * dq2) - g2
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def _energy(p, x):
    """``1/2 dq^T M dq + P(q)`` of the state [J]."""
    q1, q2, dq1, dq2 = x
    return total_energy(p, q1, q2, dq1, dq2)


def _inertia(p, x):
    """``M(q)`` as rows."""
    m11, m12, m22 = mass_matrix_entries(p, x[1])
    return (m11, m12), (m12, m22)


def _coriolis(p, x):
    """``C(q, dq)`` as rows."""
    c11, c12, c21, c22 = coriolis_entries(p, x[1], x[2], x[3])
    return (c11, c12), (c21, c22)


class TwoLinkArm(Plant):
    """Planar two-link arm, point masses ``m1``, ``m2`` at the ends of links ``l1``, ``l2``.

    Parameters
    ----------
    m1, m2 : float
        Point masses at the ends of link 1 and link 2 [kg], > 0.
    l1, l2 : float
        Link lengths [m], > 0.
    g : float
        Gravitational acceleration [m/s^2], >= 0, acting along -y.
    D : float or (2, 2) array
        Viscous joint damping [N m s/rad], symmetric positive semi-definite; a scalar means D*I.

    Raises
    ------
    ParameterError
        If a mass or length is not > 0, g < 0, D is not symmetric PSD, or a value is not finite.
    """

    title = "Two-link arm"
    states = (
        State("q1", "rad", range=(-np.pi, np.pi), step=0.01, label="$q_1$", doc="angle of link 1 from the horizontal"),
        State("q2", "rad", range=(-np.pi, np.pi), step=0.01, label="$q_2$", doc="angle of link 2 relative to link 1"),
        State("dq1", "rad/s", range=(-3.0, 3.0), step=0.05, label="$\\dot q_1$", doc="joint rate 1"),
        State("dq2", "rad/s", range=(-3.0, 3.0), step=0.05, label="$\\dot q_2$", doc="joint rate 2"),
    )
    inputs = (Input("u1", "N m", label="$u_1$", doc="joint torque 1"), Input("u2", "N m", label="$u_2$",
                                                                               doc="joint torque 2"))
    groups = {"q": ("q1", "q2"), "dq": ("dq1", "dq2")}
    positions = ("q1", "q2")
    velocities = ("dq1", "dq2")
    panel_labels = {"q1": "joint angle q", "dq1": "joint rate $\\dot q$", "u1": "torque u"}

    m1 = Param(2.5, "kg", gt=0, soft=(0.1, 10.0), step=0.1, doc="mass at the end of link 1")
    m2 = Param(1.5, "kg", gt=0, soft=(0.1, 10.0), step=0.1, doc="mass at the end of link 2")
    l1 = Param(0.4, "m", gt=0, soft=(0.05, 2.0), step=0.01, doc="length of link 1")
    l2 = Param(0.4, "m", gt=0, soft=(0.05, 2.0), step=0.01, doc="length of link 2")
    g = Param(9.81, "m/s^2", ge=0, soft=(0.0, 20.0), step=0.01, doc="gravity")
    D = Param(0.0, "N m s/rad", shape=(2, 2), psd=True, option="damping", form="scalar", soft=(0.0, 5.0),
              step=0.05, label="damping D", doc="viscous joint damping D, times I")

    @staticmethod
    def f(p, x, u):
        q1, q2, dq1, dq2 = x
        a1, a2 = acceleration(p, q1, q2, dq1, dq2, u[0], u[1])
        return dq1, dq2, a1, a2

    @staticmethod
    def supply(p, x, u):
        """``u^T dq``: the energy obeys ``E_dot = u^T dq - dq^T D dq <= u^T dq``."""
        return u[0] * x[2] + u[1] * x[3]

    # the energy, M and C formulas under their member names: the methods of the same names
    # keep lasalle 0.1's batched signatures (q, dq)
    __formula_members__ = {"energy": _energy, "inertia": _inertia, "coriolis": _coriolis}

    def drawing(self, x: ArrayLike) -> dict[str, object]:
        """The page's animation: the links as a planar chain from the base, ``x (..., 4)``.

        ``{"x1", "y1", "x2", "y2"}``: the elbow and the tip [m] (a planar chain from the origin,
        which the page draws as links), ``q1`` from the horizontal, ``q2`` relative to link 1.
        """
        x = np.asarray(x, dtype=np.float64)
        q1, q2 = x[..., 0], x[..., 1]
        x1, y1 = self.l1 * np.cos(q1), self.l1 * np.sin(q1)
        return {"x1": x1, "y1": y1, "x2": x1 + self.l2 * np.cos(q1 + q2),
                "y2": y1 + self.l2 * np.sin(q1 + q2)}

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Inertia matrix ``M(q)``: ``q (..., 2)`` -> ``(..., 2, 2)`` [kg m^2]."""
        q = np.asarray(q, dtype=np.float64)
        m11, m12, m22 = mass_matrix_entries(self.values(), q[..., 1])
        return _stack2x2(m11, m12, m12, m22, q.shape[:-1])

    def coriolis(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Christoffel matrix ``C(q, dq)`` with ``Mdot - 2C`` skew: ``(..., 2), (..., 2) -> (..., 2, 2)``."""
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        shape = np.broadcast_shapes(q.shape, dq.shape)[:-1]
        return _stack2x2(*coriolis_entries(self.values(), q[..., 1], dq[..., 0], dq[..., 1]), shape)

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torque ``g(q)``: ``(..., 2) -> (..., 2)`` [N m]."""
        q = np.asarray(q, dtype=np.float64)
        g1, g2 = gravity_entries(self.values(), q[..., 0], q[..., 1])
        return np.stack(np.broadcast_arrays(g1, g2), axis=-1)

    def energy(self, q: ArrayLike, dq: ArrayLike) -> NDArray[np.float64]:
        """Total mechanical energy ``1/2 dq^T M dq + P(q)``: ``(..., 2), (..., 2) -> (...)`` [J]."""
        q = np.asarray(q, dtype=np.float64)
        dq = np.asarray(dq, dtype=np.float64)
        e = total_energy(self.values(), q[..., 0], q[..., 1], dq[..., 0], dq[..., 1])
        return np.asarray(e, dtype=np.float64)


def _stack2x2(a, b, c, d, shape) -> NDArray[np.float64]:
    a, b, c, d = (np.broadcast_to(np.asarray(v, dtype=np.float64), shape) for v in (a, b, c, d))
    return np.stack([np.stack([a, b], axis=-1), np.stack([c, d], axis=-1)], axis=-2)


class PassivityArm(Controller):
    """Passivity-based set-point law for :class:`TwoLinkArm`.

    ``u = g(q) - Kp (q - q_ref) - k1 tanh(dq)``; storage ``V = 1/2 dq^T M dq + 1/2 e^T Kp e``.

    Parameters
    ----------
    Kp : float or (2, 2) array
        Proportional gain [N m/rad], symmetric positive definite (a scalar means Kp*I).
        Default ``10 I``: the report gives no value.
    k1 : float
        Damping-injection gain [N m], > 0, on ``tanh(dq)``.
    q_ref : (2,) array
        Constant joint reference [rad].

    Raises
    ------
    ParameterError
        If Kp is not symmetric positive definite, k1 <= 0, or a value is not finite.
    """

    plant = TwoLinkArm
    name = "two-link"
    title = "passivity law u = g(q) - Kp (q - q_ref) - k1 tanh(dq)"
    x0 = (1.0, 2.0, 0.0, 0.0)  # q(0) of the report (I.C), at rest
    t_final = 30.0  # the accurate default run settles to 2 % in about 13 s
    damping = ("k1",)
    output = ("dq1", "dq2")
    storage_unit = "J"
    storage_label = "storage V"

    Kp = Param(10.0, "N m/rad", shape=(2, 2), spd=True, form="diagonal", soft=(0.5, 60.0), step=0.5,
               label="Kp diag", doc="proportional gain (the diagonal)")
    k1 = Param(1.0, "N m", gt=0, soft=(0.05, 20.0), step=0.05, doc="damping-injection gain on tanh(dq)")
    q_ref = Param((0.4, 0.0), "rad", shape=(2,), set_point=("q1", "q2"), soft=(-3.14, 3.14), step=0.01,
                  doc="set point")

    @staticmethod
    def control(p, c, x):
        """``u = g(q) - Kp e - k1 tanh(dq)`` [N m], ``e = q - q_ref``."""
        q1, q2, dq1, dq2 = x
        g1, g2 = gravity_entries(p, q1, q2)
        e1 = q1 - c.q_ref[0]
        e2 = q2 - c.q_ref[1]
        Kp = c.Kp
        u1 = g1 - (Kp[0][0] * e1 + Kp[0][1] * e2) - c.k1 * np.tanh(dq1)
        u2 = g2 - (Kp[1][0] * e1 + Kp[1][1] * e2) - c.k1 * np.tanh(dq2)
        return u1, u2

    @staticmethod
    def storage(p, c, x):
        """``V = 1/2 dq^T M(q) dq + 1/2 e^T Kp e`` [J]."""
        q1, q2, dq1, dq2 = x
        m11, m12, m22 = mass_matrix_entries(p, q2)
        e1 = q1 - c.q_ref[0]
        e2 = q2 - c.q_ref[1]
        Kp = c.Kp
        kin = 0.5 * (m11 * dq1 * dq1 + 2.0 * m12 * dq1 * dq2 + m22 * dq2 * dq2)
        pot = 0.5 * (Kp[0][0] * e1 * e1 + (Kp[0][1] + Kp[1][0]) * e1 * e2 + Kp[1][1] * e2 * e2)
        return kin + pot

    @staticmethod
    def supply(p, c, x, u):
        """Supply rate ``nu^T y`` of the modified dynamics: ``nu = u - g(q) + Kp e``, ``y = dq`` [W].

        ``V_dot = nu^T dq - dq^T D dq <= nu^T dq`` for any input ``u``.
        """
        q1, q2, dq1, dq2 = x
        g1, g2 = gravity_entries(p, q1, q2)
        e1 = q1 - c.q_ref[0]
        e2 = q2 - c.q_ref[1]
        Kp = c.Kp
        nu1 = u[0] - g1 + Kp[0][0] * e1 + Kp[0][1] * e2
        nu2 = u[1] - g2 + Kp[1][0] * e1 + Kp[1][1] * e2
        return nu1 * dq1 + nu2 * dq2
