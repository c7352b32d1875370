"""The paper's exosystem, as another tool's user would write it down: a FROZEN, literal copy
of the core of fltrack's exosystem interface (docs/interfaces.md, the `exosystem` table,
copied by hand on 2026-12-24 from the contract at commit 8bdb2d0, core contract version 1).

FROZEN: this table never follows the contract.  It stands for an FMU someone built from
the paper (Maithripala & Berg, Section III, eqs. (11)-(12), (16), (26); reference (27) of
Section IV) and the documented interface alone, once; if fltrack's exosystem contract
changes, this file does not.  A core contract that grows, renames, re-types or re-units
one of these variables must break the guard test (test_foreign_exosystem.py) rather than
this file being edited to match.  Imports nothing (not fltrack, not even the standard
library): names, causality, variability, type, unit, start and description are literals.

Rows: (name, causality, variability, type, unit, start, description); start None for an
output (initial="calculated").
"""

#: default experiment of the exosystem (docs/interfaces.md): 0 .. 40 s, h = 10 ms
DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 40.0, "step_size": 0.01}

MODEL_DESCRIPTION = ("Virtual structure of Maithripala & Berg in the particle case b_r = 0: "
                     "eqs. (11)-(12) with (16) through the smoothing filter (26), the "
                     "reference (27); outputs the target o_V and its derivatives 1-4")

VARIABLES = (
    ("k1", "parameter", "fixed", "Real", "1/s", 10.0,
     "smoothing filter (26) gain k1 on the rate error"),
    ("k2", "parameter", "fixed", "Real", "1/s2", 10.0,
     "smoothing filter (26) gain k2 on the error"),
    ("kv", "parameter", "fixed", "Real", "1/s", 0.5,
     "velocity gain kv of (13)/(16) and (15)"),
    ("kp", "parameter", "fixed", "Real", "1/s2", 0.5,
     "position gain kp of (13)/(16) and (15)"),
    ("ref_center[1]", "parameter", "fixed", "Real", "m", 0.0,
     "centre c of the built-in reference, component 1"),
    ("ref_center[2]", "parameter", "fixed", "Real", "m", 0.0,
     "centre c of the built-in reference, component 2"),
    ("ref_center[3]", "parameter", "fixed", "Real", "m", 0.0,
     "centre c of the built-in reference, component 3"),
    ("ref_radius", "parameter", "fixed", "Real", "m", 50.0,
     "radius r of the built-in reference (27)"),
    ("ref_rate", "parameter", "fixed", "Real", "rad/s", 1.0,
     "angular rate w of the built-in reference"),
    ("ref_phase", "parameter", "fixed", "Real", "rad", 0.0,
     "phase phi of the built-in reference"),
    ("oV0_world[1]", "parameter", "fixed", "Real", "m", 0.0,
     "initial position o_V(0), component 1"),
    ("oV0_world[2]", "parameter", "fixed", "Real", "m", 0.0,
     "initial position o_V(0), component 2"),
    ("oV0_world[3]", "parameter", "fixed", "Real", "m", 0.0,
     "initial position o_V(0), component 3"),
    ("VV0_world[1]", "parameter", "fixed", "Real", "m/s", 0.0,
     "initial velocity do_V/dt (0), component 1"),
    ("VV0_world[2]", "parameter", "fixed", "Real", "m/s", 0.0,
     "initial velocity do_V/dt (0), component 2"),
    ("VV0_world[3]", "parameter", "fixed", "Real", "m/s", 0.0,
     "initial velocity do_V/dt (0), component 3"),
    ("chiV0_world[1]", "parameter", "fixed", "Real", "m/s2", 0.0,
     "initial acceleration chi_V(0) of o_V, component 1"),
    ("chiV0_world[2]", "parameter", "fixed", "Real", "m/s2", 0.0,
     "initial acceleration chi_V(0) of o_V, component 2"),
    ("chiV0_world[3]", "parameter", "fixed", "Real", "m/s2", 0.0,
     "initial acceleration chi_V(0) of o_V, component 3"),
    ("chiV0_rate_world[1]", "parameter", "fixed", "Real", "m/s3", 0.0,
     "initial rate of chi_V, component 1"),
    ("chiV0_rate_world[2]", "parameter", "fixed", "Real", "m/s3", 0.0,
     "initial rate of chi_V, component 2"),
    ("chiV0_rate_world[3]", "parameter", "fixed", "Real", "m/s3", 0.0,
     "initial rate of chi_V, component 3"),
    ("target_pos[1]", "output", "continuous", "Real", "m", None,
     "target point o_V for the vehicle, component 1"),
    ("target_pos[2]", "output", "continuous", "Real", "m", None,
     "target point o_V for the vehicle, component 2"),
    ("target_pos[3]", "output", "continuous", "Real", "m", None,
     "target point o_V for the vehicle, component 3"),
    ("target_vel[1]", "output", "continuous", "Real", "m/s", None,
     "target velocity gamma_V, component 1"),
    ("target_vel[2]", "output", "continuous", "Real", "m/s", None,
     "target velocity gamma_V, component 2"),
    ("target_vel[3]", "output", "continuous", "Real", "m/s", None,
     "target velocity gamma_V, component 3"),
    ("target_acc[1]", "output", "continuous", "Real", "m/s2", None,
     "target acceleration gamma_V', component 1"),
    ("target_acc[2]", "output", "continuous", "Real", "m/s2", None,
     "target acceleration gamma_V', component 2"),
    ("target_acc[3]", "output", "continuous", "Real", "m/s2", None,
     "target acceleration gamma_V', component 3"),
    ("target_jerk[1]", "output", "continuous", "Real", "m/s3", None,
     "target jerk gamma_V'', component 1"),
    ("target_jerk[2]", "output", "continuous", "Real", "m/s3", None,
     "target jerk gamma_V'', component 2"),
    ("target_jerk[3]", "output", "continuous", "Real", "m/s3", None,
     "target jerk gamma_V'', component 3"),
    ("target_snap[1]", "output", "continuous", "Real", "m/s4", None,
     "target snap gamma_V''', component 1"),
    ("target_snap[2]", "output", "continuous", "Real", "m/s4", None,
     "target snap gamma_V''', component 2"),
    ("target_snap[3]", "output", "continuous", "Real", "m/s4", None,
     "target snap gamma_V''', component 3"),
)

PARAMETERS = tuple(row[0] for row in VARIABLES if row[1] == "parameter")
OUTPUTS = tuple(row[0] for row in VARIABLES if row[1] == "output")
