r"""Region-of-attraction estimate for a certificate that holds only locally.

The estimate is the sublevel set :math:`\Omega_c = \{V \le c\}` around the equilibrium with
the largest ``c`` such that V_dot <= 0 on it and it lies inside the box.  Such a set is
positively invariant, and by LaSalle's principle every trajectory from it tends to the largest
invariant set in ``{V_dot = 0}`` (the equilibrium for the report's designs, see the controller
pages).  Steps:

1. **Local analysis** at the equilibrium ``x*``, exactly with SymPy: if ``V_dot(x*) > 0``, its
   gradient is non-zero, or its Hessian has a positive eigenvalue, then V_dot > 0 at states
   arbitrarily close to ``x*`` and no level set is certified (``c = 0``), with a witness state.
2. **Search**: ``8 * samples`` scrambled Sobol points of the box; ``c_viol`` is the least V
   over the points with V_dot > tol (``tol = 1e-9 * max(1, max |V_dot|)`` over the samples),
   lowered by SLSQP (minimise V subject to V_dot >= tol); ``c_box`` the least V on the box's
   faces (sampled, then L-BFGS-B on each face).  ``c = min(c_viol, c_box)``.
3. **Validation**: ``samples`` independent uniform states of ``{V <= c}`` (rejection from the
   smallest box ``x* + s (box - x*)``, ``s = 1, 1/2, 1/4, ...``, whose faces keep V > c) must
   all show V_dot <= tol; a violation lowers ``c`` to its V and the draw is repeated (five
   rounds at most).  With none among ``n`` draws, the fraction of ``Omega_c`` (by volume) where
   V_dot > 0 is at most ``1 - alpha**(1/n) ~ -ln(alpha)/n`` with confidence ``1 - alpha``
   (the rule of three: about 3/n at 95 %).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp
from numpy.typing import NDArray
from scipy.optimize import minimize

from ._sym import exact
from .certificate import Box, Evidence, RegionEstimate, RegionOptions, numpy_function
from .search import gradient_fn, sobol

Fn = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def local_analysis(
    states: Sequence[sp.Symbol], V_dot: sp.Expr, equilibrium: Sequence[float], box: Box
) -> tuple[Evidence, tuple[float, ...] | None]:
    """Value, gradient and Hessian of V_dot at the equilibrium (exact), and a witness if V_dot > 0 nearby."""
    point = {s: exact(v) for s, v in zip(states, equilibrium)}
    value = float(sp.N(V_dot.xreplace(point), 30))
    grad = np.array([float(sp.N(sp.diff(V_dot, s).xreplace(point), 30)) for s in states])
    H = np.array(
        [[float(sp.N(sp.diff(V_dot, a, b).xreplace(point), 30)) for b in states] for a in states]
    )
    H = 0.5 * (H + H.T)
    eig, vec = np.linalg.eigh(H)
    scale = max(1.0, float(np.max(np.abs(H))))
    fn = numpy_function(states, V_dot)
    x0 = np.array(equilibrium, dtype=np.float64)
    direction = None
    if value > 1e-12:
        what = f"V_dot(x*) = {value:.6g} > 0"
    elif np.max(np.abs(grad)) > 1e-12 * scale:
        what = f"grad V_dot(x*) = {np.round(grad, 6).tolist()} is not zero"
        direction = grad / np.linalg.norm(grad)
    elif eig[-1] > 1e-9 * scale:
        what = (f"the Hessian of V_dot at x* has the positive eigenvalue {eig[-1]:.6g} "
                f"(eigenvector {np.round(vec[:, -1], 4).tolist()})")
        direction = vec[:, -1]
    else:
        return Evidence(
            name="local",
            statement=(
                "V_dot is locally non-positive to second order at the equilibrium: V_dot(x*) = 0, "
                f"grad = 0, Hessian eigenvalues {np.round(eig, 6).tolist()} <= 0"
            ),
            holds=True,
        ), None
    witness = tuple(float(v) for v in x0)
    if direction is not None:
        for t in 10.0 ** -np.arange(1, 9):
            for sgn in (1.0, -1.0):
                x = x0 + sgn * t * direction
                if box.contains(x) and float(fn(x)) > 0:
                    witness = tuple(float(v) for v in x)
                    break
            else:
                continue
            break
    return Evidence(
        name="local",
        statement=f"V_dot > 0 arbitrarily close to the equilibrium x* = {tuple(equilibrium)}: {what}, "
        "so no level set of V around x* is certified",
        holds=False,
    ), witness


def _face_minimum(Vfn: Fn, Vgrad, box: Box, n: int, seed: int) -> tuple[float, NDArray[np.float64]]:
    """Least V on the faces of ``box``: sampled, then refined by L-BFGS-B within each face."""
    d = len(box.names)
    best, best_x = math.inf, box.lo.copy()
    per_face = max(64, n // (2 * d))
    for i in range(d):
        for side, value in ((0, box.lower[i]), (1, box.upper[i])):
            X = sobol(box, per_face, seed + 2 * i + side)
            X[:, i] = value
            v = Vfn(X)
            v = np.where(np.isfinite(v), v, np.inf)
            for j in np.argsort(v)[:2]:
                bounds = [(a, b) if k != i else (value, value) for k, (a, b) in enumerate(zip(box.lower, box.upper))]
                res = minimize(lambda x: float(Vfn(x)), X[j], jac=lambda x: Vgrad(x), method="L-BFGS-B",
                               bounds=bounds, options={"maxiter": 100})
                x = np.clip(res.x, box.lo, box.hi)
                x[i] = value
                fx = float(Vfn(x))
                if fx < v[j]:
                    v[j] = fx
                    X[j] = x
            k = int(np.argmin(v))
            if v[k] < best:
                best, best_x = float(v[k]), X[k].copy()
    return best, best_x


def _lowest_violation(Vfn: Fn, Vgrad, Dfn: Fn, Dgrad, box: Box, X, V, D, tol: float):
    viol = np.flatnonzero(D > tol)
    if viol.size == 0:
        return math.inf, None
    order = viol[np.argsort(V[viol])]
    c, wit = float(V[order[0]]), X[order[0]].copy()
    for j in order[:4]:
        res = minimize(
            lambda x: float(Vfn(x)), X[j], jac=lambda x: Vgrad(x), method="SLSQP",
            bounds=list(zip(box.lower, box.upper)),
            constraints=[{"type": "ineq", "fun": lambda x: float(Dfn(x)) - tol, "jac": lambda x: Dgrad(x)}],
            options={"maxiter": 200},
        )
        x = np.clip(res.x, box.lo, box.hi)
        if float(Dfn(x)) > tol and float(Vfn(x)) < c:
            c, wit = float(Vfn(x)), x
    return c, wit


def _shrunk(box: Box, center: NDArray[np.float64], s: float) -> Box:
    return Box(names=box.names, lower=tuple(center + s * (box.lo - center)), upper=tuple(center + s * (box.hi - center)))


def estimate_region(
    states: Sequence[sp.Symbol],
    V: sp.Expr,
    V_dot: sp.Expr,
    equilibrium: Sequence[float],
    box: Box,
    options: RegionOptions,
) -> tuple[RegionEstimate, Evidence]:
    """The region estimate and the local-analysis evidence (gains already numeric)."""
    local, witness = local_analysis(states, V_dot, equilibrium, box)
    n = int(options.samples)
    if not local.holds:
        return RegionEstimate(
            c=0.0, samples=0, alpha=options.alpha, violation_bound=1.0, limited_by="violation",
            sample_box=None, witness=witness, reason=local.statement,
        ), local
    Vfn, Dfn = numpy_function(states, V), numpy_function(states, V_dot)
    Vgrad, Dgrad = gradient_fn(states, V), gradient_fn(states, V_dot)
    x0 = np.array(equilibrium, dtype=np.float64)
    if not box.contains(x0):
        return RegionEstimate(
            c=0.0, samples=0, alpha=options.alpha, violation_bound=1.0, limited_by="box",
            sample_box=None, witness=None, reason=f"the equilibrium {tuple(equilibrium)} lies outside the box",
        ), local
    X = sobol(box, 8 * n, options.seed)
    V_s, D_s = Vfn(X), Dfn(X)
    tol = 1e-9 * max(1.0, float(np.nanmax(np.abs(D_s))))
    c_viol, wit = _lowest_violation(Vfn, Vgrad, Dfn, Dgrad, box, X, V_s, D_s, tol)
    c_box, box_x = _face_minimum(Vfn, Vgrad, box, 2 * n, options.seed + 1)
    limited_by = "violation" if c_viol < c_box else "box"
    c = min(c_viol, c_box)
    witness_x = wit if limited_by == "violation" else box_x
    if not c > 1e-12:
        return RegionEstimate(
            c=0.0, samples=0, alpha=options.alpha, violation_bound=1.0, limited_by=limited_by,
            sample_box=None, witness=tuple(map(float, witness_x)),
            reason=f"V_dot > 0 (or the box's face) at V = {c:.3g}: no level set is certified",
        ), local
    rng = np.random.default_rng(options.seed)
    for _ in range(5):
        sbox = box
        s = 1.0
        while s > 1e-6:
            trial = _shrunk(box, x0, s / 2)
            fmin, _ = _face_minimum(Vfn, Vgrad, trial, 256, options.seed + 2)
            if not fmin > c:
                break
            sbox, s = trial, s / 2
        accepted = np.empty((0, len(states)))
        draws = 0
        while accepted.shape[0] < n and draws < 400 * n:
            U = sbox.lo + (sbox.hi - sbox.lo) * rng.random((4 * n, len(states)))
            draws += U.shape[0]
            accepted = np.vstack([accepted, U[Vfn(U) <= c]])
        accepted = accepted[:n]
        bad = Dfn(accepted) > tol
        if not np.any(bad):
            m = accepted.shape[0]
            bound = 1.0 - options.alpha ** (1.0 / m) if m > 0 else 1.0
            conf = f"{100 * (1 - options.alpha):g} %"
            reason = (
                f"{m} independent uniform states of {{V <= {c:.6g}}} all had V_dot <= {tol:.1g}: with "
                f"confidence {conf} V_dot > 0 on at most {100 * bound:.3g} % of it (by volume); c is "
                + ("limited by a state with V_dot > 0" if limited_by == "violation" else "limited by the box")
            )
            if m < n:
                reason += f" (only {m} of {n} asked-for samples were found in the set after {draws} draws)"
            return RegionEstimate(
                c=float(c), samples=m, alpha=options.alpha, violation_bound=float(bound), limited_by=limited_by,
                sample_box=sbox, witness=tuple(map(float, witness_x)), reason=reason,
            ), local
        Vb = Vfn(accepted[bad])
        k = int(np.argmin(Vb))
        c, witness_x, limited_by = float(Vb[k]), accepted[bad][k], "violation"
        if not c > 1e-12:
            break
    return RegionEstimate(
        c=0.0, samples=0, alpha=options.alpha, violation_bound=1.0, limited_by="violation", sample_box=None,
        witness=tuple(map(float, witness_x)),
        reason="states with V_dot > 0 keep appearing at ever smaller V: no level set is certified",
    ), local
