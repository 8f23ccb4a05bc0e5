"""The report's integration loop, ``dq_next = dq + ddq dt; q_next = q + dq_next dt``.

Read in the order the report prints it (section I.B), the positions advance with the *new*
rates: semi-implicit (symplectic) Euler.  It is not a Runge-Kutta tableau - its two halves
use different states - so it runs here in NumPy on the plants' and controllers' own
``dynamics`` and ``u``, not in the compiled kernel.  The two-link finding shows that this
reading, and not forward Euler, reproduces the report's statements; the report figures'
"as in the report" mode runs it for all three systems.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validate import finite_scalar
from ..errors import ParameterError, ShapeError
from ..plants import ScalarArm, TwoLinkArm
from ..sim import Status, Trajectory
from ..sim.simulate import check_initial_states


# ---------------------------------------------------------------------------------------------
# The report's loop, read as semi-implicit Euler
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class SemiImplicitEuler:
    """The report's loop with the position advanced by the *new* rate (symplectic Euler).

    ``rates_next = rates + dt f(x)[rates]``; ``positions_next = positions + dt
    f(positions, rates_next)[positions]``.  For the arms ``f[positions] = dq``, so this is the
    report's ``dq_next = dq + ddq dt; q_next = q + dq_next dt``.  Not a Runge-Kutta tableau
    (the two halves use different states), so it runs in NumPy (:func:`report_loop`), not in
    the compiled kernel.

    Parameters
    ----------
    dt : float
        Step [s], > 0.
    n_positions : int
        Leading state components that are positions (2 for the two-link arm, 1 for the scalar
        arm, 3 for the rigid body's attitude parameters), >= 1.
    """

    dt: float
    n_positions: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", finite_scalar("dt", self.dt, positive=True))
        if not isinstance(self.n_positions, int) or self.n_positions < 1:
            raise ParameterError(f"n_positions must be an integer >= 1; got {self.n_positions!r}")

    def describe(self) -> str:
        """One line for figure captions: method and step."""
        return f"semi-implicit (symplectic) Euler, fixed step dt = {self.dt:g} s (the report's loop)"


def report_loop(
    plant: Any,
    controller: Any,
    x0: ArrayLike,
    t_final: float,
    dt: float,
    *,
    n_positions: int,
    divergence_bound: float = 1e6,
) -> Trajectory:
    """Run the report's Euler loop (semi-implicit reading) for ``B`` initial states.

    Parameters
    ----------
    plant, controller
        Any lasalle plant with ``dynamics(x, u)`` and a controller with ``u(plant, x)``.
    x0 : (B, n) array
        Initial states.
    t_final : float
        End time [s]; the grid is ``k dt`` for ``k = 0 .. floor(t_final / dt)``.
    dt : float
        Step [s], > 0 and <= t_final.
    n_positions : int
        Leading state components advanced with the new rates (see :class:`SemiImplicitEuler`).
    divergence_bound : float
        A run whose state leaves ``|x_i| <= divergence_bound`` stops with status DIVERGED.

    Returns
    -------
    Trajectory
        ``t (T,)`` = ``k dt``, ``x (B, T, n)``, ``u (B, T, m)`` (``u_k`` = the control used in
        step ``k``; the last row holds ``u`` at the last state), ``V (B, T)``; NaN rows after a
        diverged run's ``t_end``.

    Raises
    ------
    ShapeError
        If ``x0`` is not ``(B, n)``.
    ParameterError
        If ``dt`` or ``t_final`` is not > 0, ``dt > t_final``, or ``x0`` is not finite.
    """
    solver = SemiImplicitEuler(dt=dt, n_positions=n_positions)
    t_final = finite_scalar("t_final", t_final, positive=True)
    bound = finite_scalar("divergence_bound", divergence_bound, positive=True)
    if solver.dt > t_final:
        raise ParameterError(f"dt must be <= t_final = {t_final}; got dt = {solver.dt}")
    x = check_initial_states(x0, plant.n_states)
    if n_positions >= plant.n_states:
        raise ParameterError(f"n_positions must be < the plant's {plant.n_states} states; got {n_positions}")
    n_steps = math.floor(t_final / solver.dt * (1 + 1e-12))
    t = np.arange(n_steps + 1) * solver.dt
    X, U, status, t_end = _semi_implicit(plant, controller, x, np.full(x.shape[0], solver.dt),
                                          np.full(x.shape[0], n_steps), n_positions, bound)
    V = np.full(X.shape[:2], np.nan)
    finite = np.all(np.isfinite(X), axis=-1)
    V[finite] = np.asarray(controller.V(plant, X[finite]), dtype=np.float64)
    return Trajectory(
        t=t, x=X, u=U, V=V, status=status, t_end=t_end, n_steps=np.full(x.shape[0], n_steps),
        n_rejected=np.zeros(x.shape[0], dtype=np.int64), plant=plant, controller=controller, solver=solver,
    )


def _semi_implicit(plant, controller, x0, dt, n_steps, n_pos, bound):
    """Batched loop, step ``dt[b]`` and ``n_steps[b]`` steps for run ``b``.

    Returns ``X (B, max n_steps + 1, n)``, ``U`` likewise ``(.., m)``, status, t_end; a run that
    leaves the bound is frozen (NaN after it) with status DIVERGED; rows past a run's own last
    step are NaN.
    """
    B, n = x0.shape
    m = plant.n_inputs
    # TwoLinkArm (q, dq) and ScalarArm (q, dq, xi): the positions' derivative is the next
    # n_pos states, so the second evaluation of f is skipped (same result, fewer operations)
    rates_are_velocities = isinstance(plant, (TwoLinkArm, ScalarArm)) and 2 * n_pos <= n
    n_steps = np.broadcast_to(np.asarray(n_steps, dtype=np.int64), (B,))
    N = int(n_steps.max())
    X = np.full((B, N + 1, n), np.nan)
    U = np.full((B, N + 1, m), np.nan)
    status = np.full(B, int(Status.OK), dtype=np.int64)
    t_end = dt * n_steps
    X[:, 0] = x0
    live = np.ones(B, dtype=bool)
    x = x0.copy()
    h = dt[:, None]
    with np.errstate(all="ignore"):
        for k in range(N + 1):
            u = np.asarray(controller.u(plant, x), dtype=np.float64).reshape(B, m)
            U[live, k] = u[live]
            live &= k < n_steps  # runs that reached their last row stop here
            if not live.any():
                break
            f = np.asarray(plant.dynamics(x, u), dtype=np.float64)
            new = x.copy()
            new[:, n_pos:] = x[:, n_pos:] + h * f[:, n_pos:]
            if rates_are_velocities:  # the arms: d(positions)/dt is the new rates themselves
                new[:, :n_pos] = x[:, :n_pos] + h * new[:, n_pos:2 * n_pos]
            else:
                mixed = np.concatenate([x[:, :n_pos], new[:, n_pos:]], axis=1)
                new[:, :n_pos] = x[:, :n_pos] + h * np.asarray(plant.dynamics(mixed, u), dtype=np.float64)[:, :n_pos]
            bad = live & ~np.all(np.isfinite(new) & (np.abs(new) <= bound), axis=1)
            if bad.any():
                status[bad] = int(Status.DIVERGED)
                t_end[bad] = (k + 1) * dt[bad]
                live &= ~bad
            new[~live] = x[~live]  # finished or diverged runs stay frozen, never written again
            X[live, k + 1] = new[live]
            x = new
    return X, U, status, t_end


def report_loop_sweep(plant: Any, controller: Any, x0: ArrayLike, t_final: float, dts: ArrayLike, *,
                      n_positions: int, divergence_bound: float = 1e6) -> list[Trajectory]:
    """:func:`report_loop` from one initial state at several steps, in one batched loop.

    Parameters
    ----------
    x0 : (1, n) array
    dts : (K,) array of steps [s], each > 0 and <= t_final
    (the others as :func:`report_loop`)

    Returns
    -------
    list of K one-run Trajectories, run ``i`` on its own grid ``k dts[i]``.
    """
    t_final = finite_scalar("t_final", t_final, positive=True)
    bound = finite_scalar("divergence_bound", divergence_bound, positive=True)
    x = check_initial_states(x0, plant.n_states)
    if x.shape[0] != 1:
        raise ShapeError(f"x0 must hold one initial state, shape (1, {plant.n_states}); got shape {x.shape}")
    solvers = [SemiImplicitEuler(dt=float(d), n_positions=n_positions) for d in np.atleast_1d(dts)]
    if any(sv.dt > t_final for sv in solvers):
        raise ParameterError(f"every step must be <= t_final = {t_final}; got up to {max(sv.dt for sv in solvers)}")
    dt = np.array([sv.dt for sv in solvers])
    n_steps = np.floor(t_final / dt * (1 + 1e-12)).astype(np.int64)
    X, U, status, t_end = _semi_implicit(plant, controller, np.repeat(x, dt.size, axis=0), dt, n_steps,
                                          n_positions, bound)
    out = []
    for i, sv in enumerate(solvers):
        T = int(n_steps[i]) + 1
        xi, ui = X[i:i + 1, :T], U[i:i + 1, :T]
        V = np.full((1, T), np.nan)
        ok = np.all(np.isfinite(xi[0]), axis=-1)
        V[0, ok] = np.asarray(controller.V(plant, xi[0, ok]), dtype=np.float64)
        out.append(Trajectory(
            t=np.arange(T) * sv.dt, x=xi, u=ui, V=V, status=status[i:i + 1], t_end=t_end[i:i + 1],
            n_steps=n_steps[i:i + 1], n_rejected=np.zeros(1, dtype=np.int64), plant=plant, controller=controller,
            solver=sv,
        ))
    return out
