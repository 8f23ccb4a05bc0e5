"""Controllers of the course report; each carries its Lyapunov / storage function."""

from ._base import Controller as Controller
from ._base import Plant as Plant
from .backstepping import BacksteppingLaw as BacksteppingLaw
from .backstepping import BacksteppingScalarArm as BacksteppingScalarArm
from .passivity import AttitudeLaw as AttitudeLaw
from .passivity import PassivityArm as PassivityArm
from .passivity import PassivityAttitude as PassivityAttitude
from .open_loop import ZeroInput as ZeroInput
