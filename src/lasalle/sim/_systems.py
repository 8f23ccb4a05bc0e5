"""Closed-loop glue for the compiled simulator: one integer code per (plant, controller) pair.

These functions only move numbers between the state/input arrays and the formulas of
:mod:`lasalle.plants` and :mod:`lasalle.controllers`; no physics is written here.
"""

from __future__ import annotations

import numpy as np

from .._formula import formula
from ..controllers import backstepping as bs
from ..controllers import passivity as ps
from ..kinematics import attitude as att
from ..plants import rigid_body as rb
from ..plants import scalar_arm as sa
from ..plants import two_link as tl

TWO_LINK, SCALAR_ARM, RIGID_BODY = 0, 1, 2


@formula
def control(sys, pp, pc, x, u):
    """Write the control law's output for state ``x`` into ``u``."""
    if sys == TWO_LINK:
        u[0], u[1] = ps.arm_control(pp, pc, x[0], x[1], x[2], x[3])
    elif sys == SCALAR_ARM:
        u[0] = bs.backstepping_control(pp, pc, x[0], x[1], x[2])
    else:
        u[0], u[1], u[2] = ps.attitude_control(pp, pc, x[0], x[1], x[2], x[3], x[4], x[5])


@formula
def plant(sys, pp, x, u, dx):
    """Write the plant's ``f(x, u)`` into ``dx``."""
    if sys == TWO_LINK:
        dx[0] = x[2]
        dx[1] = x[3]
        dx[2], dx[3] = tl.acceleration(pp, x[0], x[1], x[2], x[3], u[0], u[1])
    elif sys == SCALAR_ARM:
        dx[0] = x[1]
        dx[1] = sa.acceleration(pp, x[0], x[1], x[2])
        dx[2] = u[0]
    else:
        dx[0], dx[1], dx[2] = att.rho_dot(int(pp[rb.KIN]), x[0], x[1], x[2], x[3], x[4], x[5])
        dx[3], dx[4], dx[5] = rb.omega_dot(pp, x[3], x[4], x[5], u[0], u[1], u[2])


@formula
def storage(sys, pp, pc, x):
    """The controller's Lyapunov / storage function at ``x``."""
    if sys == TWO_LINK:
        return ps.arm_storage(pp, pc, x[0], x[1], x[2], x[3])
    if sys == SCALAR_ARM:
        return bs.backstepping_lyapunov(pp, pc, x[0], x[1], x[2])
    return ps.attitude_storage(pp, pc, x[0], x[1], x[2], x[3], x[4], x[5])


@formula
def normalize(sys, pp, x):
    """Map ``x`` to its preferred representative in place; True if it changed.

    Only the MRP set with shadow switching does anything: ``s -> -s / |s|^2`` when ``|s| > 1``.
    """
    if sys == RIGID_BODY and pp[rb.SHADOW] == 1.0:
        s2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        if s2 > 1.0:
            x[0] = -x[0] / s2
            x[1] = -x[1] / s2
            x[2] = -x[2] / s2
            return True
    return False


_ = np  # formulas reference np only through the modules above
