"""Rigid-body controller core: relative degree two, docs/vehicles.md "Fully actuated rigid
body".  No FMI here.

Output error y = o_A - p, p the exosystem's target point with derivatives p1, p2.  The
nominal model (mass M0, buoyancy B0, drag d0; the plant: plant/rigidbody/core.py) gives

    y'' = R (F - d0 o V) / M0 + (B0 / M0 - g) e3 - p2                          (18)

so the force enters y'' directly through the decoupling matrix R / M0, invertible for every
attitude (det = 1 / M0^3): relative degree (2, 2, 2), no dynamic extension and no
singularity.  Solving y'' = v for F,

    F = R^T (M0 (p2 + v) + (M0 g - B0) e3) + d0 o V,    V = R^T do/dt,
    v = -a2 y' - a1 y - a0 int(y) dt,   s^3 + a2 s^2 + a1 s + a0 = (s + p)^3,

gives yI''' + a2 yI'' + a1 yI' + a0 yI = 0 for yI = int(y) dt (with a constant unknown force
Delta_chi: = Delta_chi, so y -> 0 and yI -> Delta_chi / a0).

The attitude does not appear in y: its dynamics are the zero dynamics.  The torque holds it
at a constant R_d with the geometric PD law on SO(3)

    tau = -k_R e_R - k_Omega Omega,   e_R = vee(R_d^T R - R^T R_d) / 2,

whose Lyapunov function k_R Psi + Omega . I Omega / 2, Psi = tr(I - R_d^T R) / 2, decreases as
-k_Omega |Omega|^2 for the true inertia I whatever it is (the law uses no inertia): almost
global asymptotic stability of R = R_d (docs/vehicles.md).

Controller state x (3): int(y) dt.  While the inputs are held y is constant, so the step
int(y) += h y is exact.

anti_windup = 1 (conditional integration with the nominal limits force_max, docs/actuators.md):
int(y) stops while a force component at its limit would be pushed further out by it
(actuators.pushes_out).  The attitude law has no integrator: nothing winds up there.
"""
from .. import actuators, integrators
from ..contract import Params
from ..geometry import (all_, any_, branch, mat_mul, not_, orthonormality_error, orthonormalize,
                        select, transpose, vee)
from .interface import INTERFACE

N_STATES = INTERFACE.n_states

#: tolerance on max |R_d^T R_d - I|; within it R_d is re-projected
RD_TOLERANCE = 1e-6


def repeated_pole_coefficients(p):
    """(a0, a1, a2) with s^3 + a2 s^2 + a1 s + a0 = (s + p)^3."""
    return integrators.repeated_pole_coefficients(p, 3)


class RigidBodyControllerCore:
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "anti_windup"])
        p.positive("M0", "nominal mass", "kg")
        p.check("buoyancy0", not_(p["buoyancy0"] >= 0.0), "nominal buoyancy must be >= 0 N, got ",
                show=True)
        for i in (1, 2, 3):
            name = f"drag0_body[{i}]"
            p.check(name, not_(p[name] >= 0.0), "nominal drag coefficient must be >= 0 kg/s, got ",
                    show=True)
        p.positive("pole", "the repeated pole", "1/s", " (stable)")
        p.positive("k_R", "attitude stiffness", "N m", " to hold the attitude (zero dynamics)")
        p.positive("k_Omega", "attitude damping", "N m s/rad",
                   " to keep the zero dynamics bounded")
        p.rotation("Rd", "desired attitude", RD_TOLERANCE)
        actuators.check_anti_windup(p)
        for i in (1, 2, 3):
            p.check(f"force_max[{i}]", not_(p[f"force_max[{i}]"] > 0.0),
                    "force limit must be > 0 N, got ", True)
        self._setup(p)

    def _setup(self, p):
        self.M0 = p["M0"]
        #: the nominal net upward force of weight and buoyancy the law cancels, M0 g - B0
        self.weight0 = p["M0"] * p["g"] - p["buoyancy0"]
        self.d0 = p.vec("drag0_body")
        self.a = repeated_pole_coefficients(p["pole"])
        self.k_R = p["k_R"]
        self.k_Omega = p["k_Omega"]
        Rd = p.mat("Rd")
        self.Rd = branch(orthonormality_error(Rd) > 0.0, orthonormalize, tuple, Rd)
        self.x0 = list(p.vec("yI0"))
        self.aw = p["anti_windup"] == 1
        self.fmax = p.vec("force_max")

    def initial_state(self):
        return list(self.x0)

    # ----------------------------------------------------------------- the law
    def output_error(self, u):
        """y = o_A - p (3-tuple)."""
        return (u[0] - u[18], u[1] - u[19], u[2] - u[20])

    def force(self, x, u):
        """F = R^T (M0 (p2 + v) + (M0 g - B0) e3) + d0 o V, v = -a2 y' - a1 y - a0 int(y)."""
        (o1, o2, o3, r0, r1, r2, r3, r4, r5, r6, r7, r8, v1, v2, v3, _, _, _,
         p01, p02, p03, p11, p12, p13, p21, p22, p23) = u
        i1, i2, i3 = x
        a0, a1, a2 = self.a
        M0 = self.M0
        q1 = M0 * (p21 - a2 * (v1 - p11) - a1 * (o1 - p01) - a0 * i1)
        q2 = M0 * (p22 - a2 * (v2 - p12) - a1 * (o2 - p02) - a0 * i2)
        q3 = M0 * (p23 - a2 * (v3 - p13) - a1 * (o3 - p03) - a0 * i3) + self.weight0
        # R^T q, and the drag d0 o V with V = R^T v_world
        d1, d2, d3 = self.d0
        return (r0 * q1 + r3 * q2 + r6 * q3 + d1 * (r0 * v1 + r3 * v2 + r6 * v3),
                r1 * q1 + r4 * q2 + r7 * q3 + d2 * (r1 * v1 + r4 * v2 + r7 * v3),
                r2 * q1 + r5 * q2 + r8 * q3 + d3 * (r2 * v1 + r5 * v2 + r8 * v3))

    def attitude_error(self, R):
        """(e_R, Psi): e_R = vee(E - E^T) / 2 and Psi = (3 - tr E) / 2 for E = R_d^T R."""
        E = mat_mul(transpose(self.Rd), R)
        return vee(E), 0.5 * (3.0 - E[0] - E[4] - E[8])

    def torque(self, u):
        """tau = -k_R e_R - k_Omega Omega, and (e_R, Psi)."""
        eR, psi = self.attitude_error(u[3:12])
        kR, kW = self.k_R, self.k_Omega
        return ((-kR * eR[0] - kW * u[15], -kR * eR[1] - kW * u[16], -kR * eR[2] - kW * u[17]),
                eR, psi)

    def holding(self, x, u):
        """True while anti-windup holds the integral (conditional integration, docs/
        actuators.md): some force component is at its nominal limit and the integral's own
        contribution to it, d F / dt = R^T (-M0 a0 y), points further out.  False (a Python
        bool, nothing computed) without anti-windup on floats; a condition while traced."""
        if self.aw is False:
            return False
        F = self.force(x, u)
        y = self.output_error(u)
        c = -self.M0 * self.a[0]
        r = u[3:12]
        dF = (c * (r[0] * y[0] + r[3] * y[1] + r[6] * y[2]),
              c * (r[1] * y[0] + r[4] * y[1] + r[7] * y[2]),
              c * (r[2] * y[0] + r[5] * y[1] + r[8] * y[2]))
        return all_([self.aw, any_([actuators.pushes_out(f, d, -m, m)
                                    for f, d, m in zip(F, dF, self.fmax)])])

    # ----------------------------------------------------------------- ModelCore
    def derivatives(self, t, x, u):
        hold = self.holding(x, u)
        if hold is True:
            return [0.0, 0.0, 0.0]
        y = list(self.output_error(u))
        return y if hold is False else [select(hold, 0.0, v) for v in y]

    def outputs(self, t, x, u):
        """force_body (3), torque_body (3), y (3), yI (3), attitude_error (3), attitude_psi."""
        tau, eR, psi = self.torque(u)
        return (list(self.force(x, u)) + list(tau) + list(self.output_error(u)) + list(x[0:3])
                + list(eR) + [psi])

    def step(self, t, h, x, u):
        """int(y) over [t, t+h] with u held: y is constant, the step is exact (with
        anti-windup: held over the step if the rule holds it at the step's start)."""
        return self.substep(t, h, x, u)

    def substep(self, t, h, x, u):
        """The step (one substep over the whole of [t, t+h]: the interface has no
        max_substep, and the compiled FMU calls this one, traced, once per step)."""
        hold = self.holding(x, u)
        if hold is True:
            return list(x[0:3])
        y = self.output_error(u)
        x1 = [x[0] + h * y[0], x[1] + h * y[1], x[2] + h * y[2]]
        return x1 if hold is False else [select(hold, a, b) for a, b in zip(x[0:3], x1)]
