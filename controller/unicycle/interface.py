"""Interface contract of the unicycle controller (relative degree 3, (s + p)^4)."""
from ..actuators import ANTI_WINDUP_EXTENSION, controller_limit_variables
from ..contract import Extension, Interface, Var, tagged, vector

_MEAS = (["o_world[1]", "o_world[2]", "R[1,1]", "R[1,2]", "R[2,1]", "R[2,2]",
          "v_world[1]", "v_world[2]", "Omega"])
_TARGET = [f"target_{d}[{i}]" for d in ("pos", "vel", "acc", "jerk") for i in (1, 2)]
_ALL = _MEAS + _TARGET


def _matrix2_inputs(name, unit, description, start):
    return [Var(f"{name}[{i},{j}]", "input", unit, f"{description}, entry ({i},{j})",
                start=float(start[2 * (i - 1) + (j - 1)]), group=name)
            for i in (1, 2) for j in (1, 2)]


#: the optional extensions (contract tiers) besides the anti-windup
NUMERICS = Extension(
    "numerics",
    "the law's numerical guards: v_min (the smallest |forward speed| accepted) and "
    "max_substep (the internal RK4 step), inert at their start values (an FMU without them "
    "uses its own); no outputs")
DIAGNOSTICS = Extension(
    "diagnostics",
    "the controller's internal signals as outputs (force_rate, the output error y, its "
    "integral yI): no parameters or inputs, so always inert; no block reads them")

INTERFACE = Interface(
    model_name="fltrack_unicycle_controller",
    description=("Dynamic feedback-linearizing output-tracking controller with integral action "
                 "for the unicycle (differential-drive robot): the forward force F is an "
                 "extension state, so y = o - target has relative degree 3 and is driven by "
                 "y''' = -a3 y'' - a2 y' - a1 y - a0 int(y) dt, (s + p)^4, using only the "
                 "nominal mass and yaw inertia.  Singular at zero forward speed."),
    variables=[
        # --- nominal model
        Var("M0", "parameter", "kg", "nominal mass M_0 used by the control law", start=1.0),
        Var("J0", "parameter", "kg.m2", "nominal yaw inertia J_0 used by the control law",
            start=1.0),
        # --- gains
        Var("pole", "parameter", "1/s",
            "repeated closed-loop pole p: (s + p)^4 = s^4 + a3 s^3 + a2 s^2 + a1 s + a0",
            start=2.0),
        # --- internal states
        Var("F0", "parameter", "N", "initial forward-force state F(0) (the dynamic extension)",
            start=0.0),
        vector("yI0", "parameter", "m.s", "initial integral of the output error int(y) dt (0)",
               start=(0.0, 0.0), frame="world"),
        *tagged([
            Var("v_min", "parameter", "m/s",
                "smallest |forward speed| the law accepts: it divides by v (the decoupling "
                "matrix is singular at v = 0) and stops with an error below this", start=0.05),
            Var("max_substep", "parameter", "s",
                "largest internal RK4 step for the controller states (inputs held)",
                start=0.01)], NUMERICS),
        # --- anti-windup and the nominal actuator limits (fltrack/actuators.py)
        *controller_limit_variables(force="force", torque_size=None, force_min=-2.0,
                                    force_max=2.0, torque_start=1.0, frame=""),
        # --- inputs: measured plant outputs
        vector("o_world", "input", "m", "measured robot position o", start=(0.0, 0.0),
               frame="world"),
        *_matrix2_inputs("R", "1", "measured attitude R(theta), body to world",
                         (1.0, 0.0, 0.0, 1.0)),
        # start: moving forward at 1 m/s, so that the law is defined before the master sets
        # the inputs (the law is singular at v = 0)
        vector("v_world", "input", "m/s", "measured robot velocity do/dt", start=(1.0, 0.0),
               frame="world"),
        Var("Omega", "input", "rad/s", "measured yaw rate Omega", start=0.0),
        # --- inputs: exosystem outputs (the first two components of its 3-vectors)
        vector("target_pos", "input", "m", "target point from the exosystem", start=(0.0, 0.0),
               frame="world"),
        vector("target_vel", "input", "m/s", "target velocity", start=(0.0, 0.0), frame="world"),
        vector("target_acc", "input", "m/s2", "target acceleration", start=(0.0, 0.0),
               frame="world"),
        vector("target_jerk", "input", "m/s3", "target jerk", start=(0.0, 0.0), frame="world"),
        # --- outputs
        Var("force", "output", "N", "forward force command F (a controller state)"),
        Var("torque", "output", "N.m", "yaw torque command tau = J0 dOmega/dt",
            feedthrough=_ALL),
        *tagged([
            Var("force_rate", "output", "N/s",
                "forward force rate dF/dt (the extension's input)", feedthrough=_ALL),
            *vector("y", "output", "m", "output error y = o - target", start=None, size=2,
                    frame="world", feedthrough=_MEAS[0:2] + _TARGET[0:2]),
            *vector("yI", "output", "m.s", "integral of the output error (a controller state)",
                    start=None, size=2, frame="world")], DIAGNOSTICS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 3 continuous states, in state-vector order
    # the contract tiers: the core is the law (nominal model, pole, the initial state; the
    # measurements and the target; force and torque)
    extensions=(NUMERICS, ANTI_WINDUP_EXTENSION, DIAGNOSTICS),
    version=1,
    states=(
        ("F", 1, "N", "forward-force state F (the dynamic extension)"),
        ("yI", 2, "m.s", "integral of the output error int(y) dt [world frame]"),
    ),
)
