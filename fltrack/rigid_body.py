"""The equations every rigid-body plant on SO(3) x R^3 shares (standard library only; bundled).

A plant whose state is (R, o, V, Omega) -- R body-to-world (9, row-major), o world, V and
Omega body -- has the same attitude kinematics (2), position kinematics (3) and Euler
equation (5) of the paper, whatever its forces; only dV/dt differs (plant/quadrotor/: one thrust along
e3 and gravity; plant/rigidbody/: three body forces, buoyancy, drag).  So both cores take
from here

* :func:`attitude_rate`  dR/dt = R Omega^                                        (2)
* :func:`world_velocity` do/dt = R V                                             (3)
* :func:`euler`          dOmega/dt = I^-1 (I Omega x Omega + tau) + Delta_T      (5)
* :func:`rkmk4`          one 4th-order Runge-Kutta-Munthe-Kaas step of the whole state
  given the core's rates (do/dt, dV/dt, dOmega/dt): R advances only through R exp(theta^),
  so it stays on SO(3) up to rounding.

and the parts of the interface and of the core that follow from that state
(:func:`initial_condition_variables`, :func:`state_outputs`, :data:`STATES`,
:class:`RigidBodyCore`).

The arithmetic is that of the quadrotor plant before this module existed, operation for
operation (its tests compare runs bit for bit).  Traceable (fltrack.build.compiled): no
value branches.
"""
from .contract import SUBSTEP_NUMERICS as NUMERICS
from .contract import Extension, ModelError, Var, matrix3, tagged, vector
from .geometry import (IDENTITY, branch, dexpinv, inverse3, mul_exp, orthonormality_error,
                       orthonormalize)
from .integrators import substeps


def attitude_rate(R, W):
    """dR/dt = R W^ (flat, row-major) with W^ = [[0,-w3,w2],[w3,0,-w1],[-w2,w1,0]]  (2)."""
    w1, w2, w3 = W
    Rd = []
    for i in (0, 3, 6):
        a, b, c = R[i], R[i + 1], R[i + 2]
        Rd += (b * w3 - c * w2, c * w1 - a * w3, a * w2 - b * w1)
    return Rd


def world_velocity(R, V):
    """do/dt = R V  (3)."""
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
    v1, v2, v3 = V
    return (r0 * v1 + r1 * v2 + r2 * v3, r3 * v1 + r4 * v2 + r5 * v3,
            r6 * v1 + r7 * v2 + r8 * v3)


def euler(I, Iinv, W, tau, dT):
    """dOmega/dt = I^-1 (I Omega x Omega + tau) + Delta_T  (5), I and Iinv flat 3 x 3."""
    w1, w2, w3 = W
    t1, t2, t3 = tau
    a1, a2, a3 = dT
    h1 = I[0] * w1 + I[1] * w2 + I[2] * w3
    h2 = I[3] * w1 + I[4] * w2 + I[5] * w3
    h3 = I[6] * w1 + I[7] * w2 + I[8] * w3
    c1 = h2 * w3 - h3 * w2 + t1
    c2 = h3 * w1 - h1 * w3 + t2
    c3 = h1 * w2 - h2 * w1 + t3
    J = Iinv
    return (J[0] * c1 + J[1] * c2 + J[2] * c3 + a1,
            J[3] * c1 + J[4] * c2 + J[5] * c3 + a2,
            J[6] * c1 + J[7] * c2 + J[8] * c3 + a3)


def rkmk4(rates, R, o, V, W, u, h):
    """One RKMK4 step of (R, o, V, W) over h with u held, for rates(R, V, W, u) ->
    (do/dt, dV/dt, dOmega/dt): R(t) = R_n exp(theta(t)^) with
    dtheta/dt = dexp^-1_{-theta}(Omega) = Omega + theta x Omega / 2 + theta x (theta x Omega) / 12.
    """
    h2 = 0.5 * h
    # stage 1 (theta = 0)
    o1, V1, W1 = rates(R, V, W, u)
    k1 = W
    # stage 2
    th = (h2 * k1[0], h2 * k1[1], h2 * k1[2])
    Vs = (V[0] + h2 * V1[0], V[1] + h2 * V1[1], V[2] + h2 * V1[2])
    Ws = (W[0] + h2 * W1[0], W[1] + h2 * W1[1], W[2] + h2 * W1[2])
    o2, V2, W2 = rates(mul_exp(R, th), Vs, Ws, u)
    k2 = dexpinv(th, Ws)
    # stage 3
    th = (h2 * k2[0], h2 * k2[1], h2 * k2[2])
    Vs = (V[0] + h2 * V2[0], V[1] + h2 * V2[1], V[2] + h2 * V2[2])
    Ws = (W[0] + h2 * W2[0], W[1] + h2 * W2[1], W[2] + h2 * W2[2])
    o3, V3, W3 = rates(mul_exp(R, th), Vs, Ws, u)
    k3 = dexpinv(th, Ws)
    # stage 4
    th = (h * k3[0], h * k3[1], h * k3[2])
    Vs = (V[0] + h * V3[0], V[1] + h * V3[1], V[2] + h * V3[2])
    Ws = (W[0] + h * W3[0], W[1] + h * W3[1], W[2] + h * W3[2])
    o4, V4, W4 = rates(mul_exp(R, th), Vs, Ws, u)
    k4 = dexpinv(th, Ws)
    h6 = h / 6.0
    th = (h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
          h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
          h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]))
    R = mul_exp(R, th)
    o = (o[0] + h6 * (o1[0] + 2.0 * (o2[0] + o3[0]) + o4[0]),
         o[1] + h6 * (o1[1] + 2.0 * (o2[1] + o3[1]) + o4[1]),
         o[2] + h6 * (o1[2] + 2.0 * (o2[2] + o3[2]) + o4[2]))
    V = (V[0] + h6 * (V1[0] + 2.0 * (V2[0] + V3[0]) + V4[0]),
         V[1] + h6 * (V1[1] + 2.0 * (V2[1] + V3[1]) + V4[1]),
         V[2] + h6 * (V1[2] + 2.0 * (V2[2] + V3[2]) + V4[2]))
    W = (W[0] + h6 * (W1[0] + 2.0 * (W2[0] + W3[0]) + W4[0]),
         W[1] + h6 * (W1[1] + 2.0 * (W2[1] + W3[1]) + W4[1]),
         W[2] + h6 * (W1[2] + 2.0 * (W2[2] + W3[2]) + W4[2]))
    return R, o, V, W


#: the model error of a state that became non-finite in a step, a printf format of (t, h)
#: (a core's ``NONFINITE_TEXT``: the compiled FMU logs the same text)
NONFINITE_TEXT = "the vehicle state became non-finite in the step from t = %.6g s with h = %g s"


def advance(rates, t, h, x, u, max_substep):
    """The co-simulation step of a rigid-body core: x = R (9), o (3), V (3), Omega (3), then
    any further states (none here) at t + h, from x at t with u held, in
    ceil(h / max_substep) RKMK4 substeps; a ModelError naming the step if the state
    overflows or becomes non-finite."""
    n = substeps(h, max_substep)
    dt = h / n
    R = tuple(x[0:9])
    o = tuple(x[9:12])
    V = tuple(x[12:15])
    W = tuple(x[15:18])
    try:
        for _ in range(n):
            R, o, V, W = rkmk4(rates, R, o, V, W, u, dt)
    except (OverflowError, ValueError):
        raise ModelError(f"the vehicle state diverged (overflow) in the step from t = {t:.6g} s "
                         f"with h = {h:g} s") from None
    x = list(R) + list(o) + list(V) + list(W)
    s = sum(x)
    if s - s != 0.0:
        raise ModelError(NONFINITE_TEXT % (t, h))
    return x


def substep(rates, h, x, u):
    """One RKMK4 substep of x = R, o, V, Omega over h (the compiled FMU calls this, traced,
    in a loop)."""
    R, o, V, W = rkmk4(rates, tuple(x[0:9]), tuple(x[9:12]), tuple(x[12:15]),
                       tuple(x[15:18]), u, h)
    return list(R) + list(o) + list(V) + list(W)


# ---------------------------------------------------------------------- interface
#: the rigid-body plants' optional extensions (contract tiers) of initial_condition_variables
#: and state_outputs: the substep limit and the drift diagnostic
DIAGNOSTICS = Extension(
    "diagnostics",
    "orthonormality_error, the integrator's drift of R_A off SO(3): an output no block reads, "
    "no parameters, so always inert (an FMU may lack it; the run then records no drift)")


def initial_condition_variables():
    """The parameters o0_world, R0, V0_body, Omega0_body and max_substep of a rigid-body plant."""
    return [
        *vector("o0_world", "parameter", "m", "initial position o_A(0)", frame="world"),
        *matrix3("R0", "parameter", "1",
                 "initial attitude R_A(0), body-to-world rotation (columns: body axes in world "
                 "coordinates); must be orthonormal with det +1", start=IDENTITY),
        *vector("V0_body", "parameter", "m/s", "initial velocity V_A(0) = R_A^T do_A/dt",
                frame="body"),
        *vector("Omega0_body", "parameter", "rad/s", "initial angular velocity Omega_A(0)",
                frame="body"),
        # the contract tier "numerics" (an optional extension, inert at its start value)
        tagged(Var("max_substep", "parameter", "s",
                   "largest internal integration step; a communication step h is split into "
                   "ceil(h/max_substep) equal Runge-Kutta-Munthe-Kaas substeps", start=0.01),
               NUMERICS),
    ]


def state_outputs():
    """The outputs o_world, R, v_world, V_body, Omega_body, orthonormality_error (states only)."""
    return [
        *vector("o_world", "output", "m", "centre-of-mass position o_A", start=None, frame="world"),
        *matrix3("R", "output", "1", "attitude R_A, body-to-world rotation"),
        *vector("v_world", "output", "m/s", "centre-of-mass velocity do_A/dt = R_A V_A",
                start=None, frame="world"),
        *vector("V_body", "output", "m/s", "centre-of-mass velocity V_A", start=None,
                frame="body"),
        *vector("Omega_body", "output", "rad/s", "angular velocity Omega_A", start=None,
                frame="body"),
        # the contract tier "diagnostics" (an optional extension: an output no block reads)
        tagged(Var("orthonormality_error", "output", "1",
                   "max |R_A^T R_A - I|, the integrator's drift off SO(3) (diagnostic)"),
               DIAGNOSTICS),
    ]


#: the 18 continuous states of a rigid-body core, in state-vector order (the FMI 3 FMU names
#: them x.<name>[..])
STATES = (
    ("R", 9, "1", "attitude R_A, body-to-world rotation (integrated as 9 states)"),
    ("o_world", 3, "m", "centre-of-mass position o_A [world frame]"),
    ("V_body", 3, "m/s", "centre-of-mass velocity V_A [body frame]"),
    ("Omega_body", 3, "rad/s", "angular velocity Omega_A [body frame]"),
)

#: tolerance on max |R0^T R0 - I| for the initial attitude; within it R0 is re-projected
R0_TOLERANCE = 1e-6


# ---------------------------------------------------------------------- the core
class RigidBodyCore:
    """What a rigid-body core on the state (R, o, V, Omega) shares: the constants of the
    state, the ModelCore methods from its ``_rates(R, V, W, u)`` (do/dt, dV/dt, dOmega/dt)
    and ``applied(u)`` (the inputs with the commands as applied), and ``N_COMMANDS`` (how
    many inputs are commands, output as applied after the state outputs)."""

    #: the message of a non-finite state after a step (fltrack.build.compiled reads it)
    NONFINITE_TEXT = NONFINITE_TEXT

    def _setup_state(self, p):
        """The inertia, the initial state and the substep from the (checked) parameters."""
        self.I = p.sym("I")
        self.Iinv = inverse3(self.I)
        R0 = p.mat("R0")
        self.R0 = branch(orthonormality_error(R0) > 0.0, orthonormalize, tuple, R0)
        self.o0 = p.vec("o0_world")
        self.V0 = p.vec("V0_body")
        self.W0 = p.vec("Omega0_body")
        self.max_substep = p["max_substep"]

    def initial_state(self):
        return list(self.R0) + list(self.o0) + list(self.V0) + list(self.W0)

    def derivatives(self, t, x, u):
        """dx/dt for model exchange and the monolithic reference (eqs. 2-5)."""
        R = x[0:9]
        W = x[15:18]
        od, Vd, Wd = self._rates(R, x[12:15], W, self.applied(u))
        return attitude_rate(R, W) + list(od) + list(Vd) + list(Wd)

    def outputs(self, t, x, u):
        """o_world, R, v_world, V_body, Omega_body, orthonormality error, the applied
        commands (interface order)."""
        R = x[0:9]
        return (list(x[9:12]) + list(R) + list(world_velocity(R, x[12:15]))
                + list(x[12:18]) + [orthonormality_error(R)]
                + list(self.applied(u)[0:self.N_COMMANDS]))

    def step(self, t, h, x, u):
        """Advance x over [t, t+h] with u held, in ceil(h/max_substep) RKMK4 substeps."""
        return advance(self._rates, t, h, x, self.applied(u), self.max_substep)

    def substep(self, t, h, x, u):
        """One RKMK4 substep over [t, t+h] (step makes ceil(h/max_substep) of them; the
        compiled FMU calls this one, traced, in a loop)."""
        return substep(self._rates, h, x, self.applied(u))
