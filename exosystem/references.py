"""References for the exosystem: o_r(t) through a reference generator, R_r(t), b_r(t).

**Position.**  Every built-in position reference is the output of one linear generator
(exosystem) whose state z has, per axis, a polynomial part (c, v, a) and two oscillators
(x1, y1) at w and (x2, y2) at 2 w:

    c' = v, v' = a, a' = 0,  x_n' = -n w y_n,  y_n' = n w x_n,    o_r = c + x1 + x2

so o_r and its derivatives 1-4 are linear in z (``derivatives``).  A built-in reference
gives z(t) analytically (``generator(t)``); an external one gives z from the held inputs
(position, velocity, acceleration); a formation follower estimates z by consensus with its
neighbours (a distributed observer, see core.py).  z is laid out quantity by quantity:
z[0:3] = c, [3:6] = v, [6:9] = a, [9:12] = x1, [12:15] = y1, [15:18] = x2, [18:21] = y2.

**Attitude.**  R_r(t) = R_r0 exp(t w_r a^): constant (w_r = 0) or turning at a constant rate
about a body axis; its body rate Omega_r = w_r a is constant.

**Offset.**  b_r(t) goes from b0 to b1 during [t0, t0 + T] along the degree-9 smoothstep,
whose derivatives 1-4 vanish at both ends: four times continuously differentiable.

Standard library only.
"""
import math

from .. import geometry
from ..geometry import branch, mul_exp

CIRCLE, HOVER, FIGURE8, HELIX, EXTERNAL = 1, 2, 3, 4, 5
KINDS = {CIRCLE: "circle", HOVER: "hover", FIGURE8: "figure8", HELIX: "helix",
         EXTERNAL: "external"}
N_GEN = 21
HALF_PI = 0.5 * math.pi


def derivatives(z, w):
    """(o_r, o_r', o_r'', o_r''', o_r'''') as 3-tuples from the generator state z at rate w."""
    w2, w3, w4 = w * w, w * w * w, w * w * w * w
    r0, r1, r2, r3, r4 = [], [], [], [], []
    for i in range(3):
        c, v, a = z[i], z[3 + i], z[6 + i]
        x1, y1, x2, y2 = z[9 + i], z[12 + i], z[15 + i], z[18 + i]
        r0.append(c + x1 + x2)
        r1.append(v - w * y1 - 2.0 * w * y2)
        r2.append(a - w2 * x1 - 4.0 * w2 * x2)
        r3.append(w3 * y1 + 8.0 * w3 * y2)
        r4.append(w4 * x1 + 16.0 * w4 * x2)
    return tuple(r0), tuple(r1), tuple(r2), tuple(r3), tuple(r4)


def generator_rate(z, w):
    """dz/dt of the generator (without consensus terms)."""
    out = [0.0] * N_GEN
    for i in range(3):
        out[i] = z[3 + i]
        out[3 + i] = z[6 + i]
        out[9 + i] = -w * z[12 + i]
        out[12 + i] = w * z[9 + i]
        out[15 + i] = -2.0 * w * z[18 + i]
        out[18 + i] = 2.0 * w * z[15 + i]
    return out


def propagate(z, w, s):
    """The generator's own flow: z after s seconds (exactly, s may be negative)."""
    out = list(z)
    ops = geometry.OPS  # traceable (fltrack.build.compiled): math.cos/sin for floats
    c1, s1 = ops.cos(w * s), ops.sin(w * s)
    c2, s2 = ops.cos(2.0 * w * s), ops.sin(2.0 * w * s)
    for i in range(3):
        c, v, a = z[i], z[3 + i], z[6 + i]
        out[i] = c + s * v + 0.5 * s * s * a
        out[3 + i] = v + s * a
        x1, y1, x2, y2 = z[9 + i], z[12 + i], z[15 + i], z[18 + i]
        out[9 + i], out[12 + i] = x1 * c1 - y1 * s1, x1 * s1 + y1 * c1
        out[15 + i], out[18 + i] = x2 * c2 - y2 * s2, x2 * s2 + y2 * c2
    return out


class Sinusoids:
    """o_r(t) = c + v t + sum_k A_k cos(n_k (w t + phi) + psi_k) e_(i_k), n_k in {1, 2}."""

    def __init__(self, center, velocity, terms, rate, phase):
        self.center = tuple(center)
        self.velocity = tuple(velocity)
        self.terms = tuple(terms)  # (axis, amplitude, harmonic n, extra phase psi)
        for term in self.terms:
            if term[2] not in (1, 2):
                raise ValueError(f"harmonic {term[2]} not in the generator (1 and 2 only)")
        self.rate = rate
        self.phase = phase
        self._cache = {}  # t -> (z, derivatives): the last two times (a step's ends)

    def _at(self, t):
        if not isinstance(t, (float, int)):  # traced (fltrack.build.compiled): no cache
            z = self._generator(t)
            return z, derivatives(z, self.rate)
        hit = self._cache.get(t)
        if hit is None:
            z = self._generator(t)
            hit = (z, derivatives(z, self.rate))
            if len(self._cache) >= 2:
                self._cache.pop(next(iter(self._cache)))
            self._cache[t] = hit
        return hit

    def generator(self, t):
        """The generator state z(t), exactly."""
        return self._at(t)[0]

    def __call__(self, t):
        """o_r and its derivatives 1-4 at t."""
        return self._at(t)[1]

    def _generator(self, t):
        z = [0.0] * N_GEN
        for i in range(3):
            z[i] = self.center[i] + self.velocity[i] * t
            z[3 + i] = self.velocity[i]
        theta = self.rate * t + self.phase
        ops = geometry.OPS
        for axis, amp, n, psi in self.terms:
            arg = n * theta + psi
            base = 9 if n == 1 else 15
            z[base + axis] += amp * ops.cos(arg)
            z[base + 3 + axis] += amp * ops.sin(arg)
        return z


#: the built-in kinds' oscillator terms (axis, amplitude, harmonic n, extra phase psi)
#: for the radius r: one term per (axis, harmonic) at most
TERMS = {
    CIRCLE: lambda r: [(0, r, 1, -HALF_PI), (1, r, 1, 0.0), (2, r, 1, 0.25 * math.pi)],
    HOVER: lambda r: [],
    FIGURE8: lambda r: [(0, r, 1, -HALF_PI), (1, 0.5 * r, 2, -HALF_PI)],
    HELIX: lambda r: [(0, r, 1, 0.0), (1, r, 1, -HALF_PI)],
}


def circle27(center, radius, rate, phase):
    """The paper's eq. (27): o_r = c + R [sin(th), cos(th), cos(th + pi/4)], th = w t + phi.

    The paper calls it circular; it is a planar ellipse with semi-axes r and sqrt(2) r
    in the plane x - y + sqrt(2) z = 0 (through c), see docs/math.md.
    """
    return Sinusoids(center, (0.0, 0.0, 0.0), TERMS[CIRCLE](radius), rate, phase)


def hover(center):
    return Sinusoids(center, (0.0, 0.0, 0.0), TERMS[HOVER](0.0), 0.0, 0.0)


def figure8(center, radius, rate, phase):
    """Lemniscate of Gerono in the horizontal plane: c + r [sin th, sin(2 th)/2, 0]."""
    return Sinusoids(center, (0.0, 0.0, 0.0), TERMS[FIGURE8](radius), rate, phase)


def helix(center, radius, rate, phase, climb_rate):
    """c + [r cos th, r sin th, v_z t]."""
    return Sinusoids(center, (0.0, 0.0, climb_rate), TERMS[HELIX](radius), rate, phase)


def builtin(kind, center, radius, rate, phase, climb_rate):
    """The built-in reference of kind (None for an external one).

    A traced kind (fltrack.build.compiled: the Integer parameter is a symbol) gives one
    Sinusoids for every kind: per (axis, harmonic) the amplitude and phase of the kind's
    term, selected by kind (amplitude 0 where the kind has none), the helix's climb rate as
    the velocity, hover's rate and phase 0: the same operations on the same numbers as the
    kind's own Sinusoids (a missing term adds 0 * cos(...) = 0 to the 0 it starts from)."""
    if isinstance(kind, (int, float)):
        return {CIRCLE: lambda: circle27(center, radius, rate, phase),
                HOVER: lambda: hover(center),
                FIGURE8: lambda: figure8(center, radius, rate, phase),
                HELIX: lambda: helix(center, radius, rate, phase, climb_rate),
                EXTERNAL: lambda: None}[kind]()
    select = geometry.select
    slots = {}  # (axis, n) -> [(is this kind, amplitude, psi)]
    for k, terms in TERMS.items():
        for axis, amp, n, psi in terms(radius):
            slots.setdefault((axis, n), []).append((kind == k, amp, psi))
    terms = []
    for (axis, n), options in slots.items():
        amp, psi = 0.0, 0.0
        for is_kind, a, ps in options:
            amp, psi = select(is_kind, a, amp), select(is_kind, ps, psi)
        terms.append((axis, amp, n, psi))
    still = kind == HOVER
    return Sinusoids(center, (0.0, 0.0, select(kind == HELIX, climb_rate, 0.0)), terms,
                     select(still, 0.0, rate), select(still, 0.0, phase))


def held_generator(p, v, a):
    """z of an external reference given position, velocity and acceleration: over a step
    the acceleration is held and jerk and snap are zero (quadratic extrapolation)."""
    return list(p) + list(v) + list(a) + [0.0] * 12


def advance_polynomial(z, s):
    """z of a purely polynomial generator (no oscillators) s seconds later."""
    out = list(z)
    for i in range(3):
        c, v, a = z[i], z[3 + i], z[6 + i]
        out[i] = c + s * v + 0.5 * s * s * a
        out[3 + i] = v + s * a
    return out


# ----------------------------------------------------------------- attitude and offset
class AttitudeReference:
    """R_r(t) = R0 exp(t w a^), body rate Omega_r = w a (constant)."""

    def __init__(self, R0, rate, axis):
        self.R0 = tuple(R0)
        n = geometry.OPS.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
        self.axis = branch(n > 0.0, lambda: tuple(a / n for a in axis), lambda: (0.0, 0.0, 1.0))
        self.omega = tuple(rate * a for a in self.axis)
        self.rate = rate
        #: R_r is constant (a condition on the parameters; traced by fltrack.build.compiled)
        self.constant = rate == 0.0

    def __call__(self, t):
        return branch(self.constant, self._constant, self._turning, t)

    def _constant(self, t):
        return self.R0

    def _turning(self, t):
        return mul_exp(self.R0, tuple(t * w for w in self.omega))


_SMOOTHSTEP9 = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)


def smoothstep9(tau):
    """Value and derivatives 1-4 of s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8
    + 70 tau^9 on [0, 1] (0 before, 1 after): derivatives 1-4 vanish at both ends."""
    # a branch on time: through geometry.branch (traced as if_else by fltrack.build.compiled)
    return branch(tau <= 0.0, _smoothstep9_before, _smoothstep9_from, tau)


def _smoothstep9_before(tau):
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def _smoothstep9_after(tau):
    return (1.0, 0.0, 0.0, 0.0, 0.0)


def _smoothstep9_from(tau):
    return branch(tau >= 1.0, _smoothstep9_after, _smoothstep9_inner, tau)


def _smoothstep9_inner(tau):
    return tuple(_poly_derivative(_SMOOTHSTEP9, d, tau) for d in range(5))


def _poly_derivative(c, d, x):
    """d-th derivative at x of the polynomial sum c[k] x^k (Horner)."""
    acc = 0.0
    for k in range(len(c) - 1, d - 1, -1):
        coef = c[k]
        for j in range(d):
            coef *= k - j
        acc = acc * x + coef
    return acc


class OffsetReference:
    """b_r(t): b0, then the smoothstep to b1 over [t0, t0 + duration], then b1."""

    def __init__(self, b0, b1, t0, duration):
        self.b0, self.b1 = tuple(b0), tuple(b1)
        self.t0, self.duration = t0, duration
        self.moving = geometry.OPS.any([x != y for x, y in zip(self.b0, self.b1)])

    def __call__(self, t):
        return branch(self.moving, self._moving, self._constant, t)

    def _constant(self, t):
        zero = (0.0, 0.0, 0.0)
        return self.b0, zero, zero, zero, zero

    def _moving(self, t):
        s = smoothstep9((t - self.t0) / self.duration)
        d = [y - x for x, y in zip(self.b0, self.b1)]
        out = [tuple(self.b0[i] + s[0] * d[i] for i in range(3))]
        for k in range(1, 5):
            f = s[k] / geometry.OPS.pow(self.duration, k)  # Python's (C's) pow, traced too
            out.append(tuple(f * d[i] for i in range(3)))
        return tuple(out)
