"""The controllers of the course report, each carrying its Lyapunov / storage function
(declared in :mod:`lasalle.systems`)."""

from ..declare import Controller as Controller
from ..declare import Plant as Plant
from ..systems.rigid_body import AttitudeLaw as AttitudeLaw
from ..systems.rigid_body import PassivityAttitude as PassivityAttitude
from ..systems.scalar_arm import BacksteppingLaw as BacksteppingLaw
from ..systems.scalar_arm import BacksteppingScalarArm as BacksteppingScalarArm
from ..systems.two_link import PassivityArm as PassivityArm
from ..systems.zero_input import ZeroInput as ZeroInput
