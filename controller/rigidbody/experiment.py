"""The rigid-body controller's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""
import math


def _inputs(t):
    """A tumbling, moving vehicle and a circling target (open loop, not a solution)."""
    from fltrack.geometry import exp_so3
    R = exp_so3((0.8 * math.sin(0.5 * t), 0.3, 1.2 * math.cos(0.3 * t)))
    out = {f"R[{i + 1},{j + 1}]": R[3 * i + j] for i in range(3) for j in range(3)}
    for i, (o, v, w) in enumerate(((math.sin(t), math.cos(t), 0.3 * math.sin(2.0 * t)),
                                   (0.5 * t, -0.2, 0.1 * math.cos(t)),
                                   (0.1 * t, 0.1, -0.4)), start=1):
        out[f"o_world[{i}]"], out[f"v_world[{i}]"], out[f"Omega_body[{i}]"] = o, v, w
    c, s = math.cos(0.5 * t), math.sin(0.5 * t)
    for i, (p, v, a) in enumerate(((2.0 * c, -s, -0.5 * c), (2.0 * s, c, -0.5 * s), (0.0, 0.0, 0.0)),
                                  start=1):
        out[f"target_pos[{i}]"], out[f"target_vel[{i}]"], out[f"target_acc[{i}]"] = p, v, a
    return out


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"M0": 2.0, "drag0_body[1]": 0.5, "k_R": 6.0},
    "signals": _inputs,
    "description": "the rigid-body control law alone, open loop, fed with a tumbling, moving "
                   "vehicle and a target on a 2 m circle at 0.5 rad/s"}

#: see plant/quadrotor/experiment.py
PROBE = {"output": "force_body[3]", "parameter": ("M0", 1.0, 3.0),
         "state_start": {"Omega_body[1]": 0.5, "target_pos[1]": 1.0}, "me_tol": 5e-5}
