"""rigidbody_plant: a fully actuated rigid body on SO(3) x R^3 (three body forces, three
body torques), e.g. an underwater vehicle without added mass: gravity, buoyancy, optional
linear drag.  The paper's Section II point I (relative degree two).

core.py holds the equations, interface.py the variable table, fmi2.py / fmi3.py the FMU
adapters.
"""
