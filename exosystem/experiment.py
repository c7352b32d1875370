"""The exosystem's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs.
fltrack.build.ref_results reads EXPERIMENT (the FMI-LS-REF results and crosscheck/), the
tests over every block (fltrack/tests/test_fmus.py, test_fmi3.py) read PROBE.
"""
import math


def _inputs(t):
    w = 0.5
    return {"ref_pos_in[1]": 10.0 * math.sin(w * t), "ref_pos_in[2]": 10.0 * math.cos(w * t),
            "ref_pos_in[3]": t,
            "ref_vel_in[1]": 10.0 * w * math.cos(w * t), "ref_vel_in[2]": -10.0 * w * math.sin(w * t),
            "ref_vel_in[3]": 1.0,
            "ref_acc_in[1]": -10.0 * w * w * math.sin(w * t),
            "ref_acc_in[2]": -10.0 * w * w * math.cos(w * t), "ref_acc_in[3]": 0.0}


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"reference": 5, "oV0_world[2]": 10.0},
    "signals": _inputs,
    "description": "the virtual structure following an external reference (a helix of radius "
                   "10 m at 0.5 rad/s, given as position, velocity and acceleration inputs)"}

#: see plant/quadrotor/experiment.py; me_tol: measured 5.7e-5 at rtol 1e-8 (1.2e-3 at 1e-6, 5.1e-7 at 1e-10)
PROBE = {"output": "target_pos[1]", "parameter": ("kp", 0.5, 2.0),
         "state_start": {"oV0_world[1]": -50.0}, "me_tol": 5e-4}
