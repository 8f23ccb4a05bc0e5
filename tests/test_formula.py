"""lasalle._formula: one formula source, run as plain Python on arrays and symbols, and compiled."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lasalle import PassivityArm, TwoLinkArm
from lasalle._formula import jit, pure
from lasalle.declare.formulas import sympy_namespace
from lasalle.systems import two_link as tl

SYMPY = sympy_namespace()


def test_nested_formulas_are_rebound():
    """PassivityArm's law calls gravity_entries by name; with symbols, NumPy's cos there would raise,
    so getting an expression proves the rebinding."""
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2")
    law = PassivityArm.formula("control")
    u1, u2 = pure(law, SYMPY)(TwoLinkArm().values(), PassivityArm().values(), (q1, q2, dq1, dq2))
    assert isinstance(u1, sp.Expr) and u1.has(sp.cos(q1)) and u1.has(sp.tanh(dq1))
    # the same source on floats gives the compiled kernel's numbers (closed form at q_ref: g(q_ref))
    g1, g2 = pure(tl.gravity_entries)(TwoLinkArm().values(), 0.4, 0.0)
    # (m1 + m2) l1 + m2 l2 = 2.2 kg m and m2 l2 = 0.6 kg m, times g cos(0.4)
    np.testing.assert_allclose((g1, g2), (2.2 * 9.81 * np.cos(0.4), 0.6 * 9.81 * np.cos(0.4)), rtol=1e-14)


def test_the_compiled_form_equals_the_python_form():
    """jit(f) runs the same bytecode in Numba: the same doubles up to libm's rounding (1 ulp of
    each cos, well within 1e-14 relative of these O(10) torques)."""
    law = PassivityArm.formula("control")
    p, c, x = TwoLinkArm().values(), PassivityArm().values(), (1.0, 2.0, 0.1, -0.2)
    np.testing.assert_allclose(jit(law)(p, c, x), pure(law)(p, c, x), rtol=1e-14)


def test_constant_hook_maps_float_literals():
    """With constant=Rational, 0.5 in the storage stays exact (V is a polynomial with rational
    coefficients in the symbols)."""
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2")
    V = pure(PassivityArm.formula("storage"), SYMPY, constant=lambda c: sp.Rational(repr(c)))(
        TwoLinkArm().symbolic_values(), PassivityArm().symbolic_values(), (q1, q2, dq1, dq2))
    assert not V.atoms(sp.Float)


def test_pure_rejects_non_functions():
    with pytest.raises(TypeError, match="expected a formula"):
        pure(42)
