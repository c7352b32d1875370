"""Controller model core: eqs. (21)-(25) of the paper.  No FMI here.

Output error y = o_A - p, where p is the exosystem's target point with derivatives
p1..p4 (the paper's gamma_V, gamma_V', gamma_V'', gamma_V''').  With the nominal
mass M0 the law predicts

    y''  = R e3 f / M0 - g e3 - p2                                          (18)
    y''' = R (Omega x e3 f + e3 f') / M0 - p3                               (19)
    y''''= R (Omega x (Omega x e3) f + 2 Omega x e3 f' + e3 f'' - e3 x Omega' f) / M0 - p4   (20)

and chooses (f'', Omega'_1, Omega'_2) so that (24) holds:

    y'''' = v := -a4 y''' - a3 y'' - a2 y' - a1 y - a0 int(y) dt.

Writing w = R^T M0 (v + p4) - Omega x (Omega x e3) f - 2 Omega x e3 f' (body frame), (20) reads
e3 f'' - e3 x Omega' f = w, i.e.  Omega'_2 f = w1, -Omega'_1 f = w2, f'' = w3, so

    Omega'_1 = -w2 / f,   Omega'_2 = w1 / f,   f'' = w3.                  (21)-(23)

The yaw torque is tau_3 = -k_Omega Omega_3 (25); tau_1, tau_2 then follow from the nominal
Euler equation I0 Omega' = I0 Omega x Omega + tau, whose third row gives Omega'_3.

Controller state x (5): f, f', int(y) dt (3).  The law divides by f: |f| < f_min is an error.

anti_windup = 1 (conditional integration with the nominal limits thrust_min, thrust_max,
torque_max; docs/actuators.md): f is held in [thrust_min, thrust_max] (f' stops and decays
while it points out: actuators.clamped_chain), and int(y) stops while a command at its limit
would be pushed further out by it (actuators.pushes_out).
"""
from .. import actuators, geometry, integrators
from ..contract import ModelError, Params
from ..geometry import STAGE_HALVINGS, guard, select, stage_overshoot
from ..integrators import substeps
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


def repeated_pole_coefficients(p):
    """(a0, a1, a2, a3, a4) with s^5 + a4 s^4 + ... + a0 = (s + p)^5."""
    return integrators.repeated_pole_coefficients(p, 5)


def routh_first_column(a):
    """(first column of the Routh array of s^5 + a4 s^4 + ... + a0 (6 entries), how many of
    them were formed): the array stops at the first row whose leading entry is <= 0.
    Traceable (fltrack.build.compiled): the float path stops there, a traced one forms every
    row and counts through geometry.select."""
    coeffs = [1.0, a[4], a[3], a[2], a[1], a[0]]
    rows = [coeffs[0::2], coeffs[1::2]]
    width = len(rows[0])
    rows = [r + [0.0] * (width - len(r)) for r in rows]
    count, alive = 2, True
    for _ in range(len(coeffs) - 2):
        top, bot = rows[-2], rows[-1]
        stop = bot[0] <= 0.0
        if stop is True:  # floats: stop here (traced: stop is a symbol)
            break
        ok = select(stop, False, True)
        alive = select(alive, ok, False)
        count = count + select(alive, 1, 0)
        new = [(bot[0] * top[k + 1] - top[0] * bot[k + 1]) / bot[0] for k in range(width - 1)] + [0.0]
        rows.append(new)
    return [r[0] for r in rows[: len(coeffs)]], count


HURWITZ_TEXT = ("s^5 + %g s^4 + %g s^3 + %g s^2 + %g s + %g is not Hurwitz (Routh first column "
                "%s must be all > 0)")


def hurwitz_problem(a):
    """None if s^5 + a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0 is Hurwitz (Routh array), else why not."""
    column, count = routh_first_column(a)
    first = column[:count]
    if len(first) < 6 or any(c <= 0.0 for c in first):
        col = ", ".join("%.6g" % c for c in first)
        return HURWITZ_TEXT % (a[4], a[3], a[2], a[1], a[0], col)
    return None


def _hurwitz_traced(a):
    column, count = routh_first_column(a)
    return [count, *column, a[4], a[3], a[2], a[1], a[0]]


# fltrack.build.compiled: the C check of this problem and the quantities it tests
hurwitz_problem.kind = "hurwitz"
hurwitz_problem.text = HURWITZ_TEXT
hurwitz_problem.traced = _hurwitz_traced

#: the run-time errors of the law (printf formats: the compiled FMU logs the same text)
THRUST_NOT_FINITE = "thrust state is not finite at t = %.6g s (the loop diverged)"
THRUST_BELOW = ("thrust |f| = %.6g N fell below f_min = %g N at t = %.6g s: "
                "the feedback linearization is singular at f = 0")
THRUST_CROSSED = ("thrust f crossed zero (from %.6g N to %.6g N) in the step from t = %.6g s: "
                  "the feedback linearization is singular at f = 0")
THRUST_OVERSHOOT = ("an RK4 stage of the thrust crossed zero (f from %.6g N to %.6g N) in the "
                    f"step from t = %.6g s, still after halving the substep {STAGE_HALVINGS} "
                    "times: f is too close to 0 for this step (the feedback linearization is "
                    "singular at f = 0); a smaller step or a slower pole")


class ControllerCore:
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        # the checks, all through Params (fltrack.build.compiled records them for the C FMU)
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n != "anti_windup"])
        p.positive("M0", "nominal mass", "kg")
        p.inertia("I0", "nominal inertia tensor")
        self.a = p.choose("use_coefficients", lambda: self._given_coefficients(p),
                          lambda: repeated_pole_coefficients(
                              p.positive("pole", "the repeated pole", "1/s", " (stable)")))
        p.positive("k_Omega", "yaw damping", "N m s/rad", " to keep the zero dynamics bounded")
        f_min = p.positive("f_min", "the thrust threshold", "N")
        p.abs_at_least("f0", f_min, "f_min", "initial thrust", "N",
                       ": the law is singular at f = 0")
        p.positive("max_substep", "the substep", "s")
        actuators.check_anti_windup(p)
        actuators.check_limits(p)
        p.check("thrust_min", geometry.all_([p["anti_windup"] == 1,
                                             geometry.not_(p["thrust_min"] >= p["f_min"])]),
                "with anti-windup the law holds f in [thrust_min, thrust_max] and is singular "
                "at f = 0: thrust_min must be >= f_min, got ", True)
        self._setup(p)

    @staticmethod
    def _given_coefficients(p):
        a = tuple(p.number(p[f"a{k}"]) for k in range(5))
        p.require("a0..a4", hurwitz_problem, a)
        return a

    def _setup(self, p):
        """The core's constants from the (checked) parameters p (a contract.Params; the
        gains self.a were chosen in __init__).  Traced by fltrack.build.compiled with
        symbols for the parameters: no value branches."""
        self.M0 = p["M0"]
        self.I0 = p.sym("I0")
        self.g = p["g"]
        self.k_Omega = p["k_Omega"]
        self.f_min = p["f_min"]
        self.x0 = [p["f0"], p["f0_rate"]] + list(p.vec("yI0"))
        self.max_substep = p["max_substep"]
        # a condition (a Python bool for floats: the float path skips the rule when off)
        self.aw = p["anti_windup"] == 1
        self.lim = actuators.read_limits(p)

    def initial_state(self):
        return list(self.x0)

    def check_thrust(self, f, t):
        """The law divides by f: |f| >= f_min, else a ModelError (THRUST_BELOW, or
        THRUST_NOT_FINITE for a nan).  A separate check (generated as one, geometry.guard;
        the float path calls it only when the plain test does not pass: it is per stage)."""
        ok = abs(f) >= self.f_min
        if ok is not True and guard("abs_floor", (f, self.f_min, t), THRUST_NOT_FINITE,
                                    THRUST_BELOW):
            if f != f:
                raise ModelError(THRUST_NOT_FINITE % t)
            raise ModelError(THRUST_BELOW % (abs(f), self.f_min, t))

    def linearizing(self, t, x, u):
        """(f'', Omega'_1, Omega'_2, y) of (21)-(24) for controller state x and inputs u."""
        f, fd, i1, i2, i3 = x
        self.check_thrust(f, t)
        (o1, o2, o3, r0, r1, r2, r3, r4, r5, r6, r7, r8, v1, v2, v3, w1, w2, w3,
         p01, p02, p03, p11, p12, p13, p21, p22, p23, p31, p32, p33, p41, p42, p43) = u
        a0, a1, a2, a3, a4 = self.a
        M0 = self.M0
        fm = f / M0
        fdm = fd / M0
        # y, y'
        y1, y2, y3 = o1 - p01, o2 - p02, o3 - p03
        yd1, yd2, yd3 = v1 - p11, v2 - p12, v3 - p13
        # y'' = R e3 f/M0 - g e3 - p2    (R e3 is the third column of R)
        ydd1 = r2 * fm - p21
        ydd2 = r5 * fm - p22
        ydd3 = r8 * fm - self.g - p23
        # y''' = R (Omega x e3 f + e3 f')/M0 - p3, Omega x e3 = (w2, -w1, 0)
        ydddb1 = w2 * fm
        ydddb2 = -w1 * fm
        yddd1 = r0 * ydddb1 + r1 * ydddb2 + r2 * fdm - p31
        yddd2 = r3 * ydddb1 + r4 * ydddb2 + r5 * fdm - p32
        yddd3 = r6 * ydddb1 + r7 * ydddb2 + r8 * fdm - p33
        # (24): desired y''''
        q1 = M0 * (-a4 * yddd1 - a3 * ydd1 - a2 * yd1 - a1 * y1 - a0 * i1 + p41)
        q2 = M0 * (-a4 * yddd2 - a3 * ydd2 - a2 * yd2 - a1 * y2 - a0 * i2 + p42)
        q3 = M0 * (-a4 * yddd3 - a3 * ydd3 - a2 * yd3 - a1 * y3 - a0 * i3 + p43)
        # w = R^T q - Omega x (Omega x e3) f - 2 Omega x e3 f',
        # Omega x (Omega x e3) = (w1 w3, w2 w3, -(w1^2 + w2^2))
        b1 = r0 * q1 + r3 * q2 + r6 * q3 - f * w1 * w3 - 2.0 * fd * w2
        b2 = r1 * q1 + r4 * q2 + r7 * q3 - f * w2 * w3 + 2.0 * fd * w1
        b3 = r2 * q1 + r5 * q2 + r8 * q3 + f * (w1 * w1 + w2 * w2)
        # (21)-(23)
        return b3, -b2 / f, b1 / f, (y1, y2, y3)

    def law(self, t, x, u):
        """(f'', tau_1, tau_2, tau_3, y) for controller state x and inputs u."""
        fdd, wd1, wd2, y = self.linearizing(t, x, u)
        return (fdd, *self.torques(wd1, wd2, u), y)

    def torques(self, wd1, wd2, u):
        """(tau_1, tau_2, tau_3) for the angular accelerations Omega'_1, Omega'_2 of (21)-(22):
        (25) and the nominal Euler equation."""
        w1, w2, w3 = u[15], u[16], u[17]
        # (25) and the nominal Euler equation I0 Omega' = I0 Omega x Omega + tau
        I = self.I0
        h1 = I[0] * w1 + I[1] * w2 + I[2] * w3
        h2 = I[3] * w1 + I[4] * w2 + I[5] * w3
        h3 = I[6] * w1 + I[7] * w2 + I[8] * w3
        c1 = h2 * w3 - h3 * w2
        c2 = h3 * w1 - h1 * w3
        c3 = h1 * w2 - h2 * w1
        tau3 = -self.k_Omega * w3
        wd3 = (c3 + tau3 - I[6] * wd1 - I[7] * wd2) / I[8]
        tau1 = I[0] * wd1 + I[1] * wd2 + I[2] * wd3 - c1
        tau2 = I[3] * wd1 + I[4] * wd2 + I[5] * wd3 - c2
        return tau1, tau2, tau3

    def anti_windup_rates(self, t, x, u):
        """dx/dt with conditional integration (anti_windup = 1, docs/actuators.md): the
        thrust chain held in [thrust_min, thrust_max] (actuators.clamped_chain, f' decaying
        at the rate a4 while it points out), int(y) frozen while the thrust or a torque
        command is at its nominal limit and the integrator's own contribution to it points
        further out (actuators.pushes_out)."""
        lo, hi, tmax = self.lim
        # the law sees the thrust the actuator can give: an RK4 stage may pass a limit
        # (the substep's end is projected back, actuators.project_chain), and thrust_min >=
        # f_min keeps the law away from its singularity f = 0
        # (select: traced, both branches run and the floor guard of this one must then see
        # the plain branch's f when anti_windup is 0)
        f, fd = select(self.aw, actuators.saturate(x[0], lo, hi), x[0]), x[1]
        fdd, wd1, wd2, y = self.linearizing(t, (f, fd, x[2], x[3], x[4]), u)
        a0, a4 = self.a[0], self.a[4]
        df, dfd = actuators.clamped_chain(x[0], fd, fdd, lo, hi, a4)
        tau = self.torques(wd1, wd2, u)
        # what d int(y)/dt = y does to the commands: q changes by -M0 a0 y, b = R^T q, and
        # through (21)-(23) f'' by b3, Omega'_1 by -b2/f, Omega'_2 by b1/f; tau_1, tau_2 by the
        # linear part of the Euler equation (tau_3 = -k_Omega Omega_3 does not depend on it)
        r = u[3:12]
        s = -self.M0 * a0
        q1, q2, q3 = s * y[0], s * y[1], s * y[2]
        b1 = r[0] * q1 + r[3] * q2 + r[6] * q3
        b2 = r[1] * q1 + r[4] * q2 + r[7] * q3
        b3 = r[2] * q1 + r[5] * q2 + r[8] * q3
        dw1, dw2 = -b2 / f, b1 / f
        I = self.I0
        dw3 = -(I[6] * dw1 + I[7] * dw2) / I[8]
        dtau1 = I[0] * dw1 + I[1] * dw2 + I[2] * dw3
        dtau2 = I[3] * dw1 + I[4] * dw2 + I[5] * dw3
        freeze = geometry.any_([actuators.pushes_out(f, b3, lo, hi),
                                actuators.pushes_out(tau[0], dtau1, -tmax[0], tmax[0]),
                                actuators.pushes_out(tau[1], dtau2, -tmax[1], tmax[1])])
        return [df, dfd, select(freeze, 0.0, y[0]), select(freeze, 0.0, y[1]),
                select(freeze, 0.0, y[2])]

    def derivatives(self, t, x, u):
        if self.aw is True:
            return self.anti_windup_rates(t, x, u)
        fdd, _, _, y = self.linearizing(t, x, u)
        plain = [x[1], fdd, y[0], y[1], y[2]]
        if self.aw is False:
            return plain
        return [select(self.aw, a, b) for a, b in zip(self.anti_windup_rates(t, x, u), plain)]

    def outputs(self, t, x, u):
        """thrust, torque_body (3), thrust_rate, y (3), yI (3) (interface order)."""
        _, tau1, tau2, tau3, y = self.law(t, x, u)
        return [x[0], tau1, tau2, tau3, x[1], y[0], y[1], y[2], x[2], x[3], x[4]]

    def step(self, t, h, x, u):
        """Advance (f, f', int y) over [t, t+h] with the measured inputs u held: classical RK4
        in ceil(h/max_substep) substeps, written out because y (hence d int(y)/dt) is constant
        while the inputs are held.  The law is singular at f = 0: a substep whose end has
        the other sign passed through it (THRUST_CROSSED); one where only an intermediate
        stage did (geometry.stage_overshoot) is retried in halves, at most STAGE_HALVINGS
        times (THRUST_OVERSHOOT).  The compiled FMU's C layer does the same around the
        traced :meth:`substep`."""
        n = substeps(h, self.max_substep)
        dt = h / n
        xk = x
        for k in range(n):
            xk = self._substep_halving(t, x[0], t + k * dt, dt, xk, u, 0)
        return xk

    def _substep_halving(self, t0, f0, s, dt, x, u, depth):
        """One RK4 substep from s over dt, halved on a stage overshoot (see step; t0, f0:
        the step's start and its thrust, which the messages name)."""
        x1, (f2, f3, f4) = self._rk4(s, dt, x, u)
        sign = x[0] > 0.0
        f = x1[0]
        if ((f > 0.0) != sign or (f2 > 0.0) != sign or (f3 > 0.0) != sign
                or (f4 > 0.0) != sign):   # step is not traced: plain tests
            if not stage_overshoot(x[0], f, f2, f3, f4):
                raise ModelError(THRUST_CROSSED % (f0, f, t0))
            if depth == STAGE_HALVINGS:
                raise ModelError(THRUST_OVERSHOOT % (f0, f, t0))
            half = 0.5 * dt
            xm = self._substep_halving(t0, f0, s, half, x, u, depth + 1)
            return self._substep_halving(t0, f0, s + half, half, xm, u, depth + 1)
        return x1

    def substep(self, t, h, x, u):
        """One RK4 substep over [t, t+h] (step makes ceil(h/max_substep) of them; the
        compiled FMU calls this one, traced, in a loop, halving it as step does on a stage
        overshoot: its sign check names the step's start, which the C layer keeps)."""
        x1, stages = self._rk4(t, h, x, u)
        if guard("same_sign", (x[0], x1[0], *stages), THRUST_CROSSED, THRUST_OVERSHOOT):
            raise ModelError((THRUST_OVERSHOOT if stage_overshoot(x[0], x1[0], *stages)
                              else THRUST_CROSSED) % (x[0], x1[0], t))
        return x1

    def _rk4(self, s, dt, x, u):
        """One classical RK4 substep from s: (the new state, the thrust of stages 2-4); with
        anti-windup, of :meth:`anti_windup_rates` (traced: both, chosen per component)."""
        if self.aw is True:
            return self._rk4_anti_windup(s, dt, x, u)
        plain, stages = self._rk4_plain(s, dt, x, u)
        if self.aw is False:
            return plain, stages
        aw, aw_stages = self._rk4_anti_windup(s, dt, x, u)
        return ([select(self.aw, a, b) for a, b in zip(aw, plain)],
                tuple(select(self.aw, a, b) for a, b in zip(aw_stages, stages)))

    def _rk4_anti_windup(self, s, dt, x, u):
        """One classical RK4 substep of anti_windup_rates (int(y)'s rate is no longer
        constant over the substep: it is frozen or not at each stage)."""
        half = 0.5 * dt
        rates = self.anti_windup_rates
        k1 = rates(s, x, u)
        x2 = [a + half * k for a, k in zip(x, k1)]
        k2 = rates(s + half, x2, u)
        x3 = [a + half * k for a, k in zip(x, k2)]
        k3 = rates(s + half, x3, u)
        x4 = [a + dt * k for a, k in zip(x, k3)]
        k4 = rates(s + dt, x4, u)
        sixth = dt / 6.0
        x1 = [a + sixth * (p + 2.0 * (q + r) + w) for a, p, q, r, w in zip(x, k1, k2, k3, k4)]
        lo, hi, _ = self.lim
        x1[0], x1[1] = actuators.project_chain(x1[0], x1[1], lo, hi)
        sat = actuators.saturate
        return x1, (sat(x2[0], lo, hi), sat(x3[0], lo, hi), sat(x4[0], lo, hi))

    def _rk4_plain(self, s, dt, x, u):
        """One classical RK4 substep of (f, f', int y) without anti-windup."""
        half = 0.5 * dt
        lin = self.linearizing
        f, fd, i1, i2, i3 = x
        a1, _, _, y = lin(s, (f, fd, i1, i2, i3), u)
        y1, y2, y3 = y
        j1, j2, j3 = i1 + half * y1, i2 + half * y2, i3 + half * y3
        f2, fd2 = f + half * fd, fd + half * a1
        a2 = lin(s + half, (f2, fd2, j1, j2, j3), u)[0]
        f3, fd3 = f + half * fd2, fd + half * a2
        a3 = lin(s + half, (f3, fd3, j1, j2, j3), u)[0]
        f4, fd4 = f + dt * fd3, fd + dt * a3
        a4 = lin(s + dt, (f4, fd4, i1 + dt * y1, i2 + dt * y2, i3 + dt * y3), u)[0]
        sixth = dt / 6.0
        f, fd = (f + sixth * (fd + 2.0 * (fd2 + fd3) + fd4),
                 fd + sixth * (a1 + 2.0 * (a2 + a3) + a4))
        i1, i2, i3 = i1 + dt * y1, i2 + dt * y2, i3 + dt * y3
        return [f, fd, i1, i2, i3], (f2, f3, f4)

    def output_derivatives(self, t, x, u):
        """Nominal-model y, y', y'', y''' (each a 3-tuple), for tests and diagnostics."""
        f, fd = x[0], x[1]
        o, R, v, W = u[0:3], u[3:12], u[12:15], u[15:18]
        p = [u[18 + 3 * k: 21 + 3 * k] for k in range(5)]
        Re3 = (R[2], R[5], R[8])
        y = tuple(o[i] - p[0][i] for i in range(3))
        yd = tuple(v[i] - p[1][i] for i in range(3))
        ydd = tuple(Re3[i] * f / self.M0 - (self.g if i == 2 else 0.0) - p[2][i] for i in range(3))
        b = (W[1] * f / self.M0, -W[0] * f / self.M0, fd / self.M0)
        yddd = tuple(R[3 * i] * b[0] + R[3 * i + 1] * b[1] + R[3 * i + 2] * b[2] - p[3][i]
                     for i in range(3))
        return y, yd, ydd, yddd
