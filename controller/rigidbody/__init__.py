"""rigidbody_controller: feedback linearization with integral action for the fully actuated
rigid body (relative degree two, (s + p)^3), and a geometric PD attitude law on SO(3) that
keeps the zero dynamics (the attitude) bounded and converging almost globally.

core.py holds the equations, interface.py the variable table, fmi2.py / fmi3.py the FMU
adapters.  Derivation: docs/vehicles.md, "Fully actuated rigid body".
"""
