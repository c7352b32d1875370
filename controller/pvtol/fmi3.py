"""FMI 3.0 adapter of the planar controller (Model Exchange and Co-Simulation): the generic
instance bound to its core (its continuous states are named in controller/pvtol/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import PvtolControllerCore


class PvtolControllerFmi3(BlockSlave3):
    core_class = PvtolControllerCore
    time_in_outputs = False
