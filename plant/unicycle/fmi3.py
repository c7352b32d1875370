"""FMI 3.0 adapter of the unicycle plant (Model Exchange and Co-Simulation): the generic
instance bound to its core (its continuous states are named in plant/unicycle/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import UnicyclePlantCore


class UnicyclePlantFmi3(BlockSlave3):
    core_class = UnicyclePlantCore
    time_in_outputs = False
