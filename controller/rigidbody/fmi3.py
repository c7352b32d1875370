"""FMI 3.0 adapter of the rigid-body controller (Model Exchange and Co-Simulation): the
generic instance bound to its core."""
from ..fmi3_runtime import BlockSlave3
from .core import RigidBodyControllerCore


class RigidBodyControllerFmi3(BlockSlave3):
    core_class = RigidBodyControllerCore
    time_in_outputs = False
