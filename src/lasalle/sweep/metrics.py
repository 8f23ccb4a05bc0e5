"""The figures of merit a sweep stores: names, units, and how each is computed per chunk."""

from __future__ import annotations

import enum
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import metrics as M
from ..errors import ParameterError
from ..sim import Trajectory


class Metric(enum.StrEnum):
    """A stored figure of merit; the value is its variable name in the store (and the CLI name)."""

    SETTLING_TIME = "settling_time"  #: :func:`lasalle.metrics.settling_time`, 2 % band [s]; inf if not settled
    OVERSHOOT = "overshoot"  #: :func:`lasalle.metrics.overshoot` [-]
    PEAK_U = "peak_u"  #: :func:`lasalle.metrics.peak_input`, max |u|
    CHATTERING = "chattering"  #: :func:`lasalle.metrics.chattering_index` [-]
    FINAL_ERROR = "final_error"  #: :func:`lasalle.metrics.final_error`
    INPUT_ENERGY = "input_energy"  #: :func:`lasalle.metrics.input_energy`
    CERTIFICATE = "certificate"  #: :func:`lasalle.verify` verdict per gain point (coded, see VERDICT_CODES)


#: The :mod:`lasalle.metrics` name (``lasalle.metrics.evaluate``) of each per-run metric.
RUN_METRICS: MappingProxyType[Metric, str] = MappingProxyType({
    Metric.SETTLING_TIME: "settling_time",
    Metric.OVERSHOOT: "overshoot",
    Metric.PEAK_U: "peak_input",
    Metric.CHATTERING: "chattering_index",
    Metric.FINAL_ERROR: "final_error",
    Metric.INPUT_ENERGY: "input_energy",
})

#: What each metric is, for the store's attributes.
DESCRIPTIONS = MappingProxyType({
    Metric.SETTLING_TIME: "2 % settling time of the error to the set point [s]; inf: not settled or run failed",
    Metric.OVERSHOOT: "largest relative overshoot of a referenced coordinate [-]",
    Metric.PEAK_U: "max_t |u(t)| (Euclidean) [the inputs' unit]",
    Metric.CHATTERING: "fraction of output steps on which the input increment reverses sign [-]",
    Metric.FINAL_ERROR: "error to the set point at the last valid sample [the set-point states' unit]",
    Metric.INPUT_ENERGY: "integral of |u|^2 dt (trapezoid) [the inputs' unit squared times s]",
    Metric.CERTIFICATE: "lasalle.verify verdict of the gain point, coded as in attribute 'codes'",
})

#: Small-integer codes of :class:`lasalle.verify.Verdict` values in the ``certificate`` variable.
VERDICT_CODES = MappingProxyType({"proven": 0, "refuted": 1, "unknown": 2})

#: Most runs of one block of :func:`run_metrics`.
METRIC_BLOCK_RUNS = 128

#: Metrics requested when none are named.
DEFAULT_METRICS = (Metric.SETTLING_TIME, Metric.OVERSHOOT, Metric.PEAK_U, Metric.FINAL_ERROR)


def parse_metrics(names: Sequence[Any]) -> tuple[Metric, ...]:
    """Metrics from names or :class:`Metric` members, in order, without repeats.

    Raises
    ------
    ParameterError
        Naming the unknown metric and listing the valid ones.
    """
    out: list[Metric] = []
    for n in names:
        try:
            m = Metric(n)
        except ValueError:
            raise ParameterError(
                f"unknown metric {n!r}; the metrics are {', '.join(m.value for m in Metric)}"
            ) from None
        if m not in out:
            out.append(m)
    if not out:
        raise ParameterError(f"name at least one metric ({', '.join(m.value for m in Metric)})")
    return tuple(out)


def run_metrics(traj: Trajectory, metrics: Sequence[Metric], threads: int | None = None) -> dict[str, NDArray[np.float64]]:
    """The per-run metrics of one chunk's trajectory, ``{name: (B,)}`` (never NaN).

    Every metric of :mod:`lasalle.metrics` is computed run by run, so the runs are split into
    row blocks of at most :data:`METRIC_BLOCK_RUNS` (the temporaries then stay in cache; about
    10 % faster than whole chunks) computed side by side on ``threads`` threads (default: the
    CPU count); NumPy releases the GIL in its array loops.  The values do not depend on the
    split.
    """
    wanted = [m for m in metrics if m in RUN_METRICS]
    threads = threads or os.cpu_count() or 1
    B = traj.n_runs

    def block(lo: int, hi: int) -> list[NDArray[np.float64]]:
        sub = traj if (lo, hi) == (0, B) else traj.select(slice(lo, hi))
        values = M.evaluate(sub, [RUN_METRICS[m] for m in wanted])
        return [np.asarray(values[RUN_METRICS[m]], dtype=np.float64) for m in wanted]

    if B <= METRIC_BLOCK_RUNS and (threads == 1 or B < 2 * threads):
        parts = [block(0, B)]
    else:
        n = max(threads, -(-B // METRIC_BLOCK_RUNS))
        edges = np.linspace(0, B, n + 1).astype(int)
        with ThreadPoolExecutor(max_workers=threads) as pool:
            parts = list(pool.map(block, edges[:-1].tolist(), edges[1:].tolist()))
    return {m.value: np.concatenate([p[i] for p in parts]) for i, m in enumerate(wanted)}


def certificate_code(plant: Any, controller: Any) -> int:
    """The :data:`VERDICT_CODES` code of ``verify(plant, controller)`` (no region estimate)."""
    from ..verify import verify

    return VERDICT_CODES[verify(plant, controller, region=None).verdict.value]
