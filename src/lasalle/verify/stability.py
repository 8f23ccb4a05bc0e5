"""From the premises to a stated stability conclusion: what :func:`lasalle.verify` adds to V_dot <= 0.

A Lyapunov / LaSalle argument needs, besides ``V_dot <= 0``:

* ``V`` positive definite at the equilibrium ``x*`` (and radially unbounded for a global
  conclusion), :func:`lasalle.verify.premises.positive_definite`, ``radially_unbounded``;
* LaSalle's invariance step (the only solution that stays in ``{V_dot = 0}`` is ``x*``),
  :func:`lasalle.verify.premises.invariance`, unless ``V_dot < 0`` away from ``x*``;
* where the term rules do not show ``V_dot <= 0`` everywhere: a rigorous proof on the box by
  interval branch and bound, :func:`lasalle.verify.interval.prove_nonpositive`, and a certified
  level set ``{V <= c}`` inside the box, :func:`~lasalle.verify.interval.certify_level_set`.

:func:`assess` runs them and :func:`lasalle.verify.premises.conclude` turns them into one of
``globally asymptotically stable``, ``asymptotically stable on {V <= c}``, ``asymptotically
stable`` (locally, no region certified), ``stable`` or ``not shown``, with the sentence a
textbook would write.  Every numeric step is rigorous (Arb balls) or labelled as a search.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import sympy as sp

from .certificate import Box
from .interval import BoundProof, BranchAndBound, LevelSet, Status, certify_level_set, prove_nonpositive
from .premises import (
    Conclusion,
    Invariance,
    Positivity,
    Premises,
    Radial,
    Scope,
    Stability,
    conclude,
    invariance,
    positive_definite,
    radially_unbounded,
)

#: The budget of each rigorous box proof (sub-boxes, seconds): a few seconds on 2 cores.
DEFAULT_BUDGET = BranchAndBound(max_boxes=20_000, max_seconds=8.0)

#: Conclusions that are asymptotic stability on a stated set (``lasalle verify`` exits 0 on these).
ASYMPTOTIC = frozenset({Conclusion.GLOBAL, Conclusion.REGION})


@dataclass(frozen=True, kw_only=True)
class StabilityReport:
    """Every premise of the stability argument and the conclusion (``Certificate.stability``).

    Attributes
    ----------
    scope : str or None
        ``"global"`` or ``"box"`` for a proven ``V_dot <= 0``; None otherwise.
    box_proof : BoundProof or None
        The interval branch and bound of ``V_dot <= 0`` on the box, when the term rules did not
        prove it globally.
    positivity, radial : Positivity, Radial
    strict : BoundProof or None
        ``V_dot < 0`` except at ``x*`` on the box (rigorous), when it was tried.
    invariance : Invariance
    level_set : LevelSet or None
        The certified ``{V <= c}`` when no global conclusion holds.
    stability : Stability
        The conclusion, its theorem and argument.
    """

    scope: str | None
    box_proof: BoundProof | None
    positivity: Positivity
    radial: Radial
    strict: BoundProof | None
    invariance: Invariance
    level_set: LevelSet | None
    stability: Stability

    @property
    def conclusion(self) -> Conclusion:
        """The conclusion."""
        return self.stability.conclusion

    @property
    def asymptotically_stable(self) -> bool:
        """Asymptotic stability, globally or on a certified region."""
        return self.stability.conclusion in ASYMPTOTIC

    @property
    def invariance_status(self) -> str:
        """``proven``, ``refuted``, ``unknown``, or ``not needed`` (V_dot < 0 away from x*)."""
        if not self.stability.invariance_needed:
            return "not needed"
        return self.invariance.status.value

    def to_json(self) -> dict[str, Any]:
        """The keys ``lasalle verify --json`` adds (``docs/verify.md``)."""
        pos = self.positivity
        cx = pos.counterexample
        return {
            "scope": self.scope,
            "V_positive": pos.status.value,
            "V_positive_scope": None if pos.scope is None else pos.scope.value,
            "V_positive_argument": pos.argument,
            "V_counterexample": None if cx is None else {"x": list(cx.x), "V": cx.value, "exact": list(cx.exact),
                                                         "enclosure": list(cx.enclosure), "bits": cx.bits},
            "V_radially_unbounded": self.radial.status.value,
            "V_radially_unbounded_argument": self.radial.argument,
            "invariance": self.invariance_status,
            "invariance_detail": self.invariance.to_json(),
            "conclusion": self.stability.conclusion.value,
            "theorem": self.stability.theorem,
            "argument": self.stability.argument,
            "region_certified": None if self.stability.c is None else {
                "c": self.stability.c, "box": None if self.stability.box is None else self.stability.box.to_dict()},
            "box_proof": None if self.box_proof is None else self.box_proof.to_json(),
            "strict_proof": None if self.strict is None else self.strict.to_json(),
            "level_set": None if self.level_set is None else self.level_set.to_json(),
        }


def assess(
    states: Sequence[sp.Symbol],
    f: Sequence[sp.Expr],
    V: sp.Expr,
    V_dot: sp.Expr,
    equilibrium: Sequence[float],
    box: Box,
    gains: Mapping[sp.Symbol, float],
    *,
    proven_globally: bool,
    refuted: bool,
    aux: Mapping[sp.Symbol, sp.Expr] | None = None,
    budget: BranchAndBound = DEFAULT_BUDGET,
) -> StabilityReport:
    """Run every premise of the stability argument and conclude.

    Parameters
    ----------
    states, f, V, V_dot
        The closed loop and its storage function (``V_dot`` simplified), gains as symbols.
    equilibrium : sequence of float
        ``x*``, the state the design regulates to.
    box : Box
        Where the rigorous proofs and the searches look.
    gains : mapping symbol -> value
    proven_globally : bool
        The term rules showed ``V_dot <= 0`` at every state.
    refuted : bool
        A state of the box with ``V_dot > 0`` was found (and confirmed).
    aux : mapping, optional
        Coordinates the rate may be written in (``{z: xi - k0(q, dq)}``).
    budget : BranchAndBound
        The budget of each branch and bound.
    """
    values = dict(gains)
    box_proof = None
    scope: str | None = "global" if proven_globally else None
    vdot_status, vdot_scope = (Status.PROVEN, Scope.GLOBAL) if proven_globally else (Status.UNKNOWN, None)
    if refuted:
        vdot_status = Status.REFUTED
    elif not proven_globally:
        box_proof = prove_nonpositive(states, V_dot, box, x_star=equilibrium, values=values, options=budget)
        vdot_status = box_proof.status
        if box_proof.status is Status.PROVEN:
            vdot_scope, scope = Scope.BOX, "box"
    positivity = positive_definite(states, V, equilibrium, values=values, box=box, aux=aux, options=budget)
    radial = radially_unbounded(states, V, equilibrium, values=values, aux=aux)
    near = True  # V_dot <= 0 to second order at x* (False: V_dot > 0 arbitrarily close to x*)
    if vdot_status is Status.REFUTED:
        # E = {V_dot = 0} is not a LaSalle set of a rate that is not <= 0; a level set exists only
        # if V_dot <= 0 near x* (exact second-order analysis at x*)
        from ._sym import exact
        from .region import local_analysis

        subs = {g: exact(v) for g, v in values.items()}
        near = local_analysis(states, sp.sympify(V_dot).xreplace(subs), equilibrium, box)[0].holds
        inv = Invariance(status=Status.UNKNOWN, E=(), chain=(),
                         argument="not examined: V_dot <= 0 is refuted, so {V_dot = 0} is not where the solutions end")
    else:
        inv = invariance(states, f, V_dot, equilibrium, values=values, aux=aux, box=box)
    strict = None
    if vdot_status is Status.PROVEN and inv.status is not Status.PROVEN:
        strict = prove_nonpositive(states, V_dot, box, x_star=equilibrium, values=values, strict=True,
                                   options=budget)
    pd_scope = positivity.scope if positivity.status is Status.PROVEN else (
        Scope.LOCAL if positivity.local is Status.PROVEN else None)
    pd_status = Status.PROVEN if pd_scope is not None else positivity.status
    global_possible = (pd_scope is Scope.GLOBAL and vdot_scope is Scope.GLOBAL
                       and radial.status is Status.PROVEN and inv.status is Status.PROVEN)
    level_set = None
    if not global_possible and pd_status is Status.PROVEN and near:
        level_set = certify_level_set(states, V, V_dot, box, x_star=equilibrium, values=values,
                                      strict=inv.status is not Status.PROVEN, options=budget)
    region_ok = level_set is not None and level_set.status is Status.PROVEN and level_set.c > 0
    premises = Premises(
        V_dot=vdot_status, V_dot_scope=vdot_scope,
        V_dot_strict=Status.PROVEN if strict is not None and strict.status is Status.PROVEN else Status.UNKNOWN,
        V_dot_strict_scope=Scope.BOX if strict is not None and strict.status is Status.PROVEN else None,
        V_positive=pd_status, V_positive_scope=pd_scope, V_radially_unbounded=radial.status,
        invariance=inv.status,
        region_c=level_set.c if region_ok else None, region_box=level_set.box if region_ok else None,
        region_strict=bool(region_ok and level_set.strict),
    )
    return StabilityReport(scope=scope, box_proof=box_proof, positivity=positivity, radial=radial, strict=strict,
                           invariance=inv, level_set=level_set, stability=conclude(premises))
