"""``verify(plant, controller)``: is the design's Lyapunov / storage function a certificate?"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError
from .certificate import (
    Box,
    Certificate,
    Counterexample,
    Evidence,
    RegionOptions,
    Search,
    Term,
    Verdict,
    numpy_function,
)

if TYPE_CHECKING:
    import sympy as sp

    from .rules import Decomposition
    from .systems import ClosedLoop, CoordinateChange

_DEFAULT_SEARCH = Search()
_DEFAULT_REGION = RegionOptions()


def verify(
    plant: Any,
    controller: Any,
    *,
    control: Callable[..., Any] | None = None,
    box: Box | Mapping[str, tuple[float, float]] | None = None,
    search: Search = _DEFAULT_SEARCH,
    region: RegionOptions | None = _DEFAULT_REGION,
    premises: bool = True,
) -> Certificate:
    """Check symbolically that the controller's V decreases along the closed loop.

    V_dot = grad V . f(x) is built with SymPy from the plant's and the controller's own formulas,
    simplified, and split into terms.  ``proven`` when every term is shown <= 0 by the rules of
    :mod:`lasalle.verify.rules`; otherwise a state with V_dot > 0 is searched for in ``box``
    (``refuted`` when one is found and confirmed at high precision, ``unknown`` if not), and
    the largest level set of V on which V_dot <= 0 is estimated by sampling.

    Parameters
    ----------
    plant, controller
        A declared plant and a controller designed for it (``Pendulum()`` with
        ``PendulumPassivity()``, ``TwoLinkArm()`` with ``PassivityArm()`` ...).
    control : formula, optional
        A law replacing the controller's, ``control(p, c, x) -> (u1, ...)`` (see
        :func:`lasalle.verify.systems.closed_loop`): e.g. a perturbed law for a mutation test.
    box : Box or mapping, optional
        Where to search, in the simulator's state order; a mapping ``{"dq": (-5, 5)}``
        replaces those states' default bounds (see ``docs/verify.md`` for the defaults).
    search : Search
        Sampler size, local starts, seed and digits of the refutation search.
    region : RegionOptions or None
        Sampling of the region-of-attraction estimate; None skips it.
    premises : bool
        Also establish the rest of the stability argument (default True): V positive definite
        and radially unbounded, LaSalle's invariance step, a rigorous proof of V_dot <= 0 on the
        box where the term rules stop, a certified level set, and the conclusion
        (:mod:`lasalle.verify.stability`).  False checks V_dot only (faster).

    Returns
    -------
    Certificate

    Raises
    ------
    IncompatibleSystemError
        If the objects are not declarations or do not belong together.
    ParameterError
        If ``box`` names a state the plant does not have or has bad bounds, or an option is
        of the wrong type.
    """
    if not isinstance(search, Search):
        raise ParameterError(f"search must be a Search(...); got {search!r}")
    if region is not None and not isinstance(region, RegionOptions):
        raise ParameterError(f"region must be a RegionOptions(...) or None; got {region!r}")
    # SymPy and SciPy's optimisers load here, so that ``import lasalle`` stays fast
    from ._sym import exact
    from .region import estimate_region
    from .search import find_counterexample
    from .systems import closed_loop

    loop = closed_loop(plant, controller, control=control)
    the_box = _box(loop, box)
    dec, change = _prove(loop)
    V_dot = _original(dec.expr, change)
    terms = tuple(Term(_original(t.expr, change), t.rule, t.holds) for t in dec.terms)
    evidence = list(loop.evidence)
    denominator = _original(dec.denominator, change)
    if denominator != 1:
        evidence.append(Evidence(
            name="denominator",
            statement=f"V_dot = N / D with D = {denominator}"
            + (f" > 0: {dec.denominator_positive}" if dec.denominator_positive else ", whose sign is not shown"),
            holds=dec.denominator_positive is not None,
            expr=denominator,
        ))
    if change is not None and dec.proven:
        evidence.append(Evidence(
            name="coordinates",
            statement=f"proven in {change.meaning}: {change.new} = {change.inverse}; "
            f"in these coordinates V_dot = {dec.expr}",
            holds=True,
            expr=change.inverse,
        ))
    gains_subs = {g: exact(v) for g, v in loop.gains.items()}
    V_dot_num = V_dot.xreplace(gains_subs)
    V_num = loop.V.xreplace(gains_subs)
    if loop.passivity is not None:
        evidence.append(_passivity(loop, the_box, search, gains_subs))
    counterexample = None
    if dec.proven:
        verdict = Verdict.PROVEN
    else:
        counterexample = find_counterexample(loop.states, V_dot_num, V_num, the_box, search)
        verdict = Verdict.REFUTED if counterexample is not None else Verdict.UNKNOWN
    report = None
    if premises:
        from .stability import assess

        aux = {ch.new: ch.inverse for ch in loop.coordinates}
        # the rate in the coordinates its proof used (``-dq**2 - k*z**2``), the coordinates as aux
        rate = dec.expr if change is not None and dec.proven else V_dot
        import sympy as sp

        shift = _irrational_shift(loop, gains_subs)
        if shift is None:
            report = assess(loop.states, loop.f, loop.V, rate, loop.equilibrium, the_box, loop.gains,
                            proven_globally=dec.proven, refuted=counterexample is not None, aux=aux)
            offset = np.zeros(len(loop.states))
        else:
            # x* is not rational (an equilibrium through sin(q1_d), say): the premises are
            # established in the coordinates x - x* (exact symbolic x*), where x* is 0
            sub, offset, _ = shift
            moved = [sp.sympify(e).xreplace(sub) for e in (*loop.f, loop.V, rate)]
            box_h = Box(names=the_box.names, lower=tuple(np.array(the_box.lower) - offset),
                        upper=tuple(np.array(the_box.upper) - offset))
            eq_h = tuple(0.0 if k in shift[2] else v for k, v in enumerate(loop.equilibrium))
            report = assess(loop.states, tuple(moved[:-2]), moved[-2], moved[-1], eq_h, box_h, loop.gains,
                            proven_globally=dec.proven, refuted=counterexample is not None,
                            aux={k: sp.sympify(v).xreplace(sub) for k, v in aux.items()})
            report = _shifted_back(report, loop, shift)
        bp = report.box_proof
        if bp is not None and bp.status.value == "proven":
            verdict = Verdict.PROVEN  # on the box: scope "box"
        elif bp is not None and bp.status.value == "refuted" and bp.counterexample is not None:
            w = bp.counterexample
            Vfn = numpy_function(loop.states, V_num)
            counterexample = Counterexample(x=tuple(np.array(w.x) + offset), V_dot=float(w.value),
                                            V_dot_digits=f"{w.value!r} "
                                            f"(enclosed in [{w.enclosure[0]!r}, {w.enclosure[1]!r}] at {w.bits} bits)",
                                            V=float(Vfn(np.array(w.x) + offset)))
            verdict = Verdict.REFUTED
    estimate = None
    if verdict is not Verdict.PROVEN and region is not None:
        estimate, local = estimate_region(loop.states, V_num, V_dot_num, loop.equilibrium, the_box, region)
        evidence.append(local)
    return Certificate(
        system=loop.system,
        verdict=verdict,
        states=loop.states,
        gains=dict(loop.gains),
        V=loop.V,
        V_dot=V_dot,
        terms=terms,
        evidence=tuple(evidence),
        counterexample=counterexample,
        box=the_box,
        search=search,
        region=estimate,
        equilibrium=loop.equilibrium,
        slice=loop.slice,
        denominator=denominator,
        stability=report,
    )


def _irrational_shift(loop: ClosedLoop, gains_subs: Mapping[Any, Any]
                      ) -> tuple[dict[Any, Any], np.ndarray, frozenset[int]] | None:
    """``({x_i: x_i + x*_i}, offsets, indices)`` for the states whose exact equilibrium
    ``x*_i`` is not a rational number; None when every one is.

    The premises' exact steps (``V(x*) = 0``, ``f(x*) = 0``) and the interval proofs take
    ``x*`` as rationals: a float approximation of an irrational ``x*`` would make ``V(x*)`` a
    rounding residual instead of 0.  Moving those states by the exact ``x*_i`` (a SymPy
    expression) puts the equilibrium at 0 exactly, with the irrational constants inside ``f``
    and ``V``, where SymPy and the interval arithmetic handle them exactly."""
    import sympy as sp

    star = loop.equilibrium_exact
    if not star:
        return None
    idx = frozenset(k for k, e in enumerate(star) if not sp.sympify(e).is_Rational)
    if not idx:
        return None
    sub = {loop.states[k]: loop.states[k] + sp.sympify(star[k]) for k in idx}
    offset = np.array([float(sp.sympify(star[k]).xreplace(gains_subs)) if k in idx else 0.0
                       for k in range(len(star))])
    return sub, offset, idx


def _shifted_back(report: Any, loop: ClosedLoop, shift: tuple[Any, np.ndarray, frozenset[int]]) -> Any:
    """A stability report computed in the coordinates ``x - x*`` with its boxes in ``x`` again,
    and its argument saying which coordinates it was made in."""
    import dataclasses

    _, offset, idx = shift

    def back(box: Box | None) -> Box | None:
        if box is None:
            return None
        return Box(names=box.names, lower=tuple(np.array(box.lower) + offset), upper=tuple(np.array(box.upper) + offset))

    moved = ", ".join(f"{loop.states[k]} - ({loop.equilibrium_exact[k]})" for k in sorted(idx))
    st = report.stability
    st = dataclasses.replace(st, box=back(st.box),
                             argument=f"{st.argument} (the premises were established in the coordinates {moved}, "
                                      "where x* is exactly 0)")
    changes: dict[str, Any] = {"stability": st}
    if report.level_set is not None:
        changes["level_set"] = dataclasses.replace(report.level_set, box=back(report.level_set.box))
    if report.box_proof is not None:
        changes["box_proof"] = dataclasses.replace(report.box_proof, box=back(report.box_proof.box))
    return dataclasses.replace(report, **changes)


def _box(loop: ClosedLoop, box: Box | Mapping[str, tuple[float, float]] | None) -> Box:
    if box is None:
        return loop.box
    if isinstance(box, Box):
        if box.names != loop.box.names:
            raise ParameterError(f"box must be over the states {list(loop.box.names)}; got {list(box.names)}")
        return box
    if isinstance(box, Mapping):
        return loop.box.with_bounds(box)
    raise ParameterError(f"box must be a Box or a mapping state -> (lower, upper); got {box!r}")


def _prove(loop: ClosedLoop) -> tuple[Decomposition, CoordinateChange | None]:
    """The proof in the first coordinates that give one; else the shortest form of V_dot."""
    import sympy as sp

    from .rules import decompose

    raw = loop.V_dot
    tried = [(decompose(raw, loop.states), None)]
    if not tried[0][0].proven:
        for ch in loop.coordinates:
            variables = tuple(ch.new if s == ch.old else s for s in loop.states)
            dz = decompose(raw.xreplace({ch.old: ch.expr}), variables)
            tried.append((dz, ch))
            if dz.proven:
                return dz, ch
    return min(tried, key=lambda p: sp.count_ops(_original(p[0].expr, p[1])))


def _original(expr: sp.Expr, change: CoordinateChange | None) -> sp.Expr:
    return expr if change is None else expr.xreplace({change.new: change.inverse})


def _passivity(loop: ClosedLoop, box: Box, search: Search, gains_subs: Mapping[sp.Symbol, Any]) -> Evidence:
    """``V_dot = nu^T y + S`` with the damping injection removed: the storage inequality if S <= 0."""
    import sympy as sp

    from .rules import decompose
    from .search import sobol

    p = loop.passivity
    if p is None:  # pragma: no cover - the caller checks
        raise ValueError("the closed loop has no passivity input")
    supply = sp.Add(*[a * b for a, b in zip(p.nu, p.y)])
    dec = decompose(p.V_dot - supply, loop.states)
    S = dec.expr
    nu_y = " + ".join(f"{a}*{b}" for a, b in zip(p.nu, p.y))
    if S == 0:
        return Evidence(
            name="passivity",
            statement=f"with {p.meaning}: V_dot = {nu_y} exactly (lossless), so V(T) - V(0) = "
            "integral_0^T nu^T y dt",
            holds=True, expr=S,
        )
    if dec.proven:
        rules = "; ".join(t.rule for t in dec.terms)
        return Evidence(
            name="passivity",
            statement=f"with {p.meaning}: V_dot = nu^T y + S, S = {S} <= 0 ({rules}), so V(T) - V(0) <= "
            "integral_0^T nu^T y dt",
            holds=True, expr=S,
        )
    where = ""
    if not S.free_symbols & set(p.nu):
        fn = numpy_function(loop.states, S.xreplace(dict(gains_subs)))
        X = sobol(box, 256, search.seed)
        vals = fn(X)
        if np.any(vals > 0):
            x = X[int(np.argmax(vals))]
            where = (f"; S > 0 at x = {tuple(np.round(x, 4).tolist())} (S = {float(np.max(vals)):.4g}), "
                     "so V is not a storage function for (nu, y) there")
    return Evidence(
        name="passivity",
        statement=f"with {p.meaning}: V_dot = nu^T y + S with S = {S} not shown <= 0{where}",
        holds=False, expr=S,
    )
