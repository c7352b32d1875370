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
"""
from ..contract import ModelError, ParameterError, Params, require_finite
from ..integrators import substeps
from .interface import INTERFACE

N_STATES = INTERFACE.n_states


def repeated_pole_coefficients(p):
    """(a0, a1, a2, a3, a4) with s^5 + a4 s^4 + ... + a0 = (s + p)^5."""
    return (p ** 5, 5 * p ** 4, 10 * p ** 3, 10 * p ** 2, 5 * p)


def hurwitz_problem(a):
    """None if s^5 + a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0 is Hurwitz (Routh array), else why not."""
    coeffs = [1.0, a[4], a[3], a[2], a[1], a[0]]
    rows = [coeffs[0::2], coeffs[1::2]]
    width = len(rows[0])
    rows = [r + [0.0] * (width - len(r)) for r in rows]
    for _ in range(len(coeffs) - 2):
        top, bot = rows[-2], rows[-1]
        if bot[0] <= 0.0:
            break
        new = [(bot[0] * top[k + 1] - top[0] * bot[k + 1]) / bot[0] for k in range(width - 1)] + [0.0]
        rows.append(new)
    first = [r[0] for r in rows[: len(coeffs)]]
    if len(first) < len(coeffs) or any(c <= 0.0 for c in first):
        col = ", ".join(f"{c:.6g}" for c in first)
        return (f"s^5 + {a[4]:g} s^4 + {a[3]:g} s^3 + {a[2]:g} s^2 + {a[1]:g} s + {a[0]:g} is not "
                f"Hurwitz (Routh first column {col} must be all > 0)")
    return None


class ControllerCore:
    interface = INTERFACE
    n_states = N_STATES

    def __init__(self, params):
        p = Params(params)
        require_finite(p, INTERFACE.parameters)
        self.M0 = p.positive("M0", "nominal mass", "kg")
        self.I0 = p.inertia("I0", "nominal inertia tensor")
        self.g = p["g"]
        if p["use_coefficients"]:
            self.a = tuple(float(p[f"a{k}"]) for k in range(5))
            why = hurwitz_problem(self.a)
            if why:
                raise ParameterError("a0..a4", why)
        else:
            self.a = repeated_pole_coefficients(p.positive("pole", "the repeated pole", "1/s",
                                                           " (stable)"))
        self.k_Omega = p.positive("k_Omega", "yaw damping", "N m s/rad",
                                  " to keep the zero dynamics bounded")
        self.f_min = p.positive("f_min", "the thrust threshold", "N")
        self.x0 = [p["f0"], p["f0_rate"]] + list(p.vec("yI0"))
        if abs(self.x0[0]) < self.f_min:
            raise ParameterError("f0", f"initial thrust |{self.x0[0]!r}| N is below f_min = "
                                 f"{self.f_min!r} N: the law is singular at f = 0")
        self.max_substep = p.positive("max_substep", "the substep", "s")

    def initial_state(self):
        return list(self.x0)

    def linearizing(self, t, x, u):
        """(f'', Omega'_1, Omega'_2, y) of (21)-(24) for controller state x and inputs u."""
        f, fd, i1, i2, i3 = x
        if not abs(f) >= self.f_min:
            if f != f:
                raise ModelError(f"thrust state is not finite at t = {t:.6g} s (the loop diverged)")
            raise ModelError(
                f"thrust |f| = {abs(f):.6g} N fell below f_min = {self.f_min:g} N at t = {t:.6g} s: "
                "the feedback linearization is singular at f = 0")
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
        return fdd, tau1, tau2, tau3, y

    def derivatives(self, t, x, u):
        fdd, _, _, y = self.linearizing(t, x, u)
        return [x[1], fdd, y[0], y[1], y[2]]

    def outputs(self, t, x, u):
        """thrust, torque_body (3), thrust_rate, y (3), yI (3) (interface order)."""
        _, tau1, tau2, tau3, y = self.law(t, x, u)
        return [x[0], tau1, tau2, tau3, x[1], y[0], y[1], y[2], x[2], x[3], x[4]]

    def step(self, t, h, x, u):
        """Advance (f, f', int y) over [t, t+h] with the measured inputs u held: classical RK4
        in ceil(h/max_substep) substeps, written out because y (hence d int(y)/dt) is constant
        while the inputs are held."""
        n = substeps(h, self.max_substep)
        dt = h / n
        half = 0.5 * dt
        lin = self.linearizing
        f, fd, i1, i2, i3 = x
        sign = f > 0.0
        for k in range(n):
            s = t + k * dt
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
            # the law is singular at f = 0: a sign change in a step passed through it
            if (f > 0.0) != sign or (f2 > 0.0) != sign or (f3 > 0.0) != sign or (f4 > 0.0) != sign:
                raise ModelError(f"thrust f crossed zero (from {x[0]:.6g} N to {f:.6g} N) in the "
                                 f"step from t = {t:.6g} s: the feedback linearization is singular "
                                 "at f = 0")
        return [f, fd, i1, i2, i3]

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
