"""Tests of the command line ``lasalle`` (lasalle.cli).

Oracles used here:

* the CSV column contract of issue 2 (``run,t,q1,q2,dq1,dq2,u1,u2,V`` and so on), typed out
  literally below;
* the closed-form gravity torque of the point-mass two-link arm at the set point,
  ``g1 = (m1 + m2) g l1 cos q1 + m2 g l2 cos(q1 + q2)``, ``g2 = m2 g l2 cos(q1 + q2)``, which at
  q_ref = (0.4, 0) with the report's m1 = 2.5 kg, m2 = 1.5 kg, l = 0.4 m, g = 9.81 m/s^2 gives
  about (19.88, 5.42) N m: the report's "u1 about 20 N m and u2 about 5 N m";
* the Lyapunov argument for the derived backstepping law, V1_dot = -dq^2 - k z^2, so q tends
  to q_ref (LaSalle);
* forward Euler's instability: with dt = 0.5 s the two-link loop (joint frequencies of
  several rad/s) blows up within a few steps, while a run started at the equilibrium stays
  there exactly (u = g(q), dq = 0 is a fixed point of every one-step method).
"""

from __future__ import annotations

import csv
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _cli import run

TWO_LINK_COLUMNS = ["run", "t", "q1", "q2", "dq1", "dq2", "u1", "u2", "V"]
SCALAR_ARM_COLUMNS = ["run", "t", "q", "dq", "xi", "tau", "V"]
RIGID_BODY_COLUMNS = ["run", "t", "rho1", "rho2", "rho3", "omega1", "omega2", "omega3", "u1", "u2", "u3", "V"]


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))


def g_closed_form(q1: float, q2: float, m1=2.5, m2=1.5, l1=0.4, l2=0.4, g=9.81) -> tuple[float, float]:
    g2 = m2 * g * l2 * math.cos(q1 + q2)
    return (m1 + m2) * g * l1 * math.cos(q1) + g2, g2


# ---------------------------------------------------------------------------------------------
# Output contract
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "system, columns",
    [("two-link", TWO_LINK_COLUMNS), ("scalar-arm", SCALAR_ARM_COLUMNS), ("rigid-body", RIGID_BODY_COLUMNS)],
)
def test_csv_header_and_row_count(tmp_path, system, columns):
    out = tmp_path / "out.csv"
    res = run("simulate", system, "--t-final", "2", "--t-step", "0.5", "--out", out)
    assert res.exit_code == 0, res.stderr
    header, data = read_csv(out)
    assert header == columns
    # t_eval = 0, 0.5, ..., 2: five rows for the one default run
    assert data.shape == (5, len(columns))
    np.testing.assert_allclose(data[:, 1], [0.0, 0.5, 1.0, 1.5, 2.0])
    assert np.all(data[:, 0] == 0)
    assert np.all(np.isfinite(data))


def test_two_link_initial_row_is_the_default_state(tmp_path):
    out = tmp_path / "a.csv"
    assert run("simulate", "two-link", "--t-final", "1", "--out", out).exit_code == 0
    _, data = read_csv(out)
    # q0 = [1, 2], dq0 = 0 (issue defaults); u(0) = g(q0) - Kp (q0 - q_ref) with Kp = 10 I, tanh(0) = 0
    g1, g2 = g_closed_form(1.0, 2.0)
    np.testing.assert_allclose(data[0, 2:6], [1.0, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(data[0, 6:8], [g1 - 10 * 0.6, g2 - 10 * 2.0], rtol=1e-9)


def test_repeated_q0_gives_one_run_per_occurrence_and_broadcasts_the_rest(tmp_path):
    out = tmp_path / "runs.csv"
    res = run(
        "simulate", "two-link", "--q0", "1", "2", "--q0", "0", "0", "--q0", "-1", "0.5", "--dq0", "0.1", "-0.2",
        "--t-final", "1", "--t-step", "0.25", "--out", out,
    )
    assert res.exit_code == 0, res.stderr
    _, data = read_csv(out)
    runs = data[:, 0].astype(int)
    assert sorted(set(runs)) == [0, 1, 2]
    assert data.shape[0] == 3 * 5
    first = {r: data[runs == r][0] for r in (0, 1, 2)}
    np.testing.assert_allclose(first[0][2:6], [1, 2, 0.1, -0.2])
    np.testing.assert_allclose(first[1][2:6], [0, 0, 0.1, -0.2])
    np.testing.assert_allclose(first[2][2:6], [-1, 0.5, 0.1, -0.2])
    assert "3 runs" in res.stdout


def test_scalar_arm_takes_one_number_per_q0(tmp_path):
    out = tmp_path / "s.csv"
    res = run("simulate", "scalar-arm", "--q0", "1", "--q0", "-0.5", "--xi0", "0.2", "--t-final", "1",
              "--t-step", "0.5", "--out", out)
    assert res.exit_code == 0, res.stderr
    _, data = read_csv(out)
    np.testing.assert_allclose(data[data[:, 1] == 0][:, 2:5], [[1, 0, 0.2], [-0.5, 0, 0.2]])


def test_rigid_body_initial_row_is_the_report_state(tmp_path):
    out = tmp_path / "r.csv"
    assert run("simulate", "rigid-body", "--t-final", "1", "--out", out).exit_code == 0
    _, data = read_csv(out)
    # rho(0) and omega(0) from the course report, section III.C
    np.testing.assert_allclose(data[0, 2:8], [-0.02, 0, 0.045, 0.004, -0.007, 0.017])
    # u(0) = -k2 tanh(omega) - 2 k1 rho for the report's kinematics (k1 = 1, k2 = 12)
    w = np.array([0.004, -0.007, 0.017])
    rho = np.array([-0.02, 0, 0.045])
    np.testing.assert_allclose(data[0, 8:11], -12 * np.tanh(w) - 2 * rho, rtol=1e-9)


def test_plot_is_written(tmp_path):
    out, png = tmp_path / "a.csv", tmp_path / "fig" / "a.png"
    res = run("simulate", "scalar-arm", "--t-final", "1", "--out", out, "--plot", png)
    assert res.exit_code == 0, res.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------
# Values against closed forms and Lyapunov arguments
# ---------------------------------------------------------------------------------------------
def test_two_link_torque_tends_to_gravity_at_the_reference(tmp_path):
    out = tmp_path / "a.csv"
    res = run("simulate", "two-link", "--t-final", "30", "--rtol", "1e-9", "--atol", "1e-12", "--out", out)
    assert res.exit_code == 0, res.stderr
    _, data = read_csv(out)
    g_ref = g_closed_form(0.4, 0.0)
    np.testing.assert_allclose(g_ref, [19.878, 5.421], atol=1e-3)  # the report's "about 20 and 5 N m"
    np.testing.assert_allclose(data[-1, 2:4], [0.4, 0.0], atol=2e-3)
    # |u - g(q_ref)| <= |g(q) - g(q_ref)| + |Kp e| + k1 |dq| ~ 25 |e| + |dq|
    np.testing.assert_allclose(data[-1, 6:8], g_ref, atol=0.05)


def test_lyapunov_backstepping_reaches_q_ref(tmp_path):
    out = tmp_path / "s.csv"
    res = run("simulate", "scalar-arm", "--law", "lyapunov", "--t-final", "30", "--rtol", "1e-9", "--atol",
              "1e-12", "--out", out)
    assert res.exit_code == 0, res.stderr
    _, data = read_csv(out)
    q, dq, xi, tau = data[-1, 2:6]
    assert abs(q - 0.3) < 1e-6  # q_ref = 0.3 rad (report II.C)
    assert abs(dq) < 1e-6 and abs(xi) < 1e-5 and abs(tau) < 1e-5
    assert np.all(np.diff(data[:, 6]) <= 1e-12)  # V1 non-increasing: V1_dot = -dq^2 - k z^2


def test_summary_table_reports_error_settling_peak_and_status(tmp_path):
    res = run("simulate", "two-link", "--t-final", "30", "--out", tmp_path / "a.csv")
    assert res.exit_code == 0
    text = res.stdout
    for needle in ("final |q - q_ref| [rad]", "2 % settling [s]", "peak |u| [N m]", "status", "ok"):
        assert needle in text
    row = next(line for line in text.splitlines() if "(1, 2, 0, 0)" in line)
    cells = [c.strip() for c in re.split(r"[│|]", row) if c.strip()]
    # the loop settles: the 2 % time lies inside the horizon and the final error is small
    assert 5.0 < float(cells[3]) < 30.0
    assert float(cells[2]) < 1e-2


# ---------------------------------------------------------------------------------------------
# Divergence: exit status 3, finite rows only
# ---------------------------------------------------------------------------------------------
def test_diverging_euler_run_exits_3_and_keeps_finite_rows(tmp_path):
    out = tmp_path / "div.csv"
    res = run("simulate", "two-link", "--solver", "euler", "--dt", "0.5", "--t-final", "50", "--out", out)
    assert res.exit_code == 3
    m = re.search(r"run 0 diverged at t = ([0-9.e+-]+) s", res.stderr)
    assert m, res.stderr
    t_div = float(m.group(1))
    assert 0 < t_div < 50
    assert "diverged at t =" in res.stdout  # the summary table says so too
    _, data = read_csv(out)
    assert np.all(np.isfinite(data))
    assert data[:, 1].max() < t_div
    assert data.shape[0] < 101  # the full run would have 50 / 0.5 + 1 rows


def test_only_the_diverging_run_is_cut(tmp_path):
    out = tmp_path / "div.csv"
    res = run("simulate", "two-link", "--solver", "euler", "--dt", "0.5", "--t-final", "50",
              "--q0", "1", "2", "--q0", "0.4", "0", "--out", out)
    assert res.exit_code == 3
    assert "run 0 diverged" in res.stderr and "run 1" not in res.stderr
    _, data = read_csv(out)
    run1 = data[data[:, 0] == 1]
    assert run1.shape[0] == 101  # started at the equilibrium q_ref, dq = 0: it stays there
    np.testing.assert_allclose(run1[:, 2:6], np.tile([0.4, 0, 0, 0], (101, 1)), atol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input: exit status 2, one line on stderr naming the option
# ---------------------------------------------------------------------------------------------
BAD_INPUTS = [
    # Kp and J not symmetric positive definite
    (["two-link", "--kp", "10", "-1"], r"--kp 10 -1: Kp must be symmetric positive definite; its eigenvalues"),
    (["rigid-body", "--j", "1", "0", "0", "0", "-1", "0", "0", "0", "1"], r"--j .*J must be symmetric positive definite"),
    (["rigid-body", "--j", "1", "2", "0", "0", "1", "0", "0", "0", "1"], r"--j .*not symmetric"),
    # m(q) = p1 + 2 p3 cos q can vanish
    (["scalar-arm", "--p1", "0.4"], r"--p1/--p3 .*p1 must exceed 2\|p3\|"),
    (["scalar-arm", "--p3", "2"], r"--p1/--p3 .*p3 = 2"),
    # non-finite numbers
    (["two-link", "--k1", "nan"], r"--k1 takes finite numbers; got 'nan'"),
    (["two-link", "--q0", "nan", "2"], r"--q0 takes finite numbers; got 'nan 2'"),
    (["rigid-body", "--omega0", "0", "inf", "0"], r"--omega0 takes finite numbers"),
    (["two-link", "--t-final", "-inf"], r"--t-final takes finite numbers"),
    # t_final <= 0, dt <= 0, dt > t_final
    (["two-link", "--t-final", "0"], r"--t-final must be > 0 \[s\]; got 0"),
    (["scalar-arm", "--t-final", "-1"], r"--t-final must be > 0 \[s\]; got -1"),
    (["two-link", "--solver", "euler", "--dt", "0"], r"--dt must be > 0 \[s\]; got 0"),
    (["two-link", "--solver", "rk4", "--dt", "-0.1"], r"--dt must be > 0 \[s\]; got -0.1"),
    (["two-link", "--solver", "rk4", "--dt", "2", "--t-final", "1"], r"--dt must be <= --t-final = 1 s; got 2"),
    # initial conditions of the wrong length
    (["two-link", "--q0", "1", "2", "3"], r"--q0 takes 2 numbers for two-link \(q1 q2 \[rad\]\); got 3 values"),
    (["two-link", "--q0", "1"], r"--q0 takes 2 numbers for two-link .*got 1 value: '1'"),
    (["scalar-arm", "--q0", "1", "2"], r"--q0 takes 1 number for scalar-arm \(q \[rad\]\); got 2 values"),
    (["rigid-body", "--rho0", "1", "2"], r"--rho0 takes 3 numbers for rigid-body"),
    (["two-link", "--q-ref", "0.4"], r"--q-ref takes 2 numbers for two-link"),
    (["two-link", "--q0", "a", "b"], r"--q0 takes 2 numbers .*got 2 values: 'a b'"),
    # unknown choices
    (["two-link", "--solver", "rk45"], r"'--solver'.*'rk45' is not one of 'euler', 'rk4', 'dopri5'"),
    (["scalar-arm", "--law", "exact"], r"'--law'.*'exact' is not one of 'report', 'lyapunov'"),
    (["rigid-body", "--kinematics", "quaternion"], r"'--kinematics'.*'quaternion' is not one of"),
    (["rigid-body", "--attitude-law", "pd"], r"'--attitude-law'.*'pd' is not one of"),
    # options that belong to another system
    (["rigid-body", "--kp", "1", "2"], r"--kp does not apply to rigid-body: it is an option of two-link"),
    (["two-link", "--rho0", "0", "0", "0"], r"--rho0 does not apply to two-link: it is an option of rigid-body"),
    (["scalar-arm", "--k2", "3"], r"--k2 does not apply to scalar-arm"),
    (["two-link", "--omega", "1"], r"--omega is not an option of lasalle simulate two-link"),
    # solver options that do not fit the solver
    (["two-link", "--solver", "euler"], r"--solver euler needs --dt"),
    (["two-link", "--dt", "0.01"], r"--dt applies to --solver euler or rk4 .*dopri5 \(the default\)"),
    (["two-link", "--solver", "dopri5", "--dt", "0.01"], r"--dt applies to --solver euler or rk4"),
    (["two-link", "--solver", "euler", "--dt", "0.01", "--rtol", "1e-3"], r"--rtol applies to --solver dopri5"),
    (["two-link", "--solver", "rk4", "--dt", "0.01", "--atol", "1e-3"], r"--atol applies to --solver dopri5"),
    # repeated options
    (["two-link", "--q0", "1", "2", "--q0", "0", "0", "--q0", "1", "1", "--dq0", "0", "0", "--dq0", "1", "1"],
     r"--dq0 was given 2 times but --q0 3 times"),
    (["two-link", "--kp", "1", "2", "--kp", "3", "4"], r"--kp was given 2 times; it takes one value for all runs"),
    # other ranges
    (["two-link", "--k1", "-1"], r"--k1 -1: k1 must be > 0"),
    (["two-link", "--damping", "-1"], r"--damping -1: D must be symmetric positive semi-definite"),
    (["two-link", "--m1", "0"], r"--m1 0: m1 must be > 0"),
    (["rigid-body", "--k2", "0"], r"--k2 0: k2 must be > 0"),
    (["two-link", "--rtol", "0"], r"--rtol must be > 0"),
    (["two-link", "--sample-period", "-1"], r"--sample-period must be > 0 \[s\]"),
    (["two-link", "--sample-period", "5", "--t-final", "1"], r"--sample-period must be <= --t-final"),
    (["two-link", "--t-step", "0"], r"--t-step must be > 0 \[s\]"),
    (["scalar-arm", "--k", "2"], r"--k is the z gain of --law lyapunov"),
    (["rigid-body", "--no-shadow"], r"--no-shadow applies to --kinematics mrp only"),
    (["two-link", "--plot", "fig.jpeg2"], r"--plot takes a file ending in .png"),
]


@pytest.mark.parametrize("args, message", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_exits_2_with_one_clear_line(tmp_path, args, message):
    out = tmp_path / "never.csv"
    res = run("simulate", *args, "--out", out)
    assert res.exit_code == 2, (res.stdout, res.stderr)
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("Error: ")
    assert re.search(message, lines[0]), lines[0]
    assert "Traceback" not in res.stderr + res.stdout
    assert not out.exists()


def test_missing_out_is_a_usage_error():
    res = run("simulate", "two-link")
    assert res.exit_code == 2
    assert "--out" in res.stderr


def test_help_lists_the_system_options():
    res = run("simulate", "rigid-body", "--help")
    assert res.exit_code == 0
    for opt in ("--rho0", "--omega0", "--k1", "--k2", "--kinematics", "--attitude-law", "--j"):
        assert opt in res.stdout
    assert "--kp" not in res.stdout


# ---------------------------------------------------------------------------------------------
# End to end in a fresh interpreter (what a shell user sees)
# ---------------------------------------------------------------------------------------------
def _lasalle(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lasalle", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def test_version_in_a_subprocess(tmp_path):
    import lasalle

    p = _lasalle("--version", cwd=tmp_path)
    assert p.returncode == 0
    assert p.stdout.strip() == f"lasalle {lasalle.__version__}"


def test_bad_input_in_a_subprocess_prints_one_line(tmp_path):
    p = _lasalle("simulate", "two-link", "--kp", "10", "-1", "--out", "x.csv", cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("Error: invalid --kp 10 -1")
    assert p.stdout == ""


def test_divergence_in_a_subprocess_exits_3(tmp_path):
    p = _lasalle("simulate", "two-link", "--solver", "euler", "--dt", "0.5", "--t-final", "50",
                 "--out", "d.csv", cwd=tmp_path)
    assert p.returncode == 3, p.stderr
    assert re.search(r"run 0 diverged at t = [0-9.]+ s", p.stderr)
    _, data = read_csv(tmp_path / "d.csv")
    assert np.all(np.isfinite(data)) and data.shape[0] >= 1
