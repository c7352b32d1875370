"""Interface contract of the planar vehicle (PVTOL / hovercraft): SE(2), thrust along body e2."""
from ..actuators import ACTUATOR_LIMITS, plant_limit_variables
from ..contract import SUBSTEP_NUMERICS as NUMERICS
from ..contract import Extension, Interface, Var, tagged, vector

#: the actuator limits (fltrack/actuators.py, docs/actuators.md): parameters, applied outputs
#: (one torque about the normal to the plane: a scalar torque_max, torque_applied)
LIMIT_PARAMETERS, APPLIED_OUTPUTS = plant_limit_variables(
    torque="torque", torque_size=None, applied_torque="torque_applied", frame="", torque_start=1.0)

#: the optional extensions (contract tiers) besides the actuator limits
DRAG = Extension(
    "drag",
    "linear drag in the body axes (drag_body, the hovercraft's): inert at its start value 0 "
    "(no drag, the paper's vehicle); no outputs")

#: the entries of the 2 x 2 attitude R(theta), row-major: R[1,1] R[1,2] R[2,1] R[2,2]
R_NAMES = ("R[1,1]", "R[1,2]", "R[2,1]", "R[2,2]")


def matrix2(name, causality, unit, description, start=None):
    """Four Vars name[i,j] of a 2 x 2 matrix (row-major)."""
    return [Var(f"{name}[{i},{j}]", causality, unit, f"{description}, entry ({i},{j})",
                start=None if start is None else float(start[2 * (i - 1) + j - 1]), group=name)
            for i in (1, 2) for j in (1, 2)]


INTERFACE = Interface(
    model_name="fltrack_pvtol_plant",
    description=("Planar rigid-body vehicle on SE(2) with one thrust along the body e2 axis and "
                 "a torque (PVTOL; g = 0 with drag: a hovercraft), with optional linear drag in "
                 "the body axes and constant unknown disturbances (Maithripala & Berg, eqs. 2-5 "
                 "with d = 2)."),
    variables=[
        # --- parameters: the actual vehicle (the controller only knows nominal values)
        Var("M", "parameter", "kg", "actual mass M of the vehicle", start=1.0),
        Var("J", "parameter", "kg.m2",
            "actual moment of inertia J about the centre of mass (axis normal to the plane)",
            start=1.0),
        Var("g", "parameter", "m/s2",
            "gravitational acceleration along -e2 (world); 0 for a hovercraft", start=1.0),
        *tagged(vector("drag_body", "parameter", "1/s",
                       "linear drag per unit mass c_i along body axis i: the drag force is "
                       "-M c_i V_i; must be >= 0", start=(0.0, 0.0), frame="body"), DRAG),
        vector("o0_world", "parameter", "m", "initial position o(0)", start=(0.0, 0.0),
               frame="world"),
        Var("theta0", "parameter", "rad",
            "initial heading theta(0): the angle from world e1 to body e1 (counterclockwise); "
            "the thrust axis body e2 points along (-sin theta, cos theta)", start=0.0),
        vector("v0_world", "parameter", "m/s", "initial velocity do/dt (0)", start=(0.0, 0.0),
               frame="world"),
        Var("omega0", "parameter", "rad/s", "initial angular rate dtheta/dt (0)", start=0.0),
        tagged(Var("max_substep", "parameter", "s",
                   "largest internal integration step; a communication step h is split into "
                   "ceil(h/max_substep) equal RK4 substeps", start=0.01), NUMERICS),
        *LIMIT_PARAMETERS,
        # --- inputs
        Var("thrust", "input", "N", "thrust f along the body e2 axis", start=1.0),
        Var("torque", "input", "N.m", "control torque tau about the axis normal to the plane",
            start=0.0),
        vector("dist_accel_world", "input", "m/s2",
               "unmodelled inertial force per unit mass Delta_chi (piecewise constant)",
               start=(0.0, 0.0), frame="world"),
        Var("dist_angaccel", "input", "rad/s2",
            "unmodelled moment per unit inertia Delta_T (piecewise constant)", start=0.0),
        # --- outputs (states or functions of them; the applied commands feed through)
        vector("o_world", "output", "m", "centre-of-mass position o", start=None, size=2,
               frame="world"),
        vector("v_world", "output", "m/s", "centre-of-mass velocity do/dt", start=None, size=2,
               frame="world"),
        vector("V_body", "output", "m/s", "centre-of-mass velocity V = R^T do/dt", start=None,
               size=2, frame="body"),
        Var("theta", "output", "rad", "heading theta (continuous, not wrapped)"),
        matrix2("R", "output", "1",
                "attitude R(theta) = [[cos, -sin], [sin, cos]], body-to-world rotation"),
        Var("omega", "output", "rad/s", "angular rate dtheta/dt"),
        *APPLIED_OUTPUTS,
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 6 continuous states, in state-vector order
    # the contract tiers: the core is the paper's planar block (M, J, g, the initial state;
    # thrust, torque, the disturbances; the states and R); drag, limits and numerics optional
    extensions=(DRAG, NUMERICS, ACTUATOR_LIMITS),
    version=1,
    states=(
        ("o_world", 2, "m", "centre-of-mass position o [world frame]"),
        ("v_world", 2, "m/s", "centre-of-mass velocity do/dt [world frame]"),
        ("theta", 1, "rad", "heading theta (SO(2) as its angle)"),
        ("omega", 1, "rad/s", "angular rate dtheta/dt"),
    ),
)
