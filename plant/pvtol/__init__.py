"""pvtol_plant: the planar vehicle, a rigid body on SE(2) = SO(2) x R^2 with one body-fixed
thrust and a torque (PVTOL; with g = 0 and drag, a hovercraft).

The planar case d = 2 of the paper's eqs. (2)-(5).  core.py holds the equations,
interface.py the variable table, fmi2.py / fmi3.py the FMU adapters; docs/vehicles.md
("## PVTOL and hovercraft") the derivation.
"""
