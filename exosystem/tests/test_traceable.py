"""The exosystem core's equations are traceable by fltrack.build.compiled (a first piece of
its compiled FMU, docs/compiled.md): with the parameters fixed (floats) and the time, state
and inputs as CasADi SX symbols, derivatives() and outputs() trace (every branch on time,
state or inputs goes through geometry.OPS: the offset's smoothstep, the neighbours'
grouping by time stamp, the generator's cos/sin) and the traced functions give the float
core's numbers, for every reference kind and a formation follower, with a turning frame,
a moving offset and an anisotropic virtual inertia: bit for bit without the turning frame;
with it, a few components of the attitude law's second derivative (T_Vd'') may differ by
1-2 ulp (measured: 1 value, relative 1.7e-16, figure8; CasADi rewrites some of the symbolic
expressions of the jets), within the 1e-12 bound of the compiled FMUs.  The traced steps:
bit-identical in every case (measured).

Here the parameters are floats (the structure they decide is fixed); with the parameters
symbolic too (the reference kind, leader, the static attitude/offset shortcuts as traced
conditions) the core is traced by fltrack.build.compiled and tested as the compiled FMU,
exosystem/tests/test_compiled.py."""
import random

import pytest

from fltrack.exosystem import references as refs
from fltrack.exosystem.core import N_STATES, ROT, ExosystemCore
from fltrack.exosystem.interface import INTERFACE, N_PORTS, PORT_SIZE
from fltrack.geometry import exp_so3

ca = pytest.importorskip("casadi")
from fltrack.build.compiled import tracing  # noqa: E402  (after the casadi skip)

NU = len(INTERFACE.inputs)
REL_TOL = 1e-12
MOVING = {"br1[1]": 3.0, "br1[3]": -1.0, "br_t0": 0.5, "br_duration": 2.0}
TURNING = {"Rr_rate": 0.3, "Rr_axis[1]": 1.0, "IV[1,1]": 2.0, "IV[1,2]": 0.1}
FOLLOWER = {"leader": False, "kappa": 0.7, "nbr1_weight": 1.0, "nbr3_weight": 0.5,
            "nbr4_weight": 2.0, "nbr6_weight": 0.25}
CASES = {f"{name}{', ' + extra if extra else ''}": (
    {"reference": kind, **({**MOVING, **TURNING} if extra else {})})
    for kind, name in refs.KINDS.items() for extra in ("", "turning frame, moving offset")}
CASES["follower"] = {"reference": refs.CIRCLE, **FOLLOWER}
CASES["follower, turning frame, moving offset"] = {"reference": refs.FIGURE8, **FOLLOWER,
                                                   **MOVING, **TURNING}


def _traced(core):
    x = ca.SX.sym("x", N_STATES)
    u = ca.SX.sym("u", NU)
    t = ca.SX.sym("t")
    xs, us = [x[k] for k in range(N_STATES)], [u[k] for k in range(NU)]
    with tracing(ca):
        dx = core.derivatives(t, xs, us)
        y = core.outputs(t, xs, us)
    f = ca.Function("f", [x, u, t], [ca.vertcat(*dx, *y)])
    assert not f.has_free()
    return f


@pytest.mark.parametrize("what", list(CASES))
def test_traced_derivatives_and_outputs_are_bit_identical(what):
    p = INTERFACE.start_values()
    p.update(CASES[what])
    core = ExosystemCore(p)
    f = _traced(core)
    rng = random.Random(what)
    differing, worst = 0, 0.0
    for _ in range(30):
        x = [rng.uniform(-2, 2) for _ in range(N_STATES)]
        x[ROT:ROT + 9] = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
        u = [rng.uniform(-2, 2) for _ in range(NU)]
        for k in range(N_PORTS):  # equal and different stamps: the grouping's both sides
            u[9 + k * PORT_SIZE] = rng.choice((0.3, 0.31, 0.5))
        t = rng.choice((0.1, 0.5, 1.3, 2.5, 3.0, 7.0))  # before, in and after the transition
        want = core.derivatives(t, list(x), list(u)) + core.outputs(t, list(x), list(u))
        got = [float(v) for v in f(x, u, t).full().ravel()]
        assert len(got) == len(want)
        differing += sum(a != b for a, b in zip(got, want))
        worst = max(worst, max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(got, want)))
    print(f"{what}: equations max relative difference {worst:.3g}, {differing} values differ")
    assert worst <= REL_TOL
    if "turning" not in what:
        assert differing == 0  # bit-identical


def _grouped_by_dict(core, u):
    """The neighbours' grouping as the core wrote it before it was made traceable."""
    groups = {}
    for k in core.ports:
        base = 9 + k * PORT_SIZE
        acc = groups.setdefault(u[base], [0.0] * refs.N_GEN)
        for j, v in enumerate(u[base + 1:base + PORT_SIZE]):
            acc[j] += core.weights[k] * v
    return groups


def test_neighbour_grouping_is_the_dict_of_stamps():
    p = INTERFACE.start_values()
    p.update(CASES["follower"])
    core = ExosystemCore(p)
    rng = random.Random(7)
    for _ in range(50):
        u = [rng.uniform(-2, 2) for _ in range(NU)]
        for k in range(N_PORTS):
            u[9 + k * PORT_SIZE] = rng.choice((0.3, 0.31, 0.5, -0.0, 0.0))
        groups, wsum = core.neighbours(u)
        assert wsum == sum(core.weights)
        assert {s: z for s, z, first in groups if first} == _grouped_by_dict(core, u)
        assert [s for s, z, first in groups if first] == list(_grouped_by_dict(core, u))


def test_smoothstep_traces_with_its_branches():
    tau = ca.SX.sym("tau")
    with tracing(ca):
        s = refs.smoothstep9(tau)
    f = ca.Function("s", [tau], [ca.vertcat(*s)])
    for v in (-1.0, 0.0, 1e-9, 0.3, 0.5, 0.999, 1.0, 2.0):
        assert [float(a) for a in f(v).full().ravel()] == list(refs.smoothstep9(v))


def _draw(rng):
    x = [rng.uniform(-2, 2) for _ in range(N_STATES)]
    x[ROT:ROT + 9] = exp_so3(tuple(rng.uniform(-2, 2) for _ in range(3)))
    u = [rng.uniform(-2, 2) for _ in range(NU)]
    for k in range(N_PORTS):
        u[9 + k * PORT_SIZE] = rng.choice((0.3, 0.31, 0.5))
    return x, u


@pytest.mark.parametrize("what", list(CASES))
def test_traced_substep_is_the_cores(what):
    """One RKMK4 substep of the numerical step (time, substep, step start, state and inputs
    symbolic; the neighbours' sums from the symbolic inputs) and, where the core steps
    exactly, the exact step (h symbolic too: expm4's scaling loop traced)."""
    p = INTERFACE.start_values()
    p.update(CASES[what])
    core = ExosystemCore(p)
    x, u, t, h, t0 = (ca.SX.sym("x", N_STATES), ca.SX.sym("u", NU), ca.SX.sym("t"),
                      ca.SX.sym("h"), ca.SX.sym("t0"))
    xs, us = [x[k] for k in range(N_STATES)], [u[k] for k in range(NU)]
    with tracing(ca):
        nbr = None if core.leader else core.neighbours(us)
        x1 = core._rkmk4(t, h, xs, us, t0, nbr)
        xe = core.exact_step(t, h, xs, us) if core.exact else x1
    f = ca.Function("f", [x, u, t, h, t0], [ca.vertcat(*x1), ca.vertcat(*xe)])
    assert not f.has_free()
    rng = random.Random(what + " step")
    differing, worst = 0, 0.0
    for _ in range(20):
        xv, uv = _draw(rng)
        tv = rng.choice((0.1, 0.5, 1.3, 2.5, 7.0))
        hv, dt = rng.choice(((0.01, 0.0), (0.004, 0.006), (0.0137, 0.02), (0.7, 0.0),
                             (40.0, 0.0)))
        nb = None if core.leader else core.neighbours(uv)
        want = core._rkmk4(tv + dt, hv, list(xv), list(uv), tv, nb)
        want_e = core.exact_step(tv + dt, hv, list(xv), list(uv)) if core.exact else want
        got, got_e = (m.full().ravel() for m in f(xv, uv, tv + dt, hv, tv))
        for g, w in ((got, want), (got_e, want_e)):
            differing += sum(a != b for a, b in zip(g, w))
            worst = max(worst, max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(g, w)))
    print(f"{what}: steps max relative difference {worst:.3g}, {differing} values differ")
    assert worst <= REL_TOL
    if "turning" not in what:
        assert differing == 0


def _expm4_while(A, h):
    """expm4 as it was written before it was made traceable (a while loop on |A h|)."""
    from fltrack.integrators import _mul4
    norm = max(sum(abs(A[4 * i + j]) for j in range(4)) for i in range(4)) * abs(h)
    squarings = 0
    while norm > 0.25:
        norm *= 0.5
        squarings += 1
    s = h / (2 ** squarings)
    M = [a * s for a in A]
    E = [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    for k in range(12, 0, -1):
        E = _mul4(M, E)
        E = [e / k for e in E]
        for d in (0, 5, 10, 15):
            E[d] += 1.0
    for _ in range(squarings):
        E = _mul4(E, E)
    return E


def test_expm4_traced_and_float_are_the_while_loops():
    """The scaling loop of expm4 through geometry.select: the float numbers are the while
    loop's (repr-identical, overflow included) and so are the traced ones."""
    from fltrack.integrators import expm4
    a, h = ca.SX.sym("a", 16), ca.SX.sym("h")
    with tracing(ca):
        E = expm4([a[k] for k in range(16)], h)
    f = ca.Function("f", [a, h], [ca.vertcat(*E)])
    rng = random.Random(4)
    for trial in range(1000):
        A = [rng.uniform(-10, 10) * rng.choice((1e-3, 1.0, 1e3)) for _ in range(16)]
        hv = rng.choice((0.0, 1e-300, 1e-9, 0.01, 0.0137, 1.0, 1e3, 1e8, -0.5))
        want = [repr(v) for v in _expm4_while(A, hv)]
        assert [repr(v) for v in expm4(A, hv)] == want
        if trial % 5 == 0 and abs(hv) <= 1e3:
            assert [repr(float(v)) for v in f(A, hv).full().ravel()] == want
