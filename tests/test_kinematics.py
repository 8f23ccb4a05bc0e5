"""Tests of the attitude parameter sets (ReportRodrigues, Gibbs, MRP) and ``skew``.

Oracles used here:

* ``scipy.spatial.transform.Rotation`` as a peer library for the rotation maps (Gibbs vector
  ``g = e tan(theta/2)`` from a rotation vector; ``Rotation.from_mrp``, ``as_mrp``);
* ``scipy.linalg.expm`` for the body-rate kinematics ``R(t) = R0 expm(t [omega]x)``, i.e.
  ``R_dot = R [omega]x`` with ``omega`` in body components and ``R`` body-to-inertial;
* closed forms of Schaub & Junkins, *Analytical Mechanics of Space Systems*: eq. (3.126)
  ``H(g) = 1/2 (I + [g]x + g g^T)``, eq. (3.154) ``H(s) = 1/4 ((1 - s^T s) I + 2 [s]x + 2 s s^T)``,
  the MRP shadow set ``-s / |s|^2``;
* ``numpy.cross`` for ``skew``; the course report's printed matrix ``I + [rho]x + rho rho^T``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from lasalle._formula import pure
from lasalle.errors import ShapeError
from lasalle.kinematics import KINEMATICS, MRP, AttitudeParameters, Gibbs, ReportRodrigues, skew
from lasalle.kinematics.attitude import GIBBS, MRP_CODE, REPORT, h_transpose_times, rho_dot

SETTINGS = settings(max_examples=50, deadline=None)


def _floats(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Bounded floats; magnitudes below 1e-8 become exactly 0 (avoids pure-underflow cases)."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: 0.0 if abs(v) < 1e-8 else v)


def _vec3(lo: float, hi: float) -> st.SearchStrategy[np.ndarray]:
    return st.lists(_floats(lo, hi), min_size=3, max_size=3).map(np.array)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


#: A rotation as (unit axis, angle in (0, 0.8 pi]); 0.8 pi keeps |g| = tan(theta/2) <= 3.1.
axes = _vec3(-1.0, 1.0).filter(lambda v: np.linalg.norm(v) > 0.1).map(_unit)
angles = _floats(1e-3, 0.8 * np.pi)
rates = _vec3(-1.0, 1.0)


def _cross_matrix(w: np.ndarray) -> np.ndarray:
    """``[w]x`` written out by hand (independent of ``lasalle.kinematics.skew``)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _gibbs_from_matrix_scipy(R: np.ndarray) -> np.ndarray:
    rv = Rotation.from_matrix(R).as_rotvec()
    theta = np.linalg.norm(rv)
    return rv / theta * np.tan(theta / 2) if theta > 0 else np.zeros(3)


def _mrp_from_matrix_scipy(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_mrp()  # |s| <= 1 (SciPy picks the short rotation)


# ---------------------------------------------------------------------------------------------
# skew and the parameter-set registry
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(v=_vec3(-10.0, 10.0), w=_vec3(-10.0, 10.0))
def test_skew_is_the_cross_product(v, w):
    """``skew(v) @ w == np.cross(v, w)``, component by component within the rounding of
    ``a*b - c*d``; skew(v)^T = -skew(v) exactly.

    Bound (STYLE rule 13): each side computes component i as ``a*b - c*d`` (the matrix product
    adds an exact 0 * w_i), with or without a fused multiply-add; either way it is within
    ``2 eps max(|a b|, |c d|)`` of the exact value (two roundings of the products, one of the
    difference: ``u (|ab| + |cd|) (2 + u)``, ``u = eps / 2``), so the two differ by at most
    ``4 eps max(|a b|, |c d|)``, times ``1 + 4 eps`` for the rounding of the bound's own products.
    The former ``4e-16 max|v| max|w|`` (1.8 eps) was below it: 1.42e-14 against 1.41e-14.
    """
    S = skew(v)
    eps = np.finfo(float).eps
    ab = np.abs([v[1] * w[2], v[2] * w[0], v[0] * w[1]])
    cd = np.abs([v[2] * w[1], v[0] * w[2], v[1] * w[0]])
    bound = 4 * eps * np.maximum(ab, cd) * (1 + 4 * eps)
    err = np.abs(S @ w - np.cross(v, w))
    assert np.all(err <= bound), (err, bound)
    np.testing.assert_array_equal(S.T, -S)
    np.testing.assert_array_equal(S, _cross_matrix(v))


def test_skew_batch_shape():
    v = np.arange(30.0).reshape(2, 5, 3)
    S = skew(v)
    assert S.shape == (2, 5, 3, 3)
    np.testing.assert_array_equal(S[1, 3], _cross_matrix(v[1, 3]))


def test_registry_names_and_protocol():
    assert dict(KINEMATICS) == {"report": ReportRodrigues, "gibbs": Gibbs, "mrp": MRP}
    with pytest.raises(TypeError):
        KINEMATICS["quaternion"] = object  # type: ignore[index]  # read-only mapping
    for cls in KINEMATICS.values():
        assert isinstance(cls(), AttitudeParameters)
    assert (ReportRodrigues.code, Gibbs.code, MRP.code) == (REPORT, GIBBS, MRP_CODE)


# ---------------------------------------------------------------------------------------------
# H(rho): closed forms and the relation between the report's matrix and Gibbs'
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(rho=_vec3(-3.0, 3.0))
def test_H_closed_forms(rho):
    """Report (as printed), Schaub & Junkins (3.126) and (3.154), written out (rtol 1e-14)."""
    S, rr, I, s2 = _cross_matrix(rho), np.outer(rho, rho), np.eye(3), rho @ rho
    atol = 1e-14 * (1 + s2)
    np.testing.assert_allclose(ReportRodrigues().H(rho), I + S + rr, rtol=1e-14, atol=atol)
    np.testing.assert_allclose(Gibbs().H(rho), 0.5 * (I + S + rr), rtol=1e-14, atol=atol)
    np.testing.assert_allclose(MRP().H(rho), 0.25 * ((1 - s2) * I + 2 * S + 2 * rr), rtol=1e-14, atol=atol)


@SETTINGS
@given(rho=_vec3(-3.0, 3.0))
def test_report_H_is_exactly_twice_gibbs_H(rho):
    """The report's ``I + [rho]x + rho rho^T`` is 2 x Gibbs' H (scaling by 2 is exact in binary)."""
    np.testing.assert_array_equal(ReportRodrigues().H(rho), 2.0 * Gibbs().H(rho))


@pytest.mark.parametrize("kin", [ReportRodrigues(), Gibbs(), MRP()])
@pytest.mark.parametrize("batch", [(1,), (4, 2)])
def test_H_batch_shape(kin, batch):
    rho = np.random.default_rng(3).uniform(-1, 1, batch + (3,))
    H = kin.H(rho)
    assert H.shape == batch + (3, 3)
    for idx in np.ndindex(*batch):
        np.testing.assert_array_equal(H[idx], kin.H(rho[idx]))


@pytest.mark.parametrize("kin", [ReportRodrigues(), Gibbs(), MRP()])
@pytest.mark.parametrize("bad", [np.zeros(2), np.zeros((3, 4)), 1.0])
def test_H_rejects_wrong_shape(kin, bad):
    with pytest.raises(ShapeError, match=r"rho must have shape \(\.\.\., 3\); got shape"):
        kin.H(bad)
    with pytest.raises(ShapeError, match=r"rho must have shape \(\.\.\., 3\)"):
        kin.to_rotation_matrix(bad)


@pytest.mark.parametrize("kin", [Gibbs(), MRP()])
def test_from_rotation_matrix_rejects_wrong_shape(kin):
    with pytest.raises(ShapeError, match=r"R must have shape \(\.\.\., 3, 3\); got shape \(3, 2\)"):
        kin.from_rotation_matrix(np.zeros((3, 2)))


@SETTINGS
@given(code=st.sampled_from([REPORT, GIBBS, MRP_CODE]), rho=_vec3(-3.0, 3.0), v=_vec3(-5.0, 5.0))
def test_h_transpose_times_and_rho_dot_formulas(code, rho, v):
    """The component formulas give ``H(rho)^T v`` and ``H(rho) v`` (rtol 1e-13)."""
    kin = {REPORT: ReportRodrigues(), GIBBS: Gibbs(), MRP_CODE: MRP()}[code]
    H = kin.H(rho)
    atol = 1e-13 * (1 + rho @ rho) * np.abs(v).max()
    np.testing.assert_allclose(pure(h_transpose_times)(code, *rho, *v), H.T @ v, rtol=1e-13, atol=atol)
    np.testing.assert_allclose(pure(rho_dot)(code, *rho, *v), H @ v, rtol=1e-13, atol=atol)


@SETTINGS
@given(code=st.sampled_from([REPORT, GIBBS, MRP_CODE]), rho=_vec3(-3.0, 3.0))
def test_H_transpose_rho_is_a_multiple_of_rho(code, rho):
    """``H^T rho = (alpha + gamma rho^T rho) rho`` since ``[rho]x rho = 0``; the coefficient is
    ``1 + s2`` (report), ``(1 + s2)/2`` (Gibbs), ``(1 + s2)/4`` (MRP)."""
    s2 = rho @ rho
    factor = {REPORT: 1 + s2, GIBBS: (1 + s2) / 2, MRP_CODE: (1 + s2) / 4}[code]
    np.testing.assert_allclose(
        pure(h_transpose_times)(code, *rho, *rho), factor * rho, rtol=1e-13, atol=1e-13 * (1 + s2) ** 1.5
    )


# ---------------------------------------------------------------------------------------------
# Rotation maps against SciPy
# ---------------------------------------------------------------------------------------------
def _assert_rotation(R):
    """Orthonormal (R^T R = I to 1e-13) with det +1 (to 1e-13)."""
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)


@SETTINGS
@given(e=axes, theta=angles)
def test_gibbs_rotation_matrix_matches_scipy(e, theta):
    """``g = e tan(theta/2)`` maps to ``Rotation.from_rotvec(theta e)`` (atol 1e-13)."""
    g = e * np.tan(theta / 2)
    R = Gibbs().to_rotation_matrix(g)
    _assert_rotation(R)
    np.testing.assert_allclose(R, Rotation.from_rotvec(theta * e).as_matrix(), atol=1e-13)


@SETTINGS
@given(s=_vec3(-2.0, 2.0))
def test_mrp_rotation_matrix_matches_scipy(s):
    """``MRP().to_rotation_matrix(s) == Rotation.from_mrp(s).as_matrix()`` (atol 1e-13), any |s|."""
    for kin in (MRP(), MRP(shadow=False), ReportRodrigues()):
        R = kin.to_rotation_matrix(s)
        _assert_rotation(R)
        np.testing.assert_allclose(R, Rotation.from_mrp(s).as_matrix(), atol=1e-13)


@SETTINGS
@given(e=axes, theta=angles)
def test_gibbs_from_rotation_matrix_inverts(e, theta):
    """``from_rotation_matrix(to_rotation_matrix(g)) == g`` and equals SciPy's (rtol 1e-11).

    |g| <= 3.1 here; the map loses ~|g|^2 digits near theta = pi, so 1e-11 relative to (1 + |g|^2).
    """
    g = e * np.tan(theta / 2)
    R = Gibbs().to_rotation_matrix(g)
    tol = 1e-11 * (1 + g @ g)
    np.testing.assert_allclose(Gibbs().from_rotation_matrix(R), g, atol=tol)
    np.testing.assert_allclose(Gibbs().from_rotation_matrix(R), _gibbs_from_matrix_scipy(R), atol=tol)


@SETTINGS
@given(s=_vec3(-2.0, 2.0))
def test_mrp_from_rotation_matrix_inverts_onto_the_unit_ball(s):
    """``from_rotation_matrix`` returns s itself when |s| <= 1, else the shadow ``-s/|s|^2``;
    it agrees with SciPy's ``as_mrp`` (atol 1e-12)."""
    n = np.linalg.norm(s)
    if abs(n - 1.0) < 1e-6:  # on the unit sphere both sets are equally valid
        return
    R = MRP().to_rotation_matrix(s)
    back = MRP().from_rotation_matrix(R)
    expected = s if n < 1.0 else -s / n**2
    np.testing.assert_allclose(back, expected, atol=1e-12)
    np.testing.assert_allclose(back, _mrp_from_matrix_scipy(R), atol=1e-12)
    np.testing.assert_allclose(ReportRodrigues().from_rotation_matrix(R), back, atol=0)
    assert np.linalg.norm(back) <= 1.0 + 1e-12


@pytest.mark.parametrize("kin", [Gibbs(), MRP(), ReportRodrigues()])
def test_rotation_maps_batch_shape(kin):
    rho = np.random.default_rng(4).uniform(-0.5, 0.5, (2, 3, 3))
    R = kin.to_rotation_matrix(rho)
    assert R.shape == (2, 3, 3, 3)
    back = kin.from_rotation_matrix(R)
    assert back.shape == (2, 3, 3)
    np.testing.assert_allclose(back, rho, atol=1e-13)
    np.testing.assert_array_equal(R[1, 2], kin.to_rotation_matrix(rho[1, 2]))


def test_identity_and_half_turn_values():
    """rho = 0 is the identity; a half turn about z has |g_z| = tan(pi/2) = inf (Gibbs
    singularity) and s = [0, 0, +-1] (MRP, tan(pi/4) = 1)."""
    for kin in (Gibbs(), MRP(), ReportRodrigues()):
        np.testing.assert_array_equal(kin.to_rotation_matrix(np.zeros(3)), np.eye(3))
    Rz = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_allclose(MRP().to_rotation_matrix([0.0, 0.0, 1.0]), Rz, atol=1e-15)
    np.testing.assert_allclose(np.abs(MRP().from_rotation_matrix(Rz)), [0.0, 0.0, 1.0], atol=1e-15)
    g = Gibbs().from_rotation_matrix(Rz)
    assert np.isinf(g[2])  # documented "inf at theta = pi" (the other entries are 0/0 there)


# ---------------------------------------------------------------------------------------------
# H(rho) omega is the derivative of the parameters of R(t) = R0 expm(t [omega]x)
# ---------------------------------------------------------------------------------------------
def _numeric_rate(from_matrix, R0, w, h=1e-5):
    """Central difference of rho(R0 expm(t [w]x)) at t = 0 (error ~ h^2 |rho'''| ~ 1e-10)."""
    W = _cross_matrix(w)
    return (from_matrix(R0 @ expm(h * W)) - from_matrix(R0 @ expm(-h * W))) / (2 * h)


@SETTINGS
@given(e=axes, theta=angles, w=rates)
def test_gibbs_H_is_the_body_rate_kinematics(e, theta, w):
    """``H_gibbs(g) omega == d/dt g(R0 expm(t [omega]x))`` at t = 0 (atol 1e-7 (1 + |g|^2)^2).

    R0 and g(t) come from SciPy only, so this checks the convention R_dot = R [omega]x with
    body-frame omega and R body-to-inertial, independently of lasalle's rotation maps.
    """
    g = e * np.tan(theta / 2)
    R0 = Rotation.from_rotvec(theta * e).as_matrix()
    numeric = _numeric_rate(_gibbs_from_matrix_scipy, R0, w)
    np.testing.assert_allclose(Gibbs().H(g) @ w, numeric, atol=1e-7 * (1 + g @ g) ** 2)
    # The report's matrix, read as a Gibbs rate, is twice too fast.
    np.testing.assert_allclose(ReportRodrigues().H(g) @ w, 2 * numeric, atol=2e-7 * (1 + g @ g) ** 2)


@SETTINGS
@given(e=axes, theta=angles, w=rates)
def test_mrp_H_is_the_body_rate_kinematics(e, theta, w):
    """``H_mrp(s) omega == d/dt s(R0 expm(t [omega]x))`` at t = 0 (atol 1e-7); s = e tan(theta/4),
    |s| <= tan(0.2 pi) < 1 so SciPy's short-rotation MRP is continuous around t = 0."""
    s = e * np.tan(theta / 4)
    R0 = Rotation.from_rotvec(theta * e).as_matrix()
    np.testing.assert_allclose(Rotation.from_matrix(R0).as_mrp(), s, atol=1e-13)
    numeric = _numeric_rate(_mrp_from_matrix_scipy, R0, w)
    np.testing.assert_allclose(MRP().H(s) @ w, numeric, atol=1e-7)
    # Through lasalle's own maps as well (to_rotation_matrix / from_rotation_matrix).
    numeric_own = _numeric_rate(MRP().from_rotation_matrix, MRP().to_rotation_matrix(s), w)
    np.testing.assert_allclose(MRP().H(s) @ w, numeric_own, atol=1e-7)


def test_inertial_rate_convention_would_fail():
    """Control for the two tests above: with R_dot = [omega]x R (inertial omega) the MRP rate
    differs from H(s) omega by O(|s| |omega|), far outside 1e-7, so the check discriminates."""
    e, theta, w = _unit(np.array([1.0, 2.0, -0.5])), 1.2, np.array([0.3, -0.8, 0.5])
    s = e * np.tan(theta / 4)
    R0 = Rotation.from_rotvec(theta * e).as_matrix()
    W, h = _cross_matrix(w), 1e-5
    inertial = (_mrp_from_matrix_scipy(expm(h * W) @ R0) - _mrp_from_matrix_scipy(expm(-h * W) @ R0)) / (2 * h)
    assert np.max(np.abs(MRP().H(s) @ w - inertial)) > 1e-2


# ---------------------------------------------------------------------------------------------
# MRP shadow set
# ---------------------------------------------------------------------------------------------
@SETTINGS
@given(s=_vec3(-3.0, 3.0).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_mrp_shadow_is_the_same_attitude(s):
    """``shadow_of(s) = -s/|s|^2``: same R (atol 1e-12), |shadow| = 1/|s| (rtol 1e-14), involution."""
    sh = MRP.shadow_of(s)
    np.testing.assert_allclose(sh, -s / (s @ s), rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(sh), 1.0 / np.linalg.norm(s), rtol=1e-14)
    np.testing.assert_allclose(MRP().to_rotation_matrix(sh), MRP().to_rotation_matrix(s), atol=1e-12)
    np.testing.assert_allclose(MRP.shadow_of(sh), s, rtol=1e-14)


def test_mrp_shadow_batch_and_shape_error():
    s = np.array([[0.5, 0.0, 0.0], [0.0, 2.0, 0.0]])
    np.testing.assert_allclose(MRP.shadow_of(s), [[-2.0, 0.0, 0.0], [0.0, -0.5, 0.0]], rtol=1e-15)
    with pytest.raises(ShapeError, match=r"rho must have shape \(\.\.\., 3\)"):
        MRP.shadow_of([1.0, 2.0])


def test_parameter_sets_are_immutable_values():
    assert MRP() == MRP(shadow=True) and hash(MRP()) == hash(MRP(shadow=True))
    assert MRP() != MRP(shadow=False)
    assert Gibbs() == Gibbs() and ReportRodrigues() != Gibbs()
    with pytest.raises(AttributeError):
        MRP().shadow = False  # type: ignore[misc]
