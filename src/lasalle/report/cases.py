"""The default cases of the course report: initial conditions, horizons and the accurate solver.

The initial states and horizons are the systems' own declared defaults (``x0`` and ``t_final``
of each controller in :mod:`lasalle.systems`), named here as the report's figures use them.
Values marked *report* are printed in the course report; the others are where the report is
silent and lasalle fixes a default (see ``docs/``).
"""

from __future__ import annotations

from types import MappingProxyType

from ..sim import Dopri5
from ..systems.rigid_body import PassivityAttitude
from ..systems.scalar_arm import BacksteppingScalarArm
from ..systems.two_link import PassivityArm

#: Two-link arm: q(0) [rad] (report, section I.C) and dq(0) [rad/s] (at rest: report is silent).
TWO_LINK_Q0 = PassivityArm.x0[:2]
TWO_LINK_DQ0 = PassivityArm.x0[2:]

#: Scalar arm: q(0) = 1 rad (report, section II.C); dq(0) = 0 [rad/s] and xi(0) = 0 [N m].
SCALAR_ARM_Q0, SCALAR_ARM_DQ0, SCALAR_ARM_XI0 = BacksteppingScalarArm.x0

#: Rigid body: rho(0) [-] and omega(0) [rad/s] (report, section III.C).
RIGID_BODY_RHO0 = PassivityAttitude.x0[:3]
RIGID_BODY_OMEGA0 = PassivityAttitude.x0[3:]

#: Simulated horizon per system [s]: long enough for the accurate default run to settle to
#: 2 % (two-link about 13 s, scalar arm under the Lyapunov law about 6.5 s, rigid body about
#: 20 s); the scalar arm gets 60 s so that the report's much slower law shows its trend too.
T_FINAL = MappingProxyType({c.name: c.t_final for c in (PassivityArm, BacksteppingScalarArm, PassivityAttitude)})

#: The integrator of the default report: tight enough that the figures show the control law,
#: not the integration error.
REPORT_SOLVER = Dopri5(rtol=1e-9, atol=1e-12)
