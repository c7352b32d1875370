"""FMI 2.0 Co-Simulation adapter of the controller: the generic slave bound to the controller core."""
from ..fmi2_runtime import BlockSlave
from .core import ControllerCore


class ControllerFmi2(BlockSlave):
    core_class = ControllerCore
