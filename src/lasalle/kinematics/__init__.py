"""Attitude parameter sets (report form, Gibbs, MRP with shadow set)."""

from .attitude import KINEMATICS as KINEMATICS
from .attitude import MRP as MRP
from .attitude import AttitudeParameters as AttitudeParameters
from .attitude import Gibbs as Gibbs
from .attitude import ReportRodrigues as ReportRodrigues
from .attitude import skew as skew
