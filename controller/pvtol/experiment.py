"""The planar controller's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs
(see plant/quadrotor/experiment.py for what reads EXPERIMENT and PROBE).
"""


def _inputs():
    from fltrack.build.ref_results import recorded_inputs
    return recorded_inputs("pvtol_mismatch")


EXPERIMENT = {
    "start": 0.0, "stop": 5.0, "step": 0.01,
    "parameters": {"M0": 1.0, "f0": 3.0},
    "table": _inputs,
    "description": "the planar control law alone, open loop, fed with the measured vehicle and "
                   "target signals of pvtol_mismatch (first 5 s: the flip from upside down)"}

#: see plant/quadrotor/experiment.py
PROBE = {"output": "thrust", "parameter": ("pole", 5.0, 3.0),
         "state_start": {"omega": 0.5, "target_pos[1]": 1.0}, "me_tol": 5e-5}
