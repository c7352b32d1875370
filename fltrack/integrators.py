"""Fixed-step integrators on flat lists of floats (standard library only; bundled)."""
import math

from . import geometry
from .contract import ModelError


def substeps(h, max_substep):
    """Number of equal substeps that keeps each one <= max_substep."""
    return max(1, int(math.ceil(h / max_substep - 1e-9)))


def rk4(fun, t, x, h, n=1):
    """n classical Runge-Kutta steps of size h/n for dx/dt = fun(t, x)."""
    dt = h / n
    half = 0.5 * dt
    sixth = dt / 6.0
    for _ in range(n):
        k1 = fun(t, x)
        k2 = fun(t + half, [a + half * b for a, b in zip(x, k1)])
        k3 = fun(t + half, [a + half * b for a, b in zip(x, k2)])
        k4 = fun(t + dt, [a + dt * b for a, b in zip(x, k3)])
        x = [a + sixth * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        t += dt
    return x


#: the end of checked_rk4's message for a non-finite state, a printf format of (t, h) (a
#: planar core's NONFINITE_TEXT is ``what`` + this: the compiled FMU logs the same text)
NONFINITE_AFTER = " became non-finite in the step from t = %.6g s with h = %g s"


def checked_rk4(fun, t, x, h, max_substep, what):
    """x at t + h from x at t by classical RK4 in substeps(h, max_substep) steps, for
    dx/dt = fun(t, x); a ModelError naming `what` ("the vehicle state") and the step if the
    state overflows or becomes non-finite (the co-simulation step of the planar plants)."""
    try:
        x = rk4(fun, t, list(x), h, substeps(h, max_substep))
    except (OverflowError, ValueError):
        raise ModelError(f"{what} diverged (overflow) in the step from t = {t:.6g} s with "
                         f"h = {h:g} s") from None
    s = sum(x)
    if s - s != 0.0:
        raise ModelError(what + NONFINITE_AFTER % (t, h))
    return x


def repeated_pole_coefficients(p, order):
    """(a0, a1, ..., a_(order-1)) with s^order + a_(order-1) s^(order-1) + ... + a0 = (s + p)^order:
    the gains of a controller that puts its loop's poles at -p (the quadrotor's and the PVTOL's
    (s + p)^5, the unicycle's (s + p)^4, the rigid body's (s + p)^3).  Powers through
    geometry.OPS.pow (traced as C's pow, as Python's float power)."""
    out = []
    for k in range(order):
        c, e = math.comb(order, k), order - k
        term = p if e == 1 else geometry.OPS.pow(p, e)
        out.append(term if c == 1 else c * term)
    return tuple(out)


def _mul4(A, B):
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12, b13, b14, b15 = B
    return [a0 * b0 + a1 * b4 + a2 * b8 + a3 * b12, a0 * b1 + a1 * b5 + a2 * b9 + a3 * b13,
            a0 * b2 + a1 * b6 + a2 * b10 + a3 * b14, a0 * b3 + a1 * b7 + a2 * b11 + a3 * b15,
            a4 * b0 + a5 * b4 + a6 * b8 + a7 * b12, a4 * b1 + a5 * b5 + a6 * b9 + a7 * b13,
            a4 * b2 + a5 * b6 + a6 * b10 + a7 * b14, a4 * b3 + a5 * b7 + a6 * b11 + a7 * b15,
            a8 * b0 + a9 * b4 + a10 * b8 + a11 * b12, a8 * b1 + a9 * b5 + a10 * b9 + a11 * b13,
            a8 * b2 + a9 * b6 + a10 * b10 + a11 * b14, a8 * b3 + a9 * b7 + a10 * b11 + a11 * b15,
            a12 * b0 + a13 * b4 + a14 * b8 + a15 * b12, a12 * b1 + a13 * b5 + a14 * b9 + a15 * b13,
            a12 * b2 + a13 * b6 + a14 * b10 + a15 * b14, a12 * b3 + a13 * b7 + a14 * b11 + a15 * b15]


#: the most squarings a traced expm4 makes (fltrack.build.compiled): |A h| up to 2^62
TRACED_SQUARINGS = 64


def expm4_in_range(A, h):
    """True if the traced expm4 (TRACED_SQUARINGS halvings) scales A h down to 1/4, as the
    float loop does (a traced condition while fltrack.build.compiled traces; the compiled
    FMU refuses an exact step beyond it)."""
    ops = geometry.OPS
    norm = ops.max(*(sum(ops.abs(A[4 * i + j]) for j in range(4)) for i in range(4))) * ops.abs(h)
    return norm <= 0.25 * 2.0 ** TRACED_SQUARINGS


def expm4(A, h):
    """exp(A h) for a 4 x 4 matrix (flat list): scaling to |A h| <= 1/4 and a 12-term Taylor
    series (truncation below 1e-18 relative), then squaring; written out for speed, since an
    adaptive step needs a new one at every step size.

    Traceable (fltrack.build.compiled): the halvings go through geometry.select, a traced
    loop making TRACED_SQUARINGS of them (each a no-op once |A h| <= 1/4), the float loop
    stopping at the first that is not needed; h * 2^-n is h / 2^n exactly."""
    ops = geometry.OPS
    norm = ops.max(*(sum(ops.abs(A[4 * i + j]) for j in range(4)) for i in range(4))) * ops.abs(h)
    halvings = []  # per halving: was it made (True for floats; a condition when traced)
    scale = 1.0
    while len(halvings) < TRACED_SQUARINGS or isinstance(norm, float):
        big = norm > 0.25
        if big is False:  # floats: |A h| <= 1/4 (a traced loop runs on, with no-ops)
            break
        norm = geometry.select(big, norm * 0.5, norm)
        scale = geometry.select(big, scale * 0.5, scale)
        halvings.append(big)
    s = h * scale
    M = [a * s for a in A]
    E = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    # Horner: I + M (I + M/2 (I + M/3 (...)))
    for k in range(12, 0, -1):
        E = _mul4(M, E)
        E = [e / k for e in E]
        for d in (0, 5, 10, 15):
            E[d] += 1.0
    for big in halvings:
        E = geometry.branch(big, lambda E: _mul4(E, E), lambda E: E, E)
    return E
