"""Interface contract of the controller (eqs. 21-25 of the paper)."""
from ..actuators import ANTI_WINDUP_EXTENSION, controller_limit_variables
from ..contract import Extension, Interface, Var, matrix3, symmetric3, tagged, vector

_MEAS = ([f"o_world[{i}]" for i in (1, 2, 3)]
         + [f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
         + [f"v_world[{i}]" for i in (1, 2, 3)]
         + [f"Omega_body[{i}]" for i in (1, 2, 3)])
_TARGET = [f"target_{d}[{i}]" for d in ("pos", "vel", "acc", "jerk", "snap") for i in (1, 2, 3)]
_ALL = _MEAS + _TARGET

#: the optional extensions (contract tiers) of the controllers that share these variables
#: (the planar vehicle's controller reuses them)
COEFFICIENTS = Extension(
    "coefficients",
    "the closed-loop polynomial given by its coefficients a0..a4 instead of the repeated "
    "pole (s + pole)^n: inert while use_coefficients is false (its start value), when a0..a4 "
    "are not read; no outputs",
    switch="use_coefficients")
NUMERICS = Extension(
    "numerics",
    "the law's numerical guards: f_min (the smallest |thrust| accepted) and max_substep (the "
    "internal RK4 step), inert at their start values (an FMU without them uses its own); "
    "no outputs")
DIAGNOSTICS = Extension(
    "diagnostics",
    "the controller's internal signals as outputs (thrust_rate, the output error y, its "
    "integral yI): no parameters or inputs, so always inert; no block reads them (an FMU may "
    "lack them, the run then records fewer columns)")

# (s + 5)^5 = s^5 + 25 s^4 + 250 s^3 + 1250 s^2 + 3125 s + 3125
_A_DEFAULT = (3125.0, 3125.0, 1250.0, 250.0, 25.0)

INTERFACE = Interface(
    model_name="fltrack_controller",
    description=("Dynamic feedback-linearizing output-tracking controller with integral action "
                 "(Maithripala & Berg, eqs. 21-25): drives y = o_A - target to zero with "
                 "y'''' = -a4 y''' - a3 y'' - a2 y' - a1 y - a0 int(y) dt, using only the "
                 "nominal mass and inertia."),
    variables=[
        # --- nominal model
        Var("M0", "parameter", "kg", "nominal mass M_0 used by the control law", start=1.0),
        symmetric3("I0", "parameter", "kg.m2",
                   "nominal inertia tensor I_0, body frame; must be symmetric positive definite",
                   start=(1.0, 1.0, 2.0, 0.0, 0.0, 0.0)),
        Var("g", "parameter", "m/s2", "gravitational acceleration assumed by the law", start=1.0),
        # --- gains
        Var("pole", "parameter", "1/s",
            "repeated closed-loop pole p: (s + p)^5 (used unless use_coefficients)", start=5.0),
        *tagged([
            Var("use_coefficients", "parameter", "",
                "if true, use a0..a4 instead of the repeated pole (rejected unless Hurwitz)",
                start=False, type="Boolean"),
            Var("a0", "parameter", "1/s5", "coefficient a0 of s^5 + a4 s^4 + ... + a0",
                start=_A_DEFAULT[0]),
            Var("a1", "parameter", "1/s4", "coefficient a1", start=_A_DEFAULT[1]),
            Var("a2", "parameter", "1/s3", "coefficient a2", start=_A_DEFAULT[2]),
            Var("a3", "parameter", "1/s2", "coefficient a3", start=_A_DEFAULT[3]),
            Var("a4", "parameter", "1/s", "coefficient a4", start=_A_DEFAULT[4])], COEFFICIENTS),
        Var("k_Omega", "parameter", "N.m.s/rad",
            "yaw-rate damping k_Omega of eq. (25): tau_3 = -k_Omega Omega_3", start=4.0),
        # --- internal states
        Var("f0", "parameter", "N", "initial thrust state f_A3(0)", start=1.5),
        Var("f0_rate", "parameter", "N/s", "initial thrust rate df_A3/dt (0)", start=0.0),
        vector("yI0", "parameter", "m.s", "initial integral of the output error int(y) dt (0)",
               frame="world"),
        *tagged([
            Var("f_min", "parameter", "N",
                "smallest |thrust| the law accepts: it divides by f (singular at f = 0) and "
                "stops with an error below this", start=1e-3),
            Var("max_substep", "parameter", "s",
                "largest internal RK4 step for the controller states (inputs held)",
                start=0.01)], NUMERICS),
        # --- anti-windup and the nominal actuator limits (fltrack/actuators.py)
        *controller_limit_variables(),
        # --- inputs: measured plant outputs
        vector("o_world", "input", "m", "measured vehicle position o_A", frame="world"),
        matrix3("R", "input", "1", "measured vehicle attitude R_A (body to world)",
                start=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)),
        vector("v_world", "input", "m/s", "measured vehicle velocity do_A/dt", frame="world"),
        vector("Omega_body", "input", "rad/s", "measured vehicle angular velocity Omega_A",
               frame="body"),
        # --- inputs: exosystem outputs
        vector("target_pos", "input", "m", "target point from the exosystem", frame="world"),
        vector("target_vel", "input", "m/s", "target velocity gamma_V", frame="world"),
        vector("target_acc", "input", "m/s2", "target acceleration gamma_V'", frame="world"),
        vector("target_jerk", "input", "m/s3", "target jerk gamma_V''", frame="world"),
        vector("target_snap", "input", "m/s4", "target snap gamma_V'''", frame="world"),
        # --- outputs
        Var("thrust", "output", "N", "thrust command f_A3 (a controller state)"),
        Var("torque_body[1]", "output", "N.m", "torque command tau_A1", frame="body",
            feedthrough=_ALL, group="torque_body"),
        Var("torque_body[2]", "output", "N.m", "torque command tau_A2", frame="body",
            feedthrough=_ALL, group="torque_body"),
        Var("torque_body[3]", "output", "N.m", "torque command tau_A3 = -k_Omega Omega_3 (25)",
            frame="body", feedthrough=["Omega_body[3]"], group="torque_body"),
        *tagged([
            Var("thrust_rate", "output", "N/s", "thrust rate df_A3/dt (a controller state)"),
            *vector("y", "output", "m", "output error y = o_A - target", start=None,
                    frame="world", feedthrough=_MEAS[0:3] + _TARGET[0:3]),
            *vector("yI", "output", "m.s", "integral of the output error (a controller state)",
                    start=None, frame="world")], DIAGNOSTICS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 5 continuous states, in state-vector order
    # the contract tiers: the core is the paper's law (nominal model, pole, k_Omega, the
    # initial controller state; the measurements and the target; thrust and torque)
    extensions=(COEFFICIENTS, NUMERICS, ANTI_WINDUP_EXTENSION, DIAGNOSTICS),
    version=1,
    states=(
        ("f", 1, "N", "thrust state f_A3"),
        ("f_rate", 1, "N/s", "thrust rate df_A3/dt"),
        ("yI", 3, "m.s", "integral of the output error int(y) dt [world frame]"),
    ),
)
