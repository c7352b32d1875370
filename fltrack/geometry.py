"""3-vectors and rotation matrices in pure Python (standard library only).

This module is bundled into every FMU, so it must not import numpy or anything
outside the standard library.  Vectors are tuples of three floats; a 3x3 matrix
is a flat tuple of nine floats in row-major order, ``R[3*i + j]`` = R_(i+1)(j+1).

For the rotation matrix R_A of a vehicle the columns are the body axes written in
world coordinates: ``R v_body = v_world``.
"""
import math
import operator

IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


class FloatOps:
    """The scalar operations behind the value-dependent code of the cores (floats).

    A core must not branch on a value with a plain ``if`` in the code that
    ``fltrack.build.compiled`` traces (its equations): the branch goes through
    :func:`branch` / :func:`select`, maxima through ``OPS.max``, transcendental functions
    through ``OPS.sqrt`` etc., and a check that raises through :func:`fails`.  For floats
    these are the plain Python operations (the numbers are those of the direct code); the
    generator swaps :data:`OPS` for CasADi's (``if_else``, ``fmax``, ...) while it traces.
    """
    sqrt = staticmethod(math.sqrt)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    tanh = staticmethod(math.tanh)
    max = staticmethod(max)
    abs = staticmethod(abs)
    all = staticmethod(all)
    any = staticmethod(any)
    not_ = staticmethod(operator.not_)
    #: x ** n (n a whole number: Python's float power, C's pow; not x*x*... as CasADi's)
    pow = staticmethod(pow)

    @staticmethod
    def select(cond, a, b):
        """a if cond else b (both already evaluated)."""
        return a if cond else b

    @staticmethod
    def branch(cond, f, g, *args):
        """f(*args) if cond else g(*args): only the branch taken is evaluated."""
        return f(*args) if cond else g(*args)

    @staticmethod
    def fails(cond):
        """The truth value of a check that raises when true (a traced function assumes it
        is false: the compiled FMU checks it before it calls the function)."""
        return bool(cond)

    @staticmethod
    def guard(kind, values, texts):
        """True if the run-time check ``kind`` of ``values`` fails (see :func:`guard`)."""
        return GUARDS[kind](*values)


def _abs_floor(v, floor, t):
    return not abs(v) >= floor


def _same_sign(ref, *values):
    s = ref > 0.0
    for v in values:
        if (v > 0.0) != s:
            return True
    return False


def stage_overshoot(ref, end, *stages):
    """True if a failed ``same_sign`` check of an integration substep is a stage overshoot:
    the end kept ref's sign, only an intermediate stage lost it.  The substep is then
    retried in two halves (at most :data:`STAGE_HALVINGS` times); a changed sign of the end
    is a real crossing and fails at once."""
    return (end > 0.0) == (ref > 0.0)


#: the run-time checks a traced function may make (the compiled FMU makes the same ones in
#: C, fltrack/build/c/fmi2_block.c): ``abs_floor`` (v, floor, t) fails if not |v| >= floor
#: (a nan v fails); ``same_sign`` (ref, end, *stages) fails if some value's sign (> 0 or
#: not) differs from ref's: its first text is the message of a real crossing (the end's
#: sign changed), its second that of a stage overshoot that survived STAGE_HALVINGS halvings
GUARDS = {"abs_floor": _abs_floor, "same_sign": _same_sign}

#: how often a substep whose ``same_sign`` check failed only at an intermediate stage
#: (:func:`stage_overshoot`) is halved before the failure stands.  A stage's reach past the
#: start scales with the step (f + dt/2 f', f + dt f'), so 10 halvings shrink it 1024-fold:
#: an overshoot left after them means |f| < ~1e-3 dt |f'|, an approach to f = 0 in all but
#: name.  Python (controller/quadrotor/core.py) and the compiled FMU's C layer use this number.
STAGE_HALVINGS = 10


#: the operations in use; fltrack.build.compiled replaces them while it traces a core
OPS = FloatOps()


def select(cond, a, b):
    """a if cond else b, for floats and for traced symbols (both a and b are evaluated)."""
    return OPS.select(cond, a, b)


def branch(cond, f, g, *args):
    """f(*args) if cond else g(*args), for floats (only the branch taken runs) and for
    traced symbols (both are traced, the result is chosen per component)."""
    return OPS.branch(cond, f, g, *args)


def all_(conds):
    """all(conds), for floats and for traced symbols (every condition is evaluated)."""
    return OPS.all(conds)


def any_(conds):
    """any(conds), for floats and for traced symbols (every condition is evaluated)."""
    return OPS.any(conds)


def not_(cond):
    """not cond, for floats and for traced symbols."""
    return OPS.not_(cond)


def fails(cond):
    """True if a raising check fails (floats); False while a core is traced."""
    return OPS.fails(cond)


def guard(kind, values, *texts):
    """True if the run-time check ``kind`` (a key of :data:`GUARDS`) of ``values`` fails,
    for floats: the core then raises its ModelError, whose message is ``texts`` (printf
    formats; see fltrack.build.compiled).  While a core is traced the values and texts are
    recorded and False is returned: the compiled FMU makes the check in C after the traced
    function, in the order of the calls, and logs the same message."""
    return OPS.guard(kind, values, texts)


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0])


def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def hat(w):
    """The skew matrix w^ with w^ v = w x v (flat, row-major)."""
    return (0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0)


def vee(S):
    """Inverse of :func:`hat` applied to the skew part of S: vee((S - S^T)/2)."""
    return (0.5 * (S[7] - S[5]), 0.5 * (S[2] - S[6]), 0.5 * (S[3] - S[1]))


def mat_vec(A, v):
    return (A[0] * v[0] + A[1] * v[1] + A[2] * v[2],
            A[3] * v[0] + A[4] * v[1] + A[5] * v[2],
            A[6] * v[0] + A[7] * v[1] + A[8] * v[2])


def mat_t_vec(A, v):
    """A^T v."""
    return (A[0] * v[0] + A[3] * v[1] + A[6] * v[2],
            A[1] * v[0] + A[4] * v[1] + A[7] * v[2],
            A[2] * v[0] + A[5] * v[1] + A[8] * v[2])


def mat_mul(A, B):
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def transpose(A):
    return (A[0], A[3], A[6], A[1], A[4], A[7], A[2], A[5], A[8])


def det(A):
    return (A[0] * (A[4] * A[8] - A[5] * A[7])
            - A[1] * (A[3] * A[8] - A[5] * A[6])
            + A[2] * (A[3] * A[7] - A[4] * A[6]))


def exp_so3(w):
    """Rodrigues' formula: the rotation exp(w^) for a rotation vector w (radians)."""
    x, y, z = w
    t2 = x * x + y * y + z * z
    # a = sin|w|/|w|, b = (1 - cos|w|)/|w|^2; for small |w| their Taylor series
    a, b = OPS.branch(t2 < 1e-8, _exp_series, _exp_rodrigues, t2)
    # exp = I + a w^ + b w^ w^, with w^ w^ = w w^T - |w|^2 I
    bxy = b * x * y
    bxz = b * x * z
    byz = b * y * z
    return (1.0 - b * (y * y + z * z), bxy - a * z, bxz + a * y,
            bxy + a * z, 1.0 - b * (x * x + z * z), byz - a * x,
            bxz - a * y, byz + a * x, 1.0 - b * (x * x + y * y))


def _exp_series(t2):
    # Taylor series; the truncation error is below 1e-24 for t2 < 1e-8
    return (1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0)


def _exp_rodrigues(t2):
    ops = OPS
    t = ops.sqrt(t2)
    return (ops.sin(t) / t, (1.0 - ops.cos(t)) / t2)


def log_so3(R):
    """Rotation vector w with exp_so3(w) = R, |w| <= pi (inverse of :func:`exp_so3`)."""
    c = max(-1.0, min(1.0, 0.5 * (R[0] + R[4] + R[8] - 1.0)))
    angle = math.acos(c)
    if angle < 1e-6:
        v = vee(R)
        return v
    if math.pi - angle < 1e-6:
        # near pi: axis from the symmetric part R + I = 2 n n^T
        diag = (R[0], R[4], R[8])
        k = max(range(3), key=lambda i: diag[i])
        col = [R[3 * i + k] + (1.0 if i == k else 0.0) for i in range(3)]
        n = scale(1.0 / norm(col), col)
        return scale(angle, n)
    v = vee(R)
    return scale(angle / math.sin(angle), v)


def orthonormality_error(R):
    """max |(R^T R - I)_ij|: zero for an exact rotation matrix."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = R
    ops = OPS
    fabs = ops.abs
    return ops.max(fabs(a0 * a0 + a3 * a3 + a6 * a6 - 1.0), fabs(a1 * a1 + a4 * a4 + a7 * a7 - 1.0),
                   fabs(a2 * a2 + a5 * a5 + a8 * a8 - 1.0), fabs(a0 * a1 + a3 * a4 + a6 * a7),
                   fabs(a0 * a2 + a3 * a5 + a6 * a8), fabs(a1 * a2 + a4 * a5 + a7 * a8))


def rotation_problem(R, tol=1e-6):
    """None if R is a rotation matrix to within tol, else a sentence saying why not."""
    if not all(math.isfinite(r) for r in R):
        return "it has entries that are not finite"
    err = orthonormality_error(R)
    if err > tol:
        return f"it is not orthonormal (max |R^T R - I| = {err:.3g} > {tol:g})"
    if det(R) < 0.0:
        return "it is a reflection (det R = -1), not a rotation"
    return None


def sym3(xx, yy, zz, xy, xz, yz):
    """The symmetric 3x3 matrix with the given entries (flat, row-major)."""
    return (xx, xy, xz, xy, yy, yz, xz, yz, zz)


def is_positive_definite_sym3(S):
    """Sylvester's criterion for a symmetric 3x3 matrix."""
    m1 = S[0]
    m2 = S[0] * S[4] - S[1] * S[3]
    return OPS.all((m1 > 0.0, m2 > 0.0, det(S) > 0.0))


def inverse3(A):
    d = det(A)
    if fails(d == 0.0):
        raise ZeroDivisionError("singular 3x3 matrix")
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = A
    return ((a4 * a8 - a5 * a7) / d, (a2 * a7 - a1 * a8) / d, (a1 * a5 - a2 * a4) / d,
            (a5 * a6 - a3 * a8) / d, (a0 * a8 - a2 * a6) / d, (a2 * a3 - a0 * a5) / d,
            (a3 * a7 - a4 * a6) / d, (a1 * a6 - a0 * a7) / d, (a0 * a4 - a1 * a3) / d)


def orthonormalize(R, iterations=20):
    """The rotation nearest to R (polar factor, Newton iteration X <- (X + X^-T)/2).

    Used only to clean up a user-given initial attitude that is orthonormal to
    within a small tolerance; det(R) must be positive.
    """
    ops = OPS
    X = tuple(R)
    done = False  # converged: X is final
    for _ in range(iterations):
        Xit = transpose(inverse3(X))
        Y = tuple(0.5 * (a + b) for a, b in zip(X, Xit))
        converged = ops.max(*(ops.abs(a - b) for a, b in zip(X, Y))) < 1e-15
        X = tuple(ops.select(done, a, b) for a, b in zip(X, Y))
        done = ops.select(done, done, converged)
        if done is True:  # floats: nothing changes any more (a traced loop runs on)
            break
    return X


def mul_exp(R, w):
    """R exp(w^), the product written out (one call instead of two on the hot path)."""
    e0, e1, e2, e3, e4, e5, e6, e7, e8 = exp_so3(w)
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
    return (r0 * e0 + r1 * e3 + r2 * e6, r0 * e1 + r1 * e4 + r2 * e7, r0 * e2 + r1 * e5 + r2 * e8,
            r3 * e0 + r4 * e3 + r5 * e6, r3 * e1 + r4 * e4 + r5 * e7, r3 * e2 + r4 * e5 + r5 * e8,
            r6 * e0 + r7 * e3 + r8 * e6, r6 * e1 + r7 * e4 + r8 * e7, r6 * e2 + r7 * e5 + r8 * e8)


def dexpinv(th, w):
    """dexp^-1_{-theta}(w) = w + theta x w / 2 + theta x (theta x w) / 12 + O(|theta|^4): the
    rate of theta in R(t) = R_n exp(theta(t)^) for R' = R w^, truncated as RKMK4 needs."""
    t1, t2, t3 = th
    c1 = t2 * w[2] - t3 * w[1]
    c2 = t3 * w[0] - t1 * w[2]
    c3 = t1 * w[1] - t2 * w[0]
    d1 = t2 * c3 - t3 * c2
    d2 = t3 * c1 - t1 * c3
    d3 = t1 * c2 - t2 * c1
    return (w[0] + 0.5 * c1 + d1 / 12.0, w[1] + 0.5 * c2 + d2 / 12.0, w[2] + 0.5 * c3 + d3 / 12.0)
