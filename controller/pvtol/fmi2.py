"""FMI 2.0 Co-Simulation adapter of the planar controller: the generic slave bound to its core."""
from ..fmi2_runtime import BlockSlave
from .core import PvtolControllerCore


class PvtolControllerFmi2(BlockSlave):
    core_class = PvtolControllerCore
