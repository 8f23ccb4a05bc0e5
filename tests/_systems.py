"""The declared systems the interoperability tests run on: the built-ins (every law and
kinematics), Spong's flexible joint (``examples/flexible_joint.py``) and the pendulum of
``docs/systems.md``, declared here as that page writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import lasalle as L
from lasalle import Controller, Input, Param, Plant, State
from lasalle.declare.registry import discover

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "flexible_joint.py"


class Pendulum(Plant):
    """Pendulum with viscous friction; theta from the downward vertical (docs/systems.md)."""

    states = (State("theta", "rad", range=(-np.pi, np.pi)), State("dtheta", "rad/s", range=(-10.0, 10.0)))
    inputs = (Input("u", "N m"),)
    m = Param(1.0, "kg", gt=0)
    l = Param(0.5, "m", gt=0)
    b = Param(0.05, "N m s/rad", ge=0)
    g = Param(9.81, "m/s^2", ge=0)

    @staticmethod
    def f(p, x, u):
        theta, dtheta = x
        (tau,) = u
        return dtheta, (tau - p.b * dtheta - p.m * p.g * p.l * np.sin(theta)) / (p.m * p.l * p.l)


class PendulumPassivity(Controller):
    """u = m g l sin(theta) - kp (theta - theta_ref) - kd tanh(dtheta)."""

    plant = Pendulum
    kp = Param(5.0, "N m/rad", gt=0)
    kd = Param(1.0, "N m", gt=0)
    theta_ref = Param(0.3, "rad", set_point="theta")

    @staticmethod
    def control(p, c, x):
        theta, dtheta = x
        return (p.m * p.g * p.l * np.sin(theta) - c.kp * (theta - c.theta_ref) - c.kd * np.tanh(dtheta),)

    @staticmethod
    def storage(p, c, x):
        theta, dtheta = x
        return 0.5 * p.m * p.l * p.l * dtheta * dtheta + 0.5 * c.kp * (theta - c.theta_ref) ** 2



def flexible_joint():
    """``(FlexibleJoint(), FlexibleJointPD())`` of the example file, found as the CLI finds it."""
    s = discover([EXAMPLE])["flexible-joint"]
    return s.plant(), s.controller()


def every_system():
    """``(id, plant, controller)`` of every declared system (and variants of their parameters)."""
    return [
        ("two-link", L.TwoLinkArm(), L.PassivityArm()),
        ("two-link damped, off-axis", L.TwoLinkArm(D=[[0.3, 0.1], [0.1, 0.2]]),
         L.PassivityArm(Kp=[[12.0, 1.0], [1.0, 8.0]], k1=2.0, q_ref=(-0.7, 1.1))),
        ("scalar-arm report", L.ScalarArm(), L.BacksteppingScalarArm()),
        ("scalar-arm lyapunov", L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov", k=2.0, q_ref=-0.4)),
        ("rigid-body report", L.RigidBody(), L.PassivityAttitude()),
        ("rigid-body gibbs", L.RigidBody(kinematics=L.Gibbs()), L.PassivityAttitude(k1=2.0, k2=5.0)),
        ("rigid-body mrp", L.RigidBody(kinematics=L.MRP()), L.PassivityAttitude(law="report-closed-form")),
        ("flexible-joint", *flexible_joint()),
        ("pendulum", Pendulum(), PendulumPassivity()),
    ]


SYSTEM_IDS = [s[0] for s in every_system()]
