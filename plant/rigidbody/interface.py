"""Interface contract of the fully actuated rigid body (paper eqs. (2)-(5) with three forces)."""
from ..actuators import ACTUATOR_LIMITS
from ..contract import Extension, Interface, Var, symmetric3, tagged, vector
from ..rigid_body import DIAGNOSTICS, NUMERICS, STATES, initial_condition_variables, state_outputs

#: the linear drag, optional (contract tier)
DRAG = Extension(
    "drag",
    "linear drag in the body axes (drag_body): inert at its start value 0 (no drag); "
    "no outputs")

INTERFACE = Interface(
    model_name="fltrack_rigidbody_plant",
    description=("Fully actuated rigid body on SO(3) x R^3 (three body forces, three body "
                 "torques), e.g. an underwater vehicle without added mass: gravity, buoyancy, "
                 "optional linear drag, constant unknown disturbances (Maithripala & Berg, "
                 "eqs. 2-5, Section II point I)."),
    variables=[
        # --- parameters: the actual vehicle (the controller only knows nominal values)
        Var("M", "parameter", "kg", "actual mass M_A of the vehicle", start=1.0),
        symmetric3("I", "parameter", "kg.m2",
                   "actual inertia tensor I_A about the centre of mass, body frame; must be "
                   "symmetric positive definite", start=(1.0, 1.0, 2.0, 0.0, 0.0, 0.0)),
        Var("g", "parameter", "m/s2", "gravitational acceleration along -e3 (world)", start=9.81),
        Var("buoyancy", "parameter", "N",
            "buoyant force along +e3 (world), acting at the centre of mass; M g = buoyancy is "
            "neutral (the default); must be >= 0", start=9.81),
        *tagged(vector("drag_body", "parameter", "kg/s",
                       "linear drag coefficients d: the drag force is -d_i V_i along body axis "
                       "i; must be >= 0", frame="body"), DRAG),
        *initial_condition_variables(),
        # --- actuator limits (fltrack/actuators.py's pattern, a symmetric box per body axis)
        *tagged([
            Var("limits", "parameter", "",
                "if true, the actuators saturate: each applied force component clipped to "
                "+-force_max[i], each applied torque component to +-torque_max[i] (false: the "
                "commands act unchanged)", start=False, type="Boolean"),
            *vector("force_max", "parameter", "N",
                    "actual limit of |force command| along each body axis; must be > 0",
                    start=(20.0, 20.0, 20.0), frame="body"),
            *vector("torque_max", "parameter", "N.m",
                    "actual limit of |torque command| about each body axis; must be > 0",
                    start=(1.0, 1.0, 1.0), frame="body")], ACTUATOR_LIMITS),
        # --- inputs
        vector("force_body", "input", "N", "control force M_A chi_u", frame="body"),
        vector("torque_body", "input", "N.m", "control torques tau_A", frame="body"),
        vector("dist_accel_world", "input", "m/s2",
               "unmodelled inertial force per unit mass Delta_chi (piecewise constant)",
               frame="world"),
        vector("dist_angaccel_body", "input", "rad/s2",
               "unmodelled moment per unit inertia Delta_T (piecewise constant)", frame="body"),
        # --- outputs (all are states: no direct feedthrough)
        *state_outputs(),
        *tagged([
            *[Var(f"force_applied_body[{i}]", "output", "N",
                  f"applied force (the command, saturated if limits), component {i}", frame="body",
                  feedthrough=[f"force_body[{i}]"], group="force_applied_body") for i in (1, 2, 3)],
            *[Var(f"torque_applied_body[{i}]", "output", "N.m",
                  f"applied torque (the command, saturated if limits), component {i}", frame="body",
                  feedthrough=[f"torque_body[{i}]"], group="torque_applied_body") for i in (1, 2, 3)]], ACTUATOR_LIMITS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the contract tiers: the core is the fully actuated body (M, I, g, buoyancy, the initial
    # state; body force and torque, the disturbances; the state outputs)
    extensions=(DRAG, NUMERICS, ACTUATOR_LIMITS, DIAGNOSTICS),
    version=1,
    states=STATES,
)
