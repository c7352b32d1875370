"""controller: the dynamic feedback-linearizing output-tracking law with integral
action of the paper, eqs. (21)-(25).

core.py holds the equations, interface.py the variable table, fmi2.py the FMU adapter.
"""
