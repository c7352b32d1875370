"""FMI 2.0 Co-Simulation adapter of the plant: the generic slave bound to the plant core."""
from ..fmi2_runtime import BlockSlave
from .core import PlantCore


class PlantFmi2(BlockSlave):
    core_class = PlantCore
