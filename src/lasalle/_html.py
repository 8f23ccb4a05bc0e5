"""Compact HTML summaries for notebooks: ``Trajectory._repr_html_`` and ``Certificate._repr_html_``.

Plain HTML tables (no scripts, no styles loaded from anywhere), every text escaped.  A
trajectory shows its runs (the first :data:`MAX_ROWS`), each with its initial state, status and
metrics; a certificate its verdict, the premises of the stability argument and V_dot.
"""

from __future__ import annotations

import html
from typing import Any

import numpy as np

#: Runs (and proof terms) listed at most; the rest are counted.
MAX_ROWS = 10
#: Characters of an expression shown at most (the full text is the cell's tooltip).
MAX_EXPR = 400

_COLOURS = {"proven": "#1a7f37", "refuted": "#cf222e", "unknown": "#9a6700", "ok": "#1a7f37", "not": "#57606a"}
_TABLE = '<table style="border-collapse:collapse;font-size:90%">'
_CELL = 'style="padding:1px 8px;text-align:left"'


def _e(v: Any) -> str:
    return html.escape(str(v), quote=True)


def _number(v: float) -> str:
    v = float(v)
    if not np.isfinite(v):
        return "inf" if v == np.inf else ("-inf" if v == -np.inf else "-")
    return f"{v:.4g}"


def _expr(e: Any) -> str:
    s = str(e)
    if len(s) <= MAX_EXPR:
        return f"<code>{_e(s)}</code>"
    return f'<code title="{_e(s)}">{_e(s[:MAX_EXPR])} ...</code>'


def _status(s: str) -> str:
    colour = _COLOURS.get(s.split(" ")[0], "#cf222e")
    return f'<span style="color:{colour};font-weight:bold">{_e(s)}</span>'


def _yes(holds: bool) -> str:
    colour = _COLOURS["proven"] if holds else _COLOURS["unknown"]
    return f'<span style="color:{colour}">{"yes" if holds else "no"}</span>'


def _row(cells: list[str], header: bool = False) -> str:
    tag = "th" if header else "td"
    return "<tr>" + "".join(f"<{tag} {_CELL}>{c}</{tag}>" for c in cells) + "</tr>"


def _metric(fn: Any, traj: Any) -> Any:
    """A metric of every run, or None where it does not apply to the system (no set point)."""
    from .errors import LasalleError

    try:
        with np.errstate(all="ignore"):
            return np.asarray(fn(traj), dtype=np.float64)
    except LasalleError:
        return None


def _unit(units: tuple[str, ...]) -> str:
    return f" [{units[0]}]" if units and all(u == units[0] for u in units) and units[0] not in ("", "-") else ""


def trajectory_html(traj: Any) -> str:
    """The HTML summary of a :class:`~lasalle.Trajectory`: a caption and one row per run."""
    from . import metrics

    plant = traj.plant
    pc = type(plant)
    B, T = traj.V.shape
    ok = int(np.count_nonzero(traj.ok))
    caption = (f"<b>Trajectory</b>: {B} run{'s' if B != 1 else ''} x {T} samples, t = {_number(traj.t[0])} to "
               f"{_number(traj.t[-1])} s; {_e(plant.describe())} under {_e(traj.controller.describe())}; "
               f"{_e(traj.solver.describe() if hasattr(traj.solver, 'describe') else traj.solver)}"
               + (f", sample period {_number(traj.sample_period)} s" if traj.sample_period is not None else "")
               + f"; {ok} of {B} ok")
    columns: list[tuple[str, Any]] = []
    set_units = ()
    try:
        set_units = tuple(pc.state_units[pc.state_index(s)] for s in metrics.set_point_states(traj))
    except Exception:  # noqa: BLE001 - a system without set points: no error metrics
        set_units = ()
    for label, fn in (
        (f"final error{_unit(set_units)}", metrics.final_error),
        ("2 % settling [s]", metrics.settling_time),
        (f"peak |u|{_unit(pc.input_units)}", metrics.peak_input),
    ):
        values = _metric(fn, traj)
        if values is not None:
            columns.append((label, values))
    V_unit = _unit((type(traj.controller).storage_unit,))
    head = ["run", f"x0 = ({_e(', '.join(pc.state_names))})", "status", *(_e(c) for c, _ in columns),
            f"V(0) -> V(end){_e(V_unit)}"]
    rows = [_row(head, header=True)]
    for b in range(min(B, MAX_ROWS)):
        x0 = "(" + ", ".join(_number(v) for v in traj.x[b, 0]) + ")"
        V = traj.V[b][np.isfinite(traj.V[b])]
        V_cell = f"{_number(V[0])} -> {_number(V[-1])}" if V.size else "-"
        rows.append(_row([str(b), x0, _status(traj.describe_status(b)), *(_number(v[b]) for _, v in columns),
                          V_cell]))
    more = f"<p>... and {B - MAX_ROWS} more runs</p>" if B > MAX_ROWS else ""
    return f'<div class="lasalle-trajectory"><p>{caption}</p>{_TABLE}{"".join(rows)}</table>{more}</div>'


def certificate_html(cert: Any) -> str:
    """The HTML summary of a :class:`~lasalle.Certificate`: verdict, premises, V, V_dot, proof terms."""
    verdict = cert.verdict.value
    conclusion = getattr(cert, "conclusion", None)
    caption = f"<b>Certificate</b> {_e(cert.system)}: V_dot &lt;= 0 {_status(verdict)}"
    scope = getattr(cert, "scope", None)
    if scope:
        caption += f" ({_e(scope)})"
    if conclusion:
        caption += f"; conclusion: {_e(conclusion)}"
    rows = [_row(["V", _expr(cert.V)]), _row(["V_dot", _expr(cert.V_dot)])]
    if cert.gains:
        rows.append(_row(["gains (symbols)", _e(", ".join(f"{g} = {v:g}" for g, v in cert.gains.items()))]))
    rows.append(_row(["equilibrium", _e("(" + ", ".join(_number(v) for v in cert.equilibrium) + ")")]))
    premises = [("V_dot <= 0", verdict)]
    for label, attr in (("V positive definite", "V_positive"), ("V radially unbounded", "V_radially_unbounded"),
                        ("invariance (LaSalle)", "invariance")):
        value = getattr(cert, attr, None)
        if value is not None:
            premises.append((label, str(value)))
    rows.append(_row(["premises", "; ".join(f"{_e(k)}: {_status(v)}" for k, v in premises)]))
    argument = getattr(cert, "argument", None)
    if argument:
        rows.append(_row(["argument", _e(argument)]))
    if cert.counterexample is not None:
        ce = cert.counterexample
        rows.append(_row(["counterexample", _e(f"x = ({', '.join(_number(v) for v in ce.x)}), "
                                               f"V_dot = {ce.V_dot:.6g}")]))
    if cert.region is not None and cert.region.c > 0:
        rows.append(_row(["region", _e(f"V <= {cert.region.c:.6g} (sampled, confidence {1 - cert.region.alpha:g})")]))
    out = f'<div class="lasalle-certificate"><p>{caption}</p>{_TABLE}{"".join(rows)}</table>'
    if cert.terms:
        terms = [_row(["term of V_dot", "rule", "holds"], header=True)]
        for t in cert.terms[:MAX_ROWS]:
            terms.append(_row([_expr(t.expr), _e(t.rule), _yes(t.holds)]))
        out += f"{_TABLE}{''.join(terms)}</table>"
        if len(cert.terms) > MAX_ROWS:
            out += f"<p>... and {len(cert.terms) - MAX_ROWS} more terms</p>"
    if cert.evidence:
        ev = [_row(["evidence", "holds", "statement"], header=True)]
        for e in cert.evidence:
            ev.append(_row([_e(e.name), _yes(e.holds), _e(e.statement)]))
        out += f"{_TABLE}{''.join(ev)}</table>"
    return out + "</div>"
