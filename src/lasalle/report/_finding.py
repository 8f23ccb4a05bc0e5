"""What a finding of the report audit hands to the page builder: values, claims, evidence.

Each finding module (``findings_two_link``, ``findings_scalar_arm``, ``findings_rigid_body``)
exposes ``compute(settings, progress) -> FindingResult``.  The page builder merges the
``values`` of every result into ``findings.json`` (one object per section), writes each
:class:`Evidence` as ``figures/<name>.png`` + ``.svg`` and ``data/<name>.csv``, and prints each
:class:`Claim` beside its figure.  Nothing in here is a conclusion: every string a finding
builds from numbers it has just computed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from ..errors import ShapeError

#: The three sections of the course report, as keyed in ``findings.json``.
Section = Literal["two_link", "scalar_arm", "rigid_body"]

#: ``progress(message)``: called by a finding before each long step (the CLI shows a bar).
Progress = Callable[[str], None]


def no_progress(message: str) -> None:
    """A :data:`Progress` that ignores its message."""


@dataclass(frozen=True, kw_only=True)
class Evidence:
    """One figure of a finding and the series it plots.

    Attributes
    ----------
    name : str
        File stem, unique over the report (``"two_link_euler_step_sweep"``).
    title : str
        Heading on the page.
    figure : matplotlib Figure
        The plot; its axes carry units.
    series : mapping str -> (N,) array
        Every plotted series, equal lengths, written as ``data/<name>.csv`` (column = key;
        include the units in the key, e.g. ``"dt_s"``, ``"t_s"``).  NaN only where the
        plot shows a gap, never as filler.
    caption : str
        What was computed and how: integrator, tolerance or step, units.
    """

    name: str
    title: str
    figure: Figure
    series: Mapping[str, NDArray[np.float64]]
    caption: str

    def __post_init__(self) -> None:
        lengths = {k: np.shape(v) for k, v in self.series.items()}
        if len({s for s in lengths.values()}) > 1 or any(len(s) != 1 for s in lengths.values()):
            raise ShapeError(f"Evidence {self.name!r}: series must be 1-D and of equal length; got {lengths}")


@dataclass(frozen=True, kw_only=True)
class Claim:
    """A statement of the course report beside what lasalle measured.

    Attributes
    ----------
    section : Section
        Where the report makes it.
    report : str
        The report's words (quoted or closely paraphrased, with its figure or equation).
    measured : str
        What lasalle computed, with numbers, method and tolerance, built from the values.
    holds : bool or None
        True if the measurement supports the claim, False if it contradicts it, None if the
        report's wording is too vague to decide (the ``measured`` text says why).
    evidence : tuple of str
        Names of the :class:`Evidence` figures that show it.
    """

    section: Section
    report: str
    measured: str
    holds: bool | None
    evidence: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class FindingResult:
    """What one finding module computed.

    Attributes
    ----------
    section : Section
        The ``findings.json`` object its values go into.
    values : mapping str -> JSON value
        Named numbers, strings, booleans, lists and objects (plain Python types, finite floats;
        ``None`` where a quantity does not exist, e.g. a settling time of a run that never
        settles, with the reason in a sibling key).  Every key is documented in
        ``docs/findings.md``.
    claims : tuple of Claim
    evidence : tuple of Evidence
    """

    section: Section
    values: Mapping[str, Any]
    claims: tuple[Claim, ...] = ()
    evidence: tuple[Evidence, ...] = field(default=())
