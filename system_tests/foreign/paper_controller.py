"""The tracking controller of Maithripala & Berg, eqs. (21)-(25), written for the foreign FMUs.

Independent of fltrack: standard library only (pythonfmu bundles nothing else), written from
the paper, Section III.  Output y = o - p with the target p and its derivatives p1..p4.  With
the nominal mass M0 the world-frame acceleration of the vehicle is a = (f/M0) R e3 - g e3, so

    y''   = (f/M0) R e3 - g e3 - p2
    y'''  = R ((f/M0) Omega x e3 + (f'/M0) e3) - p3
    y'''' = R ((f/M0) Omega x (Omega x e3) + 2 (f'/M0) Omega x e3 + (f''/M0) e3
               + (f/M0) Omega' x e3) - p4

and the law (24) asks y'''' = -a4 y''' - a3 y'' - a2 y' - a1 y - a0 int(y) dt =: v with
s^5 + a4 s^4 + ... + a0 = (s + pole)^5.  Solving for the dynamic extension f'' (23) and the
angular accelerations (21): with b = M0 R^T (v + p4) - f Omega x (Omega x e3) - 2 f' Omega x e3,
f'' e3 + f Omega' x e3 = b, and Omega' x e3 = (Omega'_2, -Omega'_1, 0), so f'' = b3,
Omega'_2 = b1/f, Omega'_1 = -b2/f.  The yaw torque is (25) tau_3 = -k_Omega Omega_3, and the
nominal Euler equation I0 Omega' = (I0 Omega) x Omega + tau then gives Omega'_3 (row 3) and
tau_1, tau_2 (rows 1, 2).

State (5): f, f', int(y) dt (3).  The co-simulation step holds the measured inputs: y is then
constant, int(y) advances exactly by h y, and (f, f') is integrated by the 3/8-rule Runge-Kutta
method in substeps of at most SUBSTEP seconds (10 ms, the paper's communication step).  With
the inputs held, (f, f') obey a linear ODE with an affine forcing, on which this method gives
classical RK4's step up to terms of order h^5 in the forcing.
"""

F_MIN = 1e-3      # N: the law divides by f


def binomial_coefficients(pole):
    """(a0, a1, a2, a3, a4) of (s + pole)^5."""
    p = pole
    return (p ** 5, 5.0 * p ** 4, 10.0 * p ** 3, 10.0 * p ** 2, 5.0 * p)


class LawError(ValueError):
    """The law cannot be evaluated (the thrust reached its singularity)."""


class TrackingController:
    SUBSTEP = 0.01

    def __init__(self, p):
        """p: {variable name: value} of the frozen interface's parameters.  Raises
        ValueError naming the parameter at fault."""
        def positive(name, what):
            value = float(p[name])
            if not value > 0.0:
                raise ValueError(f"parameter {name} = {value} must be > 0 ({what})")
            return value
        self.M0 = positive("M0", "nominal mass, kg")
        xx, yy, zz, xy, xz, yz = (float(p[f"I0[{i},{j}]"]) for i, j in
                                  ((1, 1), (2, 2), (3, 3), (1, 2), (1, 3), (2, 3)))
        self.I0 = ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))
        det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz)
        if not (xx > 0.0 and xx * yy - xy * xy > 0.0 and det > 0.0):
            raise ValueError(f"parameter I0 = {self.I0} is not positive definite "
                             "(nominal inertia tensor, kg.m2)")
        self.g = float(p["g"])
        self.a = binomial_coefficients(positive("pole", "the repeated pole of (24), 1/s"))
        self.k_Omega = positive("k_Omega", "yaw damping of (25), N.m.s/rad")
        f0 = float(p["f0"])
        if not abs(f0) >= F_MIN:
            raise ValueError(f"parameter f0 = {f0} N: |f0| must be >= {F_MIN} N (the law "
                             "divides by the thrust)")
        self.state = [f0, float(p["f0_rate"])] + [float(p[f"yI0[{k}]"]) for k in (1, 2, 3)]

    @staticmethod
    def _split(u):
        """The 33 inputs: o, R (rows), v, Omega, p0, p1, p2, p3, p4."""
        R = (tuple(u[3:6]), tuple(u[6:9]), tuple(u[9:12]))
        return (u[0:3], R, u[12:15], u[15:18], u[18:21], u[21:24], u[24:27], u[27:30],
                u[30:33])

    def law(self, f, fd, yI, u):
        """(f'', Omega'_1, Omega'_2, y) at thrust f, its rate fd, the integral yI, inputs u."""
        if not abs(f) >= F_MIN:
            raise LawError(f"thrust |f| = {abs(f):.6g} N below {F_MIN} N: the feedback "
                           "linearization is singular at f = 0")
        o, R, v, W, p0, p1, p2, p3, p4 = self._split(u)
        M0 = self.M0
        col3 = (R[0][2], R[1][2], R[2][2])            # R e3
        Wxe3 = (W[1], -W[0], 0.0)                     # Omega x e3
        WxWxe3 = (W[0] * W[2], W[1] * W[2], -(W[0] ** 2 + W[1] ** 2))
        y = [o[i] - p0[i] for i in range(3)]
        y1 = [v[i] - p1[i] for i in range(3)]
        y2 = [f / M0 * col3[i] - p2[i] for i in range(3)]
        y2[2] -= self.g
        jb = (f / M0 * Wxe3[0], f / M0 * Wxe3[1], fd / M0)
        y3 = [R[i][0] * jb[0] + R[i][1] * jb[1] + R[i][2] * jb[2] - p3[i] for i in range(3)]
        a0, a1, a2, a3, a4 = self.a
        want = [-a4 * y3[i] - a3 * y2[i] - a2 * y1[i] - a1 * y[i] - a0 * yI[i] + p4[i]
                for i in range(3)]
        b = [M0 * (R[0][j] * want[0] + R[1][j] * want[1] + R[2][j] * want[2])
             - f * WxWxe3[j] - 2.0 * fd * Wxe3[j] for j in range(3)]
        return b[2], -b[1] / f, b[0] / f, y

    def torques(self, dW1, dW2, u):
        """(tau_1, tau_2, tau_3): (25) and the nominal Euler equation."""
        W = u[15:18]
        I = self.I0
        h = [I[i][0] * W[0] + I[i][1] * W[1] + I[i][2] * W[2] for i in range(3)]
        c = (h[1] * W[2] - h[2] * W[1], h[2] * W[0] - h[0] * W[2], h[0] * W[1] - h[1] * W[0])
        tau3 = -self.k_Omega * W[2]
        dW3 = (c[2] + tau3 - I[2][0] * dW1 - I[2][1] * dW2) / I[2][2]
        dW = (dW1, dW2, dW3)
        return tuple(sum(I[i][k] * dW[k] for k in range(3)) - c[i] for i in range(2)) + (tau3,)

    def commands(self, u):
        """thrust, torque_body (3) for the current state and the inputs u."""
        f, fd, yI = self.state[0], self.state[1], self.state[2:]
        _, dW1, dW2, _ = self.law(f, fd, yI, u)
        return [f, *self.torques(dW1, dW2, u)]

    def step(self, h, u):
        """Advance (f, f', int y) over h with the inputs u held (LawError at the singularity)."""
        n = max(1, int(-(-h // self.SUBSTEP)))
        dt = h / n
        f, fd, yI = self.state[0], self.state[1], list(self.state[2:])
        y = self.law(f, fd, yI, u)[3]

        def rate(s, f, fd):
            # int(y) at time s into the substep: yI + s y (exact while the inputs are held)
            return fd, self.law(f, fd, [yI[i] + s * y[i] for i in range(3)], u)[0]
        for _ in range(n):
            k1 = rate(0.0, f, fd)
            k2 = rate(dt / 3.0, f + dt / 3.0 * k1[0], fd + dt / 3.0 * k1[1])
            k3 = rate(2.0 * dt / 3.0, f + dt * (k2[0] - k1[0] / 3.0),
                      fd + dt * (k2[1] - k1[1] / 3.0))
            k4 = rate(dt, f + dt * (k1[0] - k2[0] + k3[0]), fd + dt * (k1[1] - k2[1] + k3[1]))
            f = f + dt / 8.0 * (k1[0] + 3.0 * k2[0] + 3.0 * k3[0] + k4[0])
            fd = fd + dt / 8.0 * (k1[1] + 3.0 * k2[1] + 3.0 * k3[1] + k4[1])
            yI = [yI[i] + dt * y[i] for i in range(3)]
            if not (abs(f) < 1e300 and abs(fd) < 1e300):
                raise LawError("the thrust state is not finite (the loop diverged)")
        self.state = [f, fd] + yI
