r"""Rigid-body rotation (the course report, section III) and its passivity-based attitude law.

.. math:: \dot\rho = H(\rho)\,\omega, \qquad J\dot\omega = -\omega\times J\omega + u

State ``x = [rho1, rho2, rho3, omega1, omega2, omega3]`` (attitude parameters [-], body rate
[rad/s]); input ``u`` the body torque [N m].  ``H`` is that of the chosen parameter set
(:mod:`lasalle.kinematics`); the default is the report's equation as printed.  With MRP and
shadow switching the state changes representation during a run: the kernel switches to the
shadow set ``-s/|s|^2`` where ``|s|`` crosses 1 (the ``event`` and ``switch`` formulas).

The law: ``u = -k2 tanh(omega) - H(rho)^T grad W``, ``W = k1 ln(1 + rho^T rho)``, with the
storage ``U = 1/2 omega^T J omega + W``; ``U_dot = -k2 omega^T tanh(omega)`` for every set when
the plant's own ``H`` is used (``AttitudeLaw.DERIVED``); the report's closed form
``-k2 tanh(omega) - 2 k1 rho`` (``AttitudeLaw.REPORT_CLOSED_FORM``) is right for its own set only.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..declare import Controller, Input, Param, Plant, State
from ..kinematics.attitude import KINEMATICS, attitude_code, h_transpose_times, rho_dot

#: Inertia matrix of the course report [kg m^2].
REPORT_J = ((20.85, 1.2, 0.9), (1.2, 17.85, 1.4), (0.9, 1.4, 15.85))

#: Largest condition number of J accepted (a body whose inertia spans more than this many
#: orders of magnitude is not integrated meaningfully in double precision).
MAX_CONDITION = 1e8


def omega_dot(p, w1, w2, w3, u1, u2, u3):
    """``J^-1 (u - omega x J omega)`` component-wise [rad/s^2]."""
    J, Ji = p.J, p.Jinv
    h1 = J[0][0] * w1 + J[0][1] * w2 + J[0][2] * w3
    h2 = J[1][0] * w1 + J[1][1] * w2 + J[1][2] * w3
    h3 = J[2][0] * w1 + J[2][1] * w2 + J[2][2] * w3
    r1 = u1 - (w2 * h3 - w3 * h2)
    r2 = u2 - (w3 * h1 - w1 * h3)
    r3 = u3 - (w1 * h2 - w2 * h1)
    return (
        Ji[0][0] * r1 + Ji[0][1] * r2 + Ji[0][2] * r3,
        Ji[1][0] * r1 + Ji[1][1] * r2 + Ji[1][2] * r3,
        Ji[2][0] * r1 + Ji[2][1] * r2 + Ji[2][2] * r3,
    )


def kinetic_energy(p, w1, w2, w3):
    """``1/2 omega^T J omega`` [J]."""
    J = p.J
    h1 = J[0][0] * w1 + J[0][1] * w2 + J[0][2] * w3
    h2 = J[1][0] * w1 + J[1][1] * w2 + J[1][2] * w3
    h3 = J[2][0] * w1 + J[2][1] * w2 + J[2][2] * w3
    return 0.5 * (w1 * h1 + w2 * h2 + w3 * h3)


def _energy(p, x):
    """Rotational kinetic energy of the state [J]."""
    return kinetic_energy(p, x[3], x[4], x[5])


class RigidBody(Plant):
    """A rigid body with inertia ``J`` and a chosen attitude parameter set.

    Parameters
    ----------
    J : (3, 3) array
        Inertia matrix about the centre of mass, body axes [kg m^2]; symmetric positive
        definite, condition number at most :data:`MAX_CONDITION`.  Default: the report's matrix.
    kinematics : AttitudeParameters
        :class:`~lasalle.kinematics.ReportRodrigues` (default, the report's equation),
        :class:`~lasalle.kinematics.Gibbs` or :class:`~lasalle.kinematics.MRP`.

    Raises
    ------
    ParameterError
        If ``J`` is not symmetric positive definite or is ill-conditioned, or ``kinematics``
        is not a parameter set.
    """

    states = (
        State("rho1", "-", range=(-1.0, 1.0), step=0.005, label="$\\rho_1$", doc="attitude parameter 1"),
        State("rho2", "-", range=(-1.0, 1.0), step=0.005, label="$\\rho_2$", doc="attitude parameter 2"),
        State("rho3", "-", range=(-1.0, 1.0), step=0.005, label="$\\rho_3$", doc="attitude parameter 3"),
        State("omega1", "rad/s", range=(-1.0, 1.0), step=0.001, label="$\\omega_1$", doc="body rate 1"),
        State("omega2", "rad/s", range=(-1.0, 1.0), step=0.001, label="$\\omega_2$", doc="body rate 2"),
        State("omega3", "rad/s", range=(-1.0, 1.0), step=0.001, label="$\\omega_3$", doc="body rate 3"),
    )
    inputs = (Input("u1", "N m", label="$u_1$"), Input("u2", "N m", label="$u_2$"), Input("u3", "N m", label="$u_3$"))
    groups = {"rho": ("rho1", "rho2", "rho3"), "omega": ("omega1", "omega2", "omega3")}

    J = Param(REPORT_J, "kg m^2", shape=(3, 3), spd=True, soft=(-5.0, 40.0), step=0.05,
              label="J (row by row)", doc="inertia J, 9 numbers row by row")
    kinematics = Param(KINEMATICS["report"](), choices=KINEMATICS, encode=attitude_code,
                       expects="an attitude parameter set (ReportRodrigues(), Gibbs() or MRP())",
                       label="attitude parameters", doc="attitude parameter set")

    def check(self) -> None:
        """``J`` well conditioned: ``cond(J) <= MAX_CONDITION``."""
        from ..errors import ParameterError

        cond = float(np.linalg.cond(self.J))
        if not cond <= MAX_CONDITION:
            raise ParameterError(
                f"J must be well conditioned (condition number <= {MAX_CONDITION:g}); its condition number is "
                f"{cond:.3g} (eigenvalues {np.round(np.linalg.eigvalsh(self.J), 6).tolist()})",
                owner="RigidBody", fields=("J",),
            )

    panel_labels = {"omega1": "body rate $\\omega$", "u1": "torque u"}

    def describe(self) -> str:
        """``Rigid body (report kinematics)``."""
        return f"Rigid body ({self.kinematics.name} kinematics)"

    def panel_label(self, unit: str, names: tuple[str, ...]) -> str:
        """The attitude panel names the parameter set (``attitude $\\sigma$ (mrp)``)."""
        if "rho1" in names:
            sym = {"report": "\\rho", "gibbs": "g", "mrp": "\\sigma"}.get(self.kinematics.name, "\\rho")
            return f"attitude ${sym}$ ({self.kinematics.name})"
        return super().panel_label(unit, names)

    @staticmethod
    def derived(p):
        """``J^-1`` by cofactors (exact on exact numbers), computed once per parameter set."""
        (a, b, c), (d, e, f), (g, h, i) = p.J
        A = e * i - f * h
        B = f * g - d * i
        C = d * h - e * g
        D = c * h - b * i
        E = a * i - c * g
        G = b * f - c * e
        H = c * d - a * f
        Fm = b * g - a * h
        I3 = a * e - b * d
        det = a * A + b * B + c * C
        return {"Jinv": ((A / det, D / det, G / det), (B / det, E / det, H / det), (C / det, Fm / det, I3 / det))}

    @staticmethod
    def f(p, x, u):
        r1, r2, r3, w1, w2, w3 = x
        d1, d2, d3 = rho_dot(p.kinematics.code, r1, r2, r3, w1, w2, w3)
        a1, a2, a3 = omega_dot(p, w1, w2, w3, u[0], u[1], u[2])
        return d1, d2, d3, a1, a2, a3

    @staticmethod
    def supply(p, x, u):
        """``u^T omega``: the rotational energy obeys ``E_dot = u^T omega``."""
        return u[0] * x[3] + u[1] * x[4] + u[2] * x[5]

    @staticmethod
    def event(p, x):
        """``1 - |s|^2`` for MRP with shadow switching (switch where it becomes negative), else 1."""
        if p.kinematics.shadow == 1.0:
            return 1.0 - (x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        return 1.0

    @staticmethod
    def switch(p, x):
        """The MRP shadow set ``s -> -s / |s|^2`` (the same attitude)."""
        s2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2]
        return -x[0] / s2, -x[1] / s2, -x[2] / s2, x[3], x[4], x[5]

    __formula_members__ = {"energy": _energy}

    def drawing(self, x: ArrayLike) -> dict[str, object]:
        """The page's animation: the body frame, ``{"R"}`` with the body-to-inertial rotation
        matrices ``(..., 3, 3)`` of the parameter set (NaN where the state is not finite), which
        the page draws as three axes."""
        rho = np.asarray(x, dtype=np.float64)[..., :3]
        ok = np.all(np.isfinite(rho), axis=-1)
        R = np.full((*rho.shape[:-1], 3, 3), np.nan)
        R[ok] = self.kinematics.to_rotation_matrix(rho[ok])
        return {"R": R}

    def H(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Kinematic matrix of the parameter set: ``(..., 3) -> (..., 3, 3)``."""
        return self.kinematics.H(rho)

    def rotation_matrix(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Body-to-inertial rotation matrix: ``(..., 3) -> (..., 3, 3)``."""
        return self.kinematics.to_rotation_matrix(rho)

    def energy(self, omega: ArrayLike) -> NDArray[np.float64]:
        """Rotational kinetic energy ``1/2 omega^T J omega``: ``(..., 3) -> (...)`` [J]."""
        w = np.asarray(omega, dtype=np.float64)
        return np.asarray(kinetic_energy(self.values(), w[..., 0], w[..., 1], w[..., 2]))




class AttitudeLaw(enum.StrEnum):
    """Which attitude feedback ``PassivityAttitude`` applies."""

    #: ``u = -k2 tanh(omega) - H(rho)^T grad W``, with the plant's own ``H``: right for every set.
    DERIVED = "derived"
    #: The report's closed form ``u = -k2 tanh(omega) - 2 k1 rho``, applied unchanged to any set.
    REPORT_CLOSED_FORM = "report-closed-form"


#: The codes formulas compare ``c.law`` with (positions in :class:`AttitudeLaw`).
DERIVED_LAW, CLOSED_FORM_LAW = 0, 1


def attitude_feedforward(p, c, r1, r2, r3):
    """The passivating term ``H(rho)^T grad W`` of the chosen law [N m]."""
    s2 = r1 * r1 + r2 * r2 + r3 * r3
    if c.law == CLOSED_FORM_LAW:
        return 2.0 * c.k1 * r1, 2.0 * c.k1 * r2, 2.0 * c.k1 * r3
    gw = 2.0 * c.k1 / (1.0 + s2)
    return h_transpose_times(p.kinematics.code, r1, r2, r3, gw * r1, gw * r2, gw * r3)


class PassivityAttitude(Controller):
    """Passivity-based attitude regulator for :class:`RigidBody`.

    Parameters
    ----------
    k1 : float
        Weight of ``W = k1 ln(1 + rho^T rho)`` [N m], > 0.
    k2 : float
        Rate-damping gain on ``tanh(omega)`` [N m], > 0.
    law : AttitudeLaw
        ``DERIVED`` (default) uses the plant's ``H``, so ``U_dot = -k2 omega^T tanh(omega)``
        for every parameter set; ``REPORT_CLOSED_FORM`` applies ``-2 k1 rho`` whatever the set.

    Raises
    ------
    ParameterError
        If a gain is not a finite number > 0 or ``law`` is not an :class:`AttitudeLaw`.
    """

    plant = RigidBody
    name = "rigid-body"
    x0 = (-0.02, 0.0, 0.045, 0.004, -0.007, 0.017)  # rho(0), omega(0) of the report (III.C)
    t_final = 40.0  # the accurate default run settles to 2 % in about 20 s
    set_points = {"rho1": 0.0, "rho2": 0.0, "rho3": 0.0}
    damping = ("k2",)
    output = ("omega1", "omega2", "omega3")
    storage_unit = "J"
    storage_label = "storage U"

    k1 = Param(1.0, "N m", gt=0, soft=(0.05, 20.0), step=0.05, doc="weight of W = k1 ln(1 + rho^T rho)")
    k2 = Param(12.0, "N m", gt=0, soft=(0.1, 50.0), step=0.1, doc="rate-damping gain on tanh(omega)")
    law = Param(AttitudeLaw.DERIVED, choices=AttitudeLaw, option="attitude_law", label="attitude law",
                doc="feedback law")

    def describe(self) -> str:
        """The law in words: ``passivity law 'derived'``."""
        return f"passivity law '{self.law.value}'"

    @staticmethod
    def control(p, c, x):
        """``u = -k2 tanh(omega) - H^T grad W`` [N m]."""
        r1, r2, r3, w1, w2, w3 = x
        f1, f2, f3 = attitude_feedforward(p, c, r1, r2, r3)
        k2 = c.k2
        return -k2 * np.tanh(w1) - f1, -k2 * np.tanh(w2) - f2, -k2 * np.tanh(w3) - f3

    @staticmethod
    def storage(p, c, x):
        """``U = 1/2 omega^T J omega + k1 ln(1 + rho^T rho)`` [J]."""
        r1, r2, r3, w1, w2, w3 = x
        return kinetic_energy(p, w1, w2, w3) + c.k1 * np.log1p(r1 * r1 + r2 * r2 + r3 * r3)

    @staticmethod
    def supply(p, c, x, u):
        """Supply rate ``nu^T omega`` with ``nu = u + H^T grad W`` [W]; ``U_dot`` equals it for any ``u``."""
        r1, r2, r3, w1, w2, w3 = x
        gw = 2.0 * c.k1 / (1.0 + r1 * r1 + r2 * r2 + r3 * r3)
        h1, h2, h3 = h_transpose_times(p.kinematics.code, r1, r2, r3, gw * r1, gw * r2, gw * r3)
        return w1 * (u[0] + h1) + w2 * (u[1] + h2) + w3 * (u[2] + h3)
