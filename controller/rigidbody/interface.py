"""Interface contract of the rigid-body controller (relative degree two, docs/vehicles.md)."""
from ..actuators import ANTI_WINDUP, ANTI_WINDUP_EXTENSION
from ..contract import Extension, Interface, Var, matrix3, tagged, vector
from ..geometry import IDENTITY

_POS = [f"o_world[{i}]" for i in (1, 2, 3)]
_R = [f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
_VEL = [f"v_world[{i}]" for i in (1, 2, 3)]
_OMEGA = [f"Omega_body[{i}]" for i in (1, 2, 3)]
_TARGET = [f"target_{d}[{i}]" for d in ("pos", "vel", "acc") for i in (1, 2, 3)]

#: the optional extensions (contract tiers) besides the anti-windup
DRAG = Extension(
    "drag",
    "the nominal linear drag drag0_body the law compensates: inert at its start value 0 "
    "(no drag); no outputs")
DIAGNOSTICS = Extension(
    "diagnostics",
    "the controller's internal signals as outputs (the output error y, its integral yI, the "
    "attitude error e_R and Psi): no parameters or inputs, so always inert; no block reads "
    "them")

INTERFACE = Interface(
    model_name="fltrack_rigidbody_controller",
    description=("Feedback-linearizing output-tracking controller with integral action for a "
                 "fully actuated rigid body (Maithripala & Berg, Section II point I: relative "
                 "degree two): y'' = -a2 y' - a1 y - a0 int(y) dt with (s + p)^3, using only the "
                 "nominal mass, buoyancy and drag; the attitude (the zero dynamics) is held at "
                 "R_d by a geometric PD law on SO(3)."),
    variables=[
        # --- nominal model
        Var("M0", "parameter", "kg", "nominal mass M_0 used by the control law", start=1.0),
        Var("g", "parameter", "m/s2", "gravitational acceleration assumed by the law", start=9.81),
        Var("buoyancy0", "parameter", "N", "nominal buoyant force B_0 along +e3 (world); >= 0",
            start=9.81),
        *tagged(vector("drag0_body", "parameter", "kg/s",
                       "nominal linear drag coefficients d_0 along the body axes; >= 0",
                       frame="body"), DRAG),
        # --- gains
        Var("pole", "parameter", "1/s",
            "repeated closed-loop pole p of the position loop: (s + p)^3", start=2.0),
        Var("k_R", "parameter", "N.m",
            "attitude stiffness k_R: tau = -k_R e_R - k_Omega Omega", start=4.0),
        Var("k_Omega", "parameter", "N.m.s/rad",
            "attitude damping k_Omega: tau = -k_R e_R - k_Omega Omega", start=4.0),
        matrix3("Rd", "parameter", "1",
                "desired attitude R_d (body to world) the attitude law holds; must be "
                "orthonormal with det +1", start=IDENTITY),
        # --- anti-windup and the nominal force limits (docs/actuators.md's pattern)
        *tagged([
            Var("anti_windup", "parameter", "",
                "anti-windup: " + ", ".join(f"{k} = {v}" for k, v in ANTI_WINDUP.items())
                + " (uses the nominal limits force_max)", start=0, type="Integer", items=ANTI_WINDUP),
            *vector("force_max", "parameter", "N",
                    "nominal limit of |force command| along each body axis; must be > 0",
                    start=(20.0, 20.0, 20.0), frame="body")], ANTI_WINDUP_EXTENSION),
        # --- internal state
        vector("yI0", "parameter", "m.s", "initial integral of the output error int(y) dt (0)",
               frame="world"),
        # --- inputs: measured plant outputs
        vector("o_world", "input", "m", "measured vehicle position o_A", frame="world"),
        matrix3("R", "input", "1", "measured vehicle attitude R_A (body to world)",
                start=IDENTITY),
        vector("v_world", "input", "m/s", "measured vehicle velocity do_A/dt", frame="world"),
        vector("Omega_body", "input", "rad/s", "measured vehicle angular velocity Omega_A",
               frame="body"),
        # --- inputs: exosystem outputs
        vector("target_pos", "input", "m", "target point from the exosystem", frame="world"),
        vector("target_vel", "input", "m/s", "target velocity gamma_V", frame="world"),
        vector("target_acc", "input", "m/s2", "target acceleration gamma_V'", frame="world"),
        # --- outputs
        vector("force_body", "output", "N", "force command F = R^T (M0 (p'' + v) + (M0 g - B0) e3) "
               "+ d0 o V", start=None, frame="body", feedthrough=_POS + _R + _VEL + _TARGET),
        vector("torque_body", "output", "N.m", "torque command tau = -k_R e_R - k_Omega Omega",
               start=None, frame="body", feedthrough=_R + _OMEGA),
        *tagged([
            *vector("y", "output", "m", "output error y = o_A - target", start=None, frame="world",
                    feedthrough=_POS + _TARGET[0:3]),
            *vector("yI", "output", "m.s", "integral of the output error (the controller state)",
                    start=None, frame="world"),
            *vector("attitude_error", "output", "1",
                    "attitude error e_R = vee(R_d^T R - R^T R_d) / 2", start=None, frame="body",
                    feedthrough=_R),
            Var("attitude_psi", "output", "1",
                "attitude error function Psi = tr(I - R_d^T R) / 2 = 1 - cos(angle) in [0, 2]",
                feedthrough=_R)], DIAGNOSTICS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 10.0, "stepSize": 0.01},
    # the contract tiers: the core is the law (nominal model, pole, attitude gains and R_d,
    # the initial state; the measurements and the target; force and torque)
    extensions=(DRAG, ANTI_WINDUP_EXTENSION, DIAGNOSTICS),
    version=1,
    # the core's 3 continuous states
    states=(
        ("yI", 3, "m.s", "integral of the output error int(y) dt [world frame]"),
    ),
)
