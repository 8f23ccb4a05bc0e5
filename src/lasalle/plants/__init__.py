"""The three plants of the course report (declared in :mod:`lasalle.systems`)."""

from ..systems.rigid_body import RigidBody as RigidBody
from ..systems.scalar_arm import ScalarArm as ScalarArm
from ..systems.two_link import TwoLinkArm as TwoLinkArm
