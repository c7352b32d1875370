"""Interface contract of the unicycle plant (differential-drive robot, no-slip constraint)."""
from ..actuators import ACTUATOR_LIMITS, plant_limit_variables
from ..contract import SUBSTEP_NUMERICS as NUMERICS
from ..contract import Extension, Interface, Var, tagged, vector

#: the actuator limits (fltrack/actuators.py, docs/actuators.md): the forward force's box
#: [force_min, force_max] (a ground robot brakes and reverses: symmetric by default) and
#: |tau| <= torque_max; outputs force_applied, torque_applied
LIMIT_PARAMETERS, APPLIED_OUTPUTS = plant_limit_variables(
    force="force", torque="torque", torque_size=None, applied_torque="torque_applied",
    force_min=-2.0, force_max=2.0, torque_start=1.0, frame="")

#: the optional extensions (contract tiers) besides the actuator limits
FRICTION = Extension(
    "friction",
    "viscous friction (b_v, b_Omega) and rolling resistance (F_roll, its speed scale v_roll): "
    "inert at their start values (b_v = F_roll = b_Omega = 0: no friction, v_roll then "
    "unused); no outputs")
DIAGNOSTICS = Extension(
    "diagnostics",
    "constraint_force, the no-slip constraint's Lagrange multiplier: an output no block "
    "reads, no parameters or inputs, so always inert (an FMU may lack it)")

INTERFACE = Interface(
    model_name="fltrack_unicycle_plant",
    description=("Differential-drive robot (unicycle model) on SE(2): a planar rigid body whose "
                 "wheels do not slip sideways (no lateral velocity), driven by a forward force "
                 "and a yaw torque, with constant unknown disturbances; outputs the no-slip "
                 "constraint force (the Lagrange multiplier) the ground applies."),
    variables=[
        # --- parameters: the actual vehicle (the controller only knows nominal values)
        Var("M", "parameter", "kg", "actual mass M of the robot", start=1.0),
        Var("J", "parameter", "kg.m2", "actual yaw inertia J about the centre of mass "
            "(the midpoint of the wheel axle)", start=1.0),
        vector("o0_world", "parameter", "m", "initial position o(0)", start=(0.0, 0.0),
               frame="world"),
        Var("theta0", "parameter", "rad", "initial heading theta(0) (angle of body e1 from world "
            "e1)", start=0.0),
        Var("v0", "parameter", "m/s", "initial forward speed v(0) along body e1", start=1.0),
        Var("Omega0", "parameter", "rad/s", "initial yaw rate Omega(0)", start=0.0),
        *tagged([
            Var("b_v", "parameter", "1/s", "viscous friction rate on the forward speed: force "
                "-M b_v v (0: none)", start=0.0),
            Var("F_roll", "parameter", "N", "rolling resistance: force -F_roll tanh(v / v_roll) "
                "(0: none)", start=0.0),
            Var("v_roll", "parameter", "m/s", "speed scale of the rolling resistance's smooth sign "
                "tanh(v / v_roll)", start=0.01),
            Var("b_Omega", "parameter", "1/s", "viscous friction rate on the yaw rate: torque "
                "-J b_Omega Omega (0: none)", start=0.0)], FRICTION),
        tagged(
            Var("max_substep", "parameter", "s",
                "largest internal integration step; a communication step h is split into "
                "ceil(h/max_substep) equal Runge-Kutta substeps", start=0.01), NUMERICS),
        *LIMIT_PARAMETERS,
        # --- inputs
        Var("force", "input", "N", "forward force F along body e1 (the wheels' traction)",
            start=0.0),
        Var("torque", "input", "N.m", "yaw torque tau (the wheels' differential traction)",
            start=0.0),
        vector("dist_accel_world", "input", "m/s2",
               "unmodelled inertial force per unit mass Delta_chi (piecewise constant; its "
               "lateral component is taken by the no-slip constraint)", start=(0.0, 0.0),
               frame="world"),
        Var("dist_angaccel", "input", "rad/s2",
            "unmodelled yaw moment per unit inertia Delta_T (piecewise constant)", start=0.0),
        # --- outputs (states, except the constraint force)
        vector("o_world", "output", "m", "position o of the centre of mass", start=None,
               size=2, frame="world"),
        Var("theta", "output", "rad", "heading theta (not wrapped: it counts the turns)"),
        Var("R[1,1]", "output", "1", "attitude R(theta), body-to-world rotation, entry (1,1) = "
            "cos theta", group="R"),
        Var("R[1,2]", "output", "1", "attitude R(theta), entry (1,2) = -sin theta", group="R"),
        Var("R[2,1]", "output", "1", "attitude R(theta), entry (2,1) = sin theta", group="R"),
        Var("R[2,2]", "output", "1", "attitude R(theta), entry (2,2) = cos theta", group="R"),
        vector("v_world", "output", "m/s", "velocity do/dt = v R e1 (no lateral component: the "
               "no-slip constraint)", start=None, size=2, frame="world"),
        Var("v_forward", "output", "m/s", "forward speed v along body e1 (signed)"),
        Var("Omega", "output", "rad/s", "yaw rate Omega = dtheta/dt"),
        tagged(Var("constraint_force", "output", "N",
                   "lateral force lambda the ground applies along body e2 to keep the no-slip "
                   "constraint: lambda = M (v Omega - Delta_chi . R e2)", frame="body",
                   feedthrough=["dist_accel_world[1]", "dist_accel_world[2]"]), DIAGNOSTICS),
        *APPLIED_OUTPUTS,
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 5 continuous states, in state-vector order (the FMI 3 FMU names them x.<name>)
    # the contract tiers: the core is the no-slip robot (M, J, the initial state; force,
    # torque, the disturbances; the states and R); friction, limits, numerics optional
    extensions=(FRICTION, NUMERICS, ACTUATOR_LIMITS, DIAGNOSTICS),
    version=1,
    states=(
        ("o_world", 2, "m", "position o [world frame]"),
        ("theta", 1, "rad", "heading theta"),
        ("v_forward", 1, "m/s", "forward speed v"),
        ("Omega", 1, "rad/s", "yaw rate Omega"),
    ),
)
