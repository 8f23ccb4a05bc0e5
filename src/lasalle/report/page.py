"""The report's page (``index.html``, self-contained) and its PDF, from computed results only.

Nothing here states a conclusion: the page lays out the report's own words beside the numbers
:mod:`lasalle.report.build` computed (figure metrics, findings, claims with their verdicts).
"""

from __future__ import annotations

import base64
import html
import io
import json
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure

from ._finding import FindingResult
from .build import evidence_stem

SECTIONS = (
    ("two_link", "I. Two-link manipulator: passivity-based control"),
    ("scalar_arm", "II. Scalar manipulator with an integrator: backstepping"),
    ("rigid_body", "III. Rigid-body rotation: passivity-based attitude control"),
)

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;
color:#1d1d1f;line-height:1.45}
h1{font-size:1.7em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2.2em}h3{margin-top:1.8em}
blockquote{border-left:4px solid #999;margin:.5em 0;padding:.2em .8em;color:#444;background:#f7f7f7}
.measured{background:#eef6ff;border-left:4px solid #2d6cdf;padding:.3em .8em;font-size:.92em}
table{border-collapse:collapse;font-size:.85em;margin:.6em 0}td,th{border:1px solid #ccc;padding:.2em .5em;
vertical-align:top}th{background:#f0f0f0}img{max-width:100%;height:auto;border:1px solid #eee}
.holds{color:#0a7d32;font-weight:600}.fails{color:#b00020;font-weight:600}.ambiguous{color:#a66a00;font-weight:600}
code{background:#f3f3f3;padding:0 .2em}.small{font-size:.85em;color:#555}
"""


def _e(text: Any) -> str:
    return html.escape(str(text))


def _verdict(holds: bool | None) -> str:
    if holds is True:
        return '<span class="holds">holds</span>'
    if holds is False:
        return '<span class="fails">does not hold</span>'
    return '<span class="ambiguous">ambiguous</span>'


def _img(files: Mapping[str, Path], name: str, alt: str) -> str:
    path = files.get(f"figures/{name}.png")
    if path is None:
        return f"<p class='small'>(figure {_e(name)} missing)</p>"
    data = base64.b64encode(path.read_bytes()).decode()
    return (f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
            f'<figcaption class="small">figures/{_e(name)}.png, .svg; data/{_e(name)}.csv</figcaption></figure>')


def _num(v: Any, fmt: str = ".4g") -> str:
    if v is None:
        return "not settled"
    if isinstance(v, float):
        return format(v, fmt)
    return _e(v)


def _metrics_table(units: tuple[str, str], rows: Sequence[Mapping[str, Any]]) -> str:
    pu, en = units
    head = ("mode", "case", "x0", "2 % settling [s]", "overshoot [%]", f"peak |u| [{pu}]",
            f"&int;|u|&sup2;dt [{en}]", "final error", "chattering index [-]", "steps", "status")
    out = ["<table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>"]
    for r in rows:
        x0 = "(" + ", ".join(f"{v:g}" for v in r["x0"]) + ")"
        cells = (r["mode"], r["case"], x0, _num(r["settling_time_s"]), _num(r["overshoot_pct"], ".3g"),
                 _num(r["peak_u"]), _num(r["u_energy"]), _num(r["final_error"], ".3g"),
                 _num(r["chattering_index"], ".3g"), r["n_steps"], r["status"])
        out.append("<tr>" + "".join(f"<td>{c if isinstance(c, str) and c.startswith('<') else _e(c)}</td>"
                                   for c in cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _value_table(values: Mapping[str, Any]) -> str:
    out = ["<table><tr><th>key</th><th>value</th></tr>"]
    for k, v in values.items():
        text = json.dumps(v, allow_nan=False)
        if len(text) > 400:
            text = text[:400] + " ..."
        out.append(f"<tr><td><code>{_e(k)}</code></td><td><code>{_e(text)}</code></td></tr>")
    out.append("</table>")
    return "\n".join(out)


def render_page(
    figs: Sequence[Any], results: Sequence[FindingResult], findings: Mapping[str, Any], *,
    out_files: Mapping[str, Path],
) -> str:
    """The HTML of ``index.html`` (figures embedded as data URIs: it opens offline)."""
    meta = findings["meta"]
    claims = findings["claims"]
    counts = {k: sum(1 for c in claims if c["holds"] is v) for k, v in (("holds", True), ("fails", False),
                                                                      ("ambiguous", None))}
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>lasalle: the SC602 course report, reproduced and audited</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>The SC602 simulations report, reproduced and audited</h1>",
        "<p>Every figure of the course report (S. Khan, <i>SC602 Simulations Report</i>) rebuilt twice: "
        "<b>as in the report</b> (its equations, integrated by the loop it prints - semi-implicit Euler - at the "
        "step inferred from its statements) and "
        "<b>accurate</b> (adaptive Dopri5 at a tight tolerance), with the corrected equations dashed where the "
        "mathematics disagrees with the report. Each claim of the report stands beside what lasalle measured.</p>",
        f"<p class='small'>lasalle {_e(meta['lasalle'])}; inputs hash <code>{_e(meta['inputs_hash'][:16])}</code>; "
        f"accurate mode: Dopri5 rtol = {meta['settings']['rtol']:g}, atol = {meta['settings']['atol']:g}; "
        f"as-in-report step dt = {findings['two_link']['report_euler_dt']:.4g} s "
        "(<code>two_link.report_euler_dt</code>). Rebuild: <code>make report</code>.</p>",
        f"<p>Claims checked: {len(claims)}; {_verdict(True)} {counts['holds']}, {_verdict(False)} "
        f"{counts['fails']}, {_verdict(None)} {counts['ambiguous']}.</p>",
        _claims_table(claims),
    ]
    by_section = {s: [f for f in figs if f.spec.section == s] for s, _ in SECTIONS}
    for section, heading in SECTIONS:
        parts.append(f"<h2 id='{section}'>{_e(heading)}</h2>")
        for f in by_section[section]:
            spec = f.spec
            parts.append(f"<h3 id='{_e(spec.name)}'>{_e(spec.title)}</h3>")
            parts.append(f"<blockquote>report: &ldquo;{_e(spec.report_says)}&rdquo;</blockquote>")
            parts.append(f"<div class='measured'>measured: {_e(f.measured)}</div>")
            parts.append(_img(out_files, spec.name, spec.title))
            parts.append(_metrics_table(f.units, f.metrics))
        parts.append(f"<h3>Findings ({_e(section.replace('_', ' '))})</h3>")
        for r in (r for r in results if r.section == section):
            for c in r.claims:
                parts.append(f"<blockquote>report: &ldquo;{_e(c.report)}&rdquo;</blockquote>"
                             f"<div class='measured'>{_verdict(c.holds)}: {_e(c.measured)}</div>")
            for ev in r.evidence:
                parts.append(f"<h4>{_e(ev.title)}</h4><p class='small'>{_e(ev.caption)}</p>")
                parts.append(_img(out_files, evidence_stem(ev.name), ev.title))
        parts.append(f"<h4><code>findings.json</code> &rarr; <code>{section}</code></h4>")
        parts.append(_value_table(findings[section]))
    parts.append("<p class='small'>Library versions: "
                 + _e(", ".join(f"{k} {v}" for k, v in meta["libraries"].items())) + "</p>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _claims_table(claims: Sequence[Mapping[str, Any]]) -> str:
    out = ["<table><tr><th>section</th><th>the report says</th><th>measured</th><th>verdict</th></tr>"]
    for c in claims:
        out.append(f"<tr><td>{_e(c['section'])}</td><td>{_e(c['report'])}</td><td>{_e(c['measured'])}</td>"
                   f"<td>{_verdict(c['holds'])}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _text_page(lines: Sequence[str], title: str) -> Figure:
    fig = Figure(figsize=(8.27, 11.69))
    FigureCanvasAgg(fig)
    fig.text(0.06, 0.96, title, fontsize=13, weight="bold", va="top")
    y = 0.93
    for line in lines:
        for piece in textwrap.wrap(line, 110) or [""]:
            fig.text(0.06, y, piece, fontsize=7.5, va="top", family="monospace")
            y -= 0.0135
            if y < 0.03:
                return fig
    return fig


def render_pdf(figs: Sequence[Any], results: Sequence[FindingResult], findings: Mapping[str, Any]) -> bytes:
    """``report.pdf``: a page of claims, then every report figure and every evidence figure."""
    buf = io.BytesIO()
    with PdfPages(buf, metadata={"Title": "SC602 report, reproduced and audited by lasalle"}) as pdf:
        lines = []
        for c in findings["claims"]:
            verdict = {True: "HOLDS", False: "DOES NOT HOLD", None: "AMBIGUOUS"}[c["holds"]]
            lines += [f"[{c['section']}] {verdict}", f"  report: {c['report']}", f"  measured: {c['measured']}", ""]
        chunk = 60
        for i in range(0, max(len(lines), 1), chunk):
            pdf.savefig(_text_page(lines[i:i + chunk], "Claims of the course report and what lasalle measured"))
        for f in figs:
            pdf.savefig(f.figure)
        for r in results:
            for ev in r.evidence:
                pdf.savefig(ev.figure)
    return buf.getvalue()
