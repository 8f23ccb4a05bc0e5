"""The reproduction of the course report: default cases, figures, per-run summaries."""

from .default import DefaultReport as DefaultReport
from .default import default_simulations as default_simulations
from .default import write_default_report as write_default_report
from .summary import RunSummary as RunSummary
from .summary import error_measure as error_measure
from .summary import settling_time as settling_time
from .summary import summarize as summarize
from .summary import tracking_error as tracking_error
