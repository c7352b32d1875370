"""The planar vehicle's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""
import math


def _inputs(t):
    return {"thrust": 3.0 + math.sin(t), "torque": 0.2 * math.sin(2.0 * t),
            "dist_accel_world[1]": 0.5, "dist_angaccel": 0.1}


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"M": 2.0, "J": 1.5, "drag_body[1]": 0.3, "drag_body[2]": 0.1,
                   "o0_world[1]": -50.0, "o0_world[2]": -50.0, "theta0": 3.0, "omega0": 0.5},
    "signals": _inputs,
    "description": "the planar vehicle alone, nearly upside down at (-50, -50) m and turning, "
                   "with anisotropic drag, driven by thrust 3 + sin t N, a sinusoidal torque "
                   "and constant disturbances"}

#: see plant/quadrotor/experiment.py
PROBE = {"output": "o_world[2]", "parameter": ("M", 1.0, 3.0),
         "state_start": {"theta0": 3.0, "thrust": 2.0, "torque": 0.3}, "me_tol": 5e-4}
