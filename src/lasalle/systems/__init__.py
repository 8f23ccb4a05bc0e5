"""lasalle's own systems, each declared in one file with the public API of :mod:`lasalle.declare`.

* :mod:`.two_link`: ``TwoLinkArm`` under ``PassivityArm`` (``two-link``);
* :mod:`.scalar_arm`: ``ScalarArm`` under ``BacksteppingScalarArm`` (``scalar-arm``);
* :mod:`.rigid_body`: ``RigidBody`` under ``PassivityAttitude`` (``rigid-body``);
* :mod:`.zero_input`: ``ZeroInput``, the open loop for any plant with an energy.

Adding a system is one new file declaring a plant and its controllers: the registry finds
every controller with a ``name`` in the modules of :data:`BUILTIN_MODULES`.
"""

#: The modules of the built-in systems, in the order the command line lists them.
BUILTIN_MODULES = (
    "lasalle.systems.two_link",
    "lasalle.systems.scalar_arm",
    "lasalle.systems.rigid_body",
    "lasalle.systems.zero_input",
)
