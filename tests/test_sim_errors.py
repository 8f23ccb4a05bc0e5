"""Bad input to ``lasalle.simulate`` and its solvers: the class raised and what the message says.

Each message must name the argument, the expectation and the value given (house style, rule 6),
so each ``match`` pins the argument's name and the expectation.  The boundary values just
inside each range are accepted (tested at the end), so no check is stricter than documented.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from lasalle import (
    RK4,
    BacksteppingScalarArm,
    Dopri5,
    Euler,
    ParameterError,
    PassivityArm,
    PassivityAttitude,
    RigidBody,
    ScalarArm,
    Status,
    TwoLinkArm,
    simulate,
)
from lasalle.errors import IncompatibleSystemError, LasalleError, ShapeError

ARM, LAW = TwoLinkArm(), PassivityArm()
X0 = [[1.0, 2.0, 0.0, 0.0]]


def run(x0=X0, t_final=1.0, **kw):
    return simulate(ARM, LAW, x0, t_final, **kw)


# --- x0 ----------------------------------------------------------------------------------------
def test_single_state_gets_the_wrap_hint():
    hint = "x0 must have shape (B, 4); got shape (4,); wrap a single state as [x0], shape (1, 4)"
    with pytest.raises(ShapeError, match=re.escape(hint)):
        run(x0=[1.0, 2.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "x0, shape",
    [([[1.0, 2.0, 0.0, 0.0, 0.0]], "(1, 5)"), ([[1.0, 2.0, 0.0]], "(1, 3)"), ([[X0[0]]], "(1, 1, 4)"), (1.0, "()")],
)
def test_x0_of_the_wrong_shape(x0, shape):
    with pytest.raises(ShapeError, match=re.escape(f"x0 must have shape (B, 4); got shape {shape}")) as info:
        run(x0=x0)
    assert "wrap" not in str(info.value)  # the hint is only for a lone (n,) state


def test_x0_for_the_scalar_arm_names_its_own_length():
    with pytest.raises(ShapeError, match=re.escape("x0 must have shape (B, 3); got shape (1, 4)")):
        simulate(ScalarArm(), BacksteppingScalarArm(), X0, 1.0)


def test_empty_batch():
    with pytest.raises(ShapeError, match=r"x0 must hold at least one run; got shape \(0, 4\)"):
        run(x0=np.zeros((0, 4)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_x0_names_the_row(bad):
    x0 = np.array([X0[0], X0[0], X0[0]])
    x0[2, 1] = bad
    with pytest.raises(ParameterError, match=r"x0 must be finite; got non-finite entries in rows \[2\]"):
        run(x0=x0)


@pytest.mark.parametrize(
    "x0", [[["a", 2.0, 0.0, 0.0]], [[1.0, 2.0, 0.0], [1.0, 2.0, 0.0, 0.0]]], ids=["text", "ragged"]
)
def test_x0_that_is_not_an_array_of_numbers(x0):
    with pytest.raises(ParameterError, match="x0 must be an array of real numbers"):
        run(x0=x0)


# --- t_final and the solvers ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "t_final, match",
    [(0.0, "t_final must be > 0; got 0.0"), (-1.0, "t_final must be > 0; got -1.0"),
     (np.nan, "t_final must be finite; got nan"), (np.inf, "t_final must be finite; got inf"),
     ("ten", "t_final must be a real number; got 'ten'")],
)
def test_bad_t_final(t_final, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        run(t_final=t_final)


@pytest.mark.parametrize("cls", [Euler, RK4])
@pytest.mark.parametrize("dt, match", [(0.0, "dt must be > 0; got 0.0"), (-0.01, "dt must be > 0; got -0.01"),
                                       (np.nan, "dt must be finite; got nan")])
def test_bad_dt(cls, dt, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        cls(dt=dt)


@pytest.mark.parametrize("cls", [Euler, RK4])
def test_dt_longer_than_t_final(cls):
    with pytest.raises(ParameterError, match=re.escape("dt must be <= t_final = 1.0; got dt = 2.0")):
        run(solver=cls(dt=2.0))


@pytest.mark.parametrize(
    "kwargs, match",
    [({"rtol": 0.0}, "rtol must be > 0; got 0.0"), ({"rtol": -1e-6}, "rtol must be > 0; got -1e-06"),
     ({"rtol": 1e-16}, "rtol must be >= 1e-14 (double precision); got 1e-16"),
     ({"rtol": np.inf}, "rtol must be finite"), ({"atol": 0.0}, "atol must be > 0; got 0.0"),
     ({"max_steps": 0}, "max_steps must be a positive integer; got 0"),
     ({"max_steps": 2.5}, "max_steps must be a positive integer; got 2.5"),
     ({"first_step": -1.0}, "first_step must be > 0; got -1.0"), ({"max_step": 0.0}, "max_step must be > 0; got 0.0")],
)
def test_bad_dopri5_settings(kwargs, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        Dopri5(**kwargs)


@pytest.mark.parametrize(
    "solver", ["rk4", Dopri5, Euler, object(), 0.01], ids=["string", "class", "fixed-step-class", "object", "number"]
)
def test_solver_that_is_not_a_solver_object(solver):
    expected = "solver must be Euler(dt=...), RK4(dt=...) or Dopri5(...); got"
    with pytest.raises(ParameterError, match=re.escape(expected)):
        run(solver=solver)


def test_options_are_keyword_only():
    with pytest.raises(TypeError, match="positional"):
        simulate(ARM, LAW, X0, 1.0, Dopri5())  # type: ignore[misc]


# --- t_eval ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "t_eval, match",
    [([0.0, 0.5, 1.5], "t_eval must lie in [0, t_final = 1.0]; got [0.0, 1.5]"),
     ([-0.1, 0.5], "t_eval must lie in [0, t_final = 1.0]; got [-0.1, 0.5]"),
     ([0.0, np.nan], "t_eval must be finite; entries [1] are not"),
     ([0.0, 0.5, 0.4], "t_eval must be strictly increasing"),
     ([0.0, 0.5, 0.5], "t_eval must be strictly increasing")],
    ids=["above", "below", "nan", "decreasing", "repeated"],
)
def test_bad_t_eval_values(t_eval, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        run(t_eval=t_eval)


@pytest.mark.parametrize("t_eval, shape", [([[0.0, 0.5]], "(1, 2)"), ([], "(0,)"), (0.5, "()")])
def test_bad_t_eval_shape(t_eval, shape):
    expected = f"t_eval must be a non-empty 1-D array of times; got shape {shape}"
    with pytest.raises(ShapeError, match=re.escape(expected)):
        run(t_eval=t_eval)


# --- sample_period, divergence_bound ----------------------------------------------------------
@pytest.mark.parametrize(
    "Ts, match",
    [(0.0, "sample_period must be > 0; got 0.0"), (-0.1, "sample_period must be > 0; got -0.1"),
     (np.nan, "sample_period must be finite; got nan"), (2.0, "sample_period must be <= t_final = 1.0; got 2.0")],
)
def test_bad_sample_period(Ts, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        run(sample_period=Ts)


@pytest.mark.parametrize("bound, match", [(0.0, "divergence_bound must be > 0; got 0.0"),
                                          (np.nan, "divergence_bound must be finite; got nan")])
def test_bad_divergence_bound(bound, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        run(divergence_bound=bound)


# --- plant / controller pairing ------------------------------------------------------------------
@pytest.mark.parametrize(
    "plant, ctrl, x0, match",
    [(ScalarArm(), PassivityArm(), [[1.0, 0.0, 0.0]], "PassivityArm controls a TwoLinkArm; got plant ScalarArm"),
     (TwoLinkArm(), PassivityAttitude(), X0, "PassivityAttitude controls a RigidBody; got plant TwoLinkArm"),
     (RigidBody(), BacksteppingScalarArm(), [[0.0] * 6],
      "BacksteppingScalarArm controls a ScalarArm; got plant RigidBody")],
)
def test_controller_paired_with_the_wrong_plant(plant, ctrl, x0, match):
    with pytest.raises(IncompatibleSystemError, match=re.escape(match)):
        simulate(plant, ctrl, x0, 1.0)


def test_object_that_is_not_a_lasalle_controller():
    expected = "simulate runs the compiled closed loops of .*; got controller object"
    with pytest.raises(IncompatibleSystemError, match=expected) as info:
        simulate(ARM, object(), X0, 1.0)
    for name in ("PassivityArm", "BacksteppingScalarArm", "PassivityAttitude"):  # the valid choices are listed
        assert name in str(info.value)


def test_errors_are_lasalle_errors_and_builtins():
    """Callers can catch LasalleError, or the builtin each subclasses."""
    with pytest.raises(ValueError):
        run(t_final=-1.0)
    with pytest.raises(TypeError):
        simulate(ScalarArm(), LAW, [[1.0, 0.0, 0.0]], 1.0)
    for exc in (ParameterError, ShapeError, IncompatibleSystemError):
        assert issubclass(exc, LasalleError)


# --- the boundary values are accepted ------------------------------------------------------------
def test_boundary_values_are_accepted():
    """dt = t_final (one step), sample_period = t_final (one sample), t_eval = [0, t_final]."""
    a = run(solver=Euler(dt=1.0))
    assert a.status[0] == Status.OK and a.n_steps[0] == 1 and a.t.tolist() == [0.0, 1.0]
    b = run(solver=Dopri5(), sample_period=1.0, t_eval=[0.0, 1.0])
    assert b.status[0] == Status.OK
    # t = t_final = Ts is a sample instant: the row there holds the new sample, u(x(Ts))
    np.testing.assert_allclose(b.u[0], LAW.u(ARM, b.x[0]), rtol=1e-12)
    c = run(t_eval=[1.0])
    assert c.x.shape == (1, 1, 4) and np.all(np.isfinite(c.x))
    d = run(solver=Dopri5(rtol=1e-14, atol=1e-16), t_eval=[0.0, 0.1], t_final=0.1)
    assert d.status[0] == Status.OK


def test_x0_outside_divergence_bound_is_rejected():
    """A start already outside the bound is bad input, not a run that 'diverged' at t = 0."""
    with pytest.raises(ParameterError, match=re.escape("x0 rows [1] already lie outside divergence_bound = 3")):
        simulate(TwoLinkArm(), PassivityArm(), [[1.0, 2.0, 0.0, 0.0], [4.0, 0.0, 0.0, 0.0]], 1.0,
                 divergence_bound=3.0)
