"""pvtol_controller: the paper's dynamic feedback linearization with integral action for the
planar vehicle (PVTOL / hovercraft), relative degree four in 2D, eqs. (21)-(24) for d = 2.

core.py holds the equations, interface.py the variable table, fmi2.py / fmi3.py the FMU
adapters; docs/vehicles.md ("## PVTOL and hovercraft") the derivation.
"""
