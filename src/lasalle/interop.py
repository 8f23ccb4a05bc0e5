"""A declared system as a python-control system: :func:`to_control` and :func:`to_control_ss`.

``to_control(plant)`` is the open loop ``x_dot = f(x, u)`` as a
:class:`control.NonlinearIOSystem` (made by :func:`control.nlsys`); ``to_control(plant,
controller)`` the closed loop ``x_dot = f(x, k(x) + w)``, with an external input ``w`` added to
the law.  Names are the declaration's:

* states: the plant's states (``q1``, ``q2``, ...), open and closed loop;
* inputs: the plant's inputs (``u1``, ``u2``) in the open loop; ``<input>_ext`` (``u1_ext``) in
  the closed loop, the external input ``w`` added to the law;
* outputs: the states in the open loop; the states, the applied inputs ``k(x) + w`` (``u1``,
  ``u2``) and ``V`` in the closed loop;
* params: the plant's parameters, and the controller's in the closed loop.

The parameters' values are those of the objects exported (a default-constructed plant carries
the declared defaults): numbers as floats, vectors and matrices as arrays, choices as their
values (``BacksteppingLaw.LYAPUNOV``, ``MRP()``).  ``control.input_output_response(sys, ...,
params={"k1": 2.0})`` rebuilds the objects with those values (checked as by the constructor:
``k1 <= 0`` raises :class:`~lasalle.ParameterError`).  The update and output functions are the
NumPy form of the declared formulas, the code :meth:`Plant.dynamics` runs.

``to_control_ss`` is the exact linearisation (:func:`lasalle.linearize`) as
:func:`control.ss`, in deviations from the operating point (``dx = x - x*``, ``du = u - u*``),
with the same names.

A plant whose state changes representation during a run (``event`` / ``switch``: the MRP
shadow set) is exported without the switch: python-control integrates the one representation.

python-control is an optional dependency: ``pip install lasalle[control]``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import DeclarationError, IncompatibleSystemError, LasalleError

#: The extra that installs python-control.
EXTRA = "control"


class MissingDependencyError(LasalleError, ImportError):
    """An optional dependency is not installed; the message names the extra that installs it."""


def _control() -> Any:
    """python-control, imported on first use.

    Raises
    ------
    MissingDependencyError
        If it is not installed, naming ``pip install lasalle[control]``.
    """
    try:
        import control
    except ImportError as e:
        raise MissingDependencyError(
            f"lasalle.interop needs python-control (>= 0.10), which is not installed ({e}); install it with "
            f"`pip install lasalle[{EXTRA}]` (or `pip install control`)"
        ) from None
    return control


def _param_value(p: Any, v: Any) -> Any:
    """A parameter's value as an entry of python-control's ``params``: float, array or the choice."""
    from .declare.fields import Kind

    if p.kind is Kind.NUMBER:
        return float(v)
    if p.kind is Kind.ARRAY:
        return np.array(v, dtype=np.float64)
    return v


def _hashable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return ("array", v.shape, v.tobytes())
    if isinstance(v, (list, tuple)):
        return tuple(_hashable(x) for x in v)
    try:
        hash(v)
    except TypeError:
        return ("id", id(v))
    return v


class _Objects:
    """The plant and controller for a ``params`` dict, rebuilt only when the values change.

    python-control passes one dict of every parameter on each call; the formula values of the
    objects built for the last distinct dict are kept.
    """

    def __init__(self, plant: Any, controller: Any) -> None:
        self.plant, self.controller = plant, controller
        self.plant_names = tuple(p.name for p in type(plant).parameters())
        self.ctrl_names = () if controller is None else tuple(p.name for p in type(controller).parameters())
        self.defaults = {p.name: _param_value(p, getattr(plant, p.name)) for p in type(plant).parameters()}
        if controller is not None:
            clash = sorted(set(self.plant_names) & set(self.ctrl_names))
            if clash:
                raise DeclarationError(
                    f"{type(plant).__name__} and {type(controller).__name__} both have parameters named {clash}: "
                    "python-control's params are one namespace; rename one of them"
                )
            self.defaults.update({p.name: _param_value(p, getattr(controller, p.name))
                                  for p in type(controller).parameters()})
        self._last: tuple[Any, dict[str, Any], Any] | None = None
        self._cache: dict[Any, Any] = {}

    def values(self, params: dict[str, Any] | None) -> tuple[Any, Any]:
        """``(plant values, controller values or None)`` for ``params``."""
        params = self.defaults if not params else params
        last = self._last
        if last is not None and last[0] is params and all(params.get(k) is v for k, v in last[1].items()):
            return last[2]
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            from .errors import ParameterError

            raise ParameterError(f"params must name parameters of the exported system ({', '.join(self.defaults)}); "
                                 f"got {unknown}")
        key = tuple((k, _hashable(params.get(k, self.defaults[k]))) for k in self.defaults)
        out = self._cache.get(key)
        if out is None:
            plant = self._replace(self.plant, self.plant_names, params)
            controller = None if self.controller is None else self._replace(self.controller, self.ctrl_names, params)
            out = (plant.values(), None if controller is None else controller.values())
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = out
        self._last = (params, {k: params.get(k) for k in self.defaults}, out)
        return out

    def _replace(self, obj: Any, names: tuple[str, ...], params: dict[str, Any]) -> Any:
        changes = {k: params[k] for k in names if k in params and params[k] is not self.defaults[k]}
        return dataclasses.replace(obj, **changes) if changes else obj


def _closed_loop_input_names(plant_cls: type) -> list[str]:
    return [f"{name}_ext" for name in plant_cls.input_names]


def to_control(plant: Any, controller: Any = None, *, name: str | None = None) -> Any:
    """``plant`` (under ``controller``) as a :class:`control.NonlinearIOSystem`.

    Parameters
    ----------
    plant : Plant
        A declared plant.
    controller : Controller, optional
        A controller designed for it: the export is then the closed loop ``u = k(x) + w``.
    name : str, optional
        The system's name (default: the controller's ``name``, else the plant's class name).

    Returns
    -------
    control.NonlinearIOSystem
        Continuous time; names, outputs and params as in the module docstring.

    Raises
    ------
    MissingDependencyError
        If python-control is not installed (``pip install lasalle[control]``).
    IncompatibleSystemError
        If the objects are not declarations that belong together.
    DeclarationError
        If the plant and the controller have parameters of one name.
    """
    ct = _control()
    from ._formula import pure
    from .declare import Plant

    if not isinstance(plant, Plant):
        raise IncompatibleSystemError(f"to_control takes a declared lasalle.Plant; got plant {type(plant).__name__}")
    plant_cls = type(plant)
    f = pure(plant_cls.formula("f"))
    objects = _Objects(plant, controller)
    n = plant_cls.n_states

    if controller is None:
        def update(t: float, x: ArrayLike, u: ArrayLike, params: dict[str, Any]) -> np.ndarray:
            P, _ = objects.values(params)
            return _array(f(P, tuple(np.asarray(x, dtype=np.float64)), tuple(np.asarray(u, dtype=np.float64))), n)

        def output(t: float, x: ArrayLike, u: ArrayLike, params: dict[str, Any]) -> np.ndarray:
            return np.array(x, dtype=np.float64)

        return ct.nlsys(update, output, states=list(plant_cls.state_names), inputs=list(plant_cls.input_names),
                        outputs=list(plant_cls.state_names), params=dict(objects.defaults),
                        name=name or plant_cls.__name__)

    from .sim.simulate import check_system
    from .verify.systems import system_name

    check_system(plant, controller, "to_control")
    formulas = type(controller).formulas_for(plant_cls)
    law, storage = pure(formulas["control"]), pure(formulas["storage"])
    m = plant_cls.n_inputs

    def applied(x: ArrayLike, w: ArrayLike, params: dict[str, Any]) -> tuple[Any, Any, tuple[Any, ...], np.ndarray]:
        P, C = objects.values(params)
        xs = tuple(np.asarray(x, dtype=np.float64))
        u = _array(law(P, C, xs), m) + np.asarray(w, dtype=np.float64)
        return P, C, xs, u

    def update_cl(t: float, x: ArrayLike, w: ArrayLike, params: dict[str, Any]) -> np.ndarray:
        P, _, xs, u = applied(x, w, params)
        return _array(f(P, xs, tuple(u)), n)

    def output_cl(t: float, x: ArrayLike, w: ArrayLike, params: dict[str, Any]) -> np.ndarray:
        P, C, xs, u = applied(x, w, params)
        return np.concatenate([np.asarray(xs, dtype=np.float64), u, [float(storage(P, C, xs))]])

    outputs = [*plant_cls.state_names, *plant_cls.input_names, "V"]
    return ct.nlsys(update_cl, output_cl, states=list(plant_cls.state_names),
                    inputs=_closed_loop_input_names(plant_cls), outputs=outputs, params=dict(objects.defaults),
                    name=name or system_name(plant, controller))


def to_control_ss(plant: Any, controller: Any = None, x: ArrayLike | None = None, u: ArrayLike | None = None, *,
                  name: str | None = None) -> Any:
    """The exact linearisation of ``plant`` (under ``controller``) as a :class:`control.StateSpace`.

    Parameters
    ----------
    plant, controller, x, u
        As in :func:`lasalle.linearize` (the point defaults to the controller's equilibrium).
    name : str, optional
        As in :func:`to_control`.

    Returns
    -------
    control.StateSpace
        In deviations from the point.  Open loop: ``(A, B, I, 0)`` with the plant's state,
        input and output (= state) names.  Closed loop: ``(A_cl, B, [I; K; grad_V^T], [0; I; 0])``
        with the inputs ``<input>_ext`` and the outputs states, inputs and ``V`` of
        :func:`to_control` (so ``control.linearize(to_control(plant, controller), x*, 0)``
        approximates it by finite differences).

    Raises
    ------
    MissingDependencyError
        If python-control is not installed (``pip install lasalle[control]``).
    ParameterError, ShapeError
        For a bad point, as :func:`lasalle.linearize`.
    """
    ct = _control()
    from .linearize import linearize

    lin = linearize(plant, controller, x, u)
    plant_cls = type(plant)
    n, m = plant_cls.n_states, plant_cls.n_inputs
    states = list(plant_cls.state_names)
    if not lin.closed_loop:
        return ct.ss(lin.A, lin.B, np.eye(n), np.zeros((n, m)), states=states, inputs=list(plant_cls.input_names),
                     outputs=states, name=name or lin.system)
    C = np.vstack([np.eye(n), lin.K, lin.grad_V[None, :]])
    D = np.vstack([np.zeros((n, m)), np.eye(m), np.zeros((1, m))])
    return ct.ss(lin.A_cl, lin.B, C, D, states=states, inputs=_closed_loop_input_names(plant_cls),
                 outputs=[*states, *plant_cls.input_names, "V"], name=name or lin.system)


def _array(values: Any, size: int) -> np.ndarray:
    """A formula's tuple (or bare value for size 1) as a float ``(size,)`` array."""
    if not isinstance(values, tuple):
        values = (values,)
    return np.array([float(v) for v in values], dtype=np.float64).reshape(size)
