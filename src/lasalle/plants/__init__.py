"""The three plants of the course report."""

from .rigid_body import RigidBody as RigidBody
from .scalar_arm import ScalarArm as ScalarArm
from .two_link import TwoLinkArm as TwoLinkArm
