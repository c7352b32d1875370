"""The paper's block interfaces, frozen: what "another tool's" plant and controller implement.

This file is a literal description, written out by hand from docs/interfaces.md (the core
rows of the quadrotor plant's and controller's tables, as fixed in issue 20: Maithripala &
Berg's equations (2)-(5) and (21)-(25) need these variables and no more).  It imports nothing
from fltrack and is never regenerated: it does **not** change when fltrack's contracts grow.
That is its purpose.  The foreign FMUs of this folder (exporters.py) are built from it, and
the guard test (test_paper_interface.py) checks every frozen FMU against the *current*
contract's core: if a contract change adds a core variable, renames one, or changes its
causality, type or unit, an FMU someone exported yesterday would stop loading -- and that
test fails, instead of the exporters quietly following the contract (which is how the
actuator limits came to be refused for a real foreign plant; issue 20).

Each block is a tuple of rows ``(name, causality, variability, type, unit, start)``;
``start`` is None for outputs.  Units are the strings of fltrack's unit table; the FMUs built
here declare none (their tools write none by default), the rows say what the values mean.

The exosystem's frozen interface lives in ``exosystem_interface.py`` (its own helper owns
it) as ``VARIABLES``, rows of the same fields plus a description; :func:`blocks` picks it up
if present.
"""
from pathlib import Path

#: row fields
FIELDS = ("name", "causality", "variability", "type", "unit", "start")

#: the quadrotor plant, eqs. (2)-(5): parameters (mass, inertia, gravity, initial state),
#: inputs (thrust, body torque, the disturbances Delta_chi (world) and Delta_T (body)),
#: outputs (its state: position, attitude, velocities)
PLANT = (
    ("M", "parameter", "fixed", "Real", "kg", 1.0),
    ("I[1,1]", "parameter", "fixed", "Real", "kg.m2", 1.0),
    ("I[2,2]", "parameter", "fixed", "Real", "kg.m2", 1.0),
    ("I[3,3]", "parameter", "fixed", "Real", "kg.m2", 2.0),
    ("I[1,2]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("I[1,3]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("I[2,3]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("g", "parameter", "fixed", "Real", "m/s2", 1.0),
    ("o0_world[1]", "parameter", "fixed", "Real", "m", 0.0),
    ("o0_world[2]", "parameter", "fixed", "Real", "m", 0.0),
    ("o0_world[3]", "parameter", "fixed", "Real", "m", 0.0),
    ("R0[1,1]", "parameter", "fixed", "Real", "1", 1.0),
    ("R0[1,2]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[1,3]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[2,1]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[2,2]", "parameter", "fixed", "Real", "1", 1.0),
    ("R0[2,3]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[3,1]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[3,2]", "parameter", "fixed", "Real", "1", 0.0),
    ("R0[3,3]", "parameter", "fixed", "Real", "1", 1.0),
    ("V0_body[1]", "parameter", "fixed", "Real", "m/s", 0.0),
    ("V0_body[2]", "parameter", "fixed", "Real", "m/s", 0.0),
    ("V0_body[3]", "parameter", "fixed", "Real", "m/s", 0.0),
    ("Omega0_body[1]", "parameter", "fixed", "Real", "rad/s", 0.0),
    ("Omega0_body[2]", "parameter", "fixed", "Real", "rad/s", 0.0),
    ("Omega0_body[3]", "parameter", "fixed", "Real", "rad/s", 0.0),
    ("thrust", "input", "continuous", "Real", "N", 1.0),
    ("torque_body[1]", "input", "continuous", "Real", "N.m", 0.0),
    ("torque_body[2]", "input", "continuous", "Real", "N.m", 0.0),
    ("torque_body[3]", "input", "continuous", "Real", "N.m", 0.0),
    ("dist_accel_world[1]", "input", "continuous", "Real", "m/s2", 0.0),
    ("dist_accel_world[2]", "input", "continuous", "Real", "m/s2", 0.0),
    ("dist_accel_world[3]", "input", "continuous", "Real", "m/s2", 0.0),
    ("dist_angaccel_body[1]", "input", "continuous", "Real", "rad/s2", 0.0),
    ("dist_angaccel_body[2]", "input", "continuous", "Real", "rad/s2", 0.0),
    ("dist_angaccel_body[3]", "input", "continuous", "Real", "rad/s2", 0.0),
    ("o_world[1]", "output", "continuous", "Real", "m", None),
    ("o_world[2]", "output", "continuous", "Real", "m", None),
    ("o_world[3]", "output", "continuous", "Real", "m", None),
    ("R[1,1]", "output", "continuous", "Real", "1", None),
    ("R[1,2]", "output", "continuous", "Real", "1", None),
    ("R[1,3]", "output", "continuous", "Real", "1", None),
    ("R[2,1]", "output", "continuous", "Real", "1", None),
    ("R[2,2]", "output", "continuous", "Real", "1", None),
    ("R[2,3]", "output", "continuous", "Real", "1", None),
    ("R[3,1]", "output", "continuous", "Real", "1", None),
    ("R[3,2]", "output", "continuous", "Real", "1", None),
    ("R[3,3]", "output", "continuous", "Real", "1", None),
    ("v_world[1]", "output", "continuous", "Real", "m/s", None),
    ("v_world[2]", "output", "continuous", "Real", "m/s", None),
    ("v_world[3]", "output", "continuous", "Real", "m/s", None),
    ("V_body[1]", "output", "continuous", "Real", "m/s", None),
    ("V_body[2]", "output", "continuous", "Real", "m/s", None),
    ("V_body[3]", "output", "continuous", "Real", "m/s", None),
    ("Omega_body[1]", "output", "continuous", "Real", "rad/s", None),
    ("Omega_body[2]", "output", "continuous", "Real", "rad/s", None),
    ("Omega_body[3]", "output", "continuous", "Real", "rad/s", None),
)

#: the quadrotor controller, eqs. (21)-(25): nominal model (M0, I0, g), the repeated pole of
#: (24), the yaw damping of (25), the initial thrust and its rate, the initial integral of y;
#: inputs the measured plant state and the target with its derivatives 1-4; outputs the
#: commands
CONTROLLER = (
    ("M0", "parameter", "fixed", "Real", "kg", 1.0),
    ("I0[1,1]", "parameter", "fixed", "Real", "kg.m2", 1.0),
    ("I0[2,2]", "parameter", "fixed", "Real", "kg.m2", 1.0),
    ("I0[3,3]", "parameter", "fixed", "Real", "kg.m2", 2.0),
    ("I0[1,2]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("I0[1,3]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("I0[2,3]", "parameter", "fixed", "Real", "kg.m2", 0.0),
    ("g", "parameter", "fixed", "Real", "m/s2", 1.0),
    ("pole", "parameter", "fixed", "Real", "1/s", 5.0),
    ("k_Omega", "parameter", "fixed", "Real", "N.m.s/rad", 4.0),
    ("f0", "parameter", "fixed", "Real", "N", 1.5),
    ("f0_rate", "parameter", "fixed", "Real", "N/s", 0.0),
    ("yI0[1]", "parameter", "fixed", "Real", "m.s", 0.0),
    ("yI0[2]", "parameter", "fixed", "Real", "m.s", 0.0),
    ("yI0[3]", "parameter", "fixed", "Real", "m.s", 0.0),
    ("o_world[1]", "input", "continuous", "Real", "m", 0.0),
    ("o_world[2]", "input", "continuous", "Real", "m", 0.0),
    ("o_world[3]", "input", "continuous", "Real", "m", 0.0),
    ("R[1,1]", "input", "continuous", "Real", "1", 1.0),
    ("R[1,2]", "input", "continuous", "Real", "1", 0.0),
    ("R[1,3]", "input", "continuous", "Real", "1", 0.0),
    ("R[2,1]", "input", "continuous", "Real", "1", 0.0),
    ("R[2,2]", "input", "continuous", "Real", "1", 1.0),
    ("R[2,3]", "input", "continuous", "Real", "1", 0.0),
    ("R[3,1]", "input", "continuous", "Real", "1", 0.0),
    ("R[3,2]", "input", "continuous", "Real", "1", 0.0),
    ("R[3,3]", "input", "continuous", "Real", "1", 1.0),
    ("v_world[1]", "input", "continuous", "Real", "m/s", 0.0),
    ("v_world[2]", "input", "continuous", "Real", "m/s", 0.0),
    ("v_world[3]", "input", "continuous", "Real", "m/s", 0.0),
    ("Omega_body[1]", "input", "continuous", "Real", "rad/s", 0.0),
    ("Omega_body[2]", "input", "continuous", "Real", "rad/s", 0.0),
    ("Omega_body[3]", "input", "continuous", "Real", "rad/s", 0.0),
    ("target_pos[1]", "input", "continuous", "Real", "m", 0.0),
    ("target_pos[2]", "input", "continuous", "Real", "m", 0.0),
    ("target_pos[3]", "input", "continuous", "Real", "m", 0.0),
    ("target_vel[1]", "input", "continuous", "Real", "m/s", 0.0),
    ("target_vel[2]", "input", "continuous", "Real", "m/s", 0.0),
    ("target_vel[3]", "input", "continuous", "Real", "m/s", 0.0),
    ("target_acc[1]", "input", "continuous", "Real", "m/s2", 0.0),
    ("target_acc[2]", "input", "continuous", "Real", "m/s2", 0.0),
    ("target_acc[3]", "input", "continuous", "Real", "m/s2", 0.0),
    ("target_jerk[1]", "input", "continuous", "Real", "m/s3", 0.0),
    ("target_jerk[2]", "input", "continuous", "Real", "m/s3", 0.0),
    ("target_jerk[3]", "input", "continuous", "Real", "m/s3", 0.0),
    ("target_snap[1]", "input", "continuous", "Real", "m/s4", 0.0),
    ("target_snap[2]", "input", "continuous", "Real", "m/s4", 0.0),
    ("target_snap[3]", "input", "continuous", "Real", "m/s4", 0.0),
    ("thrust", "output", "continuous", "Real", "N", None),
    ("torque_body[1]", "output", "continuous", "Real", "N.m", None),
    ("torque_body[2]", "output", "continuous", "Real", "N.m", None),
    ("torque_body[3]", "output", "continuous", "Real", "N.m", None),
)


def names(rows, causality=None):
    """The variable names of a block's rows (of one causality if given), in order."""
    return [r[0] for r in rows if causality is None or r[1] == causality]


def starts(rows):
    """{name: start} of the rows that have one."""
    return {r[0]: r[5] for r in rows if r[5] is not None}


def blocks():
    """{fltrack block registry name: rows} of every frozen interface: the plant and the
    controller here, the exosystem from exosystem_interface.py where that file is (its rows
    cut to these FIELDS)."""
    out = {"plant": PLANT, "controller": CONTROLLER}
    exo = Path(__file__).resolve().parent / "exosystem_interface.py"
    if exo.is_file():
        namespace = {}
        exec(compile(exo.read_text(), str(exo), "exec"), namespace)
        out["exosystem"] = tuple(tuple(r[:len(FIELDS)]) for r in namespace["VARIABLES"])
    return out
