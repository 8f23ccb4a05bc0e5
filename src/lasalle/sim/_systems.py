"""Closed-loop glue for the compiled simulator: four functions per (plant, controller) pair.

For each system, ``<sys>_control(pp, pc, x) -> u``, ``<sys>_plant(pp, x, u) -> dx``,
``<sys>_storage(pp, pc, x) -> V``, ``<sys>_event(pp, x) -> g`` and ``<sys>_switch(pp, x_array)``
only route
numbers between tuples and the formulas of :mod:`lasalle.plants` and
:mod:`lasalle.controllers`; no physics is written here.  States, inputs and parameters are
tuples (values, not arrays), so the compiled inner loop does no reference counting.  The
kernel receives these functions as arguments, so each system is compiled on its own.

Events: a system whose state representation must change during a run (MRP shadow sets)
defines ``g = <sys>_event(pp, x)``, positive inside the preferred set; the kernel ends a step
where ``g`` crosses zero and applies ``<sys>_switch`` there, so a control law that uses the
representation switches at the crossing, not at the end of an arbitrary step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._formula import INLINE_OPTIONS
from ..controllers import backstepping as bs
from ..controllers import passivity as ps
from ..kinematics import attitude as att
from ..plants import rigid_body as rb
from ..plants import scalar_arm as sa
from ..plants import two_link as tl

#: Glue is inlined into the kernel at Numba-IR level, so no call boundary is left in the loop.
glue = njit(**INLINE_OPTIONS)

TWO_LINK, SCALAR_ARM, RIGID_BODY = 0, 1, 2


@glue
def no_event(pp, x):
    """States of this system have a single representation: never an event."""
    return 1.0


@glue
def no_switch(pp, x):
    """Nothing to switch."""
    return None


# --- two-link arm under PassivityArm ----------------------------------------------------------
@glue
def two_link_control(pp, pc, x):
    """``u`` of :class:`PassivityArm`."""
    return ps.arm_control(pp, pc, x[0], x[1], x[2], x[3])


@glue
def two_link_plant(pp, x, u):
    """``f(x, u)`` of :class:`TwoLinkArm`."""
    a1, a2 = tl.acceleration(pp, x[0], x[1], x[2], x[3], u[0], u[1])
    return (x[2], x[3], a1, a2)


@glue
def two_link_storage(pp, pc, x):
    """``V`` of :class:`PassivityArm`."""
    return ps.arm_storage(pp, pc, x[0], x[1], x[2], x[3])


# --- scalar arm under BacksteppingScalarArm ---------------------------------------------------
@glue
def scalar_arm_control(pp, pc, x):
    """``(tau,)`` of :class:`BacksteppingScalarArm`."""
    return (bs.backstepping_control(pp, pc, x[0], x[1], x[2]),)


@glue
def scalar_arm_plant(pp, x, u):
    """``f(x, tau)`` of :class:`ScalarArm`."""
    return (x[1], sa.acceleration(pp, x[0], x[1], x[2]), u[0])


@glue
def scalar_arm_storage(pp, pc, x):
    """``V1`` of :class:`BacksteppingScalarArm`."""
    return bs.backstepping_lyapunov(pp, pc, x[0], x[1], x[2])


# --- rigid body under PassivityAttitude -------------------------------------------------------
@glue
def rigid_body_control(pp, pc, x):
    """``u`` of :class:`PassivityAttitude`."""
    return ps.attitude_control(pp, pc, x[0], x[1], x[2], x[3], x[4], x[5])


@glue
def rigid_body_plant(pp, x, u):
    """``f(x, u)`` of :class:`RigidBody`."""
    r1, r2, r3 = att.rho_dot(int(pp[rb.KIN]), x[0], x[1], x[2], x[3], x[4], x[5])
    w1, w2, w3 = rb.omega_dot(pp, x[3], x[4], x[5], u[0], u[1], u[2])
    return (r1, r2, r3, w1, w2, w3)


@glue
def rigid_body_storage(pp, pc, x):
    """``U`` of :class:`PassivityAttitude`."""
    return ps.attitude_storage(pp, pc, x[0], x[1], x[2], x[3], x[4], x[5])


@glue
def rigid_body_event(pp, x):
    """``1 - |s|^2`` for MRP with shadow switching (switch where it becomes negative), else 1."""
    if pp[rb.SHADOW] == 1.0:
        return 1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    return 1.0


@glue
def rigid_body_switch(pp, x):
    """The MRP shadow set, in place: ``s -> -s / |s|^2`` (the same attitude)."""
    s2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
    x[0] = -x[0] / s2
    x[1] = -x[1] / s2
    x[2] = -x[2] / s2


# --- every plant under ZeroInput (u = 0, V = the plant's energy) ------------------------------
TWO_LINK_FREE, SCALAR_ARM_FREE, RIGID_BODY_FREE = 3, 4, 5


@glue
def zero_two(pp, pc, x):
    """``u = 0`` for two inputs."""
    return (0.0, 0.0)


@glue
def zero_one(pp, pc, x):
    """``u = 0`` for one input."""
    return (0.0,)


@glue
def zero_three(pp, pc, x):
    """``u = 0`` for three inputs."""
    return (0.0, 0.0, 0.0)


@glue
def two_link_energy(pp, pc, x):
    """Total mechanical energy of :class:`TwoLinkArm`."""
    return tl.total_energy(pp, x[0], x[1], x[2], x[3])


@glue
def scalar_arm_energy(pp, pc, x):
    """Kinetic energy of :class:`ScalarArm`."""
    return sa.kinetic_energy(pp, x[0], x[1])


@glue
def rigid_body_energy(pp, pc, x):
    """Rotational kinetic energy of :class:`RigidBody`."""
    return rb.kinetic_energy(pp, x[3], x[4], x[5])


# --- supply rates nu^T y for the passivity monitor (NaN: the design makes no passivity claim) --
@glue
def two_link_supply(pp, pc, x, u):
    """``nu^T dq`` of :class:`PassivityArm`'s modified dynamics."""
    return ps.arm_supply(pp, pc, x[0], x[1], x[2], x[3], u[0], u[1])


@glue
def rigid_body_supply(pp, pc, x, u):
    """``nu^T omega`` of :class:`PassivityAttitude`."""
    return ps.attitude_supply(pp, pc, x[0], x[1], x[2], x[3], x[4], x[5], u[0], u[1], u[2])


@glue
def no_supply(pp, pc, x, u):
    """No passivity claim to monitor."""
    return np.nan


@glue
def two_link_free_supply(pp, pc, x, u):
    """``u^T dq``: the arm's energy obeys ``E_dot = u^T dq - dq^T D dq``."""
    return u[0] * x[2] + u[1] * x[3]


@glue
def scalar_arm_free_supply(pp, pc, x, u):
    """``xi dq``: the scalar arm's kinetic energy obeys ``E_dot = xi dq``."""
    return x[2] * x[1]


@glue
def rigid_body_free_supply(pp, pc, x, u):
    """``u^T omega``: the rotational energy obeys ``E_dot = u^T omega``."""
    return u[0] * x[3] + u[1] * x[4] + u[2] * x[5]
