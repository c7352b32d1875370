"""FMI 3.0 adapter of the planar vehicle (Model Exchange and Co-Simulation): the generic
instance bound to its core (its continuous states are named in plant/pvtol/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import PvtolPlantCore


class PvtolPlantFmi3(BlockSlave3):
    core_class = PvtolPlantCore
    time_in_outputs = False
