"""FMI 3.0 adapter of the plant (Model Exchange and Co-Simulation): the generic instance bound
to the plant core (its continuous states are named in plant/quadrotor/interface.py)."""
from ..fmi3_runtime import BlockSlave3
from .core import PlantCore


class PlantFmi3(BlockSlave3):
    core_class = PlantCore
    time_in_outputs = False
