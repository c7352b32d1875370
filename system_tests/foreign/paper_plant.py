"""The quadrotor of Maithripala & Berg, eqs. (2)-(5), written for the foreign FMUs.

Independent of fltrack: it imports nothing at all, and the equations (rhs, outputs, inverse3)
use only + - * /, so the same functions evaluate on floats (the pythonfmu plant, which
bundles this file) and on CasADi symbols (the CasADi plant, exporters.py).  Conventions (the paper's, as the
frozen interface fixes them, paper_interface.py): R maps body to world coordinates and is
stored row-major; the position o and Delta_chi are world-frame, V, Omega, the torque and
Delta_T body-frame; the thrust acts along body e3; gravity is -g e3 (world).

    R'     = R Omega^                                  (2)
    o'     = R V                                       (3)
    V'     = V x Omega + (f/M) e3 - g R^T e3 + R^T Delta_chi      (4)
    Omega' = I^-1 ((I Omega) x Omega + tau) + Delta_T             (5)

State x (18): R (9, row-major), o (3), V (3), Omega (3).  Inputs u (10): f, tau (3),
Delta_chi (3), Delta_T (3).
"""


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def mat_vec(R, v):
    """R v for a row-major 3x3 R."""
    return tuple(R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2] for i in range(3))


def mat_t_vec(R, v):
    """R^T v for a row-major 3x3 R."""
    return tuple(R[i] * v[0] + R[3 + i] * v[1] + R[6 + i] * v[2] for i in range(3))


def inertia_matrix(xx, yy, zz, xy, xz, yz):
    """The row-major symmetric tensor of its six entries."""
    return (xx, xy, xz, xy, yy, yz, xz, yz, zz)


def inverse3(A):
    """A^-1 of a row-major 3x3 by its adjugate (no test: the caller checks det > 0)."""
    a, b, c, d, e, f, g, h, i = A
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    adj = (e * i - f * h, c * h - b * i, b * f - c * e,
           f * g - d * i, a * i - c * g, c * d - a * f,
           d * h - e * g, b * g - a * h, a * e - b * d)
    return tuple(x / det for x in adj)


def determinant3(A):
    a, b, c, d, e, f, g, h, i = A
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def rhs(M, I, I_inv, g, x, u):
    """dx/dt of eqs. (2)-(5): M mass, I and I_inv the row-major inertia and its inverse,
    g gravity, x the state (18), u the inputs (10)."""
    R, V, W = x[0:9], x[12:15], x[15:18]
    f, tau, d_chi, d_T = u[0], u[1:4], u[4:7], u[7:10]
    # (2): R' = R W^, (R W^)_ij = sum_k R_ik (W^)_kj, W^ = [[0, -W3, W2], [W3, 0, -W1], [-W2, W1, 0]]
    hat = (0.0, -W[2], W[1], W[2], 0.0, -W[0], -W[1], W[0], 0.0)
    dR = tuple(sum(R[3 * i + k] * hat[3 * k + j] for k in range(3))
               for i in range(3) for j in range(3))
    do = mat_vec(R, V)                                            # (3)
    gb = mat_t_vec(R, (0.0, 0.0, g))                              # g R^T e3
    db = mat_t_vec(R, d_chi)                                      # R^T Delta_chi
    VxW = cross(V, W)
    dV = (VxW[0] - gb[0] + db[0], VxW[1] - gb[1] + db[1],
          VxW[2] + f / M - gb[2] + db[2])                         # (4)
    IWxW = cross(mat_vec(I, W), W)
    acc = mat_vec(I_inv, (IWxW[0] + tau[0], IWxW[1] + tau[1], IWxW[2] + tau[2]))
    dW = (acc[0] + d_T[0], acc[1] + d_T[1], acc[2] + d_T[2])      # (5)
    return list(dR) + list(do) + list(dV) + list(dW)


def outputs(x):
    """o_world (3), R (9), v_world = R V (3), V_body (3), Omega_body (3)."""
    R = x[0:9]
    return list(x[9:12]) + list(R) + list(mat_vec(R, x[12:15])) + list(x[12:18])


def orthonormalize(R, sweeps=3):
    """The rotation nearest to R (polar factor), by Bjorck's iteration R <- R (3 I - R^T R)/2
    (quadratic convergence from an R that is near a rotation, as after one RK4 step)."""
    for _ in range(sweeps):
        RtR = [sum(R[3 * k + i] * R[3 * k + j] for k in range(3)) for i in range(3)
               for j in range(3)]
        S = [(3.0 if i == j else 0.0) - RtR[3 * i + j] for i in range(3) for j in range(3)]
        R = [0.5 * sum(R[3 * i + k] * S[3 * k + j] for k in range(3)) for i in range(3)
             for j in range(3)]
    return R


class Quadrotor:
    """The plant for co-simulation: classical RK4 on the 18 states in substeps of at most
    SUBSTEP seconds, R projected back onto SO(3) after each substep."""

    SUBSTEP = 0.005

    def __init__(self, p):
        """p: {variable name: value} of the frozen interface's parameters.  Raises
        ValueError naming the parameter at fault."""
        self.M = float(p["M"])
        if not self.M > 0.0:
            raise ValueError(f"parameter M = {self.M} must be > 0 (mass, kg)")
        self.I = inertia_matrix(*(float(p[f"I[{i},{j}]"]) for i, j in
                                  ((1, 1), (2, 2), (3, 3), (1, 2), (1, 3), (2, 3))))
        I = self.I
        minors = (I[0], I[0] * I[4] - I[1] * I[3], determinant3(I))
        if not all(m > 0.0 for m in minors):
            raise ValueError(f"parameter I = {list(I)} is not positive definite "
                             "(inertia tensor, kg.m2)")
        self.I_inv = inverse3(I)
        self.g = float(p["g"])
        R0 = [float(p[f"R0[{i},{j}]"]) for i in (1, 2, 3) for j in (1, 2, 3)]
        err = max(abs(sum(R0[3 * k + i] * R0[3 * k + j] for k in range(3)) - (i == j))
                  for i in range(3) for j in range(3))
        if err > 1e-6 or determinant3(R0) <= 0.0:
            raise ValueError(f"parameter R0 = {R0} is not a rotation (|R0^T R0 - I| = "
                             f"{err:.3g}, det = {determinant3(R0):.6g})")
        self.x = (R0 + [float(p[f"o0_world[{k}]"]) for k in (1, 2, 3)]
                  + [float(p[f"V0_body[{k}]"]) for k in (1, 2, 3)]
                  + [float(p[f"Omega0_body[{k}]"]) for k in (1, 2, 3)])

    def f(self, x, u):
        return rhs(self.M, self.I, self.I_inv, self.g, x, u)

    def step(self, h, u):
        """Advance the state over h with the inputs u held; ValueError if it is not finite."""
        n = max(1, int(-(-h // self.SUBSTEP)))
        dt = h / n
        x = self.x
        for _ in range(n):
            k1 = self.f(x, u)
            k2 = self.f([a + 0.5 * dt * b for a, b in zip(x, k1)], u)
            k3 = self.f([a + 0.5 * dt * b for a, b in zip(x, k2)], u)
            k4 = self.f([a + dt * b for a, b in zip(x, k3)], u)
            x = [a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
            x = orthonormalize(x[0:9]) + x[9:]
        if not all(abs(v) < 1e300 for v in x):
            raise ValueError("the state is not finite")
        self.x = x

    def outputs(self):
        return outputs(self.x)
