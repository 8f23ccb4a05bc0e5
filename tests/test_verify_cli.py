"""Tests of ``lasalle verify`` (lasalle.cli): exit statuses, the printed verdict and the JSON.

Oracles: the JSON contract of issue 3 (``verdict``, ``V``, ``V_dot``, ``terms``,
``counterexample`` with ``x`` in the simulator's state order and ``V_dot``, ``box``), typed out
literally below; the verdicts of the report's designs (docs/verify.md); the exit statuses 0
proven, 1 refuted or unknown, 2 bad input.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import lasalle as L
from _cli import run

REQUIRED_KEYS = {"verdict", "V", "V_dot", "terms", "counterexample", "box"}


def test_two_link_is_proven_exit_0(tmp_path):
    out = tmp_path / "two_link.json"
    r = run("verify", "two-link", "--damping", "0.5", "--json", out)
    assert r.exit_code == 0, r.output
    assert "PROVEN" in r.stdout
    assert "V_dot = -dq1**2/2 - dq1*k1*tanh(dq1) - dq2**2/2 - dq2*k1*tanh(dq2)" in r.stdout
    assert "skew-symmetry (holds)" in r.stdout and "passivity (holds)" in r.stdout
    d = json.loads(out.read_text())
    assert REQUIRED_KEYS <= set(d)
    assert d["verdict"] == "proven" and d["counterexample"] is None
    assert list(d["box"]) == ["q1", "q2", "dq1", "dq2"]
    assert sorted(d["terms"]) == sorted(["-dq1**2/2", "-dq2**2/2", "-dq1*k1*tanh(dq1)", "-dq2*k1*tanh(dq2)"])


def test_report_backstepping_is_refuted_exit_1(tmp_path):
    out, fig = tmp_path / "bs.json", tmp_path / "bs.png"
    r = run("verify", "scalar-arm", "--law", "report", "--json", out, "--plot", fig)
    assert r.exit_code == 1, r.output
    assert "REFUTED" in r.stdout and "counterexample: (q, dq, xi) = (" in r.stdout
    d = json.loads(out.read_text())
    assert REQUIRED_KEYS <= set(d)
    assert d["verdict"] == "refuted"
    cx = d["counterexample"]
    assert set(cx) >= {"x", "V_dot"} and len(cx["x"]) == 3 and cx["V_dot"] > 0
    assert all(d["box"][n][0] <= v <= d["box"][n][1] for n, v in zip(["q", "dq", "xi"], cx["x"]))
    # the counterexample, in the simulator's order, really has V_dot > 0 (NumPy methods)
    plant, ctrl = L.ScalarArm(), L.BacksteppingScalarArm()
    x = np.array([cx["x"]])
    f = plant.dynamics(x, ctrl.u(plant, x))
    h = 1e-6
    assert (ctrl.V(plant, x + h * f) - ctrl.V(plant, x - h * f))[0] / (2 * h) > 0
    assert d["region"]["c"] == 0.0
    assert fig.stat().st_size > 10_000


def test_lyapunov_backstepping_is_proven_exit_0():
    r = run("verify", "scalar-arm", "--law", "lyapunov", "--k", "2")
    assert r.exit_code == 0, r.output
    assert "k = 2 (the proof holds for every k > 0" in r.stdout


@pytest.mark.parametrize(
    "kinematics, law, code",
    [("gibbs", "derived", 0), ("mrp", "report-closed-form", 1), ("report", "report-closed-form", 0)],
)
def test_rigid_body_verdicts(tmp_path, kinematics, law, code):
    out = tmp_path / "rb.json"
    r = run("verify", "rigid-body", "--kinematics", kinematics, "--attitude-law", law, "--json", out)
    assert r.exit_code == code, r.output
    d = json.loads(out.read_text())
    assert d["verdict"] == ("proven" if code == 0 else "refuted")
    assert list(d["box"]) == ["rho1", "rho2", "rho3", "omega1", "omega2", "omega3"]
    if code:
        assert len(d["counterexample"]["x"]) == 6


@pytest.mark.parametrize(
    "args, message",
    [
        (["two-link", "--kp", "1"], "--kp takes 2 numbers for two-link"),
        (["two-link", "--q0", "1", "2"], "--q0 is not an option of lasalle verify two-link"),
        (["rigid-body", "--kp", "1", "2"], "--kp does not apply to rigid-body"),
        (["two-link", "--k1", "-1"], "invalid --k1 -1: k1 must be > 0"),
        (["two-link", "--kp", "1", "nan"], "--kp takes finite numbers"),
        (["scalar-arm", "--k", "2"], "--k is the z gain of --law lyapunov"),
        (["scalar-arm", "--p1", "0.4"], "p1 must exceed 2|p3|"),
        (["scalar-arm", "--law", "bogus"], "Invalid value for '--law'"),
        (["scalar-arm", "--samples", "3"], "invalid --samples 3: Search.samples must be an integer >= 16"),
        (["rigid-body", "--shadow"], "--shadow applies to --kinematics mrp only"),
        (["rigid-body", "--j", "1", "0", "0", "0", "1", "0", "0", "0", "-1"], "J must be symmetric positive definite"),
        (["two-link", "--plot", "x.txt"], "--plot takes a file ending in .png, .pdf, .svg"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message):
    r = run("verify", *args)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and message in lines[0], r.stderr


def test_json_into_a_folder_exits_2(tmp_path):
    r = run("verify", "two-link", "--json", tmp_path)
    assert r.exit_code == 2 and "--json takes a file path" in r.stderr


def test_simulate_still_works_after_sharing_the_options(tmp_path):
    r = run("simulate", "scalar-arm", "--law", "lyapunov", "--k", "2", "--q0", "1", "--t-final", "1",
            "--out", tmp_path / "s.csv")
    assert r.exit_code == 0, r.output
    r = run("simulate", "scalar-arm", "--k", "2", "--out", tmp_path / "s.csv")
    assert r.exit_code == 2 and "--k is the z gain" in r.stderr
