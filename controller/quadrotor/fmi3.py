"""FMI 3.0 adapter of the controller (Model Exchange and Co-Simulation): the generic instance
bound to the controller core (its continuous states are named in controller/quadrotor/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import ControllerCore


class ControllerFmi3(BlockSlave3):
    core_class = ControllerCore
    time_in_outputs = False
