"""``lasalle.interop``: declared systems as python-control systems.

Oracles used here:

* python-control itself: ``input_output_response`` (SciPy's DOP853) of the exported closed
  loop against ``lasalle.simulate`` (the compiled Dormand-Prince 5(4)); ``control.linearize``
  (forward differences) of the export against the exact ``lasalle.linearize``; ``control.lqr``
  on the exported open-loop linearisation;
* the declaration's NumPy methods (``plant.dynamics``, ``controller.u``, ``controller.V``),
  which the export's update and output functions must reproduce;
* the error paths: python-control missing, parameters out of their rules or unknown.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from _systems import SYSTEM_IDS, every_system, flexible_joint

import lasalle as L
from lasalle.interop import MissingDependencyError, to_control, to_control_ss

ct = pytest.importorskip("control", minversion="0.10")

EPS = np.finfo(np.float64).eps


@pytest.fixture(scope="module", params=SYSTEM_IDS)
def system(request):
    return next(s for s in every_system() if s[0] == request.param)


def test_names_and_params(system):
    _, plant, ctrl = system
    pc = type(plant)
    ol = to_control(plant)
    assert isinstance(ol, ct.NonlinearIOSystem)
    assert ol.state_labels == list(pc.state_names)
    assert ol.input_labels == list(pc.input_names)
    assert ol.output_labels == list(pc.state_names)
    assert list(ol.params) == [p.name for p in pc.parameters()]
    cl = to_control(plant, ctrl)
    assert cl.state_labels == list(pc.state_names)
    assert cl.input_labels == [f"{u}_ext" for u in pc.input_names]
    assert cl.output_labels == [*pc.state_names, *pc.input_names, "V"]
    assert list(cl.params) == [p.name for p in pc.parameters()] + [p.name for p in type(ctrl).parameters()]
    for p in (*pc.parameters(), *type(ctrl).parameters()):
        owner = plant if p in pc.parameters() else ctrl
        np.testing.assert_array_equal(np.asarray(cl.params[p.name], dtype=object),
                                      np.asarray(getattr(owner, p.name), dtype=object))
    assert cl.name == (type(ctrl).name or f"{pc.__name__}/{type(ctrl).__name__}")


def test_update_and_output_are_the_formulas(system):
    """The export evaluates the same formulas on NumPy scalars that ``plant.dynamics`` evaluates
    on arrays; NumPy's vectorised transcendental loops and its scalar path may round
    differently, within 4 ulp of each operation: 64 eps of the terms' size."""
    _, plant, ctrl = system
    rng = np.random.default_rng(14)
    lo = np.array([s.range[0] if s.range else -1.0 for s in type(plant).states])
    hi = np.array([s.range[1] if s.range else 1.0 for s in type(plant).states])
    ol, cl = to_control(plant), to_control(plant, ctrl)
    for _ in range(5):
        x = lo + (hi - lo) * rng.random(plant.n_states) * 0.5 + (hi - lo) * 0.25
        w = rng.normal(size=plant.n_inputs)
        u = ctrl.u(plant, x)
        scale = 64 * EPS * (1.0 + np.max(np.abs(plant.dynamics(x, u + w))) + np.max(np.abs(u)))
        np.testing.assert_allclose(ol.dynamics(0.0, x, u + w), plant.dynamics(x, u + w), rtol=0, atol=scale)
        np.testing.assert_allclose(cl.dynamics(0.0, x, w), plant.dynamics(x, u + w), rtol=0, atol=scale)
        y = cl.output(0.0, x, w)
        np.testing.assert_array_equal(y[: plant.n_states], x)
        np.testing.assert_allclose(y[plant.n_states:-1], u + w, rtol=0, atol=scale)
        V = float(ctrl.V(plant, x))
        np.testing.assert_allclose(y[-1], V, rtol=0, atol=64 * EPS * (1.0 + abs(V)))


# ---------------------------------------------------------------------------------------------
# The exported closed loop integrates like lasalle.simulate
# ---------------------------------------------------------------------------------------------
RESPONSE_SYSTEMS = {
    "two-link": ([1.0, 2.0, 0.0, 0.0], 4.0),
    "scalar-arm report": ([1.0, 0.0, 0.0], 4.0),
    "rigid-body report": ([-0.02, 0.0, 0.045, 0.004, -0.007, 0.017], 4.0),
    "flexible-joint": ([0.0, 0.0, 0.0, 0.0], 2.0),
}


def _control_run(sys_, t, x0, rtol, atol, params=None):
    r = ct.input_output_response(sys_, t, 0.0, x0, params=params,
                                 solve_ivp_kwargs={"method": "DOP853", "rtol": rtol, "atol": atol})
    return r.states.T, r.outputs.T


@pytest.mark.parametrize("name", list(RESPONSE_SYSTEMS))
def test_input_output_response_equals_simulate(name):
    """Both integrators at rtol 1e-10, atol 1e-12.  Each one's global error there is estimated
    by its distance to its own run at rtol 1e-12, atol 1e-14 (tolerance proportionality of
    error-per-step control, Hairer, Norsett & Wanner, sec. II.4); the two runs must agree
    within twice the sum of the estimates, plus 100 local tolerances (rtol |x| + atol) as the
    floor where an estimate happens to cross zero."""
    _, plant, ctrl = next(s for s in every_system() if s[0] == name)
    x0, T = RESPONSE_SYSTEMS[name]
    t = np.linspace(0.0, T, 81)
    rtol, atol = 1e-10, 1e-12
    runs = L.simulate(plant, ctrl, [x0], T, t_eval=t, solver=L.Dopri5(rtol=rtol, atol=atol))
    fine = L.simulate(plant, ctrl, [x0], T, t_eval=t, solver=L.Dopri5(rtol=1e-12, atol=1e-14))
    sys_ = to_control(plant, ctrl)
    xc, yc = _control_run(sys_, t, x0, rtol, atol)
    xc_fine, _ = _control_run(sys_, t, x0, 1e-12, 1e-14)
    xl = runs.x[0]
    e_l, e_c = np.abs(xl - fine.x[0]), np.abs(xc - xc_fine)
    bound = 2.0 * (e_l + e_c) + 100.0 * (rtol * np.abs(xl) + atol)
    assert np.all(np.abs(xl - xc) <= bound), np.max(np.abs(xl - xc) - bound)
    # the outputs u and V are the law and the storage along that state
    n, m = plant.n_states, plant.n_inputs
    np.testing.assert_allclose(yc[:, n:n + m], ctrl.u(plant, xc), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(yc[:, -1], ctrl.V(plant, xc), rtol=1e-12, atol=1e-12)


def test_params_rebuild_the_objects():
    """``params={"k1": 3}`` is ``PassivityArm(k1=3)``: the same right-hand side, bit for bit."""
    plant, ctrl = L.TwoLinkArm(), L.PassivityArm()
    sys_ = to_control(plant, ctrl)
    x = np.array([1.0, 2.0, 0.1, -0.3])
    other = L.PassivityArm(k1=3.0, q_ref=(0.1, 0.2))
    expect = to_control(plant, other).dynamics(0.0, x, [0.0, 0.0])
    np.testing.assert_array_equal(sys_.dynamics(0.0, x, [0.0, 0.0], params={"k1": 3.0, "q_ref": [0.1, 0.2]}), expect)
    np.testing.assert_array_equal(sys_.dynamics(0.0, x, [0.0, 0.0]), to_control(plant, ctrl).dynamics(0.0, x, [0, 0]))
    with pytest.raises(L.ParameterError, match="k1 must be > 0"):
        sys_.dynamics(0.0, x, [0.0, 0.0], params={"k1": -1.0})
    with pytest.raises(L.ParameterError, match="params must name parameters"):
        sys_.dynamics(0.0, x, [0.0, 0.0], params={"kk": 1.0})
    law = to_control(L.ScalarArm(), L.BacksteppingScalarArm())
    lyap = to_control(L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov"))
    xs = np.array([1.0, 0.2, -0.5])
    np.testing.assert_array_equal(law.dynamics(0.0, xs, [0.0], params={"law": L.BacksteppingLaw.LYAPUNOV}),
                                  lyap.dynamics(0.0, xs, [0.0]))


# ---------------------------------------------------------------------------------------------
# Linearisations
# ---------------------------------------------------------------------------------------------
def _forward_bound(d1, d2, F, h):
    """Error bound of the forward differences ``d2`` (step ``h/2``): truncation ``(h/4) f''`` is
    estimated by ``|D(h) - D(h/2)|`` (it halves with the step); rounding of the two evaluations
    within ``64 eps F / (h/2)``; twice their sum."""
    return 2.0 * (np.abs(d1 - d2) + 64.0 * EPS * F / (h / 2.0))


def test_control_linearize_matches_the_exact_linearisation(system):
    _, plant, ctrl = system
    lin = L.linearize(plant, ctrl)
    h = 1e-6  # python-control's default step
    # closed loop: (A_cl, B, [I; K; grad V], [0; I; 0]) at (x*, w = 0)
    cl = to_control(plant, ctrl)
    exact = to_control_ss(plant, ctrl)
    coarse = ct.linearize(cl, lin.x, 0.0, eps=h)
    fine = ct.linearize(cl, lin.x, 0.0, eps=h / 2)
    F = 1.0 + np.max(np.abs(lin.u)) + np.max(np.abs(lin.A_cl)) * (1.0 + np.max(np.abs(lin.x)))
    for M in ("A", "B", "C", "D"):
        got, ref, c = getattr(fine, M), getattr(exact, M), getattr(coarse, M)
        assert np.all(np.abs(got - ref) <= _forward_bound(c, got, F, h)), (M, got, ref)
    # open loop at (x*, u*)
    ol = to_control(plant)
    coarse, fine = ct.linearize(ol, lin.x, lin.u, eps=h), ct.linearize(ol, lin.x, lin.u, eps=h / 2)
    for got, ref, c in ((fine.A, lin.A, coarse.A), (fine.B, lin.B, coarse.B)):
        assert np.all(np.abs(got - ref) <= _forward_bound(c, got, F, h)), (got, ref)


def test_to_control_ss_is_the_linearisation(system):
    _, plant, ctrl = system
    lin = L.linearize(plant, ctrl)
    pc = type(plant)
    cl = to_control_ss(plant, ctrl)
    np.testing.assert_array_equal(cl.A, lin.A_cl)
    np.testing.assert_array_equal(cl.B, lin.B)
    np.testing.assert_array_equal(cl.C[plant.n_states:-1], lin.K)
    assert cl.state_labels == list(pc.state_names) and cl.output_labels == [*pc.state_names, *pc.input_names, "V"]
    ol = to_control_ss(plant, x=lin.x, u=lin.u)
    open_loop = L.linearize(plant, x=lin.x, u=lin.u)
    np.testing.assert_array_equal(ol.A, open_loop.A)
    np.testing.assert_array_equal(ol.B, open_loop.B)
    # u* rounded to float moves the point by half an ulp: A and B move by a few ulp
    np.testing.assert_allclose(open_loop.A, lin.A, rtol=0, atol=16 * EPS * np.max(np.abs(lin.A)))
    assert ol.input_labels == list(pc.input_names) and ol.output_labels == list(pc.state_names)
    np.testing.assert_array_equal(ol.C, np.eye(plant.n_states))


def test_lqr_on_the_exported_linearisation_stabilises_it(system):
    """``control.lqr`` on the open loop linearised at the design's equilibrium: the closed loop
    ``A - B K`` has every eigenvalue in the open left half plane, and they are the ``E`` lqr
    returns (both from LAPACK on the same matrix: within 1e-8 of their size)."""
    _, plant, ctrl = system
    x_star = np.asarray(ctrl.equilibrium_state(plant))
    ss = to_control_ss(plant, x=x_star)
    K, _, E = ct.lqr(ss, np.eye(plant.n_states), np.eye(plant.n_inputs))
    lam = np.linalg.eigvals(ss.A - ss.B @ K)
    assert np.all(lam.real < 0), lam
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(E), rtol=1e-8, atol=1e-8 * np.max(np.abs(E)))


def test_lqr_stabilises_the_nonlinear_flexible_joint():
    """The LQR state feedback ``u = u* - K (x - x*)`` of the linearisation, applied to the
    exported nonlinear plant from 0.1 rad off the equilibrium, converges to it."""
    plant, ctrl = flexible_joint()
    lin = L.linearize(plant, ctrl)
    K, _, _ = ct.lqr(to_control_ss(plant, x=lin.x), np.diag([100.0, 1.0, 1.0, 1.0]), np.eye(1))
    ol = to_control(plant)
    cl = ct.nlsys(lambda t, x, w, p: ol.dynamics(t, x, lin.u - K @ (x - lin.x)), None, states=ol.state_labels,
                  inputs=0, outputs=ol.state_labels)
    t = np.linspace(0.0, 10.0, 101)
    r = ct.input_output_response(cl, t, 0.0, lin.x + [0.1, 0.0, 0.0, 0.0],
                                 solve_ivp_kwargs={"method": "DOP853", "rtol": 1e-9, "atol": 1e-12})
    assert np.max(np.abs(r.states[:, -1] - lin.x)) < 1e-3 * 0.1


# ---------------------------------------------------------------------------------------------
# The optional dependency
# ---------------------------------------------------------------------------------------------
def test_missing_control_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` now raises ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install lasalle\[control\]"):
        to_control(L.TwoLinkArm(), L.PassivityArm())
    with pytest.raises(ImportError, match=r"lasalle\[control\]"):
        to_control_ss(L.TwoLinkArm(), L.PassivityArm())
    # lasalle itself and its linearisation do not need it
    assert L.linearize(L.ScalarArm(), L.BacksteppingScalarArm()).stable


def test_bad_objects():
    with pytest.raises(L.IncompatibleSystemError, match="declared lasalle.Plant"):
        to_control(object())
    with pytest.raises(L.IncompatibleSystemError):
        to_control(L.TwoLinkArm(), L.BacksteppingScalarArm())
    with pytest.raises(L.ParameterError, match="not an equilibrium"):
        to_control_ss(L.TwoLinkArm(), L.PassivityArm(), x=[1.0, 2.0, 0.0, 0.0])
