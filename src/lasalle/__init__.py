"""lasalle: model, simulate, verify and tune Lyapunov-, passivity- and backstepping-based
nonlinear controllers."""

from .controllers import AttitudeLaw as AttitudeLaw
from .controllers import BacksteppingLaw as BacksteppingLaw
from .controllers import BacksteppingScalarArm as BacksteppingScalarArm
from .controllers import PassivityArm as PassivityArm
from .controllers import PassivityAttitude as PassivityAttitude
from .controllers import ZeroInput as ZeroInput
from .errors import LasalleError as LasalleError
from .errors import ParameterError as ParameterError
from .kinematics import MRP as MRP
from .kinematics import Gibbs as Gibbs
from .kinematics import ReportRodrigues as ReportRodrigues
from .metrics import chattering_index as chattering_index
from .metrics import error_signal as error_signal
from .metrics import final_error as final_error
from .metrics import input_energy as input_energy
from .metrics import overshoot as overshoot
from .metrics import overshoot_components as overshoot_components
from .metrics import peak_input as peak_input
from .metrics import settling_time as settling_time
from .plants import RigidBody as RigidBody
from .plants import ScalarArm as ScalarArm
from .plants import TwoLinkArm as TwoLinkArm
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
