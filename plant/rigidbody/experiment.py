"""The fully actuated body's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""
import math


def _inputs(t):
    return {"force_body[1]": 0.5 * math.sin(t), "force_body[2]": 0.3 * math.cos(2.0 * t),
            "force_body[3]": 0.2 + 0.1 * math.sin(3.0 * t),
            "torque_body[1]": 0.2 * math.sin(2.0 * t), "torque_body[2]": 0.1 * math.cos(3.0 * t),
            "torque_body[3]": 0.05 * math.sin(t), "dist_accel_world[1]": 0.1,
            "dist_angaccel_body[3]": 0.05}


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"M": 2.0, "I[1,1]": 2.0, "I[2,2]": 2.0, "I[3,3]": 4.0, "buoyancy": 18.0,
                   "drag_body[1]": 0.5, "drag_body[2]": 0.5, "drag_body[3]": 1.0,
                   "Omega0_body[1]": 0.5, "R0[2,2]": -1.0, "R0[3,3]": -1.0},
    "signals": _inputs,
    "description": "the fully actuated body alone, upside down and spinning, 1.6 N heavier "
                   "than neutral, with drag, driven by sinusoidal forces and torques and "
                   "constant disturbances"}

#: see plant/quadrotor/experiment.py
PROBE = {"output": "o_world[3]", "parameter": ("M", 1.0, 3.0),
         "state_start": {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "force_body[1]": 0.5,
                         "torque_body[1]": 0.3},
         "me_tol": 5e-4}
