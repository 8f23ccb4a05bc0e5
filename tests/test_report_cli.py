"""`lasalle report` end to end on the reduced setting (--quick), with the real findings.

Oracles: the issue's findings.json contract (key names and types), the manifest rule (a
second run with the same inputs rebuilds nothing), and two closed forms the findings must
agree with whatever the setting: g(q_r) of the two-link plant (computed here from the
point-mass formula g1 = (m1 + m2) g l cos q1 + m2 g l cos(q1 + q2), g2 = m2 g l cos(q1 + q2))
and the factor 2 between the report's kinematics and Gibbs' (rho_dot = (I + [rho]x + rho rho^T)
omega against 1/2 (I + [rho]x + rho rho^T) omega).
"""

from __future__ import annotations

import json
import math

import pytest

from tests._cli import run

VERDICTS = {"proven", "refuted", "unknown"}


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    res = run("report", "--out", out, "--quick")
    return out, res


def test_quick_report_writes_everything(quick_report):
    out, res = quick_report
    assert res.exit_code == 0, res.stderr + res.stdout
    assert (out / "index.html").stat().st_size > 10_000
    assert not (out / "report.pdf").exists()  # --quick skips the PDF
    names = {p.stem for p in (out / "figures").glob("*.png")}
    assert {"two_link_k1_2", "scalar_arm_tau", "rigid_body_k2"} <= names
    assert {p.stem for p in (out / "figures").glob("*.svg")} == names
    assert "claims of the course report" in res.stdout
    assert "wrote " in res.stdout


def test_findings_json_contract(quick_report):
    out, _ = quick_report
    f = json.loads((out / "findings.json").read_text())
    tl, sa, rb = f["two_link"], f["scalar_arm"], f["rigid_body"]
    # two_link
    m1, m2, l, g, q1 = 2.5, 1.5, 0.4, 9.81, 0.4
    g_ref = [(m1 + m2) * g * l * math.cos(q1) + m2 * g * l * math.cos(q1), m2 * g * l * math.cos(q1)]
    assert tl["g_at_q_ref"] == pytest.approx(g_ref, rel=1e-12)
    assert len(tl["u_final"]) == 2 and tl["u_final"] == pytest.approx(g_ref, abs=0.05)
    assert isinstance(tl["euler_chattering_dt"], float) and tl["euler_chattering_dt"] > 0
    assert isinstance(tl["chattering_in_accurate_k1_2"], bool)
    assert isinstance(tl["report_euler_dt"], float) and tl["report_euler_dt"] > 0
    # scalar_arm
    assert sa["report_law_verdict"] in VERDICTS and sa["lyapunov_law_verdict"] in VERDICTS
    assert sa["lyapunov_law_verdict"] == "proven"  # V1_dot = -dq^2 - k z^2 (tests/test_verify.py)
    # rigid_body
    assert rb["report_kinematics_matches"] in {"gibbs", "mrp", "none"}
    assert rb["report_kinematics_matches"] == "gibbs"
    assert rb["report_kinematics_factor"] == pytest.approx(2.0, rel=1e-3)
    assert isinstance(rb["best_k2"], list) and rb["best_k2"]
    for row in rb["best_k2"]:
        assert set(row) >= {"k1", "k2", "settling_time"}
    assert set(rb["settling_time"]) >= {"report", "gibbs", "mrp"}
    # claims: every one has a verdict and names existing evidence
    figures = {p.stem for p in (out / "figures").glob("*.png")}
    for c in f["claims"]:
        assert c["holds"] in (True, False, None)
        assert set(c["evidence"]) <= figures, c


def test_second_run_is_up_to_date(quick_report):
    out, _ = quick_report
    res = run("report", "--out", out, "--quick")
    assert res.exit_code == 0, res.stderr
    assert "up to date" in res.stdout


def test_report_out_must_be_a_folder(tmp_path):
    f = tmp_path / "x.txt"
    f.write_text("")
    res = run("report", "--out", f)
    assert res.exit_code == 2
    assert "--out takes a folder" in res.stderr


def test_every_findings_key_is_documented(quick_report):
    # docs/findings.md is the contract of findings.json: each key of each section is named there
    from pathlib import Path

    out, _ = quick_report
    f = json.loads((out / "findings.json").read_text())
    doc = (Path(__file__).resolve().parents[1] / "docs" / "findings.md").read_text()
    for section in ("two_link", "scalar_arm", "rigid_body"):
        missing = [k for k in f[section] if f"`{k}`" not in doc]
        assert not missing, (section, missing)
