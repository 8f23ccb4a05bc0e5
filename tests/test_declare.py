"""A system is one declaration: a user's pendulum, in a file outside the package, through every
entry point of lasalle, and every declaration mistake.

Oracles used here:

* the pendulum's equations written again by hand, integrated by SciPy's DOP853 at rtol 1e-12;
* the closed form of its certificate: with u = m g l sin(theta) - kp (theta - theta_ref) -
  kd tanh(dtheta) and V = 1/2 m l^2 dtheta^2 + 1/2 kp (theta - theta_ref)^2,
  V_dot = dtheta (u - b dtheta - m g l sin theta) + kp (theta - theta_ref) dtheta
  = -kd dtheta tanh(dtheta) - b dtheta^2 (by hand);
* without the gravity term, V_dot = -m g l sin(theta) dtheta - ... > 0 at theta = pi/2,
  dtheta = -0.1 (sin > 0, -dtheta > 0, the other terms O(0.01)): refuted;
* exact arithmetic: the NumPy, compiled and SymPy forms of one formula agree at random points
  to a stated rounding bound.
"""

from __future__ import annotations

import json
import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lasalle as L
from lasalle import Controller, DeclarationError, Input, Param, ParameterError, Plant, State, vmath
from lasalle._formula import jit, pure
from lasalle.declare.formulas import sympy_namespace
from lasalle.declare.registry import RegistryError, discover
from lasalle.verify import Verdict

PENDULUM = '''
"""A user's pendulum, written only against lasalle's public API (the issue's example)."""
import numpy as np
import lasalle as L
from lasalle import Controller, Input, Param, Plant, State


class Pendulum(Plant):
    """Pendulum with viscous friction; theta from the downward vertical."""

    states = (State("theta", "rad", range=(-np.pi, np.pi)), State("dtheta", "rad/s", range=(-10.0, 10.0)))
    inputs = (Input("u", "N m"),)
    m = Param(1.0, "kg", gt=0)
    l = Param(0.5, "m", gt=0)
    b = Param(0.05, "N m s/rad", ge=0)
    g = Param(9.81, "m/s^2", ge=0)

    @staticmethod
    def f(p, x, u):                      # p: the plant's parameters by name; x, u: tuples in declared order
        theta, dtheta = x
        (tau,) = u
        return dtheta, (tau - p.b * dtheta - p.m * p.g * p.l * np.sin(theta)) / (p.m * p.l * p.l)


class PendulumPassivity(Controller):
    """u = m g l sin(theta) - kp (theta - theta_ref) - kd tanh(dtheta)."""

    plant = Pendulum
    name = "pendulum"                    # the CLI sub-command and the page's system name
    kp = Param(5.0, "N m/rad", gt=0)
    kd = Param(1.0, "N m", gt=0)
    theta_ref = Param(0.3, "rad", set_point="theta")
    x0 = (2.5, 0.0)                      # default initial state
    t_final = 20.0                       # default horizon [s]

    @staticmethod
    def control(p, c, x):                # c: the controller's parameters by name
        theta, dtheta = x
        return (p.m * p.g * p.l * np.sin(theta) - c.kp * (theta - c.theta_ref) - c.kd * np.tanh(dtheta),)

    @staticmethod
    def storage(p, c, x):                # V, the Lyapunov / storage function
        theta, dtheta = x
        return 0.5 * p.m * p.l * p.l * dtheta * dtheta + 0.5 * c.kp * (theta - c.theta_ref) ** 2
'''


@pytest.fixture(scope="module")
def pendulum_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("user") / "pendulum.py"
    path.write_text(PENDULUM)
    return path


@pytest.fixture(scope="module")
def system(pendulum_file):
    return discover([pendulum_file])["pendulum"]


def scipy_pendulum(x0, t_eval, m=1.0, l=0.5, b=0.05, g=9.81, kp=5.0, kd=1.0, ref=0.3):
    """The pendulum and its law written again by hand, DOP853 at rtol 1e-12."""
    from scipy.integrate import solve_ivp

    def rhs(t, x):
        th, w = x
        u = m * g * l * math.sin(th) - kp * (th - ref) - kd * math.tanh(w)
        return [w, (u - b * w - m * g * l * math.sin(th)) / (m * l * l)]

    sol = solve_ivp(rhs, (0.0, t_eval[-1]), x0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    return sol.y.T


# ---------------------------------------------------------------------------------------------
# The user's system through every entry point
# ---------------------------------------------------------------------------------------------
def test_the_file_declares_one_system(system, pendulum_file):
    assert system.name == "pendulum" and system.origin == f"file {pendulum_file}"
    assert system.plant.state_names == ("theta", "dtheta") and system.plant.input_names == ("u",)
    plant, ctrl = system.defaults()
    assert ctrl.equilibrium_state(plant) == (0.3, 0.0)  # the set point, rest elsewhere
    assert system.x0() == (2.5, 0.0) and system.t_final == 20.0


def test_simulate_equals_an_independent_scipy_run(system):
    """Dopri5 at rtol 1e-10 against DOP853 at 1e-12: both errors are below 1e-8 on this smooth,
    contracting run (the scipy oracle's own error is ~1e-11), so 1e-7 bounds their difference."""
    plant, ctrl = system.plant(m=1.2), system.controller(kp=8.0)
    t = np.linspace(0.0, 8.0, 81)
    traj = L.simulate(plant, ctrl, [[2.5, 0.0], [-1.0, 2.0]], 8.0, t_eval=t, solver=L.Dopri5(rtol=1e-10, atol=1e-12))
    assert traj.x.shape == (2, 81, 2) and np.all(traj.ok)
    for b, x0 in enumerate(([2.5, 0.0], [-1.0, 2.0])):
        np.testing.assert_allclose(traj.x[b], scipy_pendulum(x0, t, m=1.2, kp=8.0), rtol=0, atol=1e-7)
    # the input and V columns are the formulas at the samples
    np.testing.assert_allclose(traj.u[0], ctrl.u(plant, traj.x[0]), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(traj.V[0], ctrl.V(plant, traj.x[0]), rtol=1e-14, atol=1e-14)
    # the settling metric reads the declared set point: |theta - theta_ref|
    assert L.final_error(traj)[0] < 1e-3


def test_verify_proves_the_design_and_refutes_the_law_without_gravity(system):
    plant, ctrl = system.defaults()
    cert = L.verify(plant, ctrl)
    assert cert.proven and cert.system == "pendulum"
    theta, dtheta = cert.states
    kd = next(g for g in cert.gains if str(g) == "kd")
    b = sp.Rational(1, 20)
    assert sp.simplify(cert.V_dot - (-kd * dtheta * sp.tanh(dtheta) - b * dtheta**2)) == 0
    assert {str(g) for g in cert.gains} == {"kp", "kd"}  # the controller's gt=0 gains are symbols
    # the search box: the declared ranges, centred on the equilibrium
    assert cert.box.to_dict() == {"theta": [0.3 - math.pi, 0.3 + math.pi], "dtheta": [-10.0, 10.0]}

    def no_gravity(p, c, x):
        theta, dtheta = x
        return (-c.kp * (theta - c.theta_ref) - c.kd * np.tanh(dtheta),)

    bad = L.verify(plant, ctrl, control=no_gravity)
    assert bad.verdict is Verdict.REFUTED
    cx = bad.counterexample
    assert cx is not None and cx.V_dot > 0
    # re-check at the counterexample with NumPy: V_dot = dtheta (u - b dtheta - m g l sin theta) + kp e dtheta
    th, w = cx.x
    u = -5.0 * (th - 0.3) - math.tanh(w)
    assert w * (u - 0.05 * w - 9.81 * 0.5 * math.sin(th)) + 5.0 * (th - 0.3) * w > 0


def test_sweep_over_a_declared_gain(system, tmp_path):
    from lasalle.sweep import Axis, ICPoints, sweep

    plant, ctrl = system.defaults()
    res = sweep(plant, ctrl, [Axis("kd", np.array([0.5, 2.0]))], ICPoints(np.array([[2.5, 0.0]])),
                ["final_error", "settling_time"], out=tmp_path / "s", t_final=10.0)
    import xarray as xr

    ds = xr.open_zarr(res.path)
    for i, kd in enumerate((0.5, 2.0)):
        traj = L.simulate(plant, system.controller(kd=kd), [[2.5, 0.0]], 10.0)
        np.testing.assert_array_equal(ds["final_error"].values[i, 0], L.final_error(traj)[0])
    with pytest.raises(ParameterError, match="kd must be > 0"):
        sweep(plant, ctrl, [Axis("kd", np.array([-1.0]))], ICPoints(np.array([[2.5, 0.0]])), ["final_error"],
              out=tmp_path / "bad", t_final=1.0)


def test_plot_groups_panels_by_unit_and_draws_the_set_point(system):
    from lasalle.plots import plot_trajectory

    plant, ctrl = system.defaults()
    traj = L.simulate(plant, ctrl, [[2.5, 0.0]], 2.0)
    fig = plot_trajectory(traj)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["theta [rad]", "dtheta [rad/s]", "u [N m]", "V [-]"]
    refs = {float(ln.get_ydata()[0]) for ln in fig.axes[0].lines if list(ln.get_xdata()) == [0, 1]}
    assert refs == {0.3}
    assert "Pendulum with viscous friction" in fig.get_suptitle() and "kp = 5 N m/rad" in fig.get_supxlabel()


def _cli(*args):
    from _cli import run

    return run(*args)


def test_cli_simulate_verify_sweep_and_systems(system, pendulum_file, tmp_path):
    out = tmp_path / "p.csv"
    r = _cli("--systems", str(pendulum_file), "simulate", "pendulum", "--kp", "5", "--theta0", "2.5", "--dtheta0", "0",
             "--out", str(out))
    assert r.exit_code == 0, r.stderr
    header = out.read_text().splitlines()[0]
    assert header == "run,t,theta,dtheta,u,V"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    traj = L.simulate(*system.defaults(), [[2.5, 0.0]], 20.0)
    np.testing.assert_allclose(data[:, 2:4], traj.x[0], rtol=1e-9, atol=1e-12)  # CSV: 10 significant digits
    r = _cli("--systems", str(pendulum_file), "verify", "pendulum", "--json", str(tmp_path / "c.json"))
    assert r.exit_code == 0 and json.loads((tmp_path / "c.json").read_text())["verdict"] == "proven"
    r = _cli("--systems", str(pendulum_file), "simulate", "pendulum", "--kd", "-1", "--out", str(tmp_path / "x.csv"))
    assert r.exit_code == 2 and "invalid --kd -1: kd must be > 0" in r.stderr
    r = _cli("--systems", str(pendulum_file), "sweep", "pendulum", "--grid", "kd=0.5,2", "--metrics", "final_error",
             "--t-final", "5", "--out", str(tmp_path / "sw"))
    assert r.exit_code == 0, r.stderr
    r = _cli("--systems", str(pendulum_file), "systems")
    assert r.exit_code == 0 and "pendulum" in r.stdout and "two-link" in r.stdout and "--theta-ref" in r.stdout


def test_environment_variable_names_the_file(pendulum_file, tmp_path, monkeypatch):
    monkeypatch.setenv("LASALLE_SYSTEMS", str(pendulum_file))
    r = _cli("simulate", "pendulum", "--t-final", "1", "--out", str(tmp_path / "p.csv"))
    assert r.exit_code == 0, r.stderr


def test_api_simulate_and_systems(system, pendulum_file):
    from fastapi.testclient import TestClient

    from lasalle.web import create_app

    with TestClient(create_app(registry=discover([pendulum_file]), warm=False)) as client:
        info = {s["name"]: s for s in client.get("/api/systems").json()["systems"]}
        specs = {p["name"]: p for p in info["pendulum"]["params"]}
        assert specs["kp"]["default"] == 5.0 and specs["theta0"]["group"] == "initial"
        assert info["pendulum"]["units"]["theta"] == "rad"
        r = client.post("/api/simulate", json={"system": "pendulum", "params": {"kd": 2.0, "theta0": [1.0]},
                                               "t_final": 3})
        assert r.status_code == 200, r.text
        traj = L.simulate(system.plant(), system.controller(kd=2.0), [[1.0, 0.0]], 3.0)
        np.testing.assert_array_equal(np.array(r.json()["series"]["theta"]), traj.x[..., 0])
        bad = client.post("/api/simulate", json={"system": "pendulum", "params": {"kd": 0}})
        assert bad.status_code == 422 and bad.json()["field"] == "params.kd"
        assert client.post("/api/simulate", json={"system": "pendulum", "params": {"code": "import os"}}
                           ).status_code == 422


# ---------------------------------------------------------------------------------------------
# Finding systems: files, modules, entry points, and their errors
# ---------------------------------------------------------------------------------------------
def _one_line_exit_2(r, *needles):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1 and lines[0].startswith("Error: "), r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in r.stderr


def test_bad_systems_files_exit_2_naming_the_file(tmp_path, pendulum_file):
    missing = tmp_path / "nope.py"
    _one_line_exit_2(_cli("--systems", str(missing), "systems"), str(missing), "does not exist")
    broken = tmp_path / "broken.py"
    broken.write_text("import numpy as np\nraise ImportError('no module named sensors')\n")
    _one_line_exit_2(_cli("--systems", str(broken), "simulate", "two-link", "--out", str(tmp_path / "a.csv")),
                     str(broken), "does not import", "no module named sensors")
    empty = tmp_path / "empty.py"
    empty.write_text("X = 1\n")
    _one_line_exit_2(_cli("--systems", str(empty), "systems"), str(empty), "declares no system")
    twin = tmp_path / "twin.py"
    twin.write_text(PENDULUM.replace("class Pendulum", "class Pendulum2").replace("plant = Pendulum", "plant = Pendulum2"))
    _one_line_exit_2(_cli("--systems", str(pendulum_file), "--systems", str(twin), "systems"),
                     "two sources declare the system 'pendulum'", str(pendulum_file), str(twin))
    clash = tmp_path / "clash.py"
    clash.write_text(PENDULUM.replace('name = "pendulum"', 'name = "two-link"'))
    _one_line_exit_2(_cli("--systems", str(clash), "systems"), "two sources declare the system 'two-link'", "lasalle")
    assert not (tmp_path / "a.csv").exists()


def test_a_declaration_error_in_a_file_is_one_line(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text(PENDULUM.replace("np.sin(theta)) / (p.m", "math.sin(theta)) / (p.m").replace(
        "import numpy as np", "import math\nimport numpy as np"))
    _one_line_exit_2(_cli("--systems", str(bad), "systems"), str(bad), "Pendulum.f", "math.sin", "np.sin")


def test_entry_point_of_an_installed_distribution(tmp_path, monkeypatch):
    """A real distribution on sys.path: a module and a .dist-info whose entry_points.txt declares
    it under lasalle.systems, found through importlib.metadata as pip would install it."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "pendula_pkg.py").write_text(PENDULUM.replace('name = "pendulum"', 'name = "plugin-pendulum"'))
    dist = site / "pendula-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: pendula\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[lasalle.systems]\npendula = pendula_pkg\n")
    monkeypatch.syspath_prepend(str(site))
    reg = discover()
    s = reg["plugin-pendulum"]
    assert s.origin == "entry point pendula (pendula)"
    assert set(reg.names()) >= {"two-link", "scalar-arm", "rigid-body", "plugin-pendulum"}
    r = _cli("systems")
    assert r.exit_code == 0 and "plugin-pendulum" in r.stdout and "entry point pendula" in r.stdout
    # a second distribution declaring the same name: the collision names both
    other = site / "twins-1.0.dist-info"
    other.mkdir()
    (other / "METADATA").write_text("Metadata-Version: 2.1\nName: twins\nVersion: 1.0\n")
    (site / "twins_pkg.py").write_text(PENDULUM.replace('name = "pendulum"', 'name = "plugin-pendulum"')
                                       .replace("class Pendulum(", "class Pendulum3(").replace("plant = Pendulum\n",
                                                                                             "plant = Pendulum3\n"))
    (other / "entry_points.txt").write_text("[lasalle.systems]\ntwins = twins_pkg\n")
    with pytest.raises(RegistryError, match=r"two sources declare the system 'plugin-pendulum': entry point"):
        discover()
    sys.modules.pop("pendula_pkg", None)
    sys.modules.pop("twins_pkg", None)


def test_a_file_loaded_declaration_pickles(system):
    plant, ctrl = system.plant(m=2.0), system.controller(kd=0.3)
    back = pickle.loads(pickle.dumps((plant, ctrl)))
    assert back == (plant, ctrl) and type(back[0]) is type(plant)


# ---------------------------------------------------------------------------------------------
# Declaration mistakes: DeclarationError naming the class and the member
# ---------------------------------------------------------------------------------------------
class _Base(Plant):
    abstract = True
    states = (State("x", "m"), State("v", "m/s"))
    inputs = (Input("F", "N"),)


def test_formula_returning_the_wrong_number_of_values():
    with pytest.raises(DeclarationError, match=r"Cart\.f must return 2 values; it returned 3"):
        class Cart(_Base):
            @staticmethod
            def f(p, x, u):
                return x[1], u[0], 0.0


def test_parameter_named_like_a_state():
    with pytest.raises(DeclarationError, match=r"Cart\.x: a parameter may not be named like a state"):
        class Cart(_Base):
            x = Param(1.0)

            @staticmethod
            def f(p, x, u):
                return x[1], u[0]


def test_missing_members():
    with pytest.raises(DeclarationError, match=r"Cart must declare its dynamics"):
        class Cart(_Base):
            pass

    class Cart2(_Base):
        @staticmethod
        def f(p, x, u):
            return x[1], u[0]

    with pytest.raises(DeclarationError, match=r"Law must declare the law"):
        class Law(Controller):
            plant = Cart2

            @staticmethod
            def storage(p, c, x):
                return x[0] ** 2

    with pytest.raises(DeclarationError, match=r"Law2 must declare its Lyapunov / storage function"):
        class Law2(Controller):
            plant = Cart2

            @staticmethod
            def control(p, c, x):
                return (-x[0],)

    with pytest.raises(DeclarationError, match=r"Law3\.plant must be a Plant subclass"):
        class Law3(Controller):
            plant = object

            @staticmethod
            def control(p, c, x):
                return (-x[0],)

            @staticmethod
            def storage(p, c, x):
                return x[0] ** 2


def test_formulas_that_cannot_run_on_every_back_end():
    import math as _math  # noqa: F401 - the formula below names math

    with pytest.raises(DeclarationError, match=r"Cart\.f \(.*test_declare\.py, line \d+\) calls math\.sin.*np\.sin"):
        class Cart(_Base):
            @staticmethod
            def f(p, x, u):
                return x[1], math.sin(x[0]) + u[0]

    with pytest.raises(DeclarationError, match=r"np\.fft, which has no counterpart"):
        class Cart2(_Base):
            @staticmethod
            def f(p, x, u):
                return x[1], np.fft.fft(x[0]) + u[0]

    with pytest.raises(DeclarationError, match=r"holds a comprehension, lambda or nested function"):
        class Cart3(_Base):
            @staticmethod
            def f(p, x, u):
                return tuple(v for v in x)

    with pytest.raises(DeclarationError, match=r"Cart4\.f fails on the NumPy back-end: AttributeError.*mass"):
        class Cart4(_Base):
            m = Param(1.0, "kg", gt=0)

            @staticmethod
            def f(p, x, u):
                return x[1], u[0] / p.mass


def test_inconsistent_params_and_attributes():
    with pytest.raises(DeclarationError, match=r"Cart\.k: the default -1\.0 breaks its own rule: k must be > 0"):
        class Cart(_Base):
            k = Param(-1.0, gt=0)

            @staticmethod
            def f(p, x, u):
                return x[1], u[0]

    with pytest.raises(DeclarationError, match=r"symmetric, spd and psd need a square shape"):
        class Cart2(_Base):
            K = Param((1.0, 2.0), shape=(2,), spd=True)

            @staticmethod
            def f(p, x, u):
                return x[1], u[0]

    with pytest.raises(DeclarationError, match=r"State name must be a Python identifier"):
        State("x y")
    with pytest.raises(DeclarationError, match=r"range must be finite with low < high"):
        State("x", range=(1.0, -1.0))


# ---------------------------------------------------------------------------------------------
# Each declared constraint: ParameterError naming the parameter, the rule and the value
# ---------------------------------------------------------------------------------------------
class Rules(_Base):
    """Every kind of rule."""

    a = Param(1.0, gt=0)
    b = Param(0.0, ge=0)
    c = Param(0.0, lt=1)
    d = Param(1.0, le=1)
    K = Param(1.0, "N/m", shape=(2, 2), spd=True)
    D = Param(0.0, shape=(2, 2), psd=True)
    S = Param(((1.0, 2.0), (2.0, 1.0)), shape=(2, 2), symmetric=True)
    w = Param((1.0, 2.0), shape=(2,), gt=0)
    mode = Param("soft", choices={"soft": "soft", "hard": "hard"})
    on = Param(True)

    def check(self):
        if self.a < self.b:
            raise ParameterError(f"a must be >= b; got a = {self.a}, b = {self.b}", fields=("a", "b"))

    @staticmethod
    def f(p, x, u):
        return x[1], (u[0] - p.K[0][0] * x[0] - p.D[1][1] * x[1]) / p.a


@pytest.mark.parametrize("kwargs, match", [
    ({"a": 0.0}, r"a must be > 0; got 0\.0"),
    ({"b": -1e-9}, r"b must be >= 0; got -1e-09"),
    ({"c": 1.0}, r"c must be < 1; got 1\.0"),
    ({"d": 1.5}, r"d must be <= 1; got 1\.5"),
    ({"a": float("nan")}, r"a must be finite; got nan"),
    ({"a": "big"}, r"a must be a real number; got 'big'"),
    ({"a": True}, r"a must be a real number; got True"),
    ({"K": [[1.0, 0.0], [0.0, -1.0]]}, r"K must be symmetric positive definite; its eigenvalues are \[-1\.0, 1\.0\]"),
    ({"K": [[1.0, 0.5], [0.0, 1.0]]}, r"K must be symmetric positive definite; it is not symmetric"),
    ({"D": -1.0}, r"D must be symmetric positive semi-definite; its eigenvalues"),
    ({"S": [[1.0, 2.0], [3.0, 1.0]]}, r"S must be symmetric; it is not symmetric"),
    ({"w": (1.0, -2.0)}, r"w must be > 0 \(every entry\)"),
    ({"mode": "medium"}, r"mode must be one of \['soft', 'hard'\]"),
    ({"on": 1}, r"on must be True or False; got 1"),
    ({"a": 0.5, "b": 0.7}, r"a must be >= b"),
])
def test_declared_rules_are_enforced(kwargs, match):
    with pytest.raises(ParameterError, match=match) as info:
        Rules(**kwargs)
    assert info.value.owner == "Rules" and set(info.value.fields) <= set(kwargs) | {"a", "b"}


def test_shape_errors_and_value_semantics():
    from lasalle.errors import ShapeError

    with pytest.raises(ShapeError, match=r"K must have shape \(2, 2\); got shape \(3, 3\)"):
        Rules(K=np.eye(3))
    r = Rules(K=3.0)  # a number for a square matrix: that number times I
    np.testing.assert_array_equal(r.K, 3.0 * np.eye(2))
    assert r == Rules(K=[[3.0, 0.0], [0.0, 3.0]]) and hash(r) == hash(Rules(K=3.0 * np.eye(2)))
    with pytest.raises(ValueError, match="read-only"):
        r.K[0, 0] = 1.0
    import dataclasses

    assert dataclasses.replace(r, a=2.0).a == 2.0 and dataclasses.replace(r, a=2.0) != r
    with pytest.raises(TypeError):
        Rules(1.0)  # keyword-only
    # formulas read matrices as rows, choices as their position, flags as 1.0 / 0.0
    v = Rules(mode="hard", on=False).values()
    assert v.K == ((1.0, 0.0), (0.0, 1.0)) and v.mode == 1 and v.on == 0.0


# ---------------------------------------------------------------------------------------------
# One source, three back-ends: NumPy, compiled, SymPy agree
# ---------------------------------------------------------------------------------------------
SYMPY = sympy_namespace()


def _three(fn, args_num, args_sym, subs):
    """The formula on NumPy floats, compiled (on libm, the scalar path's; on lasalle.vmath, the
    lane path's), and on SymPy symbols evaluated at the same point."""
    a = np.atleast_1d(np.asarray(pure(fn)(*args_num), dtype=np.float64))
    b = np.atleast_1d(np.asarray(jit(fn)(*args_num), dtype=np.float64))
    v = np.atleast_1d(np.asarray(jit(fn, namespace=vmath)(*args_num), dtype=np.float64))
    s = pure(fn, SYMPY, constant=lambda c: sp.Rational(repr(c)))(*args_sym)
    s = s if isinstance(s, tuple) else (s,)
    c = np.array([float(sp.N(sp.sympify(e).xreplace(subs), 30)) for e in s])
    return a, b, v, c


CASES = [
    (L.TwoLinkArm, L.PassivityArm, 4, dict(m1=(0.5, 5.0), l1=(0.1, 1.0), g=(0.0, 10.0)), dict(k1=(0.1, 5.0))),
    (L.ScalarArm, L.BacksteppingScalarArm, 3, dict(p1=(2.0, 5.0)), dict(k=(0.1, 5.0), q_ref=(-1.0, 1.0))),
    (L.RigidBody, L.PassivityAttitude, 6, {}, dict(k1=(0.1, 5.0), k2=(0.1, 20.0))),
]


@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**20), st.sampled_from(range(len(CASES))))
def test_numpy_compiled_and_sympy_agree(seed, case):
    """At random declared parameters and states.  Bound: each back-end rounds the same
    operations (NumPy and Numba call the same libm, lasalle.vmath's functions are within 3 ulps
    of it: tests/test_vmath.py; SymPy is exact at 30 digits), so they differ by a few ulps of
    the largest intermediate term: 1e-10 relative to 1 + |terms| is a loose bound for these
    O(1e3) sums of O(1)..O(100) terms."""
    plant_cls, ctrl_cls, n, pr, cr = CASES[case]
    rng = np.random.default_rng(seed)
    plant = plant_cls(**{k: float(rng.uniform(*r)) for k, r in pr.items()})
    ctrl = ctrl_cls(**{k: float(rng.uniform(*r)) for k, r in cr.items()})
    x = tuple(float(v) for v in rng.uniform(-1.0, 1.0, n))
    xs = tuple(sp.Symbol(f"x{i}") for i in range(n))
    subs = {s: sp.Rational(repr(v)) for s, v in zip(xs, x)}
    P, C = plant.values(), ctrl.values()
    Ps, Cs = plant.symbolic_values(), ctrl.symbolic_values()
    u = tuple(float(v) for v in ctrl.u(plant, np.array(x)))
    for fn, num, sym in (
        (plant_cls.formula("f"), (P, x, u), (Ps, xs, tuple(sp.Rational(repr(v)) for v in u))),
        (ctrl_cls.formula("control"), (P, C, x), (Ps, Cs, xs)),
        (ctrl_cls.formula("storage"), (P, C, x), (Ps, Cs, xs)),
    ):
        a, b, v, c = _three(fn, num, sym, subs)
        scale = 1.0 + np.abs(c)
        assert np.all(np.abs(a - c) <= 1e-10 * scale), (fn.__name__, a, c)
        assert np.all(np.abs(b - c) <= 1e-10 * scale), (fn.__name__, b, c)
        assert np.all(np.abs(v - c) <= 1e-10 * scale), (fn.__name__, "vmath", v, c)


def test_V_dot_is_derived_along_the_closed_loop(system):
    """Not written by hand: controller.V_dot is grad V . f(x, u(x)) (the complex step), here
    against the closed form -kd dtheta tanh(dtheta) - b dtheta^2 at random states.  The complex
    step has no cancellation error; the residual is the rounding of f's terms, ~1e-15 * 50."""
    plant, ctrl = system.defaults()
    x = np.random.default_rng(3).uniform(-3.0, 3.0, (200, 2))
    want = -1.0 * x[:, 1] * np.tanh(x[:, 1]) - 0.05 * x[:, 1] ** 2
    np.testing.assert_allclose(ctrl.V_dot(plant, x), want, rtol=0, atol=1e-12)
