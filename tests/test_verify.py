"""Tests of the symbolic certificates (lasalle.verify).

Oracles used here:

* the closed forms the report's designs are known to give (docs/controllers/*.md and issue 3):
  two-link ``V_dot = -dq^T D dq - k1 dq^T tanh(dq)``; Lyapunov backstepping
  ``V1_dot = -dq^2 - k z^2``, ``z = xi - k0(q, dq)``; the derived attitude law
  ``U_dot = -k2 omega^T tanh(omega)`` under every parameter set; the report's closed form
  ``-k2 omega^T tanh(omega) - (2 - c) k1 omega^T rho`` with ``H^T rho = c (1 + rho^T rho) rho / 2``,
  c = 2 (report), 1 (Gibbs), 1/2 (MRP);
* the report's backstepping law at ``x = (q_r - 1, 0, 2)``: ``V1_dot = (m - 2)/m^2 > 0`` with
  ``m = m(q_r - 1)`` (by hand: there ``e = -1``, ``z = 2 - m``, and the law leaves
  ``V1_dot = -(xi + m e)(xi + e)/m^2`` at ``dq = 0``);
* an independent numerical derivative: ``dV/dt`` along the closed loop by central differences
  of the controllers' NumPy ``V`` along ``plant.dynamics(x, controller.u(x))``;
* for the region estimate, a law whose rate is ``-dq^2 - k z^2 + z^4`` by construction, so the
  largest level set of ``V1 = e^2/2 + dq^2/2 + z^2/2`` with ``V1_dot <= 0`` is ``V1 < k/2``.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lasalle as L
from lasalle.errors import IncompatibleSystemError, ParameterError, ShapeError
from lasalle.systems import scalar_arm as bs
from lasalle.systems import two_link as tl
from lasalle.verify import Box, RegionOptions, Search, Verdict
from lasalle.verify._sym import exact, symbolic
from lasalle.verify.rules import NONNEG, NONPOS, POS, decompose, sign
from lasalle.verify.search import high_precision

#: Small search for the property tests: they check V_dot, not the search.
QUICK = Search(samples=64, starts=2)

#: Relative tolerance of the central-difference derivative (step 1e-5): its error is below
#: 1e-10 * (1 + |V| + |f|^2) at the states drawn here (measured), so 1e-7 leaves a wide margin.
FD_STEP = 1e-5
FD_RTOL = 1e-7


def numeric_V_dot(plant, ctrl, x, control=None):
    """dV/dt along the closed loop by central differences of the NumPy methods; and its scale."""
    x = np.asarray(x, dtype=float)
    if control is None:
        u = ctrl.u(plant, x)
    else:
        cols = tuple(x[..., i] for i in range(plant.n_states))
        out = control(plant.values(), ctrl.values(), cols)
        out = out if isinstance(out, tuple) else (out,)
        u = np.stack(np.broadcast_arrays(*out), axis=-1)
    f = plant.dynamics(x, u)
    d = (ctrl.V(plant, x + FD_STEP * f) - ctrl.V(plant, x - FD_STEP * f)) / (2 * FD_STEP)
    scale = 1.0 + np.abs(ctrl.V(plant, x)) + np.sum(f * f, axis=-1)
    return d, scale


def states_in(box: Box, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return box.lo + (box.hi - box.lo) * rng.random((n, len(box.names)))


def gain(cert, name: str) -> sp.Symbol:
    return next(g for g in cert.gains if str(g) == name)


# ---------------------------------------------------------------------------------------------
# Mutated laws (test-only), written like the controllers' formulas and run through the same
# machinery: one term of each law with its sign flipped.
def arm_damping_flipped(p, c, x):
    q1, q2, dq1, dq2 = x
    g1, g2 = tl.gravity_entries(p, q1, q2)
    e1 = q1 - c.q_ref[0]
    e2 = q2 - c.q_ref[1]
    u1 = g1 - (c.Kp[0][0] * e1 + c.Kp[0][1] * e2) + c.k1 * np.tanh(dq1)
    u2 = g2 - (c.Kp[1][0] * e1 + c.Kp[1][1] * e2) + c.k1 * np.tanh(dq2)
    return u1, u2


def backstepping_z_gain_flipped(p, c, x):
    q, dq, xi = x
    z = xi - bs.virtual_control(p, c, q, dq)
    return bs.backstepping_control(p, c, q, dq, xi) + 2.0 * c.k * z


_attitude_law = L.PassivityAttitude.formula("control")


def attitude_damping_flipped(p, c, x):
    u1, u2, u3 = _attitude_law(p, c, x)
    k2 = c.k2
    return u1 + 2.0 * k2 * np.tanh(x[3]), u2 + 2.0 * k2 * np.tanh(x[4]), u3 + 2.0 * k2 * np.tanh(x[5])


def backstepping_cubic(p, c, x):
    """The Lyapunov law plus z^3: V1_dot = -dq^2 - k z^2 + z^4, negative only for z^2 < k."""
    q, dq, xi = x
    z = xi - bs.virtual_control(p, c, q, dq)
    return bs.backstepping_control(p, c, q, dq, xi) + z * z * z


# ---------------------------------------------------------------------------------------------
# Every design and variant
VARIANTS = {
    "two-link": (L.TwoLinkArm(), L.PassivityArm(), Verdict.PROVEN),
    "two-link, D coupled": (L.TwoLinkArm(D=[[2.0, 1.0], [1.0, 2.0]]), L.PassivityArm(), Verdict.PROVEN),
    "backstepping report": (L.ScalarArm(), L.BacksteppingScalarArm(law="report"), Verdict.REFUTED),
    "backstepping lyapunov": (L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov"), Verdict.PROVEN),
}
for _kin in (L.ReportRodrigues(), L.Gibbs(), L.MRP()):
    VARIANTS[f"attitude derived, {_kin.name}"] = (L.RigidBody(kinematics=_kin), L.PassivityAttitude(), Verdict.PROVEN)
    VARIANTS[f"attitude closed form, {_kin.name}"] = (
        L.RigidBody(kinematics=_kin),
        L.PassivityAttitude(law=L.AttitudeLaw.REPORT_CLOSED_FORM),
        Verdict.PROVEN if _kin.name == "report" else Verdict.REFUTED,
    )


@pytest.fixture(scope="module")
def certificates():
    """One certificate per variant, computed once for this module (not cached globally)."""
    return {name: L.verify(p, c) for name, (p, c, _) in VARIANTS.items()}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_every_variant_gets_its_known_verdict(certificates, name):
    plant, ctrl, expected = VARIANTS[name]
    cert = certificates[name]
    assert cert.verdict is expected
    if expected is Verdict.PROVEN:
        assert cert.counterexample is None and cert.region is None
        assert cert.terms and all(t.holds for t in cert.terms)
        x = states_in(cert.box, 400, 1)
        d, scale = numeric_V_dot(plant, ctrl, x)
        assert np.all(d <= FD_RTOL * scale)
    else:
        cx = cert.counterexample
        assert cx is not None and cert.box.contains(cx.x)
        assert cx.V_dot > 0 and sp.Float(cx.V_dot_digits) > 0
        d, scale = numeric_V_dot(plant, ctrl, np.array([cx.x]))
        assert d[0] > FD_RTOL * scale[0]
        assert not all(t.holds for t in cert.terms)


def test_two_link_rate_is_minus_damping_minus_k1_dq_tanh_dq(certificates):
    for name, D in (("two-link", np.zeros((2, 2))), ("two-link, D coupled", np.array([[2.0, 1.0], [1.0, 2.0]]))):
        cert = certificates[name]
        q1, q2, dq1, dq2 = cert.states
        k1 = gain(cert, "k1")
        dq = sp.Matrix([dq1, dq2])
        expected = -(dq.T * sp.Matrix(D.astype(int)) * dq)[0] - k1 * (dq1 * sp.tanh(dq1) + dq2 * sp.tanh(dq2))
        assert sp.simplify(cert.V_dot - expected) == 0
        skew = cert.evidence_named("skew-symmetry")
        assert skew is not None and skew.holds
        N = skew.expr
        assert sp.simplify(N + N.T) == sp.zeros(2, 2)
    rules = [t.rule for t in certificates["two-link, D coupled"].terms]
    assert any("quadratic form" in r and "[[2, 1], [1, 2]]" in r for r in rules)


def test_lyapunov_backstepping_rate_is_minus_dq2_minus_k_z2(certificates):
    plant, ctrl, _ = VARIANTS["backstepping lyapunov"]
    cert = certificates["backstepping lyapunov"]
    coords = cert.evidence_named("coordinates")
    assert coords is not None and coords.holds and "-dq**2 - k*z**2" in coords.statement
    x = states_in(cert.box, 200, 2)
    z = x[:, 2] - ctrl.k0(plant, x)
    np.testing.assert_allclose(cert.V_dot_at(x), -x[:, 1] ** 2 - ctrl.k * z**2, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("kin, factor", [("report", 0), ("gibbs", 1), ("mrp", sp.Rational(3, 2))])
def test_attitude_rates_for_each_parameter_set(certificates, kin, factor):
    derived = certificates[f"attitude derived, {kin}"]
    r1, r2, r3, w1, w2, w3 = derived.states
    k1, k2 = gain(derived, "k1"), gain(derived, "k2")
    damping = -k2 * (w1 * sp.tanh(w1) + w2 * sp.tanh(w2) + w3 * sp.tanh(w3))
    assert sp.simplify(derived.V_dot - damping) == 0
    closed = certificates[f"attitude closed form, {kin}"]
    assert sp.simplify(closed.V_dot - (damping - factor * k1 * (w1 * r1 + w2 * r2 + w3 * r3))) == 0


def test_report_backstepping_known_counterexample(certificates):
    plant, ctrl, _ = VARIANTS["backstepping report"]
    cert = certificates["backstepping report"]
    x = (ctrl.q_ref - 1.0, 0.0, 2.0)
    m = float(plant.mass(x[0]))
    assert m > 2
    assert float(cert.V_dot_at(np.array(x))) == pytest.approx((m - 2) / m**2, rel=1e-12)
    hp = high_precision(cert.numeric(cert.V_dot), cert.states, x, 50)
    qr = exact(ctrl.q_ref)
    m_exact = exact(plant.p1) + 2 * exact(plant.p3) * sp.cos(qr - 1)
    assert abs(hp - sp.N((m_exact - 2) / m_exact**2, 50)) < sp.Float(10) ** -45
    d, _ = numeric_V_dot(plant, ctrl, np.array([x]))
    assert d[0] == pytest.approx((m - 2) / m**2, rel=1e-6)


def test_refuted_report_designs_certify_no_level_set(certificates):
    for name in ("backstepping report", "attitude closed form, gibbs", "attitude closed form, mrp"):
        plant, ctrl, _ = VARIANTS[name]
        cert = certificates[name]
        local = cert.evidence_named("local")
        assert local is not None and not local.holds and "positive eigenvalue" in local.statement
        assert cert.region is not None and cert.region.c == 0.0
        d, _ = numeric_V_dot(plant, ctrl, np.array([cert.region.witness]))
        assert d[0] > 0
        V = ctrl.V(plant, np.array(cert.region.witness))
        assert V < 0.05  # the witness lies close to the equilibrium


def test_passivity_of_the_modified_dynamics(certificates):
    assert certificates["two-link"].evidence_named("passivity").holds
    assert "lossless" in certificates["two-link"].evidence_named("passivity").statement
    coupled = certificates["two-link, D coupled"].evidence_named("passivity")
    assert coupled.holds and "<= integral" in coupled.statement
    dq1, dq2 = certificates["two-link, D coupled"].states[2:]
    assert sp.expand(coupled.expr + 2 * dq1**2 + 2 * dq1 * dq2 + 2 * dq2**2) == 0
    for kin in ("report", "gibbs", "mrp"):
        assert certificates[f"attitude derived, {kin}"].evidence_named("passivity").holds
    assert certificates["attitude closed form, report"].evidence_named("passivity").holds
    assert not certificates["attitude closed form, gibbs"].evidence_named("passivity").holds
    assert certificates["backstepping lyapunov"].evidence_named("passivity") is None


def test_json_form(certificates):
    for name, cert in certificates.items():
        d = json.loads(json.dumps(cert.to_json()))
        assert d["verdict"] in ("proven", "refuted", "unknown")
        assert isinstance(d["V"], str) and isinstance(d["V_dot"], str)
        assert isinstance(d["terms"], list) and all(isinstance(t, str) for t in d["terms"])
        plant = VARIANTS[name][0]
        assert list(d["box"]) == list(plant.state_names)
        assert all(len(b) == 2 and b[0] < b[1] for b in d["box"].values())
        if d["counterexample"] is None:
            assert d["verdict"] != "refuted"
        else:
            assert len(d["counterexample"]["x"]) == plant.n_states
            assert isinstance(d["counterexample"]["V_dot"], float) and d["counterexample"]["V_dot"] > 0


# ---------------------------------------------------------------------------------------------
# Property tests over random parameters and states
def num(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Parameters with three decimals: physical values, and small exact rationals for SymPy."""
    return st.floats(lo, hi).map(lambda v: round(v, 3)).filter(lambda v: lo <= v <= hi)


@st.composite
def two_link_pairs(draw):
    pos = num(0.2, 3.0)
    a, b, c = draw(num(0.0, 2.0)), draw(num(-1.0, 1.0)), draw(num(0.0, 2.0))
    D = np.array([[a + abs(b), b], [b, c + abs(b)]])  # diagonally dominant: PSD
    plant = L.TwoLinkArm(m1=draw(pos), m2=draw(pos), l1=draw(pos), l2=draw(pos), g=draw(num(0, 10)), D=D)
    k11, k22 = draw(num(0.5, 20.0)), draw(num(0.5, 20.0))
    ctrl = L.PassivityArm(Kp=np.diag([k11, k22]), k1=draw(num(0.1, 5.0)),
                          q_ref=(draw(num(-1, 1)), draw(num(-1, 1))))
    return plant, ctrl


@st.composite
def scalar_arm_pairs(draw):
    p1 = draw(num(1.0, 5.0))
    plant = L.ScalarArm(p1=p1, p3=round(draw(num(-0.45, 0.45)) * p1, 3))
    ctrl = L.BacksteppingScalarArm(law=draw(st.sampled_from(list(L.BacksteppingLaw))),
                                   k=draw(num(0.1, 5.0)), q_ref=draw(num(-1, 1)))
    return plant, ctrl


@st.composite
def rigid_body_pairs(draw):
    A = np.array(draw(st.lists(num(-2, 2), min_size=9, max_size=9))).reshape(3, 3)
    J = A @ A.T + np.diag(draw(st.lists(num(1.0, 20.0), min_size=3, max_size=3)))
    kin = draw(st.sampled_from([L.ReportRodrigues(), L.Gibbs(), L.MRP()]))
    plant = L.RigidBody(J=np.round(J, 3), kinematics=kin)
    ctrl = L.PassivityAttitude(k1=draw(num(0.1, 5.0)), k2=draw(num(0.1, 20.0)),
                               law=draw(st.sampled_from(list(L.AttitudeLaw))))
    return plant, ctrl


PROPERTY = settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def check_against_numerics(plant, ctrl, seed):
    cert = L.verify(plant, ctrl, search=QUICK, region=None)
    x = states_in(cert.box, 200, seed)
    d, scale = numeric_V_dot(plant, ctrl, x)
    assert np.all(np.abs(cert.V_dot_at(x) - d) <= FD_RTOL * scale)
    if cert.proven:
        assert np.all(d <= FD_RTOL * scale)
    if cert.counterexample is not None:
        dc, sc = numeric_V_dot(plant, ctrl, np.array([cert.counterexample.x]))
        assert dc[0] > FD_RTOL * sc[0]
    return cert


@PROPERTY
@given(two_link_pairs(), st.integers(0, 2**16))
def test_two_link_symbolic_rate_matches_numerical_derivative(pair, seed):
    cert = check_against_numerics(*pair, seed)
    assert cert.proven
    assert cert.evidence_named("skew-symmetry").holds
    assert cert.evidence_named("passivity").holds


@PROPERTY
@given(scalar_arm_pairs(), st.integers(0, 2**16))
def test_scalar_arm_symbolic_rate_matches_numerical_derivative(pair, seed):
    cert = check_against_numerics(*pair, seed)
    if pair[1].law is L.BacksteppingLaw.LYAPUNOV:
        assert cert.proven
    # the report's law is not always refuted: with m(q) = 1 (p1 = 1, p3 = 0) its
    # V1_dot = -dq^2 + ... reduces to a sum of squares; check_against_numerics covers both


@PROPERTY
@given(rigid_body_pairs(), st.integers(0, 2**16))
def test_rigid_body_symbolic_rate_matches_numerical_derivative(pair, seed):
    plant, ctrl = pair
    cert = check_against_numerics(plant, ctrl, seed)
    certified = ctrl.law is L.AttitudeLaw.DERIVED or plant.kinematics.name == "report"
    assert cert.proven == certified
    assert cert.evidence_named("passivity").holds == certified


# ---------------------------------------------------------------------------------------------
# Mutation: a law with one term's sign flipped must be refuted
@pytest.mark.parametrize(
    "plant, ctrl, law",
    [
        (L.TwoLinkArm(), L.PassivityArm(), arm_damping_flipped),
        (L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov"), backstepping_z_gain_flipped),
        (L.RigidBody(kinematics=L.MRP()), L.PassivityAttitude(), attitude_damping_flipped),
    ],
    ids=["two-link damping", "backstepping z gain", "attitude damping"],
)
def test_mutated_law_is_refuted(plant, ctrl, law):
    assert L.verify(plant, ctrl, region=None).proven
    cert = L.verify(plant, ctrl, control=law, region=None)
    assert cert.verdict is Verdict.REFUTED
    d, scale = numeric_V_dot(plant, ctrl, np.array([cert.counterexample.x]), control=law)
    assert d[0] > FD_RTOL * scale[0]
    assert float(cert.V_dot_at(np.array(cert.counterexample.x))) == pytest.approx(d[0], rel=1e-5)


def test_negative_gain_through_an_unchecked_construction_is_refuted():
    ctrl = L.PassivityArm()
    object.__setattr__(ctrl, "k1", -1.0)  # bypasses the check at construction, on purpose
    cert = L.verify(L.TwoLinkArm(), ctrl, region=None)
    assert cert.verdict is Verdict.REFUTED
    assert not cert.gains  # a non-positive gain stays a number, never a positive symbol
    d, scale = numeric_V_dot(L.TwoLinkArm(), ctrl, np.array([cert.counterexample.x]))
    assert d[0] > FD_RTOL * scale[0]


# ---------------------------------------------------------------------------------------------
# Region of attraction
def test_region_estimate_of_a_locally_certified_law():
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov", k=1.0)
    box = {"q": (ctrl.q_ref - 3.0, ctrl.q_ref + 3.0), "dq": (-3.0, 3.0), "xi": (-16.0, 16.0)}
    cert = L.verify(plant, ctrl, control=backstepping_cubic, box=box)
    assert cert.verdict is Verdict.REFUTED
    assert cert.evidence_named("local").holds
    r = cert.region
    assert r is not None and r.limited_by == "violation"
    assert r.c == pytest.approx(ctrl.k / 2, rel=0.02)  # V1_dot > 0 needs z^2 > k: V1 >= k/2
    assert r.samples == RegionOptions().samples
    assert r.violation_bound == pytest.approx(1 - 0.05 ** (1 / r.samples)) and r.violation_bound < 1.1e-3
    # independently: states of {V <= 0.99 c} from the NumPy methods all have V1_dot <= 0
    X = states_in(r.sample_box, 20000, 5)
    X = X[ctrl.V(plant, X) <= 0.99 * r.c]
    assert X.shape[0] > 500
    d, scale = numeric_V_dot(plant, ctrl, X, control=backstepping_cubic)
    assert np.all(d <= FD_RTOL * scale)
    # the witness that limits c has V_dot > 0 and V close to c
    dw, _ = numeric_V_dot(plant, ctrl, np.array([r.witness]), control=backstepping_cubic)
    assert dw[0] > 0 and float(ctrl.V(plant, np.array(r.witness))) == pytest.approx(r.c, rel=1e-6)


def test_region_figure(certificates, tmp_path):
    from lasalle.plots import save_figure
    from lasalle.plots.region import plot_region

    fig = plot_region(certificates["backstepping report"], points=41)
    assert len(fig.axes) == 2
    path = save_figure(fig, tmp_path / "region.png")
    assert path.stat().st_size > 10_000


# ---------------------------------------------------------------------------------------------
# The building blocks
def test_symbolic_formulas_are_exact_and_follow_module_calls():
    x = sp.symbols("q1 q2 dq1 dq2", real=True)
    u1, _ = symbolic(L.PassivityArm.formula("control"))(L.TwoLinkArm().symbolic_values(),
                                                        L.PassivityArm().symbolic_values(), x)  # calls gravity_entries
    assert not u1.atoms(sp.Float)
    g, l1, l2 = sp.Rational(981, 100), sp.Rational(2, 5), sp.Rational(2, 5)
    expected = 4 * g * l1 + sp.Rational(3, 2) * g * l2 + 10 * sp.Rational(2, 5)  # g1 - Kp e1 at rest, q = 0
    assert u1.subs({s: 0 for s in x}) == expected
    with pytest.raises(TypeError, match="expects a @formula"):
        symbolic(42)
    assert exact(0.242) == sp.Rational(121, 500)


def test_sign_rules():
    x, y = sp.symbols("x y", real=True)
    k = sp.Symbol("k", positive=True)
    assert sign(x * sp.tanh(x), []) == NONNEG
    assert sign(x * sp.tanh(3 * x), []) == NONNEG
    assert sign(-k * x**3 * sp.tanh(x), []) == NONPOS
    assert sign(x * sp.tanh(y), []) is None
    assert sign(3 + 2 * sp.cos(x), []) == POS
    assert sign(1 + 2 * sp.cos(x), []) is None
    assert sign((3 + 2 * sp.cos(x)) ** -2, []) == POS
    assert decompose(-x**2 - x * y - y**2, (x, y)).proven
    assert not decompose(-x**2 - 3 * x * y - y**2, (x, y)).proven
    assert not decompose(x * y, (x, y)).proven
    assert decompose(-(x**2) / (2 + sp.sin(y)), (x, y)).proven


def test_bad_input():
    with pytest.raises(IncompatibleSystemError, match="BacksteppingScalarArm controls a ScalarArm"):
        L.verify(L.TwoLinkArm(), L.BacksteppingScalarArm())
    with pytest.raises(IncompatibleSystemError, match="verify runs the compiled closed loops of declared systems"):
        L.verify(L.TwoLinkArm(), object())
    with pytest.raises(ParameterError, match=r"box names must be states \['q', 'dq', 'xi'\]; got \['q1'\]"):
        L.verify(L.ScalarArm(), L.BacksteppingScalarArm(), box={"q1": (0, 1)})
    with pytest.raises(ParameterError, match="box bounds of dq must satisfy lower < upper; got"):
        L.verify(L.ScalarArm(), L.BacksteppingScalarArm(), box={"dq": (1, -1)})
    with pytest.raises(ParameterError, match="search must be a Search"):
        L.verify(L.ScalarArm(), L.BacksteppingScalarArm(), search=100)
    with pytest.raises(ParameterError, match=r"Search.samples must be an integer >= 16; got 3"):
        Search(samples=3)
    with pytest.raises(ParameterError, match=r"RegionOptions.alpha must lie in \(0, 1\); got 2"):
        RegionOptions(alpha=2)
    with pytest.raises(ShapeError, match="one lower and one upper bound per state"):
        Box(names=("a", "b"), lower=(0.0,), upper=(1.0, 2.0))
    with pytest.raises(ShapeError, match=r"x must have shape \(\.\.\., 4\)"):
        L.verify(L.TwoLinkArm(), L.PassivityArm()).V_dot_at(np.zeros(3))


def test_replace_keeps_other_bounds():
    cert_box = L.verify(L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov"), box={"dq": (-5, 5)}).box
    assert cert_box.to_dict()["dq"] == [-5.0, 5.0]
    assert cert_box.to_dict()["xi"] == [-8.0, 8.0]
    assert dataclasses.replace(cert_box, lower=(0.0, 0.0, 0.0)).lower == (0.0, 0.0, 0.0)


def backstepping_cross_term(p, c, x):
    """The Lyapunov law plus cos(q) dq: V1_dot = -dq^2 - k z^2 + cos(q) dq z, <= 0 for k >= 1/4
    (|cos(q) dq z| <= (dq^2 + z^2)/2 for k = 1), which no rule shows."""
    q, dq, xi = x
    return bs.backstepping_control(p, c, q, dq, xi) + np.cos(q) * dq


def test_true_but_unprovable_rate_is_unknown_and_its_region_is_limited_by_the_box():
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov", k=1.0)
    cert = L.verify(plant, ctrl, control=backstepping_cross_term)
    assert cert.verdict is Verdict.UNKNOWN and cert.counterexample is None
    r = cert.region
    assert r.limited_by == "box" and r.c > 0 and r.samples == RegionOptions().samples
    # c is the least V on the faces of the box: no state of a face has a smaller V
    box = cert.box
    for i in range(3):
        for side in (box.lower[i], box.upper[i]):
            X = states_in(box, 4000, i)
            X[:, i] = side
            assert np.min(ctrl.V(plant, X)) >= r.c * (1 - 1e-9)
    assert any(abs(r.witness[i] - b) < 1e-12 for i in range(3) for b in (box.lower[i], box.upper[i]))


@pytest.mark.parametrize("name", list(VARIANTS))
def test_symbolic_rate_matches_the_compiled_right_hand_side(certificates, name):
    """The issue's oracle: SymPy's V_dot equals the derivative of V along the *compiled* closed
    loop.  The kernel integrates from x0 (Dopri5, rtol 1e-12); two central differences of V
    around t = h, Richardson-combined, approximate V_dot at x(h) with error O(h^4)."""
    plant, ctrl, _ = VARIANTS[name]
    cert = certificates[name]
    rng = np.random.default_rng(7)
    lo, hi = np.array(cert.box.lower), np.array(cert.box.upper)
    x0 = lo + (hi - lo) * rng.uniform(0.2, 0.8, (4, len(lo)))
    if isinstance(plant, L.RigidBody):
        x0[:, :3] *= 0.5  # stay inside |rho| < 1, away from an MRP shadow switch in the window
    h = 1e-4
    t = [0.0, h / 2, h, 3 * h / 2, 2 * h]
    tr = L.simulate(plant, ctrl, x0, 2 * h, solver=L.Dopri5(rtol=1e-12, atol=1e-14), t_eval=t)
    assert np.all(tr.ok)
    d_wide = (tr.V[:, 4] - tr.V[:, 0]) / (2 * h)
    d_narrow = (tr.V[:, 3] - tr.V[:, 1]) / h
    fd = (4 * d_narrow - d_wide) / 3
    sym = cert.V_dot_at(tr.x[:, 2])
    # the kernel's error in V over the window (~1e-12 |V|) divided by h sets the floor
    np.testing.assert_allclose(sym, fd, rtol=1e-6, atol=1e-6 * (1.0 + np.abs(tr.V[:, 2])).max())
