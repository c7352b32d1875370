"""FMI 2.0 Co-Simulation adapter of the unicycle plant: the generic slave bound to its core."""
from ..fmi2_runtime import BlockSlave
from .core import UnicyclePlantCore


class UnicyclePlantFmi2(BlockSlave):
    core_class = UnicyclePlantCore
