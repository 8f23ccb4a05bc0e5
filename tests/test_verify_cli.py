"""Tests of ``lasalle verify`` (lasalle.cli): exit statuses, the printed verdict and the JSON.

Oracles: the JSON contract of issue 3 (``verdict``, ``V``, ``V_dot``, ``terms``,
``counterexample`` with ``x`` in the simulator's state order and ``V_dot``, ``box``), typed out
literally below; the verdicts of the report's designs (docs/verify.md); the exit statuses 0
proven, 1 refuted or unknown, 2 bad input.
"""

from __future__ import annotations

import json
import re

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


# --- issue 13: --box, the premises and the conclusion, exit 0 only for asymptotic stability ----
def test_box_replaces_the_bounds_of_the_named_states_only(tmp_path):
    """``--box`` reaches the certificate's box (the JSON's), the other states keep the default."""
    out = tmp_path / "tl.json"
    r = run("verify", "two-link", "--box", "dq1=-1:1", "--box", "q1=-1:2", "--json", out)
    assert r.exit_code == 0, r.output
    box = json.loads(out.read_text())["box"]
    assert box["dq1"] == [-1.0, 1.0] and box["q1"] == [-1.0, 2.0]
    assert box["dq2"] == [-3.0, 3.0]  # the default (docs/verify.md)
    assert "box: q1 in [-1, 2], q2 in [-3.14159, 3.14159], dq1 in [-1, 1], dq2 in [-3, 3]" in r.stdout


def test_premises_and_conclusion_are_printed_and_in_the_json(tmp_path):
    out = tmp_path / "tl.json"
    r = run("verify", "two-link", "--json", out)
    assert r.exit_code == 0, r.output
    for premise in ("V positive definite", "V radially unbounded", "V_dot <= 0", "invariance (LaSalle)"):
        assert premise in r.stdout
    assert "conclusion: globally asymptotically stable" in r.stdout
    assert "argument: By LaSalle's invariance principle" in r.stdout
    d = json.loads(out.read_text())
    # the schema of docs/verify.md's JSON section
    for key, value in (("conclusion", "globally asymptotically stable"), ("V_positive", "proven"),
                       ("V_radially_unbounded", "proven"), ("invariance", "proven"), ("scope", "global")):
        assert d[key] == value, key
    assert d["theorem"] and d["argument"].startswith("By LaSalle")


def test_refuted_law_exits_1_with_conclusion_not_shown():
    r = run("verify", "scalar-arm", "--law", "report")
    assert r.exit_code == 1, r.output
    assert "conclusion: not shown" in r.stdout
    assert "not examined: V_dot <= 0 is refuted" in r.stdout


@pytest.mark.parametrize(
    "box, message",
    [
        ("dq9=-1:1", "--box dq9=-1:1: 'dq9' is not a state of two-link; the states are q1, q2, dq1, dq2"),
        ("dq1=1:-1", "--box dq1=1:-1: LO must be < HI; got [1, -1]"),
        ("dq1=1:1", "--box dq1=1:1: LO must be < HI; got [1, 1]"),
        ("dq1=-inf:1", "--box dq1=-inf:1: the bounds must be finite; got [-inf, 1]"),
        ("dq1=nan:1", "the bounds must be finite"),
        ("dq1=a:2", "--box dq1=a:2: LO and HI must be numbers"),
        ("dq1=１:2", "LO and HI must be numbers"),
        ("dq1", "--box is written STATE=LO:HI (e.g. q1=-1:1); got 'dq1'"),
        ("dq1=-1:0:1", "--box is written STATE=LO:HI"),
    ],
)
def test_box_errors_exit_2_with_one_line(box, message):
    r = run("verify", "two-link", "--box", box)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and message in lines[0], r.stderr


def test_box_given_twice_exits_2():
    r = run("verify", "two-link", "--box", "dq1=-1:1", "--box", "dq1=-2:2")
    assert r.exit_code == 2 and "--box dq1 was given twice" in r.stderr, r.output


def test_exit_status_follows_the_conclusion(monkeypatch):
    """0 only for asymptotic stability globally or on a certified region; 1 for a local-only
    asymptotic conclusion, for ``stable`` and for ``not shown`` (the conclusion is injected, so
    that each branch is exercised independently of which designs reach it)."""
    from lasalle.verify.certificate import Certificate

    for conclusion, asymptotic, code in (("asymptotically stable on {V <= c}", True, 0),
                                         ("asymptotically stable", False, 1), ("stable", False, 1)):
        monkeypatch.setattr(Certificate, "asymptotically_stable", property(lambda self, a=asymptotic: a))
        monkeypatch.setattr(Certificate, "conclusion", property(lambda self, c=conclusion: c))
        r = run("verify", "two-link")
        assert r.exit_code == code, (conclusion, r.output)
        assert f"conclusion: {conclusion}".split(" {")[0] in r.stdout


CUBIC = '''
from lasalle import Controller, Input, Plant, State


class Cubic(Plant):
    """x' = -x + x^3 + u: the origin attracts exactly |x| < 1."""

    states = (State("x", "-", range=(-1.5, 1.5)),)
    inputs = (Input("u", "-"),)

    @staticmethod
    def f(p, x, u):
        return (-x[0] + x[0] ** 3 + u[0],)


class CubicOpen(Controller):
    name = "cubic"
    plant = Cubic
    set_points = {"x": 0.0}

    @staticmethod
    def control(p, c, x):
        return (0.0,)

    @staticmethod
    def storage(p, c, x):
        return 0.5 * x[0] ** 2
'''


@pytest.mark.parametrize(("box", "verdict", "c_max"), [((), "REFUTED", 0.5), (("--box", "x=-0.9:0.9"), "PROVEN", 0.405)])
def test_region_conclusion_exits_0(tmp_path, box, verdict, c_max):
    """x' = -x + x^3 with V = x^2/2: V_dot = -x^2 (1 - x^2) is > 0 for |x| > 1, so on the default
    box |x| <= 1.5 the verdict is refuted, yet the level set {V <= c} is certified for c below
    V(1) = 0.5 (the faces of the box do not limit it); on |x| <= 0.9 V_dot <= 0 is proven on the
    box and c is limited by the faces, V(0.9) = 0.405.  Both conclude asymptotic stability on
    the level set: exit 0."""
    f = tmp_path / "cubic.py"
    f.write_text(CUBIC)
    r = run("--systems", f, "verify", "cubic", *box)
    assert r.exit_code == 0, r.output
    assert f"lasalle verify cubic: {verdict}" in r.stdout
    m = re.search(r"conclusion: asymptotically stable on \{V <= ([0-9.e+-]+)\}", r.stdout)
    assert m is not None, r.stdout
    assert 0.95 * c_max <= float(m.group(1)) <= c_max
