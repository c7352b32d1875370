"""The plant's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs.
fltrack.build.ref_results reads EXPERIMENT (the FMI-LS-REF results and crosscheck/), the
tests over every block (fltrack/tests/test_fmus.py, test_fmi3.py) read PROBE.
"""
import math


def _inputs(t):
    return {"thrust": 3.0 + math.sin(t), "torque_body[1]": 0.2 * math.sin(2.0 * t),
            "torque_body[2]": 0.1 * math.cos(3.0 * t), "torque_body[3]": 0.05 * math.sin(t),
            "dist_accel_world[1]": 0.5, "dist_angaccel_body[3]": 0.1}


EXPERIMENT = {
    "start": 0.0, "stop": 10.0, "step": 0.01,
    "parameters": {"M": 2.0, "I[1,1]": 2.0, "I[2,2]": 2.0, "I[3,3]": 4.0,
                   "o0_world[1]": -50.0, "o0_world[2]": -50.0, "o0_world[3]": -50.0,
                   "R0[2,2]": -1.0, "R0[3,3]": -1.0},
    "signals": _inputs,
    "description": "the vehicle alone, upside down at (-50, -50, -50) m, driven by "
                   "thrust 3 + sin t N, small sinusoidal torques and constant disturbances"}

#: output: one that moves in a short run; parameter: (name, value A, value B) that change it
#: (two instances with A and B must differ); state_start: parameters and inputs of the FMU
#: state replay test; me_tol: largest |ME - scipy| / (1 + |scipy|) over the reference
#: experiment with CVode at rtol 1e-8 (measured 5.9e-5; 4.0e-3 at 1e-6, 8.2e-7 at 1e-10)
PROBE = {"output": "o_world[3]", "parameter": ("M", 1.0, 3.0),
         "state_start": {"R0[2,2]": -1.0, "R0[3,3]": -1.0, "thrust": 2.0, "torque_body[1]": 0.3},
         "me_tol": 5e-4}
