"""Plant model core: the rigid body of the paper, eqs. (2)-(5).  No FMI here.

State x (18): R (9, row-major, body-to-world), o (3, world), V (3, body), Omega (3, body).
Inputs u (10): thrust f, torque tau (3, body), Delta_chi (3, world), Delta_T (3, body).

    dR/dt     = R Omega^                                              (2)
    do/dt     = R V                                                   (3)
    dV/dt     = -Omega x V + (0, 0, f/M) - g R^T e3 + R^T Delta_chi     (4)
    dOmega/dt = I^-1 (I Omega x Omega + tau) + Delta_T                (5)

(4) is the paper's V' = -Omega^ V + chi_u + chi_c + R^T Delta_chi with chi_u = f e3 / M and
chi_c = -g R^T e3; (5) is I Omega' = I Omega x Omega + tau + I Delta_T, i.e. the paper's
T_u = I^-1 tau written for a general (not necessarily diagonal) inertia tensor.

With ``limits`` the actuators saturate (fltrack/actuators.py, docs/actuators.md): f and tau
above are the applied values, f clipped to [thrust_min, thrust_max] and each tau_i to
+-torque_max[i]; without it (the default) they are the commands, unchanged.

The co-simulation step integrates with the 4th-order Runge-Kutta-Munthe-Kaas method
(RKMK4): R advances only through R exp(theta^), so it stays on SO(3) up to rounding.
"""
import math

from .. import actuators
from ..contract import ModelError, Params
from ..geometry import (branch, dexpinv, inverse3, mul_exp,
                        orthonormality_error, orthonormalize)
from .interface import INTERFACE

#: tolerance on max |R0^T R0 - I| for the initial attitude; within it R0 is re-projected
R0_TOLERANCE = 1e-6

N_STATES = INTERFACE.n_states


class PlantCore:
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        # the checks, all through Params (fltrack.build.compiled records them for the C FMU)
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "limits"])
        p.positive("M", "mass", "kg")
        p.inertia("I", "inertia tensor")
        p.rotation("R0", "initial attitude", R0_TOLERANCE)
        p.positive("max_substep", "the substep", "s")
        actuators.check_limits(p)
        self._setup(p)

    def _setup(self, p):
        """The core's constants from the (checked) parameters p (a contract.Params).

        Traced by fltrack.build.compiled with symbols for the parameters, like the
        equations below: no value branches except through geometry.branch/select."""
        self.M = p["M"]
        self.I = p.sym("I")
        self.Iinv = inverse3(self.I)
        self.g = p["g"]
        R0 = p.mat("R0")
        self.R0 = branch(orthonormality_error(R0) > 0.0, orthonormalize, tuple, R0)
        self.o0 = p.vec("o0_world")
        self.V0 = p.vec("V0_body")
        self.W0 = p.vec("Omega0_body")
        self.max_substep = p["max_substep"]
        # a condition (a Python bool for floats: the float path skips the saturation)
        self.limits = p["limits"] != 0
        self.lim = actuators.read_limits(p)

    def applied(self, u):
        """u with the thrust and torques replaced by the applied (saturated) values if
        limits; u itself otherwise."""
        if self.limits is False:
            return u
        f, tau = actuators.applied(self.limits, u[0], u[1:4], self.lim)
        return [f, *tau, *u[4:]]

    def initial_state(self):
        return list(self.R0) + list(self.o0) + list(self.V0) + list(self.W0)

    # ----------------------------------------------------------------- equations
    def _rates(self, R, V, W, u):
        """(do/dt, dV/dt, dOmega/dt) of eqs. (3)-(5)."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        v1, v2, v3 = V
        w1, w2, w3 = W
        f, t1, t2, t3, d1, d2, d3, a1, a2, a3 = u
        # (3) do/dt = R V
        od = (r0 * v1 + r1 * v2 + r2 * v3, r3 * v1 + r4 * v2 + r5 * v3,
              r6 * v1 + r7 * v2 + r8 * v3)
        # (4) dV/dt = -W x V + f/M e3 + R^T (Delta_chi - g e3)
        gz = d3 - self.g
        fm = f / self.M
        Vd = (-(w2 * v3 - w3 * v2) + r0 * d1 + r3 * d2 + r6 * gz,
              -(w3 * v1 - w1 * v3) + r1 * d1 + r4 * d2 + r7 * gz,
              -(w1 * v2 - w2 * v1) + r2 * d1 + r5 * d2 + r8 * gz + fm)
        # (5) dW/dt = I^-1 (I W x W + tau) + Delta_T
        I = self.I
        h1 = I[0] * w1 + I[1] * w2 + I[2] * w3
        h2 = I[3] * w1 + I[4] * w2 + I[5] * w3
        h3 = I[6] * w1 + I[7] * w2 + I[8] * w3
        c1 = h2 * w3 - h3 * w2 + t1
        c2 = h3 * w1 - h1 * w3 + t2
        c3 = h1 * w2 - h2 * w1 + t3
        J = self.Iinv
        Wd = (J[0] * c1 + J[1] * c2 + J[2] * c3 + a1,
              J[3] * c1 + J[4] * c2 + J[5] * c3 + a2,
              J[6] * c1 + J[7] * c2 + J[8] * c3 + a3)
        return od, Vd, Wd

    def derivatives(self, t, x, u):
        """dx/dt for model exchange and the monolithic reference (eqs. 2-5)."""
        R = x[0:9]
        W = x[15:18]
        w1, w2, w3 = W
        # (2) dR/dt = R W^ with W^ = [[0,-w3,w2],[w3,0,-w1],[-w2,w1,0]]
        Rd = []
        for i in (0, 3, 6):
            a, b, c = R[i], R[i + 1], R[i + 2]
            Rd += (b * w3 - c * w2, c * w1 - a * w3, a * w2 - b * w1)
        od, Vd, Wd = self._rates(R, x[12:15], W, self.applied(u))
        return Rd + list(od) + list(Vd) + list(Wd)

    def outputs(self, t, x, u):
        """o_world, R, v_world, V_body, Omega_body, orthonormality error, thrust_applied,
        torque_applied_body (interface order)."""
        R = x[0:9]
        v1, v2, v3 = x[12], x[13], x[14]
        vw = [R[0] * v1 + R[1] * v2 + R[2] * v3, R[3] * v1 + R[4] * v2 + R[5] * v3,
              R[6] * v1 + R[7] * v2 + R[8] * v3]
        return (list(x[9:12]) + list(R) + vw + list(x[12:18]) + [orthonormality_error(R)]
                + list(self.applied(u)[0:4]))

    # ----------------------------------------------------------------- integration
    def step(self, t, h, x, u):
        """Advance x over [t, t+h] with u held, in ceil(h/max_substep) RKMK4 substeps."""
        n = max(1, int(math.ceil(h / self.max_substep - 1e-9)))
        dt = h / n
        R = tuple(x[0:9])
        o = tuple(x[9:12])
        V = tuple(x[12:15])
        W = tuple(x[15:18])
        u = self.applied(u)
        try:
            for _ in range(n):
                R, o, V, W = self._rkmk4(R, o, V, W, u, dt)
        except (OverflowError, ValueError):
            raise ModelError(f"the vehicle state diverged (overflow) in the step from t = {t:.6g} s "
                             f"with h = {h:g} s") from None
        x = list(R) + list(o) + list(V) + list(W)
        s = sum(x)
        if s - s != 0.0:
            raise ModelError(f"the vehicle state became non-finite in the step from t = {t:.6g} s "
                             f"with h = {h:g} s")
        return x

    def substep(self, t, h, x, u):
        """One RKMK4 substep over [t, t+h] (step makes ceil(h/max_substep) of them; the
        compiled FMU calls this one, traced, in a loop)."""
        R, o, V, W = self._rkmk4(tuple(x[0:9]), tuple(x[9:12]), tuple(x[12:15]),
                                 tuple(x[15:18]), self.applied(u), h)
        return list(R) + list(o) + list(V) + list(W)

    def _rkmk4(self, R, o, V, W, u, h):
        """One RKMK4 step: R(t) = R_n exp(theta(t)^) with
        dtheta/dt = dexp^-1_{-theta}(Omega) = Omega + theta x Omega / 2 + theta x (theta x Omega) / 12.
        """
        rates = self._rates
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
