"""lasalle: model, simulate, verify and tune Lyapunov-, passivity- and backstepping-based
nonlinear controllers."""

from .declare import Controller as Controller
from .declare import Input as Input
from .declare import Param as Param
from .declare import Plant as Plant
from .declare import State as State
from .errors import DeclarationError as DeclarationError
from .errors import IncompatibleSystemError as IncompatibleSystemError
from .errors import LasalleError as LasalleError
from .errors import ParameterError as ParameterError
from .errors import ShapeError as ShapeError
from .linearize import Linearization as Linearization
from .linearize import linearize as linearize
from .kinematics import MRP as MRP
from .kinematics import Gibbs as Gibbs
from .kinematics import ReportRodrigues as ReportRodrigues
from .systems.rigid_body import AttitudeLaw as AttitudeLaw
from .systems.rigid_body import PassivityAttitude as PassivityAttitude
from .systems.rigid_body import RigidBody as RigidBody
from .systems.scalar_arm import BacksteppingLaw as BacksteppingLaw
from .systems.scalar_arm import BacksteppingScalarArm as BacksteppingScalarArm
from .systems.scalar_arm import ScalarArm as ScalarArm
from .systems.two_link import PassivityArm as PassivityArm
from .systems.two_link import TwoLinkArm as TwoLinkArm
from .systems.zero_input import ZeroInput as ZeroInput
from .metrics import chattering_index as chattering_index
from .metrics import error_signal as error_signal
from .metrics import final_error as final_error
from .metrics import input_energy as input_energy
from .metrics import overshoot as overshoot
from .metrics import overshoot_components as overshoot_components
from .metrics import peak_input as peak_input
from .metrics import settling_time as settling_time
from .sim import RK4 as RK4
from .sim import Dopri5 as Dopri5
from .sim import Euler as Euler
from .sim import Status as Status
from .sim import Trajectory as Trajectory
from .sim import simulate as simulate
from .verify import Certificate as Certificate
from .verify import verify as verify

__version__ = "0.1.0"

# ``lasalle.sweep(...)`` is the function (as the sweep issue spells it); its classes live in the
# package of the same name: ``from lasalle.sweep import Axis, ICGrid``.
from .sweep import sweep as sweep  # noqa: E402  (after __version__, which it reads)
