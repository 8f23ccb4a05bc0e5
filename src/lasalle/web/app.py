"""The FastAPI application of ``lasalle serve``: the JSON API and the tuning page.

::

    GET  /                   the page (static HTML/JS/CSS, Plotly served from the plotly package)
    GET  /api/systems        systems, their controls and defaults, the server's limits
    POST /api/simulate       one batch of runs: series, metrics, status, animation geometry
    POST /api/verify         the certificate's verdict (cached per system and parameters)
    POST /api/sweep          metrics on a coarse grid over two parameters (the gain map)
    GET  /api/health         liveness, and whether the kernels are warm
    GET  /openapi.json       the schema of all of the above

The simulations are Numba kernels that release the GIL: each computation runs in a worker
thread of its own, at most one per slot of the app's :class:`Pool` s (simulations and maps;
certificates).  A request that finds every slot taken is answered 429 at once (with
``Retry-After``); one that runs past the wall-time limit is answered 413 (the computation
finishes in its thread and then frees its slot; a certificate computed that way is cached, so
asking again gets it).  The kernels are loaded in the background at start-up and
requests wait for that before their clock starts, so that compilation does not count against
the wall-time limit.
"""

from __future__ import annotations

import asyncio
import contextlib
import importlib.resources
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from .. import __version__
from .. import metrics as MX
from ..errors import LasalleError
from ..sim import Status, simulate
from . import models as M
from . import systems as S
from ..declare.registry import Registry, discover
from .systems import InputError, LimitError, Limits

log = logging.getLogger("lasalle.web")

T = TypeVar("T")

STATIC = Path(__file__).parent / "static"

#: ``lasalle.simulate`` argument names -> request fields, for its errors.
_SIMULATE_FIELDS = {"t_final": "t_final", "dt": "dt", "sample_period": "sample_period", "t_eval": "t_step",
                    "x0": "params"}

#: The routes that need a simulation slot.
_SIMULATION_PATHS = frozenset({"/api/simulate", "/api/sweep"})

_ERRORS: dict[int | str, dict[str, Any]] = {
    400: {"model": M.ErrorResponse, "description": "a body that cannot be read (not UTF-8, not a form of JSON)"},
    413: {"model": M.ErrorResponse, "description": "over a limit (runs, points, steps, wall time, body size)"},
    422: {"model": M.ErrorResponse, "description": "invalid input; 'field' names the request field"},
    429: {"model": M.ErrorResponse, "description": "every computation slot is busy; retry after Retry-After s"},
}


class Busy(Exception):
    """Every slot of a pool is taken: HTTP 429."""


class LRUCache:
    """A thread-safe mapping that keeps the ``size`` most recently used entries.

    Parameters
    ----------
    size : int
        Entries kept, >= 1.
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> Any | None:
        """The value of ``key`` (now the most recent), or None."""
        with self._lock:
            if key not in self._data:
                return None
            self._data.move_to_end(key)
            return self._data[key]

    def put(self, key: Hashable, value: Any) -> None:
        """Store ``value``; drop the least recently used entry beyond ``size``."""
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)


class Pool:
    """At most ``slots`` computations at once, each in its own daemon thread.

    A call that finds every slot taken raises :class:`Busy` at once: the server answers 429
    instead of queueing.  Daemon threads, so that a computation past its wall-time limit (it
    cannot be interrupted: Numba and SymPy do not poll) never keeps the process from exiting.

    Parameters
    ----------
    slots : int
        Computations at once.
    name : str
        Thread-name prefix.
    """

    def __init__(self, slots: int, name: str) -> None:
        self.slots = slots
        self.name = name
        self._sem = threading.BoundedSemaphore(slots)

    @property
    def busy(self) -> int:
        """Slots taken now."""
        return self.slots - self._sem._value  # type: ignore[attr-defined]

    @property
    def full(self) -> bool:
        """Every slot is taken."""
        return self.busy >= self.slots

    def check(self) -> None:
        """Raise :class:`Busy` now if every slot is taken (before a request does any work).

        Raises
        ------
        Busy
        """
        if self.full:
            raise Busy(f"all {self.slots} {self.name.removeprefix('lasalle-')} slots are busy; retry in a moment")

    async def run(self, fn: Callable[[], T], timeout: float, what: str) -> T:
        """``fn()`` in a worker thread; its result, or its exception.

        Raises
        ------
        Busy
            If every slot is taken.
        LimitError
            If ``fn`` runs past ``timeout`` seconds (it goes on in its thread, keeping its slot
            until it ends).
        """
        if not self._sem.acquire(blocking=False):
            raise Busy(f"all {self.slots} {what} slots are busy; retry in a moment")
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[T] = loop.create_future()

        def deliver(ok: bool, value: Any) -> None:
            if fut.done():  # the request gave up at its wall-time limit
                return
            if ok:
                fut.set_result(value)
            else:
                fut.set_exception(value)

        def job() -> None:
            try:
                ok, value = True, fn()
            except Exception as e:  # noqa: BLE001 - handed to the awaiting request, which re-raises it
                ok, value = False, e
            finally:
                self._sem.release()
            if not loop.is_closed():
                loop.call_soon_threadsafe(deliver, ok, value)

        try:
            threading.Thread(target=job, name=self.name, daemon=True).start()
        except BaseException:
            self._sem.release()
            raise
        try:
            return await asyncio.wait_for(fut, timeout)
        except TimeoutError:
            raise LimitError(f"the {what} took longer than the server's limit of {timeout:g} s; ask for less "
                             "(a shorter t_final, looser tolerances, fewer runs or cells)") from None


class ServerState:
    """What one app holds: its systems, limits, pools, certificate cache and warm-up state."""

    def __init__(self, limits: Limits, warm: bool, registry: Registry, models: M.Models) -> None:
        self.limits = limits
        self.registry = registry
        self.models = models
        self.sim_pool = Pool(limits.concurrent_simulations, "lasalle-simulation")
        self.verify_pool = Pool(limits.concurrent_verifications, "lasalle-verification")
        self.certificates = LRUCache(limits.verify_cache_size)
        self.warm = warm
        self.ready = threading.Event()
        self.warm_s: float | None = None
        if not warm:
            self.ready.set()

    def warm_up(self) -> None:
        """Load (or compile) every system's kernel and the metrics' with a short run; then mark the
        server ready (a cold compile takes seconds, which must not count against a request's
        wall-time limit)."""
        t0 = time.perf_counter()
        try:
            for name, system in self.registry.systems.items():
                req = self.models.by_system[name].simulate(system=name, t_final=0.01)
                s = S.setup(system, req, self.limits)
                _metrics_raw(simulate(s.plant, s.controller, s.x0, s.t_final, solver=s.solver))
        except Exception:
            log.exception("warm-up failed; the first requests compile the kernels themselves")
        finally:
            self.warm_s = time.perf_counter() - t0
            self.ready.set()

    async def wait_ready(self) -> None:
        """Return once the warm-up has finished (at once when it has, or when there is none)."""
        while not self.ready.is_set():
            await asyncio.sleep(0.02)


# ---------------------------------------------------------------------------------------------
# The computations (run in the pools' threads)
# ---------------------------------------------------------------------------------------------
def _simulate(s: S.Setup) -> Any:
    try:
        return simulate(s.plant, s.controller, s.x0, s.t_final, solver=s.solver, t_eval=s.t_eval,
                        sample_period=s.sample_period)
    except LasalleError as e:
        first = str(e).split(" ", 1)[0]
        where = "the initial-condition fields of params: " if first == "x0" else ""
        raise InputError(where + str(e), _SIMULATE_FIELDS.get(first)) from None


#: The metrics of every response, by name.
#: The metrics of every simulate response (lasalle.metrics names, also the response's keys).
METRICS = ("settling_time", "overshoot", "peak_input", "chattering_index", "final_error", "input_energy")


def _metrics_raw(traj: Any) -> dict[str, np.ndarray]:
    """Each metric ``(B,)``; NaN for runs without one finite sample (lasalle.metrics refuses them)."""
    first = np.all(np.isfinite(traj.x[:, 0]), axis=-1) & np.all(np.isfinite(traj.u[:, 0]), axis=-1)
    out = {k: np.full(traj.n_runs, np.nan) for k in METRICS}
    idx = np.flatnonzero(first)
    if idx.size == 0:
        return out
    sub = traj if idx.size == traj.n_runs else traj.select(idx)
    for k, v in MX.evaluate(sub, METRICS).items():
        out[k][idx] = v
    return out


def _metrics(traj: Any) -> dict[str, Any]:
    return {k: S.nulls(v) for k, v in _metrics_raw(traj).items()}


def simulate_response(s: S.Setup) -> dict[str, Any]:
    """Simulate ``s`` and shape the result as :class:`~lasalle.web.models.SimulateResponse`."""
    traj = _simulate(s)
    names = traj.columns[2:]
    data = np.concatenate([traj.x, traj.u, traj.V[..., None]], axis=-1)  # (B, T, k)
    return {
        "system": s.system,
        "solver": traj.solver.describe(),
        "sample_period": s.sample_period,
        "t": traj.t.tolist(),
        "columns": list(names),
        "series": {name: S.nulls(data[..., i]) for i, name in enumerate(names)},
        "metrics": _metrics(traj),
        "status": [Status(int(v)).name.lower() for v in traj.status],
        "status_text": [traj.describe_status(b) for b in range(traj.n_runs)],
        "t_end": traj.t_end.tolist(),
        "geometry": S.geometry(traj.plant, traj.x),
    }


def _encode(model: type, data: dict[str, Any]) -> bytes:
    """``data`` checked against ``model`` and encoded as JSON, in the worker thread.

    FastAPI would otherwise validate and encode the response (``(B, T)`` lists of floats) on
    the event loop, where it delays every other request's answer.
    """
    return model.model_validate(data).model_dump_json().encode()


def verify_response(system: str, plant: Any, controller: Any) -> dict[str, Any]:
    """Certify ``(plant, controller)``; the response without its ``cached`` flag."""
    from ..verify import verify

    try:
        cert = verify(plant, controller)
    except LasalleError as e:
        raise InputError(f"params: {e}", "params") from None
    cx = cert.counterexample
    return {
        "system": system,
        "verdict": cert.verdict.value,
        "V": str(cert.V),
        "V_dot": str(cert.V_dot),
        "counterexample": None if cx is None else {"x": list(cx.x), "V_dot": cx.V_dot, "V": cx.V},
        "conclusion": cert.conclusion,
        "argument": cert.argument,
        "certificate": cert.to_json(),
    }


def sweep_response(system: Any, req: Any, limits: Limits) -> dict[str, Any]:
    """Metrics of every cell of the grid ``req.y.values x req.x.values``."""
    nx, ny = len(req.x.values), len(req.y.values)
    if nx * ny > limits.max_sweep_cells:
        raise LimitError(f"y.values x x.values give a gain map of {ny} x {nx} = {nx * ny} cells; the server "
                         f"allows at most {limits.max_sweep_cells}", "x.values")
    base = S.setup(system, req, limits)
    if base.x0.shape[0] != 1:
        raise InputError("a gain map simulates one run a cell: give each initial-condition field of params "
                         f"one vector; got {base.x0.shape[0]} runs", "params")
    plants, controllers, x0 = [], [], []
    for yv in req.y.values:
        for xv in req.x.values:
            p = S.sweep_value(system, req.params, req.x, xv, "x")
            p = S.sweep_value(system, p, req.y, yv, "y")
            try:
                plant, controller = S.build_system(system, p)
                cell_x0 = S.initial_states(system, p)
            except InputError as e:
                raise InputError(f"at x = {xv:g}, y = {yv:g}: {e}", e.field) from None
            plants.append(plant)
            controllers.append(controller)
            x0.append(cell_x0[0])
    cells = S.Setup(system=req.system, plant=plants, controller=controllers, x0=np.array(x0),
                    t_final=base.t_final, solver=base.solver, t_eval=base.t_eval,
                    sample_period=base.sample_period, points=base.points)
    if base.points * nx * ny > limits.max_sweep_points:
        raise LimitError(f"the gain map asks for {nx * ny} cells x {base.points} output points; the server "
                         f"allows at most {limits.max_sweep_points} samples (use a larger t_step)", "t_step")
    traj = _simulate(cells)
    metrics = {k: np.reshape(np.array(v, dtype=np.float64), (ny, nx)) for k, v in _metrics_raw(traj).items()}
    status = np.array([Status(int(v)).name.lower() for v in traj.status], dtype=object).reshape(ny, nx)
    return {
        "system": req.system,
        "x": {"name": req.x.name, "index": req.x.index, "values": list(req.x.values)},
        "y": {"name": req.y.name, "index": req.y.index, "values": list(req.y.values)},
        "metrics": {k: S.nulls(v) for k, v in metrics.items()},
        "status": status.tolist(),
    }


def certificate_key(system: str, plant: Any, controller: Any) -> tuple[Any, ...]:
    """The cache key of a certificate: the system and the exact parameter vectors."""
    return (system, type(plant).__name__, type(controller).__name__,
            np.asarray(plant.params(), dtype=np.float64).tobytes(),
            np.asarray(controller.params(), dtype=np.float64).tobytes())


# ---------------------------------------------------------------------------------------------
# The app
# ---------------------------------------------------------------------------------------------
def _field(loc: tuple[Any, ...], systems: Any = ()) -> str:
    """A validation error's location as a dotted request field (``params.q0[1]``)."""
    parts: list[str] = []
    for p in loc[1:] if loc and loc[0] == "body" else loc:
        if isinstance(p, int):
            if not parts:
                continue
            parts[-1] += f"[{p}]"
        elif isinstance(p, str) and p.isidentifier():
            parts.append(p)
        elif isinstance(p, str) and p in systems and not parts:
            continue  # the discriminator's tag
        else:
            break
    return ".".join(parts)


def _error(status: int, message: str, field: str | None = None, detail: list[dict[str, Any]] | None = None,
           headers: dict[str, str] | None = None) -> JSONResponse:
    body = M.ErrorResponse(error=message, field=field or None, detail=detail).model_dump(mode="json")
    return JSONResponse(body, status_code=status, headers=headers)


def create_app(limits: Limits | None = None, *, warm: bool = True, registry: Registry | None = None) -> FastAPI:
    """The ``lasalle serve`` application.

    Parameters
    ----------
    limits : Limits, optional
        Runs, points, steps, cells, wall time and concurrency per request (default
        :class:`~lasalle.web.systems.Limits()`).
    warm : bool
        Load the kernels in the background at start-up (requests wait for it); False starts
        cold, so that the first request of each system compiles (tests that need no warm-up).
    registry : Registry, optional
        The systems served (default: :func:`lasalle.declare.registry.discover`, lasalle's own,
        the installed packages' and ``LASALLE_SYSTEMS``).  Requests choose among them by name;
        the API never loads code.

    Returns
    -------
    fastapi.FastAPI
        With the routes of the module docstring; its state (slots, certificate cache, warm-up)
        lives in ``app.state.lasalle``, one per app.
    """
    limits = Limits() if limits is None else limits
    registry = discover() if registry is None else registry
    models = M.build_models(registry)
    state = ServerState(limits, warm, registry, models)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        if state.warm and not state.ready.is_set():
            threading.Thread(target=state.warm_up, name="lasalle-warm-up", daemon=True).start()
        yield

    app = FastAPI(
        title="lasalle",
        version=__version__,
        summary="Simulate, verify and tune the course report's nonlinear controllers.",
        lifespan=lifespan,
        docs_url=None,  # FastAPI's /docs and /redoc pages load their scripts from a CDN
        redoc_url=None,
    )
    app.state.lasalle = state

    from .guard import BodyLimit, InternalErrors

    # innermost middleware (registered first): the body's bytes are counted as FastAPI reads them,
    # chunked or not, and 413 is answered at the limit
    app.add_middleware(BodyLimit, max_body_bytes=limits.max_body_bytes)

    @app.middleware("http")
    async def body_limit_and_timing(request: Request, call_next: Any) -> Any:
        """413 for a body over the limit; every answer says how long the app took (Server-Timing)."""
        t0 = time.perf_counter()
        length = request.headers.get("content-length")
        if length is not None and length.isdigit() and int(length) > limits.max_body_bytes:
            response = _error(413, f"the request body has {length} bytes; the server takes at most "
                                   f"{limits.max_body_bytes}")
        elif request.url.path in _SIMULATION_PATHS and state.sim_pool.full:
            # shed load before reading and validating the body: a busy server answers at once
            response = _error(429, f"all {state.sim_pool.slots} simulation slots are busy; retry in a moment",
                              headers={"Retry-After": "1"})
        else:
            response = await call_next(request)
        response.headers["Server-Timing"] = f"app;dur={(time.perf_counter() - t0) * 1e3:.2f}"
        return response

    # outermost: every error no handler takes is answered as a JSON 500 on a connection that
    # stays open (the other guards are registered above)
    app.add_middleware(InternalErrors)

    @app.exception_handler(RequestValidationError)
    async def on_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        detail = []
        for e in exc.errors():
            kind = str(e.get("type", ""))
            field = "system" if kind.startswith("union_tag") or kind == "literal_error" and tuple(
                e.get("loc", ()))[-1:] == ("system",) else _field(tuple(e.get("loc", ())), registry.systems)
            detail.append({"field": field, "message": str(e.get("msg", "")), "type": str(e.get("type", ""))})
        first = detail[0] if detail else {"field": "", "message": "invalid request"}
        where = first["field"] or "body"
        return _error(422, f"{where}: {first['message']}", first["field"], detail)

    @app.exception_handler(StarletteHTTPException)
    async def on_http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return _error(exc.status_code, str(exc.detail), None, headers=getattr(exc, "headers", None))

    @app.exception_handler(LimitError)
    async def on_limit(request: Request, exc: LimitError) -> JSONResponse:
        return _error(413, str(exc), exc.field)

    @app.exception_handler(InputError)
    async def on_input(request: Request, exc: InputError) -> JSONResponse:
        return _error(422, str(exc), exc.field)

    @app.exception_handler(Busy)
    async def on_busy(request: Request, exc: Busy) -> JSONResponse:
        return _error(429, str(exc), None, headers={"Retry-After": "1"})

    # -- the page ---------------------------------------------------------------------------
    @app.get("/", include_in_schema=False)
    async def page() -> FileResponse:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    plotly_js = Path(str(importlib.resources.files("plotly") / "package_data" / "plotly.min.js"))

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    async def plotly() -> FileResponse:
        return FileResponse(plotly_js, media_type="text/javascript", headers={"Cache-Control": "max-age=86400"})

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    # -- the API ----------------------------------------------------------------------------
    @app.get("/api/health", tags=["server"])
    async def health() -> dict[str, Any]:
        """Liveness: ``{"status": "ok", "ready": bool, "warm_s": seconds or null}``."""
        return {"status": "ok", "ready": state.ready.is_set(), "warm_s": state.warm_s}

    @app.get("/api/systems", response_model=M.SystemsResponse, tags=["systems"])
    async def systems() -> M.SystemsResponse:
        """The systems, their parameters (defaults, units, slider ranges) and the server's limits."""
        from ..sim import Dopri5

        return M.SystemsResponse(
            systems=S.system_info(registry),
            limits=M.LimitsOut(
                max_runs=limits.max_runs, max_points=limits.max_points, max_steps=limits.max_steps,
                max_sweep_cells=limits.max_sweep_cells, wall_time_s=limits.wall_time_s,
                verify_wall_time_s=limits.verify_wall_time_s,
                concurrent_simulations=limits.concurrent_simulations,
                concurrent_verifications=limits.concurrent_verifications,
            ),
            solver_defaults={"rtol": Dopri5().rtol, "atol": Dopri5().atol},
        )

    async def api_simulate(req: Any) -> Any:
        """Simulate one system; every field left out takes the declared default."""
        await state.wait_ready()
        state.sim_pool.check()
        s = S.setup(registry[req.system], req, limits)
        body = await state.sim_pool.run(lambda: _encode(M.SimulateResponse, simulate_response(s)),
                                        limits.wall_time_s, "simulation")
        return Response(body, media_type="application/json")

    async def api_verify(req: Any) -> Any:
        """Certify the design: proven, refuted (with a counterexample) or unknown."""
        plant, controller = S.build_system(registry[req.system], req.params)
        key = certificate_key(req.system, plant, controller)
        hit = state.certificates.get(key)
        if hit is not None:
            return {**hit, "cached": True}

        def job() -> dict[str, Any]:
            out = verify_response(req.system, plant, controller)
            state.certificates.put(key, out)
            return out

        state.verify_pool.check()
        out = await state.verify_pool.run(job, limits.verify_wall_time_s, "verification")
        return {**out, "cached": False}

    async def api_sweep(req: Any) -> Any:
        """Metrics on a grid over two parameters, one run a cell (the page's gain map)."""
        await state.wait_ready()
        state.sim_pool.check()
        system = registry[req.system]
        if req.x.name == req.y.name and req.x.index == req.y.index:
            raise InputError(f"y.name and y.index repeat the x axis ({req.x.name}"
                             f"{'' if req.x.index is None else f'[{req.x.index}]'}); sweep two different "
                             "parameters", "y.name")
        for axis, where in ((req.x, "x"), (req.y, "y")):
            S.sweep_value(system, req.params, axis, axis.values[0], where)  # a bad axis is a 422 before any work
        body = await state.sim_pool.run(lambda: _encode(M.SweepResponse, sweep_response(system, req, limits)),
                                        limits.wall_time_s, "gain map")
        return Response(body, media_type="application/json")

    # the request models are built from the declarations, so the routes' annotations are set here
    for fn, model, path, response, tag in ((api_simulate, models.simulate, "/api/simulate", M.SimulateResponse,
                                            "simulate"),
                                           (api_verify, models.verify, "/api/verify", M.VerifyResponse, "verify"),
                                           (api_sweep, models.sweep, "/api/sweep", M.SweepResponse, "sweep")):
        fn.__annotations__ = {"req": model, "return": Any}
        app.post(path, response_model=response, responses=_ERRORS, tags=[tag])(fn)

    return app
