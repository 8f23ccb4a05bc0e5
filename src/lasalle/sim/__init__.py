"""Tableaus, solvers, the batched compiled integrator and the Trajectory result."""

from .simulate import simulate as simulate
from .solvers import RK4 as RK4
from .solvers import Dopri5 as Dopri5
from .solvers import Euler as Euler
from .tableaus import ButcherTableau as ButcherTableau
from .trajectory import Monitor as Monitor
from .trajectory import Status as Status
from .trajectory import Trajectory as Trajectory
