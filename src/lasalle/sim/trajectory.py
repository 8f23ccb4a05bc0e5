"""The result of :func:`lasalle.simulate`: batch-first arrays and a per-run status."""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray


class Status(enum.IntEnum):
    """How one run ended."""

    OK = 0  #: reached ``t_final``
    DIVERGED = 1  #: a state left ``divergence_bound`` or stopped being finite at ``t_end``
    STEP_SIZE_TOO_SMALL = 2  #: the adaptive step fell below round-off at ``t_end``
    MAX_STEPS = 3  #: the solver's ``max_steps`` was used up at ``t_end``


@dataclass(frozen=True, eq=False)
class Monitor:
    """What ``simulate(..., monitor=True)`` checked along every accepted step.

    Attributes
    ----------
    V_rises : (B,) int array
        Steps on which ``V`` rose by more than the step's tolerance
        ``|V(y_new + err) - V(y_new)|`` (``err`` the solver's local error estimate).
    V_rise_excess, t_V_rise : (B,) arrays
        The largest such excess [V's unit] and when it ended [s]; ``-inf`` / NaN if none.
    supply : (B, T) array or None
        ``S(t) = int_0^t nu^T y dt`` at the output times [J] (the method's own quadrature of
        the stage supply rates; cubic Hermite between step ends), None where the design makes no
        passivity claim (the backstepping law).
    passivity_margin, t_passivity : (B,) arrays or None
        ``min_t [S(t) + tolerances - (V(t) - V(0))]`` and where it occurred; the passivity
        inequality ``V(t) - V(0) <= int nu^T y`` held along the run where the margin is >= 0.
    """

    V_rises: NDArray[np.int64]
    V_rise_excess: NDArray[np.float64]
    t_V_rise: NDArray[np.float64]
    supply: NDArray[np.float64] | None
    passivity_margin: NDArray[np.float64] | None
    t_passivity: NDArray[np.float64] | None

    @property
    def V_nonincreasing(self) -> NDArray[np.bool_]:
        """``(B,)`` True where no step raised ``V`` beyond its tolerance."""
        return self.V_rises == 0

    @property
    def passive(self) -> NDArray[np.bool_] | None:
        """``(B,)`` True where the passivity inequality held, or None without a supply rate."""
        return None if self.passivity_margin is None else self.passivity_margin >= 0.0


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled closed-loop runs.

    Attributes
    ----------
    t : (T,) array
        Output times [s], shared by every run.
    x : (B, T, n) array
        States; rows after a run's ``t_end`` (non-OK runs) are NaN.
    u : (B, T, m) array
        Inputs applied at the output times (the held value under a sample period).
    V : (B, T) array
        The controller's Lyapunov / storage function along the run.
    status : (B,) array of :class:`Status` codes
    t_end : (B,) array
        Time each run reached: ``t_final`` when OK, else the time it stopped [s].
    n_steps, n_rejected : (B,) int arrays
        Accepted and rejected steps per run.
    plant, controller, solver : the objects simulated
        With per-run plants or controllers, ``plant`` / ``controller`` are run 0's (their
        class is every run's); read each run's own from :attr:`plants` / :attr:`controllers`
        or :meth:`plant_of` / :meth:`controller_of`.
    sample_period : float or None
        The digital controller's period [s], or None for continuous feedback.
    monitor : Monitor or None
        The along-trajectory checks of ``V`` and of the passivity inequality, when asked for.
    plants, controllers : (B,) tuple or None
        Each run's own plant / controller when ``simulate`` was given one per run; None when
        every run shares ``plant`` / ``controller``.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    V: NDArray[np.float64]
    status: NDArray[np.int64]
    t_end: NDArray[np.float64]
    n_steps: NDArray[np.int64]
    n_rejected: NDArray[np.int64]
    plant: Any
    controller: Any
    solver: Any
    sample_period: float | None = None
    monitor: Monitor | None = None
    plants: tuple[Any, ...] | None = None
    controllers: tuple[Any, ...] | None = None

    def plant_of(self, run: int) -> Any:
        """The plant of run ``run`` (the shared one unless the runs have their own)."""
        return self.plant if self.plants is None else self.plants[run]

    def controller_of(self, run: int) -> Any:
        """The controller of run ``run`` (the shared one unless the runs have their own)."""
        return self.controller if self.controllers is None else self.controllers[run]

    def select(self, runs: slice | NDArray[np.int64] | list[int]) -> Trajectory:
        """The runs ``runs`` of this trajectory, batch axis kept (views for a slice).

        Per-run arrays, per-run plants and controllers and the monitor are cut alike;
        ``plant`` / ``controller`` become the first selected run's.

        Raises
        ------
        ShapeError
            If the selection holds no run.
        """
        from ..errors import ShapeError

        idx = runs if isinstance(runs, slice) else np.asarray(runs, dtype=np.int64)
        first = np.arange(self.n_runs)[idx]
        if first.size == 0:
            raise ShapeError(f"runs must select at least one of the {self.n_runs} runs; got {runs!r}")
        b0 = int(first[0])
        pick = (lambda objs: None if objs is None else tuple(objs[i] for i in first))
        monitor = self.monitor
        if monitor is not None:
            monitor = replace(monitor, **{f.name: getattr(monitor, f.name)[idx] for f in fields(monitor)
                                          if getattr(monitor, f.name) is not None})
        return replace(
            self, x=self.x[idx], u=self.u[idx], V=self.V[idx], status=self.status[idx], t_end=self.t_end[idx],
            n_steps=self.n_steps[idx], n_rejected=self.n_rejected[idx], plant=self.plant_of(b0),
            controller=self.controller_of(b0), plants=pick(self.plants), controllers=pick(self.controllers),
            monitor=monitor,
        )

    @property
    def n_runs(self) -> int:
        """Batch size ``B``."""
        return int(self.x.shape[0])

    @property
    def ok(self) -> NDArray[np.bool_]:
        """``(B,)`` True where the run reached ``t_final``."""
        return self.status == Status.OK

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``(B, T)`` True where a row holds a computed, finite sample."""
        return np.all(np.isfinite(self.x), axis=-1)

    @property
    def columns(self) -> tuple[str, ...]:
        """CSV column names: ``run, t``, the plant's states, its inputs, ``V``."""
        return ("run", "t", *self.plant.state_names, *self.plant.input_names, "V")

    def table(self) -> NDArray[np.float64]:
        """All finite rows as one ``(rows, len(columns))`` array, run by run."""
        B, T = self.V.shape
        run = np.broadcast_to(np.arange(B)[:, None, None], (B, T, 1)).astype(np.float64)
        tt = np.broadcast_to(self.t[None, :, None], (B, T, 1))
        full = np.concatenate([run, tt, self.x, self.u, self.V[..., None]], axis=-1)
        keep = np.all(np.isfinite(full), axis=-1)
        return full[keep]

    def to_csv(self, path: str | Path) -> Path:
        """Write the finite rows as CSV with :attr:`columns` as header; return the path.

        Rows after a run stopped are left out, so the file never holds NaN.  The file appears
        whole or not at all: it is written beside ``path`` and renamed into place, so that a
        failure or a kill mid-write leaves the previous file intact.
        """
        from .._atomic import atomic_path

        path = Path(path)
        data = self.table()
        fmt = ["%d"] + ["%.10g"] * (data.shape[1] - 1)
        with atomic_path(path) as tmp:  # the old file stays whole until the new one is
            np.savetxt(tmp, data, delimiter=",", header=",".join(self.columns), comments="", fmt=fmt)
        return path

    def describe_status(self, run: int) -> str:
        """Human-readable end of run ``run``: 'ok' or 'diverged at t = 3.2 s'."""
        st = Status(int(self.status[run]))
        if st is Status.OK:
            return "ok"
        return f"{st.name.lower().replace('_', ' ')} at t = {self.t_end[run]:.6g} s"

    def to_xarray(self) -> Any:
        """The runs as an :class:`xarray.Dataset`: dimensions ``run`` and ``time``, one variable per
        state, input and ``V`` with ``units`` attributes, per-run parameters as coordinates
        (see :mod:`lasalle.sim.labelled`)."""
        from .labelled import to_xarray

        return to_xarray(self)

    def to_dataframe(self) -> Any:
        """The finite rows as a long :class:`pandas.DataFrame` with the CSV's :attr:`columns`."""
        from .labelled import to_dataframe

        return to_dataframe(self)

    def _repr_html_(self) -> str:
        """A compact table for notebooks: the runs, their status and metrics."""
        from .._html import trajectory_html

        return trajectory_html(self)
