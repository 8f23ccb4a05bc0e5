"""``write_default_report``: the three default simulations of the course report, CSV + PNG."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import BacksteppingLaw, BacksteppingScalarArm, PassivityArm, PassivityAttitude
from ..plants import RigidBody, ScalarArm, TwoLinkArm
from ..plots import plot_comparison, plot_trajectory, save_figure
from ..sim import Trajectory, simulate
from . import cases as C
from .summary import error_measure, summarize


@dataclass(frozen=True, kw_only=True)
class DefaultReport:
    """What :func:`write_default_report` produced.

    Attributes
    ----------
    trajectories : dict name -> Trajectory
        ``two_link``, ``scalar_arm_report``, ``scalar_arm_lyapunov``, ``rigid_body``.
    files : tuple of Path
        Every file written, CSV and PNG.
    """

    trajectories: dict[str, Trajectory]
    files: tuple[Path, ...]


def default_simulations() -> dict[str, Trajectory]:
    """Run the report's three systems (the scalar arm under both laws) with Dopri5 1e-9/1e-12."""
    solver = C.REPORT_SOLVER
    arm = simulate(
        TwoLinkArm(), PassivityArm(), [[*C.TWO_LINK_Q0, *C.TWO_LINK_DQ0]], C.T_FINAL["two-link"], solver=solver
    )
    scalar = {
        law: simulate(
            ScalarArm(), BacksteppingScalarArm(law=law),
            [[C.SCALAR_ARM_Q0, C.SCALAR_ARM_DQ0, C.SCALAR_ARM_XI0]], C.T_FINAL["scalar-arm"], solver=solver,
        )
        for law in BacksteppingLaw
    }
    body = simulate(
        RigidBody(), PassivityAttitude(), [[*C.RIGID_BODY_RHO0, *C.RIGID_BODY_OMEGA0]], C.T_FINAL["rigid-body"],
        solver=solver,
    )
    return {
        "two_link": arm,
        "scalar_arm_report": scalar[BacksteppingLaw.REPORT],
        "scalar_arm_lyapunov": scalar[BacksteppingLaw.LYAPUNOV],
        "rigid_body": body,
    }


def write_default_report(out_dir: str | Path) -> DefaultReport:
    """Simulate the default cases and write their CSV files, figures and a summary.

    Files (in ``out_dir``, created if missing): ``two_link.csv``, ``two_link.png``,
    ``scalar_arm_report.csv``, ``scalar_arm_lyapunov.csv``, ``scalar_arm.png`` (both laws on
    one figure), ``rigid_body.csv``, ``rigid_body.png`` and ``summary.csv`` (final error, 2 %
    settling time, peak input and status of every run).

    Parameters
    ----------
    out_dir : path
        Output folder.

    Returns
    -------
    DefaultReport
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajs = default_simulations()
    files: list[Path] = [tr.to_csv(out / f"{name}.csv") for name, tr in trajs.items()]
    files.append(save_figure(plot_trajectory(trajs["two_link"]), out / "two_link.png"))
    files.append(
        save_figure(
            plot_comparison(
                {"report law": trajs["scalar_arm_report"], "Lyapunov law": trajs["scalar_arm_lyapunov"]}
            ),
            out / "scalar_arm.png",
        )
    )
    files.append(save_figure(plot_trajectory(trajs["rigid_body"]), out / "rigid_body.png"))
    files.append(_write_summary(out / "summary.csv", trajs))
    return DefaultReport(trajectories=trajs, files=tuple(files))


def _write_summary(path: Path, trajs: dict[str, Trajectory]) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "run", "error", "final_error", "error_unit", "settling_time_s", "peak_input",
                    "input_unit", "status"])
        for name, tr in trajs.items():
            m = error_measure(tr)
            for s in summarize(tr):
                w.writerow([
                    name, s.run, m.symbol, f"{s.final_error:.6g}", m.unit,
                    "" if s.settling_time is None else f"{s.settling_time:.6g}",
                    f"{s.peak_u:.6g}" if np.isfinite(s.peak_u) else "", m.input_unit, s.description,
                ])
    return path
