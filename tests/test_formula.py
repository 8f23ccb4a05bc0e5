"""lasalle._formula.pure: one formula source, run as plain Python on arrays and symbols."""

from __future__ import annotations

import types

import numpy as np
import pytest
import sympy as sp

from lasalle import PassivityArm, TwoLinkArm
from lasalle._formula import pure
from lasalle.controllers import passivity as ps
from lasalle.plants import two_link as tl

SYMPY = types.SimpleNamespace(cos=sp.cos, sin=sp.sin, tanh=sp.tanh, log=sp.log, log1p=lambda x: sp.log(1 + x))


def test_nested_formulas_called_through_a_module_are_rebound():
    """arm_control calls tl.gravity_entries through the module; with symbols, a compiled
    dispatcher there would raise, so getting an expression proves the rebinding."""
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2")
    u1, u2 = pure(ps.arm_control, SYMPY)(list(TwoLinkArm().params()), list(PassivityArm().params()), q1, q2, dq1, dq2)
    assert isinstance(u1, sp.Expr) and u1.has(sp.cos(q1)) and u1.has(sp.tanh(dq1))
    # the same source on floats gives the compiled kernel's numbers (closed form at q_ref: g(q_ref))
    g1, g2 = pure(tl.gravity_entries)(TwoLinkArm().params(), 0.4, 0.0)
    # (m1 + m2) l1 + m2 l2 = 2.2 kg m and m2 l2 = 0.6 kg m, times g cos(0.4)
    np.testing.assert_allclose((g1, g2), (2.2 * 9.81 * np.cos(0.4), 0.6 * 9.81 * np.cos(0.4)), rtol=1e-14)


def test_constant_hook_maps_float_literals():
    """With constant=Rational, 0.5 in arm_storage stays exact (V is a polynomial with rational
    coefficients in the symbols)."""
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2")
    pp = [sp.Rational(5, 2), sp.Rational(3, 2), sp.Rational(2, 5), sp.Rational(2, 5), sp.Rational(981, 100), 0, 0, 0, 0]
    pc = [10, 0, 0, 10, 1, sp.Rational(2, 5), 0]
    V = pure(ps.arm_storage, SYMPY, constant=lambda c: sp.Rational(repr(c)))(pp, pc, q1, q2, dq1, dq2)
    assert not V.atoms(sp.Float)


def test_pure_rejects_non_functions():
    with pytest.raises(TypeError, match="pure\\(\\) expects a function decorated with @formula"):
        pure(42)
