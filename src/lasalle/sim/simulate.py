"""``simulate``: batched closed-loop simulation in compiled code."""

from __future__ import annotations

import _thread
import math
import os
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import finite_scalar
from ..declare import Controller, Plant
from ..errors import IncompatibleSystemError, ParameterError, ShapeError
from .solvers import RK4, Dopri5, Euler, Solver
from .trajectory import Monitor, Trajectory

#: Number of output points of an adaptive run when ``t_eval`` is not given.
DEFAULT_OUTPUT_POINTS = 1001


def check_system(plant: Any, controller: Any, who: str = "simulate") -> None:
    """Raise unless ``plant`` and ``controller`` are declarations that belong together.

    Raises
    ------
    IncompatibleSystemError
        Naming what was given.
    """
    if isinstance(controller, Controller) and isinstance(plant, Plant):
        controller.check_plant(plant)
        return
    from ..declare.registry import discover

    known = ", ".join(f"{s.controller.__name__}() with {s.plant.__name__}()"
                      for s in discover(environment=False, entry_points=False).systems.values())
    what = (f"{who} runs the compiled closed loops of declared systems: an instance of a lasalle.Controller "
            f"subclass with one of its lasalle.Plant (lasalle's own: {known})")
    if not isinstance(controller, Controller):
        raise IncompatibleSystemError(f"{what}; got controller {type(controller).__name__}")
    if not isinstance(plant, Plant):
        raise IncompatibleSystemError(f"{what}; got plant {type(plant).__name__}")
    controller.check_plant(plant)


def default_t_eval(t_final: float, solver: Solver) -> NDArray[np.float64]:
    """Output grid used when ``t_eval`` is None.

    Fixed-step solvers report every step (``k dt`` and ``t_final``); adaptive ones report
    :data:`DEFAULT_OUTPUT_POINTS` evenly spaced points.
    """
    if not solver.tableau.adaptive:
        n = int(math.floor(t_final / solver.dt * (1 + 1e-12)))
        grid = np.arange(n + 1) * solver.dt
        if t_final - grid[-1] > 1e-9 * solver.dt:
            grid = np.append(grid, t_final)
        else:
            grid[-1] = t_final if abs(grid[-1] - t_final) <= 1e-9 * solver.dt else grid[-1]
        return grid
    return np.linspace(0.0, t_final, DEFAULT_OUTPUT_POINTS)


def simulate(
    plant: Any,
    controller: Any,
    x0: ArrayLike,
    t_final: float,
    *,
    solver: Solver | None = None,
    t_eval: ArrayLike | None = None,
    sample_period: float | None = None,
    divergence_bound: float = 1e6,
    monitor: bool = False,
    lanes: bool | None = None,
) -> Trajectory:
    """Simulate ``B`` closed-loop runs of ``plant`` under ``controller`` from ``x0``.

    Parameters
    ----------
    plant, controller
        A lasalle plant and a controller designed for it; or either (or both) a sequence of
        ``B`` objects of one class, one per run, so that each run carries its own parameters
        (a gain sweep).  Objects repeated in the sequence are read once.
    x0 : (B, n) array
        Initial states, one row per run (``B = 1`` is ``[x0]``).
    t_final : float
        End time [s], > 0.
    solver : Euler, RK4 or Dopri5
        Default ``Dopri5(rtol=1e-6, atol=1e-9)``.
    t_eval : (T,) array, optional
        Increasing output times in ``[0, t_final]`` [s].  Default: every step for fixed-step
        solvers, 1001 evenly spaced points for Dopri5 (dense output).
    sample_period : float, optional
        Run the controller as a digital controller: ``u`` is computed at ``k * sample_period``
        and held (zero-order hold) while the plant is integrated by ``solver``.
    divergence_bound : float
        A run whose state leaves ``|x_i| <= divergence_bound`` (or stops being finite) ends
        with status ``DIVERGED``.
    monitor : bool
        Also check, on every accepted step, that ``V`` does not rise beyond the step's error
        tolerance and that the passivity inequality ``V(t) - V(0) <= int nu^T y`` holds
        (see :class:`~lasalle.sim.trajectory.Monitor`); costs about one extra control-law and
        supply evaluation per stage.
    lanes : bool, optional
        ``True``: the lane path, which advances :func:`lasalle.vmath.lanes` runs at a time in
        the SIMD lanes of one core (the formulas' ``np`` functions are then
        :mod:`lasalle.vmath`'s vectorisable ones); ``False``: the scalar path, one run at a
        time with NumPy's (libm) functions, the reference.  Default: lanes for batches of at
        least ``2 W`` runs on a machine with ``W >= 2`` lanes, else scalar.  Every run takes
        its own steps either way, so the two agree to the rounding of the maths (a few ulps
        per evaluation, grown by the integration; tests/test_lanes_simulate.py bounds it),
        and a run's result on one path does not depend on the other runs of its batch.

    Returns
    -------
    Trajectory
        ``t (T,)``, ``x (B, T, n)``, ``u (B, T, m)``, ``V (B, T)``, per-run status.  With
        per-run objects, ``plant`` / ``controller`` hold run 0's and ``plants`` /
        ``controllers`` every run's.

    Raises
    ------
    ShapeError
        If ``x0`` is not ``(B, n)``, ``t_eval`` is not 1-D, or a sequence of plants or
        controllers does not hold ``B`` objects.
    ParameterError
        If ``t_final <= 0``, ``dt > t_final``, ``t_eval`` is outside ``[0, t_final]`` or not
        increasing, ``sample_period <= 0``, ``x0`` is not finite, or ``monitor`` or
        ``lanes`` is not a bool.
    IncompatibleSystemError
        If the controller and plant do not belong together, or a sequence mixes classes.
    """
    plants = _per_run("plant", plant)
    controllers = _per_run("controller", controller)
    plant0 = plant if plants is None else plants[0]
    controller0 = controller if controllers is None else controllers[0]
    check_system(plant0, controller0)
    x0 = check_initial_states(x0, plant0.n_states)
    B = x0.shape[0]
    # Writable C-ordered copies for every B: a read-only view (what broadcasting gives for
    # B = 1) is another Numba type and would compile the kernel a second time.
    PP = _param_rows("plant", plant0, plants, B)
    PC = _param_rows("controller", controller0, controllers, B)
    if not isinstance(monitor, bool):
        raise ParameterError(f"monitor must be True or False; got {monitor!r}")
    if lanes is not None and not isinstance(lanes, bool):
        raise ParameterError(f"lanes must be True, False or None (automatic); got {lanes!r}")
    return _run(plant0, controller0, PP, PC, x0, t_final, solver, t_eval, sample_period, divergence_bound,
                monitor, plants, controllers, lanes)


def _per_run(name: str, obj: Any) -> tuple[Any, ...] | None:
    """``obj`` as a tuple of per-run objects of one class, or None for one shared object."""
    if not isinstance(obj, (list, tuple)):
        return None
    if len(obj) == 0:
        raise ShapeError(f"{name} must be one object or a sequence of one per run; got an empty {type(obj).__name__}")
    cls = type(obj[0])
    other = next((o for o in obj if type(o) is not cls), None)
    if other is not None:
        raise IncompatibleSystemError(
            f"a sequence of {name}s must hold one class; got {cls.__name__} and {type(other).__name__}"
        )
    return tuple(obj)


def _param_rows(name: str, first: Any, objs: tuple[Any, ...] | None, B: int) -> NDArray[np.float64]:
    """``(B, N)`` parameter rows: the shared object's repeated, or each run's own.

    Each distinct object (by identity) calls ``params()`` once, so a sweep that passes ``B``
    references to a few gain settings pays for the settings, not for the runs.
    """
    if objs is None:
        return np.repeat(_row(first)[None, :], B, axis=0)
    if len(objs) != B:
        raise ShapeError(f"{name} sequence must hold one object per run, B = {B} (the rows of x0); got {len(objs)}")
    index: dict[int, int] = {}
    rows: list[NDArray[np.float64]] = []
    which = np.empty(B, dtype=np.int64)
    for b, o in enumerate(objs):
        k = index.get(id(o))
        if k is None:
            k = index[id(o)] = len(rows)
            rows.append(_row(o))
        which[b] = k
    return np.ascontiguousarray(np.stack(rows)[which])


def _row(obj: Any) -> NDArray[np.float64]:
    """``obj.params()``, or one 0 for an object without parameters (the kernel reads a tuple of >= 1)."""
    p = obj.params()
    return p if p.size else np.zeros(1)


def check_initial_states(x0: ArrayLike, n: int) -> NDArray[np.float64]:
    """``x0`` as a C-ordered ``(B, n)`` float array, ``B >= 1``, finite.

    Raises
    ------
    ShapeError, ParameterError
        Naming ``x0``, the expected shape and what was given.
    """
    try:
        a = np.array(x0, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"x0 must be an array of real numbers; got {x0!r}") from None
    if a.ndim != 2 or a.shape[1] != n:
        hint = f"; wrap a single state as [x0], shape (1, {n})" if a.shape == (n,) else ""
        raise ShapeError(f"x0 must have shape (B, {n}); got shape {a.shape}{hint}")
    if a.shape[0] == 0:
        raise ShapeError(f"x0 must hold at least one run; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"x0 must be finite; got non-finite entries in rows {np.where(~np.isfinite(a).all(1))[0].tolist()}")
    return np.ascontiguousarray(a)


#: How often the calling thread wakes while the compiled runs work, to handle Ctrl-C [s].
POLL_S = 0.05


def _in_threads(work, B: int, threads: int | None = None, stop: NDArray[np.int64] | None = None,
                min_chunk: int = 1) -> None:
    """Call ``work(lo, hi)`` over chunks of ``range(B)`` on a thread pool.

    The compiled entry points release the GIL, so the chunks run truly in parallel.  Chunks
    are small (about 8 per thread, of at least ``min_chunk`` runs) so that runs of unequal
    length balance out.  The work always
    runs in pool threads, never in the calling one, which waits in steps of :data:`POLL_S`: so a
    Ctrl-C (``KeyboardInterrupt`` in the main thread) is seen at once.  Then, and on any other
    exception, ``stop[0]`` is set to 1 (the compiled runs read it every few hundred steps and
    end: see :mod:`lasalle.sim._kernel`), the workers are waited for, and the exception goes on.
    """
    if B < 2:  # before os.cpu_count(), a system call that is 2 % of a short single run here
        return _in_one_thread(work, B, stop)
    threads = threads or os.cpu_count() or 1
    if B < 2 * threads or threads == 1:
        return _in_one_thread(work, B, stop)
    n_chunks = max(threads, min(8 * threads, B // min_chunk))
    edges, workers = np.linspace(0, B, n_chunks + 1).astype(int), threads
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="lasalle-simulate")
    futures: list[Any] = []
    try:
        futures = [pool.submit(work, int(lo), int(hi)) for lo, hi in zip(edges[:-1], edges[1:])]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=POLL_S, return_when=FIRST_EXCEPTION)
            for f in futures:
                if f.done() and f.exception() is not None:
                    raise f.exception()  # type: ignore[misc]
    except BaseException:
        if stop is not None:
            stop[0] = 1
        for f in futures:
            f.cancel()
        pool.shutdown(wait=True)
        raise
    pool.shutdown(wait=True)


def _in_one_thread(work, B: int, stop: NDArray[np.int64] | None) -> None:
    """:func:`_in_threads` for one chunk: ``work(0, B)`` on one new thread, waited for in steps
    of :data:`POLL_S`.

    The thread is :mod:`_thread`'s, started without :class:`threading.Thread`'s start-up
    handshake (the caller waiting until the new thread runs): here that handshake was 0.2 ms,
    about a fifth of a short single run, and a thread pool costs twice a thread's start.  The
    worker releases ``done`` when it ends, however it ends."""
    errors: list[BaseException] = []
    done = _thread.allocate_lock()
    done.acquire()

    def target() -> None:
        try:
            work(0, B)
        except BaseException as e:  # handed to the calling thread below
            errors.append(e)
        finally:
            done.release()

    _thread.start_new_thread(target, ())
    try:
        while not done.acquire(timeout=POLL_S):
            pass
    except BaseException:
        if stop is not None:
            stop[0] = 1
        done.acquire()  # the compiled runs read stop and end within a few hundred steps
        raise
    if errors:
        raise errors[0]


#: Runs per chunk of a lane-path batch, per lane: a chunk's lanes idle while its last runs end, so
#: a chunk holds at least this many runs per lane (about 6 % idle at the end of each).
LANE_CHUNK_RUNS = 16


def _run(plant, controller, PP, PC, x0, t_final, solver, t_eval, sample_period, divergence_bound,
         monitor=False, plants=None, controllers=None, lanes=None) -> Trajectory:
    from .glue import glue_for

    glue = glue_for(type(plant), type(controller))
    t_final = finite_scalar("t_final", t_final, positive=True)
    solver = Dopri5() if solver is None else solver
    if not isinstance(solver, (Euler, RK4, Dopri5)):
        raise ParameterError(f"solver must be Euler(dt=...), RK4(dt=...) or Dopri5(...); got {solver!r}")
    if isinstance(solver, (Euler, RK4)) and solver.dt > t_final:
        raise ParameterError(f"dt must be <= t_final = {t_final}; got dt = {solver.dt}")
    Ts = 0.0
    if sample_period is not None:
        Ts = finite_scalar("sample_period", sample_period, positive=True)
        if Ts > t_final:
            raise ParameterError(f"sample_period must be <= t_final = {t_final}; got {Ts}")
    bound = finite_scalar("divergence_bound", divergence_bound, positive=True)
    outside = np.where(np.any(np.abs(x0) > bound, axis=1))[0]
    if outside.size:
        raise ParameterError(
            f"x0 rows {outside[:10].tolist()} already lie outside divergence_bound = {bound:g}; "
            "raise divergence_bound or start inside it"
        )
    if t_eval is None:
        te = default_t_eval(t_final, solver)
    else:
        te = np.array(t_eval, dtype=np.float64)
        if te.ndim != 1 or te.size == 0:
            raise ShapeError(f"t_eval must be a non-empty 1-D array of times; got shape {te.shape}")
        if not np.all(np.isfinite(te)):
            raise ParameterError(f"t_eval must be finite; entries {np.where(~np.isfinite(te))[0][:10].tolist()} are not")
        if te[0] < 0 or te[-1] > t_final * (1 + 1e-12):
            raise ParameterError(f"t_eval must lie in [0, t_final = {t_final}]; got [{te.min()}, {te.max()}]")
        if np.any(np.diff(te) <= 0):
            raise ParameterError("t_eval must be strictly increasing")
        te = np.minimum(te, t_final)

    tab = solver.tableau
    s = tab.stages
    e = tab.b_err if tab.b_err is not None else np.zeros(s + 1)
    dense = tab.dense if tab.dense is not None else np.zeros((s + 1, 1))
    adaptive = isinstance(solver, Dopri5)
    B, n = x0.shape
    m = plant.n_inputs
    T = te.shape[0]
    out_x = np.full((B, T, n), np.nan)
    out_u = np.full((B, T, m), np.nan)
    out_V = np.full((B, T), np.nan)
    status = np.zeros(B, dtype=np.int64)
    t_end = np.zeros(B)
    n_steps = np.zeros(B, dtype=np.int64)
    n_rej = np.zeros(B, dtype=np.int64)
    # Writable copies: one array type for every tableau, so each system compiles once.
    method = tuple(np.array(a, dtype=np.float64, order="C") for a in (tab.c, tab.A, tab.b, e, dense))
    settings = (
        adaptive, tab.dense is not None, tab.error_order,
        solver.dt if not adaptive else 0.0,
        solver.rtol if adaptive else 0.0,
        solver.atol if adaptive else 0.0,
        (solver.first_step or 0.0) if adaptive else 0.0,
        solver.max_step if adaptive else np.inf,
        solver.max_steps if adaptive else np.iinfo(np.int64).max,
        Ts, bound,
    )
    stop = np.zeros(1, dtype=np.int64)  # set by _in_threads on Ctrl-C: the runs end within milliseconds
    outputs = (out_x, out_u, out_V, status, t_end, n_steps, n_rej, stop)
    out_S = np.full((B, T), np.nan) if monitor else None
    mon = np.full((B, 5), np.nan) if monitor else None
    monitored = (out_S, mon) if monitor else None
    if lanes is None:
        lanes = glue.lanes >= 2 and B >= 2 * glue.lanes
    entry = glue.run_lanes if lanes else glue.run
    _in_threads(lambda lo, hi: entry(lo, hi, PP, PC, x0, te, t_final, method, settings, outputs, monitored), B,
                stop=stop, min_chunk=LANE_CHUNK_RUNS * glue.lanes if lanes else 1)
    return Trajectory(
        t=te, x=out_x, u=out_u, V=out_V, status=status, t_end=t_end, n_steps=n_steps,
        n_rejected=n_rej, plant=plant, controller=controller, solver=solver,
        sample_period=None if sample_period is None else Ts,
        monitor=_monitor(glue.has_supply, mon, out_S) if monitor else None,
        plants=plants, controllers=controllers,
    )


def _monitor(claims: bool, mon: NDArray[np.float64], out_S: NDArray[np.float64]) -> Monitor:
    return Monitor(
        V_rises=mon[:, 2].astype(np.int64),
        V_rise_excess=mon[:, 0],
        t_V_rise=mon[:, 1],
        supply=out_S if claims else None,
        passivity_margin=mon[:, 3] if claims else None,
        t_passivity=mon[:, 4] if claims else None,
    )
