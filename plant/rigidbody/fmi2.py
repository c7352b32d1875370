"""FMI 2.0 Co-Simulation adapter of the rigid body: the generic slave bound to its core."""
from ..fmi2_runtime import BlockSlave
from .core import RigidBodyPlantCore


class RigidBodyPlantFmi2(BlockSlave):
    core_class = RigidBodyPlantCore
