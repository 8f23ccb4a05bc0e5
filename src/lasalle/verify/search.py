"""The refutation search: a state in the box where V_dot > 0, confirmed at high precision.

1. ``Search.samples`` scrambled Sobol points (``scipy.stats.qmc.Sobol``, seeded) in the box;
2. from the ``Search.starts`` points with the largest V_dot, L-BFGS-B maximises V_dot inside
   the box (gradient from SymPy);
3. the best point is rounded to the fewest decimals that keep at least half its V_dot (a
   readable state), then V_dot is evaluated again at the *exact rational* coordinates of that
   state with SymPy to ``Search.digits`` significant digits: it must be positive, beyond
   ``10**(-digits/2)``, for the point to count.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.stats import qmc

from ._sym import exact
from .certificate import Box, Counterexample, Search, numpy_function


def sobol(box: Box, n: int, seed: int) -> NDArray[np.float64]:
    """``2**ceil(log2 n)`` scrambled Sobol points in ``box``: ``(N, len(box.names))``."""
    d = len(box.names)
    m = max(4, math.ceil(math.log2(max(n, 2))))
    u = qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)
    return box.lo + (box.hi - box.lo) * u


def high_precision(expr: sp.Expr, states: Sequence[sp.Symbol], x: Sequence[float], digits: int) -> sp.Float:
    """``expr`` at the exact rational point written by ``x`` (decimal form), to ``digits`` digits."""
    point = {s: exact(v) for s, v in zip(states, x)}
    return sp.N(expr.xreplace(point), digits)


def maximise(fn, grad, box: Box, starts: NDArray[np.float64]) -> list[tuple[NDArray[np.float64], float]]:
    """Local maxima of ``fn`` inside ``box`` from each start (L-BFGS-B), best first."""
    bounds = list(zip(box.lower, box.upper))
    out = []
    for x0 in starts:
        def neg(x):
            v = float(fn(x))
            return -v if math.isfinite(v) else 1e300

        def neg_grad(x):
            g = np.array(grad(x), dtype=np.float64)
            return -np.where(np.isfinite(g), g, 0.0)

        res = minimize(neg, x0, jac=neg_grad, method="L-BFGS-B", bounds=bounds, options={"maxiter": 200})
        x = np.clip(res.x, box.lo, box.hi)
        v = float(fn(x))
        if math.isfinite(v):
            out.append((x, v))
    out.sort(key=lambda p: -p[1])
    return out


def gradient_fn(states: Sequence[sp.Symbol], expr: sp.Expr):
    """NumPy gradient of ``expr``: ``x (n,) -> (n,)``."""
    parts = [numpy_function(states, sp.diff(expr, s)) for s in states]
    return lambda x: np.array([float(p(x)) for p in parts])


def _readable(fn, box: Box, x: NDArray[np.float64], value: float) -> NDArray[np.float64]:
    for d in range(0, 9):
        xr = np.clip(np.round(x, d), box.lo, box.hi)
        v = float(fn(xr))
        if math.isfinite(v) and v >= 0.5 * value:
            return xr
    return x


def find_counterexample(
    states: Sequence[sp.Symbol], V_dot: sp.Expr, V: sp.Expr, box: Box, search: Search
) -> Counterexample | None:
    """A state of ``box`` where the numeric ``V_dot`` (gains substituted) is > 0, or None."""
    if not V_dot.free_symbols & set(states):
        value = sp.N(V_dot, search.digits)
        if value.is_real and value > 0:
            x = tuple(0.5 * (a + b) for a, b in zip(box.lower, box.upper))
            return Counterexample(x=x, V_dot=float(value), V_dot_digits=str(value), V=float(numpy_function(states, V)(x)))
        return None
    fn = numpy_function(states, V_dot)
    X = sobol(box, search.samples, search.seed)
    vals = fn(X)
    vals = np.where(np.isfinite(vals), vals, -np.inf)
    best = X[np.argsort(-vals)[: search.starts]]
    candidates = maximise(fn, gradient_fn(states, V_dot), box, best)
    candidates += [(X[i], float(vals[i])) for i in np.argsort(-vals)[: search.starts]]
    candidates.sort(key=lambda p: -p[1])
    threshold = sp.Float(10) ** (-(search.digits // 2))
    Vfn = numpy_function(states, V)
    for x, v in candidates[: search.starts]:
        if not v > 0:
            break
        xr = _readable(fn, box, x, v)
        xs = tuple(float(a) for a in xr)
        hp = high_precision(V_dot, states, xs, search.digits)
        if hp.is_real and hp > threshold:
            return Counterexample(x=xs, V_dot=float(hp), V_dot_digits=str(hp), V=float(Vfn(np.array(xs))))
    return None
