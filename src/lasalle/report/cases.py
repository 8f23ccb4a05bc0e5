"""The default cases of the course report: initial conditions, horizons and the accurate solver.

Values marked *report* are printed in the course report; the others are where the report is
silent and the issue fixes a default (see ``docs/``).
"""

from __future__ import annotations

from types import MappingProxyType

from ..sim import Dopri5

#: Two-link arm: q(0) [rad] (report, section I.C) and dq(0) [rad/s] (at rest: report is silent).
TWO_LINK_Q0 = (1.0, 2.0)
TWO_LINK_DQ0 = (0.0, 0.0)

#: Scalar arm: q(0) = 1 rad (report, section II.C); dq(0) = 0 [rad/s] and xi(0) = 0 [N m].
SCALAR_ARM_Q0 = 1.0
SCALAR_ARM_DQ0 = 0.0
SCALAR_ARM_XI0 = 0.0

#: Rigid body: rho(0) [-] and omega(0) [rad/s] (report, section III.C).
RIGID_BODY_RHO0 = (-0.02, 0.0, 0.045)
RIGID_BODY_OMEGA0 = (0.004, -0.007, 0.017)

#: Simulated horizon per system [s]: long enough for the accurate default run to settle to
#: 2 % (two-link about 13 s, scalar arm under the Lyapunov law about 6.5 s, rigid body about
#: 20 s); the scalar arm gets 60 s so that the report's much slower law shows its trend too.
T_FINAL = MappingProxyType({"two-link": 30.0, "scalar-arm": 60.0, "rigid-body": 40.0})

#: The integrator of the default report: tight enough that the figures show the control law,
#: not the integration error.
REPORT_SOLVER = Dopri5(rtol=1e-9, atol=1e-12)
