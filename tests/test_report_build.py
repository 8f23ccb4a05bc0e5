"""Tests of the report pipeline (lasalle.report.build, figures, page) with stand-in findings.

The finding modules are replaced by small stand-ins here so that these tests check the
pipeline itself - manifest and rebuild rules, files, JSON hygiene, the figures' two modes -
independently of the findings (tested in tests/test_findings_*.py, and end to end by
tests/test_report_cli.py).

Oracles:

* the report's loop written out in this file (dq += ddq h, then q += dq h with the new dq,
  ddq from the plant's NumPy formulas M, C, g) for the "as in the report" mode;
* the closed-form steady torque g(q_r) of the accurate mode (u -> g(q_r) as q -> q_r);
* SHA-256 of the files on disk for the manifest.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import types

import numpy as np
import pytest
from matplotlib.figure import Figure

import lasalle as L
from lasalle.errors import LasalleError, ParameterError
from lasalle.report import build as B
from lasalle.report._finding import Claim, Evidence, FindingResult
from lasalle.report.figures import (
    Mode, draw_figure, figure_metrics, figure_series, measured_line, report_figures, run_figure,
)

SHORT = {"two-link": 4.0, "scalar-arm": 4.0, "rigid-body": 4.0}


def _stand_in(section: str, values: dict) -> types.SimpleNamespace:
    @dataclasses.dataclass(frozen=True)
    class Settings:
        n: int = 3

        @classmethod
        def reduced(cls):
            return cls(n=1)

    def compute(settings=None, progress=lambda m: None):
        progress("working")
        fig = Figure()
        fig.subplots().plot([0, 1, 2], [settings.n, 0, 1])
        return FindingResult(
            section=section, values=dict(values, n=settings.n),
            claims=(Claim(section=section, report=f"{section} claim", measured=f"n = {settings.n}", holds=True,
                          evidence=(f"{section}_evidence",)),),
            evidence=(Evidence(name=f"{section}_evidence", title="stand-in", figure=fig,
                               series={"x": np.arange(3.0), "y": np.array([settings.n, 0.0, 1.0])},
                               caption="stand-in evidence"),),
        )

    return types.SimpleNamespace(Settings=Settings, compute=compute)


@pytest.fixture
def stand_ins(monkeypatch):
    # lasalle's own source is one input of the hash; other edits to the tree while the suite
    # runs must not make these tests flaky, so it is pinned here (its effect is tested below).
    monkeypatch.setattr(B, "source_tree_digest", lambda: "pinned")
    mods = {
        "findings_two_link": _stand_in("two_link", {"report_euler_dt": 0.01}),
        "findings_scalar_arm": _stand_in("scalar_arm", {"verdict": "refuted"}),
        "findings_rigid_body": _stand_in("rigid_body", {"factor": 2.0, "sets": {"gibbs": 1.5, "mrp": None}}),
    }
    monkeypatch.setattr(B, "finding_module", lambda name: mods[name])
    return mods


#: Figures the pipeline tests build (one per section, one with several starts, one with a
#: correct mode): the full list is tested by test_report_figures_are_every_figure_the_report_describes.
FEW = ("two_link_u", "two_link_initial_states", "scalar_arm_q", "rigid_body_norms")


def _settings(**kw):
    base = dict(rtol=1e-6, atol=1e-9, t_final=tuple(SHORT.items()), pdf=False, only=FEW, workers=1)
    base.update(kw)
    return B.ReportSettings(**base)


def test_build_writes_the_page_findings_figures_and_data(stand_ins, tmp_path):
    steps = []
    rep = B.build_report(tmp_path / "r", _settings(pdf=True), on_step=lambda d, a: steps.append(a))
    out = tmp_path / "r"
    assert not rep.up_to_date
    assert sum(steps) == B.n_steps(_settings())
    specs = [s for s in report_figures(t_final=SHORT) if s.name in FEW]
    for s in specs:
        for f in (f"figures/{s.name}.png", f"figures/{s.name}.svg", f"data/{s.name}.csv", f"data/{s.name}_metrics.csv"):
            assert (out / f).is_file(), f
    for section in ("two_link", "scalar_arm", "rigid_body"):
        assert (out / f"figures/finding_{section}_evidence.png").is_file()
    assert (out / "report.pdf").read_bytes()[:5] == b"%PDF-"
    findings = json.loads((out / "findings.json").read_text())
    assert findings["two_link"] == {"report_euler_dt": 0.01, "n": 3}
    assert findings["rigid_body"]["sets"] == {"gibbs": 1.5, "mrp": None}
    assert [c["section"] for c in findings["claims"]] == ["two_link", "scalar_arm", "rigid_body"]
    page = (out / "index.html").read_text()
    # self-contained: every image is a data URI, nothing is fetched
    assert page.count("data:image/png;base64,") == len(specs) + 3
    assert not re.search(r"(src|href)=[\"']https?://", page)
    for s in specs:
        assert s.report_says.replace("'", "&#x27;") in page or s.report_says in page
    man = json.loads((out / "manifest.json").read_text())
    assert set(man["files"]) == {str(p.relative_to(out)) for p in rep.files}


def test_second_run_is_up_to_date_and_a_change_rebuilds_without_stale_files(stand_ins, tmp_path):
    out = tmp_path / "r"
    first = B.build_report(out, _settings())
    again = B.build_report(out, _settings())
    assert again.up_to_date and again.inputs_hash == first.inputs_hash
    # a changed setting is a new inputs hash: everything is rebuilt
    changed = B.build_report(out, _settings(rtol=1e-7))
    assert not changed.up_to_date and changed.inputs_hash != first.inputs_hash
    # a damaged output is not trusted either
    (out / "findings.json").write_text("{}")
    assert not B.check_manifest(out, changed.inputs_hash)
    # files of an earlier build that the new one does not write are removed; others' files stay
    (out / "figures" / "mine.txt").write_text("not lasalle's")
    stale = out / "figures" / "finding_two_link_evidence.png"
    assert stale.exists()
    mods = dict(stand_ins)
    mods["findings_two_link"] = _stand_in("two_link", {"report_euler_dt": 0.01})
    ev_less = types.SimpleNamespace(
        Settings=mods["findings_two_link"].Settings,
        compute=lambda settings=None, progress=None: FindingResult(section="two_link", values={"report_euler_dt": 0.01}),
    )
    mods["findings_two_link"] = ev_less
    B.finding_module = lambda name: mods[name]  # restored by monkeypatch of the fixture
    B.build_report(out, _settings(rtol=1e-8))
    assert not stale.exists()
    assert (out / "figures" / "mine.txt").read_text() == "not lasalle's"


def test_non_finite_findings_are_refused_before_anything_is_written(stand_ins, monkeypatch, tmp_path):
    mods = dict(stand_ins)
    mods["findings_scalar_arm"] = _stand_in("scalar_arm", {"settling": float("nan")})
    monkeypatch.setattr(B, "finding_module", lambda name: mods[name])
    with pytest.raises(LasalleError, match=r"findings\.scalar_arm\.settling is nan"):
        B.build_report(tmp_path / "r", _settings())
    assert not (tmp_path / "r" / "findings.json").exists()
    with pytest.raises(LasalleError, match=r"findings\.x\[1\] is a ndarray"):
        B.check_json_values({"x": [1, np.zeros(2)]})


def test_inputs_hash_covers_source_settings_and_versions(stand_ins):
    a = B.inputs_record(_settings())
    assert a["settings"]["findings"]["findings_two_link"] is not None
    assert set(a["libraries"]) == set(B.HASHED_LIBRARIES)
    h = B.inputs_hash(a)
    assert B.inputs_hash(dict(a, source_sha256="edited")) != h
    assert B.inputs_hash(dict(a, libraries=dict(a["libraries"], numpy="0"))) != h
    assert B.inputs_hash(B.inputs_record(_settings(atol=1e-10))) != h
    with pytest.raises(ParameterError, match="only must name report figures"):
        B.ReportSettings(only=("no_such_figure",))


def test_out_must_be_a_folder(stand_ins, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ParameterError, match="out must be a folder"):
        B.build_report(f, _settings())


def _euler_two_link(plant, ctl, x0, h, n):
    """The report's loop as printed: dq_next = dq + ddq h, then q_next = q + dq_next h."""
    x = np.array(x0, dtype=float)
    out = [x.copy()]
    for _ in range(n):
        q, dq = x[:2], x[2:]
        u = plant.gravity(q) - ctl.Kp @ (q - np.asarray(ctl.q_ref)) - ctl.k1 * np.tanh(dq)
        ddq = np.linalg.solve(plant.mass_matrix(q), u - plant.coriolis(q, dq) @ dq - plant.D @ dq - plant.gravity(q))
        dq_next = dq + h * ddq
        x = np.concatenate([q + h * dq_next, dq_next])
        out.append(x.copy())
    return np.array(out)


def test_report_mode_is_the_reports_euler_loop_and_accurate_mode_reaches_g_of_q_ref():
    spec = next(s for s in report_figures(t_final={"two-link": 30.0, "scalar-arm": 4.0, "rigid-body": 4.0})
                if s.name == "two_link_u")
    fr = run_figure(spec, report_dt=0.002, accurate=L.Dopri5(rtol=1e-9, atol=1e-12))
    tr = fr.runs[Mode.REPORT]["k1 = 1"]
    case = spec.cases[0]
    ref = _euler_two_link(case.plant, case.controller, case.x0[0], 0.002, 500)
    np.testing.assert_allclose(tr.x[0, :501], ref, rtol=1e-10, atol=1e-10)
    acc = fr.runs[Mode.ACCURATE]["k1 = 1"]
    g_ref = case.plant.gravity(np.array([0.4, 0.0]))
    # u = g(q) - Kp e - k1 tanh(dq) -> g(q_r): at 30 s the distance is bounded by
    # (|dg/dq| + |Kp|) |e| + k1 |dq|; dg/dq = -[[a + b, b], [b, b]] (sines <= 1) with
    # a = (m1 + m2) g l = 15.7, b = m2 g l = 5.9 N m/rad: Frobenius norm <= 23.9 N m/rad
    e = np.linalg.norm(acc.x[0, -1, :2] - np.array([0.4, 0.0]))
    bound = (23.9 + 10.0) * e + 1.0 * np.linalg.norm(acc.x[0, -1, 2:])
    assert 0 < bound < 1e-2
    assert np.linalg.norm(acc.u[0, -1] - g_ref) <= bound
    assert Mode.CORRECT not in fr.runs  # the arm's equations are the report's own


def test_metrics_series_and_measured_line_of_a_figure():
    spec = next(s for s in report_figures(t_final=SHORT) if s.name == "scalar_arm_initial_states")
    fr = run_figure(spec, report_dt=0.01, accurate=L.Dopri5(rtol=1e-8, atol=1e-11))
    rows = figure_metrics(fr)
    n = len(spec.cases[0].x0)
    assert [r["mode"] for r in rows] == ["report"] * n + ["accurate"] * n + ["correct"] * n
    for r in rows:
        assert r["peak_u"] >= 0 and 0 <= r["chattering_index"] <= 1
    series = figure_series(fr)
    lengths = {len(v) for v in series.values()}
    assert len(lengths) == 1
    # every sample of every run, once: Euler has 401 per run, the adaptive modes 2001
    assert lengths.pop() == n * (401 + 2001 + 2001)
    assert np.all(np.isfinite(series["q_rad"]))
    line = measured_line(fr)
    assert "report, q0 grid" in line and "correct, q0 grid" in line
    fig = draw_figure(fr)
    assert len(fig.axes) == 2


def test_report_figures_are_every_figure_the_report_describes():
    names = [s.name for s in report_figures()]
    assert len(names) == len(set(names))
    # section I: q, |u|, u components, q components, several starts, k1 = 2, k1 = 0.5;
    # section II: q, tau, several q0; section III: norms, components, the k1 and k2 studies
    assert names == [
        "two_link_q_error", "two_link_u_norm", "two_link_u", "two_link_q", "two_link_initial_states",
        "two_link_k1_2", "two_link_k1_0_5", "scalar_arm_q", "scalar_arm_tau", "scalar_arm_initial_states",
        "rigid_body_norms", "rigid_body_components", "rigid_body_k1", "rigid_body_k2",
    ]
    k1 = next(s for s in report_figures() if s.name == "rigid_body_k1")
    assert [c.controller.k1 for c in k1.cases] == [4.0, 1.0, 0.25]
    k2 = next(s for s in report_figures() if s.name == "rigid_body_k2")
    assert [c.controller.k2 for c in k2.cases] == [24.0, 12.0, 6.0]
    with pytest.raises(ParameterError, match="t_final must give a positive horizon"):
        report_figures(t_final={"two-link": 1.0})
    with pytest.raises(ParameterError, match="report_dt must be a step"):
        run_figure(report_figures()[0], report_dt=-1.0, accurate=L.Dopri5())


def test_metrics_csv_has_one_row_per_run(stand_ins, tmp_path):
    B.build_report(tmp_path / "r", _settings())
    with open(tmp_path / "r" / "data" / "two_link_initial_states_metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 5  # report and accurate modes, five starts
    assert {r["mode"] for r in rows} == {"report", "accurate"}
