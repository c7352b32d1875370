"""FMI 3.0 adapter of the unicycle controller (Model Exchange and Co-Simulation): the generic
instance bound to its core (its continuous states are named in controller/unicycle/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import UnicycleControllerCore


class UnicycleControllerFmi3(BlockSlave3):
    core_class = UnicycleControllerCore
    time_in_outputs = False
