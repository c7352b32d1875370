"""The robot controller's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""
import math


def _inputs(t):
    """A robot on the circle of radius 2.3 m at 0.5 rad/s (speed 1.15 m/s), the target on the
    circle of radius 2 m: the law's inputs, open loop."""
    w, ro, rt = 0.5, 2.3, 2.0
    c, s = math.cos(w * t), math.sin(w * t)
    return {"o_world[1]": ro * c, "o_world[2]": ro * s,
            "R[1,1]": -s, "R[1,2]": -c, "R[2,1]": c, "R[2,2]": -s,
            "v_world[1]": -ro * w * s, "v_world[2]": ro * w * c, "Omega": w,
            "target_pos[1]": rt * c, "target_pos[2]": rt * s,
            "target_vel[1]": -rt * w * s, "target_vel[2]": rt * w * c,
            "target_acc[1]": -rt * w * w * c, "target_acc[2]": -rt * w * w * s,
            "target_jerk[1]": rt * w ** 3 * s, "target_jerk[2]": -rt * w ** 3 * c}


EXPERIMENT = {
    "start": 0.0, "stop": 5.0, "step": 0.01,
    "parameters": {"pole": 2.0},
    "signals": _inputs,
    "description": "the control law alone, open loop, fed with a robot on a circle 0.3 m "
                   "outside the target's"}

#: see plant/quadrotor/experiment.py; me_tol: measured 1.1e-5 at rtol 1e-8
PROBE = {"output": "force", "parameter": ("pole", 2.0, 3.0),
         "state_start": {"Omega": 0.5, "target_pos[1]": 1.0}, "me_tol": 1e-4}
