"""FMI 2.0 Co-Simulation adapter of the planar vehicle: the generic slave bound to its core."""
from ..fmi2_runtime import BlockSlave
from .core import PvtolPlantCore


class PvtolPlantFmi2(BlockSlave):
    core_class = PvtolPlantCore
