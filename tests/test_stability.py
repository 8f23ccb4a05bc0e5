"""The complete certificate (issue 13): each premise proven and refuted on small declared systems,
the conclusion and its argument, and the built-in designs' expected conclusions.

Oracles used here (closed forms, by hand):

* x' = -x + x^3, V = x^2/2: V_dot = -x^2 (1 - x^2) <= 0 exactly for |x| <= 1, > 0 for |x| > 1;
  the largest level set inside |x| <= 1.5 with V_dot <= 0 is V < 1/2 (|x| < 1);
* x1' = x2, x2' = -x2 - x1 + x1^3 with V = x2^2/2 + x1^2/2 - x1^4/4: V_dot = -x2^2 <= 0 and
  E = {x2 = 0} holds the equilibria x1 = +-1 besides 0 (an invariant set: LaSalle's step fails);
* x' = -x, V = -x^2/2: V(1) = -1/2 < 0 (a sign error: V is not positive definite);
* a V that ignores a state, V = x1^2/2 for (x1, x2): V = 0 at (0, 1) != x* (semidefinite).
"""

from __future__ import annotations

import numpy as np
import pytest

import lasalle as L
from lasalle import Controller, Input, Param, Plant, State
from lasalle.verify import Verdict


class Cubic(Plant):
    """x' = -x + x^3 + u."""

    states = (State("x", "-", range=(-1.5, 1.5)),)
    inputs = (Input("u", "-"),)

    @staticmethod
    def f(p, x, u):
        return -x[0] + x[0] ** 3 + u[0]


class CubicOpen(Controller):
    """u = 0, V = x^2/2."""

    plant = Cubic
    set_points = {"x": 0.0}

    @staticmethod
    def control(p, c, x):
        return (0.0,)

    @staticmethod
    def storage(p, c, x):
        return 0.5 * x[0] ** 2


class Duffing(Plant):
    """x1' = x2, x2' = -x2 - x1 + x1^3 + u: equilibria at x1 = 0, +-1."""

    states = (State("x1", "-", range=(-2.0, 2.0)), State("x2", "-", range=(-2.0, 2.0)))
    inputs = (Input("u", "-"),)

    @staticmethod
    def f(p, x, u):
        x1, x2 = x
        return x2, -x2 - x1 + x1 ** 3 + u[0]


class DuffingEnergy(Controller):
    """u = 0 and the energy V = x2^2/2 + x1^2/2 - x1^4/4 (V_dot = -x2^2)."""

    plant = Duffing
    set_points = {"x1": 0.0, "x2": 0.0}

    @staticmethod
    def control(p, c, x):
        return (0.0,)

    @staticmethod
    def storage(p, c, x):
        x1, x2 = x
        return 0.5 * x2 * x2 + 0.5 * x1 * x1 - 0.25 * x1 ** 4


class Decay(Plant):
    """x' = -k x + u."""

    states = (State("x", "-", range=(-2.0, 2.0)),)
    inputs = (Input("u", "-"),)
    k = Param(1.0, gt=0)

    @staticmethod
    def f(p, x, u):
        return -p.k * x[0] + u[0]


class SignError(Controller):
    """u = 0 with V = -x^2/2: a sign error."""

    plant = Decay
    set_points = {"x": 0.0}

    @staticmethod
    def control(p, c, x):
        return (0.0,)

    @staticmethod
    def storage(p, c, x):
        return -0.5 * x[0] ** 2


class Pair(Plant):
    """x1' = -x1, x2' = -x2 + u."""

    states = (State("x1", "-", range=(-1.0, 1.0)), State("x2", "-", range=(-1.0, 1.0)))
    inputs = (Input("u", "-"),)

    @staticmethod
    def f(p, x, u):
        return -x[0], -x[1] + u[0]


class Semidefinite(Controller):
    """u = 0 with V = x1^2/2, which ignores x2."""

    plant = Pair
    set_points = {"x1": 0.0, "x2": 0.0}

    @staticmethod
    def control(p, c, x):
        return (0.0,)

    @staticmethod
    def storage(p, c, x):
        return 0.5 * x[0] ** 2


class Strict(Controller):
    """u = -x2 with V = (x1^2 + x2^2)/2: V_dot = -x1^2 - 2 x2^2 < 0 away from 0 (no LaSalle step)."""

    plant = Pair
    set_points = {"x1": 0.0, "x2": 0.0}
    kd = Param(1.0, gt=0)

    @staticmethod
    def control(p, c, x):
        return (-c.kd * x[1],)

    @staticmethod
    def storage(p, c, x):
        return 0.5 * (x[0] ** 2 + x[1] ** 2)


def test_cubic_is_proven_on_a_box_inside_the_unit_interval():
    cert = L.verify(Cubic(), CubicOpen(), box={"x": (-0.9, 0.9)})
    assert cert.verdict is Verdict.PROVEN and cert.scope == "box"
    bp = cert.stability.box_proof
    assert bp is not None and bp.status.value == "proven" and bp.boxes >= 1 and bp.depth >= 0 and bp.seconds >= 0
    assert cert.V_positive == "proven" and cert.invariance in ("proven", "not needed")
    # {V <= c} inside |x| <= 0.9: V on the faces is 0.405, V_dot <= 0 there (|x| < 1)
    assert cert.conclusion == "asymptotically stable on {V <= c}"
    c = cert.stability.stability.c
    assert 0.9 * 0.405 < c <= 0.405  # certified to 1e-3 relative below the face value
    assert cert.asymptotically_stable and "{V <= " in cert.argument


def test_cubic_is_refuted_on_a_larger_box_with_a_counterexample_outside_the_unit_interval():
    cert = L.verify(Cubic(), CubicOpen(), box={"x": (-1.5, 1.5)})
    assert cert.verdict is Verdict.REFUTED
    x = cert.counterexample.x[0]
    assert abs(x) > 1.0 and -x**2 + x**4 > 0
    # still a certified region: V < 1/2 is where V_dot <= 0 (|x| < 1)
    assert cert.conclusion == "asymptotically stable on {V <= c}"
    c = cert.stability.stability.c
    assert 0.49 < c <= 0.5


def test_a_second_equilibrium_in_E_refutes_the_invariance_step():
    cert = L.verify(Duffing(), DuffingEnergy())
    assert cert.verdict is Verdict.PROVEN  # V_dot = -x2^2 <= 0 everywhere
    assert cert.invariance == "refuted"
    inv = cert.stability.invariance
    assert inv.invariant is not None and abs(abs(inv.invariant.x[0]) - 1.0) < 1e-9 and abs(inv.invariant.x[1]) < 1e-9
    assert cert.conclusion != "globally asymptotically stable"
    assert not cert.to_json()["invariance"] == "proven"


def test_a_sign_error_in_V_is_refuted():
    cert = L.verify(Decay(), SignError())
    assert cert.V_positive == "refuted"
    cx = cert.to_json()["V_counterexample"]
    assert cx is not None and cx["V"] <= 0 and cx["x"] != [0.0]
    assert cert.conclusion == "not shown" and not cert.asymptotically_stable


def test_a_semidefinite_V_is_not_positive_definite():
    cert = L.verify(Pair(), Semidefinite())
    assert cert.V_positive == "refuted"
    cx = cert.to_json()["V_counterexample"]
    assert cx is not None and abs(cx["x"][0]) < 1e-12 and cx["x"][1] != 0.0  # V = 0 off x*
    assert cert.conclusion == "not shown"


def test_negative_definite_rate_needs_no_invariance_step():
    cert = L.verify(Pair(), Strict())
    assert cert.proven and cert.V_positive == "proven" and cert.V_radially_unbounded == "proven"
    assert cert.conclusion == "globally asymptotically stable"
    # V_dot = -x1^2 - kd x2^2 vanishes only at x*: LaSalle's step is trivially proven (or not needed)
    assert cert.invariance in ("proven", "not needed")


@pytest.fixture(scope="module")
def built_in():
    return {
        "two-link": L.verify(L.TwoLinkArm(), L.PassivityArm()),
        "scalar lyapunov": L.verify(L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov")),
        "scalar report": L.verify(L.ScalarArm(), L.BacksteppingScalarArm(law="report")),
        "attitude mrp": L.verify(L.RigidBody(kinematics=L.MRP()), L.PassivityAttitude()),
    }


def test_the_built_in_designs_conclusions(built_in):
    arm = built_in["two-link"]
    assert arm.conclusion == "globally asymptotically stable" and "LaSalle" in arm.argument
    chain = " => ".join(arm.stability.invariance.chain)
    assert "dq1" in chain and "q1" in chain  # dq = 0 => ddq = 0 => Kp (q - q_ref) = 0 => q = q_ref
    assert arm.V_positive == "proven" and arm.V_radially_unbounded == "proven" and arm.invariance == "proven"
    assert built_in["scalar lyapunov"].conclusion == "globally asymptotically stable"
    rep = built_in["scalar report"]
    assert rep.conclusion == "not shown" and rep.counterexample is not None
    att = built_in["attitude mrp"]
    assert att.conclusion == "globally asymptotically stable" and att.invariance == "proven"


def test_json_has_the_premises_and_the_conclusion(built_in):
    import json

    for cert in built_in.values():
        d = json.loads(json.dumps(cert.to_json()))
        for key in ("scope", "V_positive", "V_counterexample", "V_radially_unbounded", "invariance", "conclusion",
                    "argument"):
            assert key in d
        assert d["conclusion"] in ("globally asymptotically stable", "asymptotically stable on {V <= c}",
                                   "asymptotically stable", "stable", "not shown")
        assert d["V_positive"] in ("proven", "refuted", "unknown")
        assert d["invariance"] in ("proven", "refuted", "unknown", "not needed")


def test_the_certificate_is_sound_along_trajectories(built_in):
    """A globally asymptotically stable design converges from far away: the two-link arm from
    rest at (3, -3) reaches q_ref (the accurate run), as the conclusion says it must."""
    traj = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[3.0, -3.0, 0.0, 0.0]], 60.0)
    assert np.abs(traj.x[0, -1, :2] - np.array([0.4, 0.0])).max() < 1e-3
