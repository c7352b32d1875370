"""The controller's reference experiment and the probes the every-block FMU tests use.

Host side only: no FMU adapter imports this module, so it is not bundled into the FMUs.
fltrack.build.ref_results reads EXPERIMENT (the FMI-LS-REF results and crosscheck/), the
tests over every block (fltrack/tests/test_fmus.py, test_fmi3.py) read PROBE.
"""


def _inputs():
    from fltrack.build.ref_results import recorded_inputs
    return recorded_inputs("case_iii")


EXPERIMENT = {
    "start": 0.0, "stop": 5.0, "step": 0.01,
    "parameters": {"M0": 1.0, "f0": 3.0, "k_Omega": 10.0},
    "table": _inputs,
    "description": "the control law alone, open loop, fed with the measured vehicle and target "
                   "signals of the paper's case (iii) (first 5 s)"}

#: see plant/quadrotor/experiment.py; me_tol: measured 4.9e-6 at rtol 1e-8 (3.2e-4 at 1e-6, 9.7e-8 at 1e-10)
PROBE = {"output": "thrust", "parameter": ("pole", 5.0, 3.0),
         "state_start": {"Omega_body[1]": 0.5, "target_pos[1]": 1.0}, "me_tol": 5e-5}
