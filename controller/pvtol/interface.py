"""Interface contract of the planar vehicle's controller (eqs. 21-24 of the paper, d = 2)."""
from ..actuators import ANTI_WINDUP_EXTENSION, controller_limit_variables
from ..contract import Extension, Interface, Var, tagged, vector
from ..controller.interface import COEFFICIENTS, DIAGNOSTICS, NUMERICS
from ..controller.interface import INTERFACE as QUADROTOR
from ..pvtol_plant.interface import R_NAMES, matrix2

_MEAS = (["o_world[1]", "o_world[2]", *R_NAMES, "v_world[1]", "v_world[2]", "omega"])
_TARGET = [f"target_{d}[{i}]" for d in ("pos", "vel", "acc", "jerk", "snap") for i in (1, 2)]
_ALL = _MEAS + _TARGET

#: the quadrotor controller's variables that mean the same here: the gains ((s + p)^5 or
#: given Hurwitz coefficients), the thrust threshold, the substep
_QUADROTOR_GAINS = [QUADROTOR.var(n) for n in ("pole", "use_coefficients", "a0", "a1", "a2",
                                               "a3", "a4")]
_QUADROTOR_LAW = [QUADROTOR.var(n) for n in ("f_min", "max_substep")]


#: the nominal drag, optional (contract tier)
DRAG = Extension(
    "drag",
    "the nominal linear drag drag0 the law compensates: inert at its start value 0 (the "
    "paper's law, no drag); no outputs")


def _target(name, unit, description):
    return vector(name, "input", unit, description, start=(0.0, 0.0), frame="world")


INTERFACE = Interface(
    model_name="fltrack_pvtol_controller",
    description=("Dynamic feedback-linearizing output-tracking controller with integral action "
                 "for the planar vehicle (PVTOL / hovercraft; Maithripala & Berg eqs. 21-24 with "
                 "d = 2): drives y = o - target to zero with y'''' = -a4 y''' - a3 y'' - a2 y' "
                 "- a1 y - a0 int(y) dt, using only the nominal mass, inertia and drag."),
    variables=[
        # --- nominal model
        Var("M0", "parameter", "kg", "nominal mass M_0 used by the control law", start=1.0),
        Var("J0", "parameter", "kg.m2", "nominal moment of inertia J_0", start=1.0),
        Var("g", "parameter", "m/s2", "gravitational acceleration assumed by the law (along "
            "-e2 world; 0 for a hovercraft)", start=1.0),
        tagged(Var("drag0", "parameter", "1/s",
                   "nominal linear drag per unit mass c_0, the same along both body axes "
                   "(isotropic: docs/vehicles.md says why); must be >= 0", start=0.0), DRAG),
        # --- gains: the quadrotor controller's, the same (s + p)^5 (one table for both)
        *_QUADROTOR_GAINS,
        # --- internal states
        Var("f0", "parameter", "N", "initial thrust state f(0)", start=1.5),
        Var("f0_rate", "parameter", "N/s", "initial thrust rate df/dt (0)", start=0.0),
        vector("yI0", "parameter", "m.s", "initial integral of the output error int(y) dt (0)",
               start=(0.0, 0.0), frame="world"),
        *_QUADROTOR_LAW,
        # --- anti-windup and the nominal actuator limits (fltrack/actuators.py)
        *controller_limit_variables(torque_size=None, torque_start=1.0, frame=""),
        # --- inputs: measured plant outputs
        vector("o_world", "input", "m", "measured vehicle position o", start=(0.0, 0.0),
               frame="world"),
        matrix2("R", "input", "1", "measured attitude R(theta) (body to world)",
                start=(1.0, 0.0, 0.0, 1.0)),
        vector("v_world", "input", "m/s", "measured vehicle velocity do/dt", start=(0.0, 0.0),
               frame="world"),
        Var("omega", "input", "rad/s", "measured angular rate dtheta/dt", start=0.0),
        # --- inputs: exosystem outputs (its first two components)
        *_target("target_pos", "m", "target point from the exosystem"),
        *_target("target_vel", "m/s", "target velocity gamma_V"),
        *_target("target_acc", "m/s2", "target acceleration gamma_V'"),
        *_target("target_jerk", "m/s3", "target jerk gamma_V''"),
        *_target("target_snap", "m/s4", "target snap gamma_V'''"),
        # --- outputs
        Var("thrust", "output", "N", "thrust command f (a controller state)"),
        Var("torque", "output", "N.m", "torque command tau = J_0 domega/dt of (21)",
            feedthrough=_ALL),
        *tagged([
            Var("thrust_rate", "output", "N/s", "thrust rate df/dt (a controller state)"),
            *vector("y", "output", "m", "output error y = o - target", start=None, size=2,
                    frame="world", feedthrough=_MEAS[0:2] + _TARGET[0:2]),
            *vector("yI", "output", "m.s", "integral of the output error (a controller state)",
                    start=None, size=2, frame="world")], DIAGNOSTICS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the core's 4 continuous states, in state-vector order
    # the contract tiers: the quadrotor controller's (its coefficients, numerics and
    # diagnostics are the same variables), and the nominal drag
    extensions=(DRAG, COEFFICIENTS, NUMERICS, ANTI_WINDUP_EXTENSION, DIAGNOSTICS),
    version=1,
    states=(
        ("f", 1, "N", "thrust state f"),
        ("f_rate", 1, "N/s", "thrust rate df/dt"),
        ("yI", 2, "m.s", "integral of the output error int(y) dt [world frame]"),
    ),
)
