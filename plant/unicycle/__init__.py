"""unicycle_plant: a differential-drive robot (unicycle model) on SE(2) with the no-slip
constraint, driven by a forward force and a yaw torque.

The paper's Section II point II (relative degree three with the dynamic extension of the
controller); docs/vehicles.md "## Unicycle".  core.py holds the equations, interface.py the
variable table, fmi2.py / fmi3.py the FMU adapters.
"""
