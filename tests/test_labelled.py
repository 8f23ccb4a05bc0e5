"""Labelled results: ``Trajectory.to_xarray``, ``Trajectory.to_dataframe`` and the notebook
summaries ``Trajectory._repr_html_`` and ``Certificate._repr_html_``.

Oracles used here: the trajectory's own arrays (the labelled forms must hold them unchanged,
bit for bit), the CSV written by ``Trajectory.to_csv`` (the data frame is its table), the
declarations' names and units, and Python's HTML parser (the summaries are well formed).
"""

from __future__ import annotations

import dataclasses
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import lasalle as L


@pytest.fixture(scope="module")
def arm_runs():
    """Three runs of the two-link arm, each with its own gains (k1 and the matrix Kp)."""
    plant, base = L.TwoLinkArm(), L.PassivityArm()
    ctrls = [dataclasses.replace(base, k1=k, Kp=np.diag([kp, 2 * kp])) for k, kp in ((0.5, 5.0), (1.0, 10.0),
                                                                                       (2.0, 20.0))]
    x0 = [[1.0, 2.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [-1.0, 0.5, 0.2, 0.0]]
    return L.simulate(plant, ctrls, x0, 2.0, t_eval=np.linspace(0.0, 2.0, 21))


@pytest.fixture(scope="module")
def scalar_runs():
    """Two runs of the scalar arm sharing one controller, one of them stopped by a tight
    divergence bound (its rows after ``t_end`` are NaN)."""
    return L.simulate(L.ScalarArm(), L.BacksteppingScalarArm(), [[1.0, 0.0, 0.0], [2.9, 1.0, 0.0]], 4.0,
                      t_eval=np.linspace(0.0, 4.0, 41), divergence_bound=3.0)


def test_to_xarray_holds_the_arrays_with_units(arm_runs):
    tr = arm_runs
    ds = tr.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert dict(ds.sizes) == {"run": 3, "time": 21, "Kp_dim_0": 2, "Kp_dim_1": 2, "q_ref_dim_0": 2}
    np.testing.assert_array_equal(ds["time"].values, tr.t)
    assert ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["run"].values, [0, 1, 2])
    plant = type(tr.plant)
    for i, (name, unit) in enumerate(zip(plant.state_names, plant.state_units)):
        assert ds[name].dims == ("run", "time")
        np.testing.assert_array_equal(ds[name].values, tr.x[..., i])
        assert ds[name].attrs["units"] == unit
    for i, (name, unit) in enumerate(zip(plant.input_names, plant.input_units)):
        np.testing.assert_array_equal(ds[name].values, tr.u[..., i])
        assert ds[name].attrs["units"] == unit == "N m"
    np.testing.assert_array_equal(ds["V"].values, tr.V)
    assert ds["V"].attrs["units"] == "J"
    assert list(ds["status"].values) == ["ok", "ok", "ok"]
    np.testing.assert_array_equal(ds["t_end"].values, tr.t_end)
    # the per-run gains are coordinates along run
    np.testing.assert_array_equal(ds["k1"].values, [0.5, 1.0, 2.0])
    assert ds["k1"].dims == ("run",) and ds["k1"].attrs["units"] == "N m"
    assert ds["Kp"].dims == ("run", "Kp_dim_0", "Kp_dim_1")
    np.testing.assert_array_equal(ds["Kp"].values[:, 1, 1], [10.0, 20.0, 40.0])
    assert "k1" in ds.coords and "m1" not in ds.coords  # the plant is shared: its parameters are attrs
    assert "m1 = 2.5 kg" in ds.attrs["plant_parameters"]
    # selections by label work as xarray users expect
    np.testing.assert_array_equal(ds["q1"].sel(run=ds["k1"] == 1.0).values[0], tr.x[1, :, 0])


def test_to_xarray_choices_and_stopped_runs(scalar_runs):
    tr = scalar_runs
    assert tr.describe_status(1).startswith("diverged")
    ds = tr.to_xarray()
    assert list(ds["status"].values) == ["ok", "diverged"]
    assert np.isnan(ds["q"].values[1, -1]) and np.isfinite(ds["q"].values[0, -1])
    assert ds["tau"].attrs["units"] == "N m/s" and ds["xi"].attrs["units"] == "N m"
    assert ds.attrs["controller"] == "BacksteppingScalarArm" and "law = report" in ds.attrs["controller_parameters"]
    per_run = L.simulate(L.ScalarArm(), [L.BacksteppingScalarArm(), L.BacksteppingScalarArm(law="lyapunov")],
                         [[1.0, 0.0, 0.0]] * 2, 1.0, t_eval=np.linspace(0.0, 1.0, 5))
    assert list(per_run.to_xarray()["law"].values) == ["report", "lyapunov"]


def test_to_dataframe_is_the_csv(scalar_runs, tmp_path):
    tr = scalar_runs
    df = tr.to_dataframe()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(tr.columns) == ["run", "t", "q", "dq", "xi", "tau", "V"]
    assert df["run"].dtype == np.int64
    np.testing.assert_array_equal(df.to_numpy(dtype=np.float64), tr.table())
    assert len(df) < 2 * tr.t.size and np.all(np.isfinite(df.to_numpy()))  # the stopped run's NaN rows are out
    csv = pd.read_csv(tr.to_csv(tmp_path / "s.csv"))
    assert list(csv.columns) == list(df.columns) and len(csv) == len(df)
    # the CSV holds 10 significant digits: within 5e-10 relative (half a unit of the 10th digit)
    np.testing.assert_allclose(csv.to_numpy(dtype=np.float64), df.to_numpy(dtype=np.float64), rtol=5e-10, atol=0)


class _Checker(HTMLParser):
    """Collects the text and checks that every tag opened is closed, in order."""

    VOID = frozenset({"br", "hr", "img", "meta", "link", "input"})

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.text: list[str] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (self.stack, tag)
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def parse(html: str) -> _Checker:
    p = _Checker()
    p.feed(html)
    p.close()
    assert not p.stack, p.stack
    assert "script" not in p.tags and "style" not in p.tags
    return p


def test_trajectory_html(arm_runs, scalar_runs):
    p = parse(arm_runs._repr_html_())
    text = " ".join(p.text)
    assert "3 runs x 21 samples" in text and "3 of 3 ok" in text
    assert "x0 = (q1, q2, dq1, dq2)" in text and "2 % settling [s]" in text and "peak |u| [N m]" in text
    assert p.tags.count("tr") == 1 + 3
    text = " ".join(parse(scalar_runs._repr_html_()).text)
    assert "1 of 2 ok" in text and "diverged at t =" in text and "[N m/s]" in text


def test_trajectory_html_many_runs_and_no_set_point():
    plant = L.TwoLinkArm()
    tr = L.simulate(plant, L.ZeroInput(), np.zeros((12, 4)) + [0.1, 0.0, 0.0, 0.0], 0.2,
                    t_eval=np.linspace(0.0, 0.2, 3))
    p = parse(tr._repr_html_())
    text = " ".join(p.text)
    assert "and 2 more runs" in text and p.tags.count("tr") == 1 + 10
    assert "final error" not in text and "peak |u|" in text  # ZeroInput has no set point


def test_certificate_html():
    cert = L.verify(L.ScalarArm(), L.BacksteppingScalarArm(law="lyapunov"))
    p = parse(cert._repr_html_())
    text = " ".join(p.text)
    assert "Certificate" in text and "scalar-arm" in text and "proven" in text
    assert str(cert.V_dot) in text and "premises" in text and "V positive definite" in text
    assert cert.conclusion in text
    refuted = L.verify(L.ScalarArm(), L.BacksteppingScalarArm(), premises=False)
    text = " ".join(parse(refuted._repr_html_()).text)
    assert "refuted" in text and "counterexample" in text
    # expressions are escaped: a '<' of a rule never opens a tag
    assert "<=" in text
