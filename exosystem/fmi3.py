"""FMI 3.0 adapter of the exosystem (Model Exchange and Co-Simulation): the generic instance
bound to the exosystem core (its 63 continuous states are named in exosystem/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import ExosystemCore


class ExosystemFmi3(BlockSlave3):
    core_class = ExosystemCore
