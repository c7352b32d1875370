"""Interface contract of the plant (the vehicle A of the paper, eqs. (2)-(5))."""
from ..actuators import plant_limit_variables
from ..contract import Interface, Var, vector, matrix3, symmetric3
from ..geometry import IDENTITY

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
        vector("o0_world", "parameter", "m", "initial position o_A(0)", frame="world"),
        matrix3("R0", "parameter", "1",
                "initial attitude R_A(0), body-to-world rotation (columns: body axes in world "
                "coordinates); must be orthonormal with det +1", start=IDENTITY),
        vector("V0_body", "parameter", "m/s", "initial velocity V_A(0) = R_A^T do_A/dt",
               frame="body"),
        vector("Omega0_body", "parameter", "rad/s", "initial angular velocity Omega_A(0)",
               frame="body"),
        Var("max_substep", "parameter", "s",
            "largest internal integration step; a communication step h is split into "
            "ceil(h/max_substep) equal Runge-Kutta-Munthe-Kaas substeps", start=0.01),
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
        vector("o_world", "output", "m", "centre-of-mass position o_A", start=None, frame="world"),
        matrix3("R", "output", "1", "attitude R_A, body-to-world rotation"),
        vector("v_world", "output", "m/s", "centre-of-mass velocity do_A/dt = R_A V_A",
               start=None, frame="world"),
        vector("V_body", "output", "m/s", "centre-of-mass velocity V_A", start=None,
               frame="body"),
        vector("Omega_body", "output", "rad/s", "angular velocity Omega_A", start=None,
               frame="body"),
        Var("orthonormality_error", "output", "1",
            "max |R_A^T R_A - I|, the integrator's drift off SO(3) (diagnostic)"),
        *APPLIED_OUTPUTS,
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 18 continuous states, in state-vector order (the FMI 3 FMU names them x.<name>[..])
    states=(
        ("R", 9, "1", "attitude R_A, body-to-world rotation (integrated as 9 states)"),
        ("o_world", 3, "m", "centre-of-mass position o_A [world frame]"),
        ("V_body", 3, "m/s", "centre-of-mass velocity V_A [body frame]"),
        ("Omega_body", 3, "rad/s", "angular velocity Omega_A [body frame]"),
    ),
)
