"""Unicycle controller core: dynamic feedback linearization, relative degree 3.  No FMI here.

The plant (plant/unicycle/core.py) as the law models it, with the nominal M0, J0 and no
friction or disturbance: do/dt = v e1, dtheta/dt = Omega, dv/dt = F / M0,
dOmega/dt = tau / J0, where e1 = R e1 = (cos theta, sin theta), e2 = R e2 =
(-sin theta, cos theta), de1/dt = Omega e2, de2/dt = -Omega e1.  Output error y = o - p,
p the exosystem's target with derivatives p1, p2, p3:

    y'   = v e1 - p1
    y''  = (F / M0) e1 + v Omega e2 - p2

F appears in y'' but tau only in y''' (through Omega'): the decoupling matrix of (F, tau)
at y'' is [e1 / M0, 0], singular.  The dynamic extension makes F a state, F' = u_F, and

    y''' = e1 (F' / M0 - v Omega^2) + e2 (v Omega' + 2 F Omega / M0) - p3

in which (F', Omega') enter through [e1 / M0, v e2] = R diag(1/M0, v): invertible iff
v != 0.  The law chooses them so that

    y''' = w := -a3 y'' - a2 y' - a1 y - a0 int(y) dt,     (s + p)^4 = s^4 + a3 s^3 + ...

i.e. with q = w + p3 (q1 = e1 . q, q2 = e2 . q):

    F'     = M0 (q1 + v Omega^2)
    Omega' = (q2 - 2 F Omega / M0) / v,        tau = J0 Omega'

Controller state x (3): F, int(y) dt (2).  v = e1 . v_world is measured; |v| < v_min is an
error (SPEED_BELOW), never a division by zero.

anti_windup = 1 (conditional integration with the nominal limits force_min, force_max,
torque_max; docs/actuators.md, docs/vehicles.md): the force state F, which is the command,
stops at a limit while F' points out (actuators.pushes_out) and is projected back into the
box after each substep; int(y) stops while F or tau is at its limit and the integrator's own
contribution to it points further out: d int(y)/dt = y changes q by -a0 y, so F' by
-M0 a0 (e1 . y) and tau by -J0 a0 (e2 . y) / v.
"""
from .. import actuators, geometry, integrators
from ..contract import ModelError, Params
from ..geometry import guard, select
from ..integrators import rk4, substeps
from .interface import INTERFACE

N_STATES = INTERFACE.n_states

#: the run-time errors of the law
SPEED_NOT_FINITE = "forward speed is not finite at t = %.6g s (the loop diverged)"
SPEED_BELOW = ("forward speed |v| = %.6g m/s fell below v_min = %g m/s at t = %.6g s: the "
               "dynamic extension's decoupling matrix [[cos theta, -v sin theta], [sin theta, "
               "v cos theta]] is singular at zero forward speed v = 0")


def repeated_pole_coefficients(p):
    """(a0, a1, a2, a3) with s^4 + a3 s^3 + a2 s^2 + a1 s + a0 = (s + p)^4."""
    return integrators.repeated_pole_coefficients(p, 4)


class UnicycleControllerCore:
    """Traceable (fltrack.build.compiled): the checks through Params, the value branches
    through geometry (select, any_), the speed check through geometry.guard."""
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "anti_windup"])
        actuators.check_anti_windup(p)
        actuators.check_limits(p, force="force", torque_size=None)
        self.aw = p["anti_windup"] == 1
        self.lim = actuators.read_limits(p, force="force", torque_size=None)
        self.M0 = p.positive("M0", "nominal mass", "kg")
        self.J0 = p.positive("J0", "nominal yaw inertia", "kg m2")
        self.a = repeated_pole_coefficients(p.positive("pole", "the repeated pole", "1/s",
                                                       " (stable)"))
        self.v_min = p.positive("v_min", "the forward-speed threshold", "m/s",
                                ": the law is singular at v = 0")
        self.max_substep = p.positive("max_substep", "the substep", "s")
        num = p.number  # float (symbols as they are while traced)
        self.x0 = [num(p["F0"]), num(p["yI0[1]"]), num(p["yI0[2]"])]

    def initial_state(self):
        return list(self.x0)

    def speed(self, t, u):
        """The measured forward speed v = e1 . v_world (an error below v_min: a run-time
        check generated as one, geometry.guard; the float path makes the plain test)."""
        v = u[2] * u[6] + u[4] * u[7]
        ok = abs(v) >= self.v_min
        if ok is not True and guard("abs_floor", (v, self.v_min, t), SPEED_NOT_FINITE,
                                    SPEED_BELOW):
            if v != v:
                raise ModelError(SPEED_NOT_FINITE % t)
            raise ModelError(SPEED_BELOW % (abs(v), self.v_min, t))
        return v

    def law(self, t, x, u):
        """(F', tau, Omega', y) for controller state x and inputs u (module docstring)."""
        F, i1, i2 = x
        (o1, o2, c1, s2, s1, c2, vw1, vw2, W,
         p01, p02, p11, p12, p21, p22, p31, p32) = u
        # e1 = (R11, R21), e2 = (R12, R22): the columns of R
        e11, e12, e21, e22 = c1, s1, s2, c2
        v = self.speed(t, u)
        a0, a1, a2, a3 = self.a
        M0 = self.M0
        y1, y2 = o1 - p01, o2 - p02
        yd1, yd2 = vw1 - p11, vw2 - p12
        fm, vW = F / M0, v * W
        ydd1 = fm * e11 + vW * e21 - p21
        ydd2 = fm * e12 + vW * e22 - p22
        q1 = -a3 * ydd1 - a2 * yd1 - a1 * y1 - a0 * i1 + p31
        q2 = -a3 * ydd2 - a2 * yd2 - a1 * y2 - a0 * i2 + p32
        qe1 = e11 * q1 + e12 * q2
        qe2 = e21 * q1 + e22 * q2
        Fd = M0 * (qe1 + vW * W)
        Wd = (qe2 - 2.0 * fm * W) / v
        return Fd, self.J0 * Wd, Wd, (y1, y2)

    def derivatives(self, t, x, u):
        Fd, tau, _, y = self.law(t, x, u)
        plain = [Fd, y[0], y[1]]
        if self.aw is False:
            return plain
        aw = self.anti_windup_rates(t, x, u, Fd, tau, y)
        if self.aw is True:
            return aw
        return [select(self.aw, a, b) for a, b in zip(aw, plain)]  # traced: both, chosen

    def anti_windup_rates(self, t, x, u, Fd, tau, y):
        """dx/dt with conditional integration (module docstring), from the law's F', tau
        and y."""
        lo, hi, (tmax,) = self.lim
        F, a0, v = x[0], self.a[0], self.speed(t, u)
        e11, e12, e21, e22 = u[2], u[4], u[3], u[5]
        dF = -self.M0 * a0 * (e11 * y[0] + e12 * y[1])
        dtau = -self.J0 * a0 * (e21 * y[0] + e22 * y[1]) / v
        freeze = geometry.any_([actuators.pushes_out(F, dF, lo, hi),
                                actuators.pushes_out(tau, dtau, -tmax, tmax)])
        return [select(actuators.pushes_out(F, Fd, lo, hi), 0.0, Fd),
                select(freeze, 0.0, y[0]), select(freeze, 0.0, y[1])]

    def outputs(self, t, x, u):
        """force, torque, force_rate, y (2), yI (2) (interface order)."""
        Fd, tau, _, y = self.law(t, x, u)
        return [x[0], tau, Fd, y[0], y[1], x[1], x[2]]

    def step(self, t, h, x, u):
        """Advance (F, int y) over [t, t+h] with the measured inputs u held: classical RK4 in
        ceil(h/max_substep) substeps (v is an input, held: checked once per evaluation)."""
        n = substeps(h, self.max_substep)
        dt = h / n
        for k in range(n):
            x = self.substep(t + k * dt, dt, x, u)
        return x

    def substep(self, t, h, x, u):
        """One RK4 substep; with anti-windup F is then projected back into [force_min,
        force_max] (a substep may pass a limit by up to h |F'| before the switch sees it)."""
        x = rk4(lambda s, z: self.derivatives(s, z, u), t, list(x), h)
        if self.aw is not False:
            lo, hi, _ = self.lim
            x[0] = select(self.aw, actuators.saturate(x[0], lo, hi), x[0])
        return x

    def output_derivatives(self, t, x, u):
        """Nominal-model y, y', y'' (each a 2-tuple), for tests and diagnostics."""
        F = x[0]
        o, R, vw, W = u[0:2], u[2:6], u[6:8], u[8]
        p = [u[9 + 2 * k: 11 + 2 * k] for k in range(4)]
        e1, e2 = (R[0], R[2]), (R[1], R[3])
        v = e1[0] * vw[0] + e1[1] * vw[1]
        y = tuple(o[i] - p[0][i] for i in range(2))
        yd = tuple(vw[i] - p[1][i] for i in range(2))
        ydd = tuple(F / self.M0 * e1[i] + v * W * e2[i] - p[2][i] for i in range(2))
        return y, yd, ydd
