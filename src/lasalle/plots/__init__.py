"""Figures: pure functions from :class:`~lasalle.Trajectory` to a matplotlib ``Figure``."""

from .trajectory import Panel as Panel
from .trajectory import integration_line as integration_line
from .trajectory import panels as panels
from .trajectory import parameters_line as parameters_line
from .trajectory import plant_title as plant_title
from .trajectory import plot_comparison as plot_comparison
from .trajectory import plot_trajectory as plot_trajectory
from .trajectory import save_figure as save_figure
from .trajectory import system_title as system_title
