"""FMI 2.0 Co-Simulation adapter of the rigid-body controller: the generic slave bound to its
core."""
from ..fmi2_runtime import BlockSlave
from .core import RigidBodyControllerCore


class RigidBodyControllerFmi2(BlockSlave):
    core_class = RigidBodyControllerCore
