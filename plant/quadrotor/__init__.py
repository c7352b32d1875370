"""plant: the vehicle, a rigid body on SO(3) x R^3 with one thrust and full torque.

Paper eqs. (2)-(5).  core.py holds the equations, interface.py the variable table,
fmi2.py the FMU adapter.
"""
