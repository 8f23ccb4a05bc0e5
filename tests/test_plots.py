"""Tests of the figures (lasalle.plots).

Oracles used here:

* the figure contract of the task: every figure states the integrator with its tolerance or
  step and the feedback mode, and every axis label carries a unit;
* the closed-form gravity torque at the set point, g(q_ref) = (19.878, 5.421) N m for the
  report's arm at q_ref = (0.4, 0), drawn as the torque panel's reference line;
* matplotlib itself: the data drawn must be the trajectory's samples, and building figures
  must not touch pyplot's global figure list.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import lasalle as L
from lasalle.errors import ParameterError
from lasalle.plots import panels, plot_comparison, plot_trajectory, save_figure

FAST = L.Dopri5(rtol=1e-6, atol=1e-9)


@pytest.fixture(scope="module")
def two_link():
    return L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[1, 2, 0, 0], [0, 0, 0, 0]], 2.0, solver=FAST)


@pytest.fixture(scope="module")
def scalar_arm():
    return {
        law: L.simulate(L.ScalarArm(), L.BacksteppingScalarArm(law=law), [[1, 0, 0]], 2.0, solver=FAST)
        for law in L.BacksteppingLaw
    }


@pytest.fixture(scope="module")
def rigid_body():
    x0 = [[-0.02, 0, 0.045, 0.004, -0.007, 0.017]]
    return L.simulate(L.RigidBody(kinematics=L.MRP()), L.PassivityAttitude(), x0, 2.0, solver=L.RK4(dt=0.01),
                      sample_period=0.1)


def _caption(fig) -> str:
    return fig.get_supxlabel()


def _labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_two_link_figure_has_units_solver_and_gravity_reference(two_link):
    fig = plot_trajectory(two_link)
    assert isinstance(fig.canvas, FigureCanvasAgg)
    assert _labels(fig) == ["joint angle q [rad]", "joint rate $\\dot q$ [rad/s]", "torque u [N m]", "storage V [J]"]
    assert fig.axes[-1].get_xlabel() == "time t [s]"
    cap = _caption(fig)
    assert "Integrator: Dormand-Prince 5(4), rtol = 1e-06, atol = 1e-09" in cap
    assert "continuous feedback" in cap and "Kp = 10 I N m/rad" in cap
    torque = fig.axes[2]
    refs = sorted(line.get_ydata()[0] for line in torque.lines if line.get_linestyle() == "--" and
                  line.get_color() == "0.5")
    g2 = 1.5 * 9.81 * 0.4 * math.cos(0.4)
    np.testing.assert_allclose(refs, [g2, 4.0 * 9.81 * 0.4 * math.cos(0.4) + g2], rtol=1e-12)


def test_one_line_per_run_and_component_holding_the_samples(two_link):
    fig = plot_trajectory(two_link)
    data_lines = [ln for ln in fig.axes[0].lines if ln.get_color() != "0.5"]
    assert len(data_lines) == 2 * 2  # two runs x (q1, q2)
    np.testing.assert_array_equal(data_lines[0].get_xdata(), two_link.t)
    np.testing.assert_array_equal(data_lines[0].get_ydata(), two_link.x[0, :, 0])
    np.testing.assert_array_equal(data_lines[3].get_ydata(), two_link.x[1, :, 1])


def test_rigid_body_figure_names_kinematics_and_sampling(rigid_body):
    fig = plot_trajectory(rigid_body)
    assert len(fig.axes) == len(panels(rigid_body)) == 4
    assert "(mrp) [-]" in _labels(fig)[0] and "[rad/s]" in _labels(fig)[1] and "[N m]" in _labels(fig)[2]
    cap = _caption(fig)
    assert "RK4, fixed step dt = 0.01 s" in cap
    assert "zero-order hold, period 0.1 s" in cap
    assert "kg m²" in cap
    assert "mrp kinematics" in fig.get_suptitle()


def test_comparison_overlays_both_backstepping_laws(scalar_arm):
    fig = plot_comparison({"report law": scalar_arm["report"], "Lyapunov law": scalar_arm["lyapunov"]})
    assert "report law vs Lyapunov law" in fig.get_suptitle()
    assert "torque rate $\\tau = \\dot\\xi$ [N m/s]" in _labels(fig)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["report law", "Lyapunov law"]
    assert "Dormand-Prince 5(4), rtol = 1e-06" in _caption(fig)


def test_comparison_rejects_mixed_plants_and_empty_input(scalar_arm, two_link):
    with pytest.raises(ParameterError, match="share one plant type"):
        plot_comparison({"a": scalar_arm["report"], "b": two_link})
    with pytest.raises(ParameterError, match="at least one trajectory"):
        plot_comparison({})


def test_diverged_run_is_marked_and_captioned():
    tr = L.simulate(L.TwoLinkArm(), L.PassivityArm(), [[1, 2, 0, 0]], 50.0, solver=L.Euler(dt=0.5))
    assert tr.status[0] == L.Status.DIVERGED
    fig = plot_trajectory(tr)
    assert "run 0 diverged at t =" in _caption(fig)
    crosses = [ln for ln in fig.axes[0].lines if ln.get_marker() == "x"]
    assert len(crosses) == 1


def test_figures_do_not_use_pyplot_state(two_link, tmp_path):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plot_trajectory(two_link)
    assert plt.get_fignums() == before
    png = save_figure(fig, tmp_path / "sub" / "a.png", dpi=50)
    pdf = save_figure(fig, tmp_path / "a.pdf")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pdf.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize(
    "plant, x0",
    [(L.TwoLinkArm(), [1, 2, 0, 0]), (L.ScalarArm(), [1, 0.5, 0]), (L.RigidBody(), [0.1, 0, 0, 0.01, 0.02, 0])],
    ids=["two-link", "scalar-arm", "rigid-body"],
)
def test_open_loop_runs_plot_with_energy_axis(plant, x0):
    tr = L.simulate(plant, L.ZeroInput(), [x0], 0.5, solver=FAST)
    fig = plot_trajectory(tr)
    assert _labels(fig)[-1] == "energy V [J]"
    assert "ZeroInput" in fig.get_suptitle() and "ZeroInput" in fig.get_supxlabel()


def test_per_run_set_points_are_all_drawn():
    # a gain sweep's trajectory: each run carries its own controller (and set point)
    ctrls = [L.PassivityArm(q_ref=(0.4, 0.0)), L.PassivityArm(q_ref=(-0.2, 0.3))]
    tr = L.simulate(L.TwoLinkArm(), ctrls, [[1.0, 2.0, 0.0, 0.0]] * 2, 0.5, solver=L.RK4(dt=0.01))
    fig = plot_trajectory(tr)
    ax_q = fig.axes[0]
    # axhline draws a Line2D whose x data are the axes fraction [0, 1]
    refs = sorted({float(ln.get_ydata()[0]) for ln in ax_q.lines if list(ln.get_xdata()) == [0, 1]})
    assert refs == pytest.approx([-0.2, 0.0, 0.3, 0.4])
    ax_u = fig.axes[2]
    g = [L.TwoLinkArm().gravity(np.array(c.q_ref)) for c in ctrls]
    torque_refs = sorted({float(ln.get_ydata()[0]) for ln in ax_u.lines if list(ln.get_xdata()) == [0, 1]})
    assert torque_refs == pytest.approx(sorted({float(v) for gi in g for v in gi}))
