"""FMI 2.0 Co-Simulation adapter of the unicycle controller: the generic slave bound to its core."""
from ..fmi2_runtime import BlockSlave
from .core import UnicycleControllerCore


class UnicycleControllerFmi2(BlockSlave):
    core_class = UnicycleControllerCore
