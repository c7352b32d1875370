"""FMI 3.0 adapter of the rigid body (Model Exchange and Co-Simulation): the generic instance
bound to its core (its continuous states are named in plant/rigidbody/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import RigidBodyPlantCore


class RigidBodyPlantFmi3(BlockSlave3):
    core_class = RigidBodyPlantCore
    time_in_outputs = False
