r"""Exact linearisation of a declared system, from the SymPy form of the formulas it simulates.

:func:`linearize` differentiates the plant's ``f(p, x, u)`` (and the controller's
``control(p, c, x)``) symbolically, with the parameters as exact rationals (``0.242 ->
121/500``), and evaluates the Jacobians at the operating point to 30 significant digits before
rounding them to float64: every entry is the correctly rounded value of the exact derivative
(up to the last of those 30 digits), not a finite difference.

.. math::

    \delta\dot x = A\,\delta x + B\,\delta u, \qquad
    A = \frac{\partial f}{\partial x}(x^*, u^*), \quad B = \frac{\partial f}{\partial u}(x^*, u^*)

and with a controller ``u = k(x)``: ``K = dk/dx (x*)`` and the closed loop
``A_cl = A + B K`` (the Jacobian of ``f(x, k(x))``, summed exactly before rounding).

The operating point
-------------------
* With a controller: ``x`` defaults to ``controller.equilibrium_state(plant)`` (the design's
  equilibrium: its ``equilibrium`` formula, else the set points and 0 elsewhere) and ``u`` is the
  law there, ``k(x)``; passing ``u`` as well is refused (the law decides it).
* Without a controller: ``x`` is required, and ``u`` defaults to the input that holds ``x`` at
  rest, found by Newton's method on ``f(x, u) = 0`` in ``u`` with the exact ``B`` (least squares
  when ``B`` is not square); if no input holds ``x``, :class:`~lasalle.ParameterError` says so.

A linearisation is a model of the deviations from an equilibrium, so by default the point
must be one: every ``|f_i(x, u)|`` must be at most :data:`EQUILIBRIUM_RTOL` times the first-order
size of ``f_i`` at the point, ``sum_j |A_ij x_j| + sum_k |B_ik| (|u_k| + sum_j |K_kj x_j|)``
(what rounding the point to float64 can leave).  ``require_equilibrium=False`` takes the
Jacobians at any point; :attr:`Linearization.f0` then holds the drift ``f(x, u)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, ShapeError

#: Significant digits of the evaluation of the exact Jacobians (then rounded to float64).
DIGITS = 30
#: A point is an equilibrium when ``|f_i| <= EQUILIBRIUM_RTOL * (first-order size of f_i)``.
EQUILIBRIUM_RTOL = 1e-8
#: Newton steps allowed when solving ``f(x, u) = 0`` for the holding input ``u``.
NEWTON_STEPS = 30


@dataclass(frozen=True, kw_only=True, eq=False)
class Linearization:
    """The exact linearisation of a plant (and of its closed loop) at an operating point.

    Attributes
    ----------
    A : (n, n) array
        ``df/dx`` at ``(x, u)`` [1/s, in the states' units].
    B : (n, m) array
        ``df/du`` at ``(x, u)``.
    K : (m, n) array or None
        ``dk/dx`` of the controller's law at ``x`` (``u ~ u* + K (x - x*)``); None without a
        controller.
    A_cl : (n, n) array or None
        ``A + B K``, the closed loop's Jacobian; None without a controller.
    grad_V : (n,) array or None
        The gradient of the controller's ``V`` at ``x`` (0 at a minimum of ``V``); None without
        a controller.
    x : (n,) array
        The state linearised at.
    u : (m,) array
        The input there (the law's value with a controller).
    f0 : (n,) array
        ``f(x, u)``: zero to rounding at an equilibrium.
    eigenvalues : (n,) complex array
        Of ``A_cl`` with a controller, else of ``A``; sorted by real part, then imaginary part.
    state_names, state_units, input_names, input_units : tuple of str
        The plant's declared names and units, in the matrices' order.
    system : str
        The controller's ``name`` (or ``Plant/Controller``), or the plant's class name.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    K: NDArray[np.float64] | None
    A_cl: NDArray[np.float64] | None
    grad_V: NDArray[np.float64] | None
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    f0: NDArray[np.float64]
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    system: str
    eigenvalues: NDArray[np.complex128] = field(init=False)

    def __post_init__(self) -> None:
        for name in ("A", "B", "K", "A_cl", "grad_V", "x", "u", "f0"):
            a = getattr(self, name)
            if a is not None:
                a = np.array(a, dtype=np.float64)
                a.flags.writeable = False
                object.__setattr__(self, name, a)
        lam = np.linalg.eigvals(self.A_cl if self.A_cl is not None else self.A)
        lam = np.asarray(sorted(lam.astype(np.complex128), key=lambda z: (z.real, z.imag)), dtype=np.complex128)
        lam.flags.writeable = False
        object.__setattr__(self, "eigenvalues", lam)

    @property
    def closed_loop(self) -> bool:
        """Whether a controller was linearised too (``K``, ``A_cl`` and ``grad_V`` are set)."""
        return self.A_cl is not None

    @property
    def stable(self) -> bool:
        """Every eigenvalue has a negative real part (the equilibrium is locally exponentially
        stable, by Lyapunov's indirect method)."""
        return bool(np.all(self.eigenvalues.real < 0.0))

    def __repr__(self) -> str:
        what = "closed loop" if self.closed_loop else "open loop"
        lam = ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" if z.imag else f"{z.real:.4g}" for z in self.eigenvalues)
        return (f"Linearization({self.system}, {what}, x = {np.round(self.x, 6).tolist()}, "
                f"u = {np.round(self.u, 6).tolist()}, eigenvalues [{lam}])")


def linearize(plant: Any, controller: Any = None, x: ArrayLike | None = None, u: ArrayLike | None = None, *,
              require_equilibrium: bool = True) -> Linearization:
    """The exact Jacobians of ``plant`` (and of its closed loop under ``controller``) at a point.

    Parameters
    ----------
    plant : Plant
        A declared plant.
    controller : Controller, optional
        A controller designed for it; adds ``K``, ``A_cl`` and ``grad_V``.
    x : (n,) array, optional
        The state [the states' units].  Default: the controller's equilibrium; required
        without a controller.
    u : (m,) array, optional
        The input, without a controller only.  Default: the input that holds ``x`` at rest.
    require_equilibrium : bool
        Refuse a point that is not an equilibrium (default True; see the module docstring).

    Returns
    -------
    Linearization

    Raises
    ------
    ShapeError
        If ``x`` is not ``(n,)`` or ``u`` not ``(m,)``.
    ParameterError
        If ``x`` or ``u`` is not finite, ``x`` is missing without a controller, ``u`` is given
        with one, no input holds ``x`` at rest, the point is not an equilibrium (with
        ``require_equilibrium``), or a Jacobian is not finite there (a formula not
        differentiable at the point).
    IncompatibleSystemError
        If ``plant`` is not a declared plant, or ``controller`` is not designed for it.
    """
    import sympy as sp

    from .declare import Plant
    from .errors import IncompatibleSystemError
    from .verify._sym import exact, symbolic

    if not isinstance(plant, Plant):
        raise IncompatibleSystemError(f"linearize takes a declared lasalle.Plant; got plant {type(plant).__name__}")
    if not isinstance(require_equilibrium, bool):
        raise ParameterError(f"require_equilibrium must be True or False; got {require_equilibrium!r}")
    plant_cls = type(plant)
    n, m = plant_cls.n_states, plant_cls.n_inputs
    xs = tuple(sp.Symbol(s, real=True) for s in plant_cls.state_names)
    us = tuple(sp.Symbol(f"_u_{s}", real=True) for s in plant_cls.input_names)
    P = plant.symbolic_values()
    f = sp.Matrix([sp.sympify(v) for v in _tuple(symbolic(plant_cls.formula("f"))(P, xs, us))])
    A_sym, B_sym = f.jacobian(xs), f.jacobian(us)

    law = storage = None
    if controller is not None:
        from .sim.simulate import check_system
        from .verify.systems import system_name

        check_system(plant, controller, "linearize")
        if u is not None:
            raise ParameterError("u is the controller's law at x when a controller is given; pass u only "
                                 "without a controller (for the open loop)")
        formulas = type(controller).formulas_for(plant_cls)
        C = controller.symbolic_values()
        law = sp.Matrix([sp.sympify(v) for v in _tuple(symbolic(formulas["control"])(P, C, xs))])
        storage = sp.sympify(symbolic(formulas["storage"])(P, C, xs))
        system = system_name(plant, controller)
        x_val = _vector("x", controller.equilibrium_state(plant) if x is None else x, n, plant_cls.state_names)
    else:
        system = plant_cls.__name__
        if x is None:
            raise ParameterError(f"x is required without a controller: the state of {system} to linearise at "
                                 f"({', '.join(plant_cls.state_names)}); or give a controller, whose equilibrium "
                                 "is used")
        x_val = _vector("x", x, n, plant_cls.state_names)

    x_exact = {s: exact(v) for s, v in zip(xs, x_val)}

    def at(expr: Any, point: dict[Any, Any]) -> NDArray[np.float64]:
        out = sp.Matrix(expr).xreplace(point).evalf(DIGITS)
        return np.array([[_real(v) for v in row] for row in out.tolist()], dtype=np.float64)

    if law is not None:
        u_exact = {s: v for s, v in zip(us, law.xreplace(x_exact))}
        u_val = at(law, x_exact)[:, 0]
    elif u is not None:
        u_val = _vector("u", u, m, plant_cls.input_names)
        u_exact = {s: exact(v) for s, v in zip(us, u_val)}
    else:
        u_val = _holding_input(f, B_sym, xs, us, x_exact, x_val, plant_cls, require_equilibrium, at)
        u_exact = {s: exact(v) for s, v in zip(us, u_val)}

    point = {**x_exact, **u_exact}
    A, B, f0 = at(A_sym, point), at(B_sym, point), at(f, point)[:, 0]
    K = A_cl = grad_V = None
    if law is not None:
        K_sym = law.jacobian(xs)
        K = at(K_sym, x_exact)
        A_cl = at(A_sym.xreplace(point) + B_sym.xreplace(point) * K_sym.xreplace(x_exact), {})
        grad_V = at(sp.Matrix([storage]).jacobian(xs), x_exact)[0]
    for name, a in (("A", A), ("B", B), ("K", K), ("A_cl", A_cl), ("grad_V", grad_V), ("f(x, u)", f0)):
        if a is not None and not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(np.atleast_2d(a)))[0].tolist()
            raise ParameterError(
                f"{name} is not finite at x = {x_val.tolist()}, u = {u_val.tolist()} (entry {bad}): a formula of "
                f"{system} is not differentiable (or not defined) there; linearise at another point",
                fields=("x",))
    if require_equilibrium:
        _check_equilibrium(f0, A, B, K, x_val, u_val, plant_cls, system, closed=law is not None)
    return Linearization(
        A=A, B=B, K=K, A_cl=A_cl, grad_V=grad_V, x=x_val, u=u_val, f0=f0, state_names=plant_cls.state_names,
        state_units=plant_cls.state_units, input_names=plant_cls.input_names, input_units=plant_cls.input_units,
        system=system,
    )


def _tuple(v: Any) -> tuple[Any, ...]:
    return tuple(v) if isinstance(v, (tuple, list)) else (v,)


def _real(v: Any) -> float:
    """A SymPy number evaluated to :data:`DIGITS` digits as a float (NaN if not a finite real)."""
    try:
        z = complex(v)
    except (TypeError, ValueError):
        return math.nan
    if z.imag != 0.0 or not math.isfinite(z.real):
        return math.nan
    return z.real


def _vector(name: str, value: Any, size: int, names: Sequence[str]) -> NDArray[np.float64]:
    """``value`` as a finite ``(size,)`` float array, or a ShapeError / ParameterError naming ``name``."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be {size} numbers ({', '.join(names)}); got {value!r}",
                             fields=(name,)) from None
    if a.shape != (size,):
        raise ShapeError(f"{name} must have shape ({size},) ({', '.join(names)}); got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = [n for n, v in zip(names, a) if not math.isfinite(v)]
        raise ParameterError(f"{name} must be finite; got {a.tolist()} ({', '.join(bad)} not finite)", fields=(name,))
    return a


def _scale(A: NDArray[np.float64], B: NDArray[np.float64], K: NDArray[np.float64] | None,
           x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """The first-order size of ``f`` at the point: ``sum_j |A_ij x_j| + sum_k |B_ik| (|u_k| + sum_j |K_kj x_j|)``."""
    ku = np.abs(u) + (np.abs(K) @ np.abs(x) if K is not None else 0.0)
    return np.abs(A) @ np.abs(x) + np.abs(B) @ ku


def _check_equilibrium(f0: NDArray[np.float64], A: NDArray[np.float64], B: NDArray[np.float64],
                       K: NDArray[np.float64] | None, x: NDArray[np.float64], u: NDArray[np.float64],
                       plant_cls: type, system: str, *, closed: bool) -> None:
    bound = EQUILIBRIUM_RTOL * _scale(A, B, K, x, u)
    bad = np.abs(f0) > bound
    if not np.any(bad):
        return
    rates = ", ".join(f"f[{n}] = {v:.6g}" for n, v, b in zip(plant_cls.state_names, f0, bad) if b)
    what = "the closed loop" if closed else "the plant at this input"
    raise ParameterError(
        f"x = {x.tolist()} (u = {u.tolist()}) is not an equilibrium of {what} ({system}): {rates}; linearise at an "
        "equilibrium, or pass require_equilibrium=False to take the Jacobians at any point",
        fields=("x",))


def _holding_input(f: Any, B_sym: Any, xs: tuple[Any, ...], us: tuple[Any, ...], x_exact: dict[Any, Any],
                   x_val: NDArray[np.float64], plant_cls: type, require: bool, at: Any) -> NDArray[np.float64]:
    """The input ``u`` with ``f(x, u) = 0``: Newton's method in ``u`` from 0 with the exact ``B``
    (least squares where ``B`` is not square or singular)."""
    from .verify._sym import exact

    fx = f.xreplace(x_exact)
    Bx = B_sym.xreplace(x_exact)
    u = np.zeros(len(us))
    r = np.full(len(xs), np.inf)
    for _ in range(NEWTON_STEPS):
        point = {s: exact(v) for s, v in zip(us, u)}
        r = at(fx, point)[:, 0]
        Bk = at(Bx, point)
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(Bk))):
            break
        step = np.linalg.lstsq(Bk, r, rcond=None)[0]
        u_new = u - step
        if np.all(np.abs(u_new - u) <= 4 * np.finfo(np.float64).eps * np.maximum(np.abs(u_new), 1e-300)):
            u = u_new
            break
        u = u_new
    if not require:
        return u
    point = {s: exact(v) for s, v in zip(us, u)}
    r = at(fx, point)[:, 0]
    A = at(f.jacobian(xs).xreplace(x_exact), point)
    Bk = at(Bx, point)
    bound = EQUILIBRIUM_RTOL * _scale(A, Bk, None, x_val, u)
    if np.all(np.isfinite(r)) and np.all(np.abs(r) <= bound):
        return u
    rates = ", ".join(f"f[{n}] = {v:.6g}" for n, v in zip(plant_cls.state_names, r))
    raise ParameterError(
        f"no input holds x = {x_val.tolist()} of {plant_cls.__name__} at rest: the least-squares input "
        f"u = {u.tolist()} leaves {rates}; give an equilibrium state x, or u with require_equilibrium=False",
        fields=("x",))
