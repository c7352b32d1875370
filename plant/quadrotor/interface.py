"""Interface contract of the plant (the vehicle A of the paper, eqs. (2)-(5))."""
from ..actuators import ACTUATOR_LIMITS, plant_limit_variables
from ..contract import Interface, Var, vector, symmetric3
from ..rigid_body import DIAGNOSTICS, NUMERICS, STATES, initial_condition_variables, state_outputs

#: the actuator limits (fltrack/actuators.py, docs/actuators.md): parameters, applied outputs
LIMIT_PARAMETERS, APPLIED_OUTPUTS = plant_limit_variables()

INTERFACE = Interface(
    model_name="fltrack_plant",
    description=("Rigid-body vehicle on SO(3) x R^3 with one thrust along body e3 and full "
                 "body torque (quadrotor), with constant unknown disturbances "
                 "(Maithripala & Berg, eqs. 2-5)."),
    variables=[
        # --- parameters: the actual vehicle (the controller only knows nominal values)
        Var("M", "parameter", "kg", "actual mass M_A of the vehicle", start=1.0),
        symmetric3("I", "parameter", "kg.m2",
                   "actual inertia tensor I_A about the centre of mass, body frame; must be "
                   "symmetric positive definite", start=(1.0, 1.0, 2.0, 0.0, 0.0, 0.0)),
        Var("g", "parameter", "m/s2", "gravitational acceleration along -e3 (world)", start=1.0),
        *initial_condition_variables(),
        *LIMIT_PARAMETERS,
        # --- inputs
        Var("thrust", "input", "N", "thrust f_A3 along the body e3 axis", start=1.0),
        vector("torque_body", "input", "N.m", "control torques tau_A", frame="body"),
        vector("dist_accel_world", "input", "m/s2",
               "unmodelled inertial force per unit mass Delta_chi (piecewise constant)",
               frame="world"),
        vector("dist_angaccel_body", "input", "rad/s2",
               "unmodelled moment per unit inertia Delta_T (piecewise constant)", frame="body"),
        # --- outputs (all are states, but for the applied commands at the end)
        *state_outputs(),
        *APPLIED_OUTPUTS,
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the contract tiers: the core is what the paper's block needs (M, I, g, the initial
    # state; thrust, body torque, the disturbances; the state outputs); the rest is optional
    extensions=(ACTUATOR_LIMITS, NUMERICS, DIAGNOSTICS),
    version=1,
    states=STATES,
)
