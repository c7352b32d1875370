"""unicycle_controller: the dynamic feedback-linearizing output-tracking law with integral
action for the unicycle (differential-drive robot), relative degree three after the dynamic
extension by the forward force (the paper's Section II point II; docs/vehicles.md
"## Unicycle").

core.py holds the equations, interface.py the variable table, fmi2.py / fmi3.py the FMU
adapters.
"""
