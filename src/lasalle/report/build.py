"""``build_report``: the whole reproduction and audit of the course report in one folder.

Layout of ``out`` (see ``docs/report.md``)::

    index.html        one self-contained page (figures embedded as PNG data URIs)
    report.pdf        the same figures and claims, one page each (matplotlib's PDF backend)
    findings.json     the computed findings: objects two_link, scalar_arm, rigid_body (+ claims, meta)
    figures/*.png, figures/*.svg
    data/*.csv        every plotted series; data/<figure>_metrics.csv the table under it
    manifest.json     the hash of every input and of every file written

A second run with the same inputs finds ``manifest.json``, checks every listed file against
its SHA-256 and stops ("up to date").  Any change - a setting, a line of lasalle's source, a
library version - changes the inputs hash, and the whole report is rebuilt: the files of the
previous manifest are removed first and the new manifest is written last, so an interrupted
build never leaves a manifest that vouches for stale files.
"""

from __future__ import annotations

import csv
import dataclasses
import multiprocessing
import hashlib
import importlib
import json
import math
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LasalleError, ParameterError
from ..sim import Dopri5
from . import cases as C
from ._finding import Evidence, FindingResult
from .figures import (
    draw_figure, figure_metrics, figure_series, input_units, measured_line, report_figures, run_figure,
)

#: The finding modules, in the order they run (two_link first: it infers the Euler step the
#: "as in the report" figures use).
FINDING_MODULES = ("findings_two_link", "findings_scalar_arm", "findings_rigid_body")

#: Libraries whose versions enter the inputs hash.
HASHED_LIBRARIES = ("numpy", "scipy", "numba", "sympy", "matplotlib")

MANIFEST = "manifest.json"

#: ``on_step(description, advance)``: progress callback of :func:`build_report`.
OnStep = Callable[[str, int], None]


def _silent(description: str, advance: int) -> None:
    """An :data:`OnStep` that ignores its arguments."""


def finding_module(name: str) -> Any:
    """Import ``lasalle.report.<name>`` (one of :data:`FINDING_MODULES`)."""
    if name not in FINDING_MODULES:
        raise ParameterError(f"finding module must be one of {FINDING_MODULES}; got {name!r}")
    return importlib.import_module(f"{__package__}.{name}")


@dataclass(frozen=True, kw_only=True)
class ReportSettings:
    """Every knob of :func:`build_report`; the defaults are the full report.

    Attributes
    ----------
    rtol, atol : float
        Tolerances of the accurate (Dopri5) mode.
    t_final : tuple of (system, float)
        Horizon [s] per system of the report's figures.
    findings : tuple of (module, Settings)
        The settings of each finding module (default: each module's ``Settings()``).
    pdf : bool
        Also write ``report.pdf``.
    workers : int
        Processes that compute findings and figures side by side (0: one per CPU core; 1: all
        in this process).  Not an input of the results, so not hashed.
    only : tuple of str
        Build only these report figures (names of :func:`~lasalle.report.figures.report_figures`);
        empty: all of them.  For previews and tests; the findings are always computed.
    """

    rtol: float = C.REPORT_SOLVER.rtol
    atol: float = C.REPORT_SOLVER.atol
    t_final: tuple[tuple[str, float], ...] = tuple(C.T_FINAL.items())
    findings: tuple[tuple[str, Any], ...] = ()
    pdf: bool = True
    only: tuple[str, ...] = ()
    workers: int = 0

    def __post_init__(self) -> None:
        names = [s.name for s in report_figures()]
        if not isinstance(self.workers, int) or self.workers < 0:
            raise ParameterError(f"workers must be an integer >= 0 (0: one per core); got {self.workers!r}")
        unknown = [n for n in self.only if n not in names]
        if unknown:
            raise ParameterError(f"only must name report figures {names}; got unknown {unknown}")

    @classmethod
    def reduced(cls) -> ReportSettings:
        """A fast setting for tests: the same code paths, shorter horizons, coarse sweeps."""
        return cls(
            rtol=1e-7, atol=1e-10,
            t_final=(("two-link", 15.0), ("scalar-arm", 20.0), ("rigid-body", 25.0)),
            findings=tuple((m, finding_module(m).Settings.reduced()) for m in FINDING_MODULES),
            pdf=False,
        )

    def figure_specs(self) -> tuple[Any, ...]:
        """The report figures this setting builds."""
        specs = report_figures(t_final=dict(self.t_final))
        return tuple(s for s in specs if not self.only or s.name in self.only)

    def finding_settings(self, module: str) -> Any:
        """The settings for finding ``module`` (its default when not given)."""
        for name, s in self.findings:
            if name == module:
                return s
        return finding_module(module).Settings()

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (the hashed form): every field, the finding settings expanded."""
        return {
            "rtol": self.rtol, "atol": self.atol, "t_final": dict(self.t_final), "pdf": self.pdf,
            "only": list(self.only),
            "findings": {m: _plain(dataclasses.asdict(self.finding_settings(m))) for m in FINDING_MODULES},
        }


def _plain(v: Any) -> Any:
    """JSON-able copy of settings values (enums by value, tuples as lists)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "value") and not isinstance(v, (int, float, str, bool)):
        return _plain(v.value)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def source_tree_digest() -> str:
    """SHA-256 of every file of the installed lasalle package (sources, page templates)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                       and p.suffix not in {".nbi", ".nbc", ".pyc"}):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def inputs_record(settings: ReportSettings) -> dict[str, Any]:
    """What the report depends on: settings, lasalle's source, library and Python versions."""
    from .. import __version__

    versions = {lib: importlib.import_module(lib).__version__ for lib in HASHED_LIBRARIES}
    return {
        "settings": settings.to_json(), "lasalle": __version__, "source_sha256": source_tree_digest(),
        "libraries": versions, "python": platform.python_version(),
    }


def inputs_hash(record: Mapping[str, Any]) -> str:
    """SHA-256 of :func:`inputs_record`'s canonical JSON."""
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True, kw_only=True)
class FigureResult:
    """One report figure as built (in a worker process): the table, the measurement, the files.

    Attributes
    ----------
    spec : FigureSpec
        The figure (looked up again in the parent process: specs hold functions).
    metrics : list of dict
        :func:`~lasalle.report.figures.figure_metrics`.
    measured : str
        :func:`~lasalle.report.figures.measured_line`.
    units : (str, str)
        Units of peak |u| and of the input energy.
    files : dict rel path -> bytes
        PNG, SVG, series CSV and metrics CSV.
    figure : matplotlib Figure
        The drawn figure (for the PDF).
    """

    spec: Any
    metrics: list[dict[str, Any]]
    measured: str
    units: tuple[str, str]
    files: dict[str, bytes]
    figure: Any


@dataclass(frozen=True, kw_only=True)
class ReportResult:
    """What :func:`build_report` did.

    Attributes
    ----------
    out : Path
    up_to_date : bool
        True when nothing was rebuilt (the manifest matched the inputs and the files).
    inputs_hash : str
    findings : dict
        The content of ``findings.json``.
    files : tuple of Path
        Every file the report consists of.
    seconds : float
        Wall time of this call.
    """

    out: Path
    up_to_date: bool
    inputs_hash: str
    findings: dict[str, Any]
    files: tuple[Path, ...]
    seconds: float
    figures: tuple[FigureResult, ...] = field(default=())


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_manifest(out: Path, digest: str) -> bool:
    """True if ``out/manifest.json`` was written for ``digest`` and every file it lists is intact."""
    path = out / MANIFEST
    if not path.is_file():
        return False
    try:
        man = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    if man.get("inputs_hash") != digest:
        return False
    for rel, sha in man.get("files", {}).items():
        f = out / rel
        if not f.is_file() or _sha256(f) != sha:
            return False
    return True


def _remove_previous(out: Path) -> None:
    """Delete the manifest and the files it lists (never anything else in ``out``)."""
    path = out / MANIFEST
    if not path.is_file():
        return
    try:
        man = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        man = {}
    path.unlink()
    for rel in man.get("files", {}):
        f = (out / rel).resolve()
        if out.resolve() in f.parents and f.is_file():
            f.unlink()


def _write_atomic(path: Path, data: bytes) -> Path:
    """Replace ``path`` by ``data``: whole or not at all (see :mod:`lasalle._atomic`)."""
    from .._atomic import write_bytes_atomic

    return write_bytes_atomic(path, data)


def _csv_bytes(columns: Mapping[str, Any]) -> bytes:
    import io

    keys = list(columns)
    n = len(columns[keys[0]]) if keys else 0
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    cols = [np.asarray(columns[k]) for k in keys]
    for i in range(n):
        w.writerow([_cell(c[i]) for c in cols])
    return buf.getvalue().encode()


def _cell(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    return str(v.item() if isinstance(v, np.generic) else v)


def _rows_csv(rows: Sequence[Mapping[str, Any]]) -> bytes:
    keys = list(rows[0]) if rows else []
    cols = {k: [("" if r[k] is None else (" ".join(f"{x:g}" for x in r[k]) if isinstance(r[k], list) else r[k]))
                for r in rows] for k in keys}
    return _csv_bytes(cols)


def _figure_bytes(fig: Any, fmt: str) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=100)
    return buf.getvalue()


def check_json_values(obj: Any, where: str = "findings") -> None:
    """Raise if a findings value is not plain JSON or holds a non-finite float.

    Raises
    ------
    LasalleError
        Naming the key path of the offending value.
    """
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise LasalleError(f"{where}: keys must be strings; got {k!r}")
            check_json_values(v, f"{where}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_json_values(v, f"{where}[{i}]")
    elif isinstance(obj, bool) or obj is None or isinstance(obj, (str, int)):
        return
    elif isinstance(obj, float):
        if not math.isfinite(obj):
            raise LasalleError(f"{where} is {obj!r}: findings hold finite numbers only (None where a value does not exist)")
    else:
        raise LasalleError(f"{where} is a {type(obj).__name__}, not a plain JSON value")


def build_report(
    out: str | Path,
    settings: ReportSettings | None = None,
    *,
    force: bool = False,
    on_step: OnStep = _silent,
) -> ReportResult:
    """Reproduce every figure of the course report, compute the findings, write the page.

    Parameters
    ----------
    out : path
        Output folder (created).  Only files this function wrote (listed in its manifest) are
        ever removed from it.
    settings : ReportSettings, optional
        Default: the full report.
    force : bool
        Rebuild even when the manifest says the report is up to date.
    on_step : callable(description, advance)
        Progress callback; :func:`n_steps` gives the total of ``advance``.

    Returns
    -------
    ReportResult

    Raises
    ------
    ParameterError
        If ``out`` is an existing file.
    LasalleError
        If a finding produced a non-finite or non-JSON value (nothing is written then).
    """
    t0 = time.perf_counter()
    settings = ReportSettings() if settings is None else settings
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out must be a folder; got the file {str(out)!r}")
    record = inputs_record(settings)
    digest = inputs_hash(record)
    if not force and check_manifest(out, digest):
        man = json.loads((out / MANIFEST).read_text())
        findings = json.loads((out / "findings.json").read_text())
        on_step("up to date", n_steps(settings))
        return ReportResult(out=out, up_to_date=True, inputs_hash=digest, findings=findings,
                            files=tuple(out / f for f in man["files"]), seconds=time.perf_counter() - t0)
    out.mkdir(parents=True, exist_ok=True)
    _remove_previous(out)
    drawn_results: dict[str, FigureResult] = {}

    written: dict[str, Path] = {}

    def put(rel: str, data: bytes) -> None:
        written[rel] = _write_atomic(out / rel, data)

    with _executor(settings.workers) as pool:
        todo = {pool.submit(_finding_task, name, settings.finding_settings(name)): name for name in FINDING_MODULES}
        for name in FINDING_MODULES:
            on_step(f"finding: {name.removeprefix('findings_').replace('_', '-')}", 0)
        done: dict[str, tuple[FindingResult, dict[str, bytes]]] = {}
        figure_jobs: dict[Any, str] = {}
        specs = settings.figure_specs()
        while todo or figure_jobs:
            finished, _ = wait([*todo, *figure_jobs], return_when=FIRST_COMPLETED)
            for fut in finished:
                if fut in todo:
                    name = todo.pop(fut)
                    done[name] = fut.result()
                    on_step(f"finding {name.removeprefix('findings_')} done", 1)
                    if name == FINDING_MODULES[0]:
                        report_dt = _report_dt(done[name][0])
                        for spec in specs:
                            job = pool.submit(_figure_task, spec.name, dict(settings.t_final), report_dt,
                                              settings.rtol, settings.atol)
                            figure_jobs[job] = spec.name
                else:
                    figure_jobs.pop(fut)
                    fres = fut.result()
                    on_step(f"figure {fres.spec} done", 1)
                    drawn_results[fres.spec] = fres
    results = [done[name][0] for name in FINDING_MODULES]
    evidence: list[Evidence] = [e for r in results for e in r.evidence]
    names = [e.name for e in evidence]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LasalleError(f"evidence names must be unique over the findings; repeated: {dup}")
    findings = _findings_json(results, record, digest)
    check_json_values(findings)
    by_name = {s.name: s for s in specs}
    figs = [dataclasses.replace(drawn_results[s.name], spec=by_name[s.name]) for s in specs]
    for f in figs:
        for rel, data in f.files.items():
            put(rel, data)
    on_step("evidence figures", 0)
    for name in FINDING_MODULES:
        for rel, data in done[name][1].items():
            put(rel, data)
    on_step("evidence figures done", 1)

    put("findings.json", (json.dumps(findings, indent=2, allow_nan=False) + "\n").encode())
    on_step("page", 0)
    from .page import render_page, render_pdf

    put("index.html", render_page(figs, results, findings, out_files=written).encode())
    if settings.pdf:
        put("report.pdf", render_pdf(figs, results, findings))
    on_step("page done", 1)
    manifest = {
        "inputs_hash": digest, "inputs": record,
        "files": {rel: _sha256(p) for rel, p in sorted(written.items())},
    }
    _write_atomic(out / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())
    return ReportResult(out=out, up_to_date=False, inputs_hash=digest, findings=findings,
                        files=tuple(written.values()), seconds=time.perf_counter() - t0, figures=tuple(figs))


def _report_dt(res: FindingResult) -> float:
    dt = res.values.get("report_euler_dt")
    if not isinstance(dt, float) or not math.isfinite(dt) or dt <= 0:
        raise LasalleError(f"findings.two_link.report_euler_dt must be a positive step [s]; got {dt!r}")
    return dt


def _finding_task(name: str, settings: Any) -> tuple[FindingResult, dict[str, bytes]]:
    """Compute finding ``name`` and render its evidence (PNG, SVG, CSV), in a worker process."""
    res = finding_module(name).compute(settings)
    files: dict[str, bytes] = {}
    for e in res.evidence:
        stem = evidence_stem(e.name)
        files[f"figures/{stem}.png"] = _figure_bytes(e.figure, "png")
        files[f"figures/{stem}.svg"] = _figure_bytes(e.figure, "svg")
        files[f"data/{stem}.csv"] = _csv_bytes(e.series)
    return res, files


def _figure_task(name: str, t_final: dict[str, float], report_dt: float, rtol: float, atol: float) -> FigureResult:
    """Simulate, draw and render report figure ``name``, in a worker process.

    The returned ``spec`` is the figure's name (specs hold functions and do not pickle); the
    parent puts the spec back.
    """
    spec = next(s for s in report_figures(t_final=t_final) if s.name == name)
    fr = run_figure(spec, report_dt=report_dt, accurate=Dopri5(rtol=rtol, atol=atol))
    fig = draw_figure(fr)
    rows = figure_metrics(fr)
    plant = spec.cases[0].plant
    files = {
        f"figures/{name}.png": _figure_bytes(fig, "png"),
        f"figures/{name}.svg": _figure_bytes(fig, "svg"),
        f"data/{name}.csv": _csv_bytes(figure_series(fr)),
        f"data/{name}_metrics.csv": _rows_csv(rows),
    }
    return FigureResult(spec=name, metrics=rows, measured=measured_line(fr), units=input_units(plant), files=files,
                        figure=fig)


class _InProcess:
    """The executor of ``workers = 1``: each task runs at submit, in this process."""

    def __enter__(self) -> _InProcess:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as e:  # re-raised by fut.result() in the caller
            fut.set_exception(e)
        return fut


def _executor(workers: int) -> Any:
    n = workers or os.cpu_count() or 1
    if n == 1:
        return _InProcess()
    # spawn: the parent may hold Numba's and the thread pool's threads, which fork would copy
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))


#: Evidence figures are written as ``figures/finding_<name>.png`` (and ``data/finding_<name>.csv``),
#: apart from the report's own figures, whose names they may repeat.
EVIDENCE_PREFIX = "finding_"


def evidence_stem(name: str) -> str:
    """File stem of the evidence figure ``name``."""
    return EVIDENCE_PREFIX + name


def n_steps(settings: ReportSettings | None = None) -> int:
    """Total ``advance`` of :func:`build_report`'s ``on_step`` calls under ``settings``."""
    settings = ReportSettings() if settings is None else settings
    return len(FINDING_MODULES) + len(settings.figure_specs()) + 2


def _findings_json(results: Sequence[FindingResult], record: Mapping[str, Any], digest: str) -> dict[str, Any]:
    out: dict[str, Any] = {"two_link": {}, "scalar_arm": {}, "rigid_body": {}}
    for r in results:
        clash = set(out[r.section]) & set(r.values)
        if clash:
            raise LasalleError(f"findings.{r.section}: keys computed twice: {sorted(clash)}")
        out[r.section].update(_plain(dict(r.values)))
    out["claims"] = []
    figures = {s.name for s in report_figures()}
    for r in results:
        own = {e.name for e in r.evidence}
        for c in r.claims:
            unknown = [n for n in c.evidence if n not in own and n not in figures]
            if unknown:
                raise LasalleError(f"findings.{r.section}: a claim names evidence {unknown} that is neither one of "
                                   f"its figures {sorted(own)} nor a report figure")
            out["claims"].append({"section": c.section, "report": c.report, "measured": c.measured,
                                  "holds": c.holds,
                                  "evidence": [evidence_stem(n) if n in own else n for n in c.evidence]})
    out["meta"] = {"inputs_hash": digest, "lasalle": record["lasalle"], "libraries": record["libraries"],
                   "settings": record["settings"]}
    return out
