"""The reproduction of the course report: default cases, figures, per-run summaries."""

from .build import ReportResult as ReportResult
from .build import ReportSettings as ReportSettings
from .build import build_report as build_report
from .summary import RunSummary as RunSummary
from .summary import error_measure as error_measure
from .summary import settling_time as settling_time
from .summary import summarize as summarize
from .summary import tracking_error as tracking_error
