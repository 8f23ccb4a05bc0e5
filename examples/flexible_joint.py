r"""Spong's single link with a flexible joint, under PD control of the motor angle with gravity
feedforward: a system written only against lasalle's public API (``docs/systems.md``).

.. math::

    I \ddot q_1 + M g L \sin q_1 + k (q_1 - q_2) = 0, \qquad J \ddot q_2 - k (q_1 - q_2) = u

``q1`` is the link angle from the downward vertical, ``q2`` the motor angle (after the gear),
``k`` the joint stiffness.  The law (Spong, "Modeling and control of elastic joint robots",
J. Dyn. Syst. Meas. Control 109, 1987; Spong, Hutchinson & Vidyasagar, *Robot Modeling and
Control*, 2nd ed., sec. 9.5) regulates the link to ``q1_d``:

.. math:: u = -k_p (q_2 - q_{2d}) - k_d \dot q_2 + M g L \sin q_{1d}, \qquad
          q_{2d} = q_{1d} + M g L \sin(q_{1d}) / k

(``q2_d`` is the motor angle that holds the link at ``q1_d`` against gravity through the spring).
The storage function is the energy, plus the proportional term's potential, minus the constant
feedforward torque's potential, shifted to vanish at the equilibrium ``x* = (q1_d, q2_d, 0, 0)``:

.. math:: V = \tfrac12 I \dot q_1^2 + \tfrac12 J \dot q_2^2 + \tfrac12 k (q_1 - q_2)^2
          + M g L (1 - \cos q_1) + \tfrac12 k_p (q_2 - q_{2d})^2 - M g L \sin(q_{1d}) (q_2 - q_{2d}) - V_0

and along the closed loop :math:`\dot V = -k_d \dot q_2^2 \le 0`.  :math:`\dot V = 0` forces
:math:`\dot q_2 \equiv 0`, then :math:`\ddot q_2 = 0`, so ``q1`` is constant, then
:math:`\dot q_1 = \ddot q_1 = 0`: the states in it are equilibria, and with
:math:`k\,k_p > M g L (k + k_p)` the potential part of ``V`` is strictly convex, so ``x*`` is the
only one and LaSalle's principle gives convergence to it from every initial state.

Physical values (a small arm with a harmonic drive): a 1 kg point mass at ``L = 0.5 m``
(``I = M L^2 = 0.25 kg m^2``), motor inertia reflected through the gear ``J = 0.1 kg m^2``, joint
stiffness ``k = 100 N m/rad``; gains ``kp = 50 N m/rad``, ``kd = 5 N m s/rad``: ``k kp = 5000 >
M g L (k + kp) = 736`` [N^2 m^2/rad^2], so the equilibrium is unique.

Run it::

    lasalle --systems examples/flexible_joint.py simulate flexible-joint --q1-d 0.8 --q0 0 0 --out fj.csv
    lasalle --systems examples/flexible_joint.py verify flexible-joint
"""

from __future__ import annotations

import numpy as np

from lasalle import Controller, Input, Param, Plant, State


class FlexibleJoint(Plant):
    """Single link with a flexible joint (Spong's model): link angle q1, motor angle q2."""

    states = (
        State("q1", "rad", range=(-np.pi, np.pi), label="$q_1$", doc="link angle from the downward vertical"),
        State("q2", "rad", range=(-np.pi, np.pi), label="$q_2$", doc="motor angle"),
        State("dq1", "rad/s", range=(-10.0, 10.0), label="$\\dot q_1$", doc="link rate"),
        State("dq2", "rad/s", range=(-10.0, 10.0), label="$\\dot q_2$", doc="motor rate"),
    )
    inputs = (Input("u", "N m", doc="motor torque"),)
    groups = {"q": ("q1", "q2"), "dq": ("dq1", "dq2")}
    panel_labels = {"q1": "angles q", "dq1": "rates $\\dot q$", "u": "motor torque u"}

    I = Param(0.25, "kg m^2", gt=0, soft=(0.01, 2.0), step=0.01, doc="link inertia about the joint")
    J = Param(0.1, "kg m^2", gt=0, soft=(0.01, 1.0), step=0.01, doc="motor inertia (through the gear)")
    M = Param(1.0, "kg", gt=0, soft=(0.1, 5.0), step=0.1, doc="link mass")
    L = Param(0.5, "m", gt=0, soft=(0.1, 2.0), step=0.01, doc="distance of the mass from the joint")
    g = Param(9.81, "m/s^2", ge=0, soft=(0.0, 20.0), step=0.01, doc="gravity")
    k = Param(100.0, "N m/rad", gt=0, soft=(1.0, 500.0), step=1.0, doc="joint stiffness")

    @staticmethod
    def f(p, x, u):
        q1, q2, dq1, dq2 = x
        spring = p.k * (q1 - q2)
        ddq1 = (-p.M * p.g * p.L * np.sin(q1) - spring) / p.I
        ddq2 = (spring + u[0]) / p.J
        return dq1, dq2, ddq1, ddq2

    @staticmethod
    def energy(p, x):
        """Kinetic, spring and gravity energy, zero at rest hanging down [J]."""
        q1, q2, dq1, dq2 = x
        return (0.5 * p.I * dq1 * dq1 + 0.5 * p.J * dq2 * dq2 + 0.5 * p.k * (q1 - q2) ** 2
                + p.M * p.g * p.L * (1.0 - np.cos(q1)))

    @staticmethod
    def supply(p, x, u):
        """``u dq2``: the energy obeys ``E_dot = u dq2`` (the motor does the work)."""
        return u[0] * x[3]

    def drawing(self, x):
        """The page's animation: the link as a planar chain from the joint (q1 from straight down)."""
        x = np.asarray(x, dtype=np.float64)
        return {"x1": self.L * np.sin(x[..., 0]), "y1": -self.L * np.cos(x[..., 0])}


def motor_set_point(p, c):
    """``q2_d = q1_d + M g L sin(q1_d) / k`` [rad]: the motor angle that holds the link at q1_d."""
    return c.q1_d + p.M * p.g * p.L * np.sin(c.q1_d) / p.k


class FlexibleJointPD(Controller):
    """u = -kp (q2 - q2_d) - kd dq2 + M g L sin(q1_d): motor PD with gravity feedforward."""

    plant = FlexibleJoint
    name = "flexible-joint"
    title = "motor PD with gravity feedforward"
    x0 = (0.0, 0.0, 0.0, 0.0)
    t_final = 10.0
    damping = ("kd",)
    output = ("dq2",)
    storage_unit = "J"
    storage_label = "storage V"

    kp = Param(50.0, "N m/rad", gt=0, soft=(1.0, 200.0), step=1.0, doc="proportional gain on the motor angle")
    kd = Param(5.0, "N m s/rad", gt=0, soft=(0.1, 50.0), step=0.1, doc="damping gain on the motor rate")
    q1_d = Param(0.8, "rad", set_point="q1", soft=(-3.14, 3.14), step=0.01, doc="link set point")

    @staticmethod
    def equilibrium(p, c):
        return c.q1_d, motor_set_point(p, c), 0.0, 0.0

    @staticmethod
    def control(p, c, x):
        q1, q2, dq1, dq2 = x
        q2_d = motor_set_point(p, c)
        return (-c.kp * (q2 - q2_d) - c.kd * dq2 + p.M * p.g * p.L * np.sin(c.q1_d),)

    @staticmethod
    def storage(p, c, x):
        q1, q2, dq1, dq2 = x
        q2_d = motor_set_point(p, c)
        mgl = p.M * p.g * p.L
        energy = (0.5 * p.I * dq1 * dq1 + 0.5 * p.J * dq2 * dq2 + 0.5 * p.k * (q1 - q2) ** 2
                  + mgl * (1.0 - np.cos(q1)))
        at_rest = 0.5 * p.k * (c.q1_d - q2_d) ** 2 + mgl * (1.0 - np.cos(c.q1_d))
        return energy - at_rest + 0.5 * c.kp * (q2 - q2_d) ** 2 - mgl * np.sin(c.q1_d) * (q2 - q2_d)

    @staticmethod
    def supply(p, c, x, u):
        """``nu dq2`` with ``nu = u + kp (q2 - q2_d) - M g L sin(q1_d)``: V_dot = nu dq2 for any u."""
        q1, q2, dq1, dq2 = x
        q2_d = motor_set_point(p, c)
        return (u[0] + c.kp * (q2 - q2_d) - p.M * p.g * p.L * np.sin(c.q1_d)) * dq2
