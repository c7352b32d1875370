"""The robot's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""
import math


def _inputs(t):
    return {"force": 0.5 * math.sin(t), "torque": 0.2 * math.cos(2.0 * t),
            "dist_accel_world[1]": 0.1, "dist_accel_world[2]": -0.05, "dist_angaccel": 0.05}


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"M": 2.0, "J": 0.5, "b_v": 0.1, "F_roll": 0.05, "b_Omega": 0.2, "v0": 1.0,
                   "Omega0": 0.3},
    "signals": _inputs,
    "description": "the robot alone, moving at 1 m/s, driven by a sinusoidal force and torque, "
                   "with friction and constant disturbances"}

#: see plant/quadrotor/experiment.py; me_tol: measured 6.8e-6 at rtol 1e-8
PROBE = {"output": "o_world[1]", "parameter": ("v0", 1.0, 2.0),
         "state_start": {"force": 0.5, "torque": 0.2}, "me_tol": 7e-5}
