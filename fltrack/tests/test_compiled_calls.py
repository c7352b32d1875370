"""A core's TRACED_CALLS (fltrack/build/compiled_calls.py, docs/compiled.md "Build
time", Called, not inlined): the method traced once as a casadi.Function, each call a call node, and the
numbers those of the inlined trace bit for bit (the bound is 0: the same IEEE operations
on the same operands; what could break it is CasADi simplifying differently with and
without the call, which the constants and the node sharing below are there to prevent)."""
import math
import struct

import pytest

ca = pytest.importorskip("casadi")
from fltrack import geometry  # noqa: E402  (after the casadi skip)
from fltrack.build.c_plant import CBuildError  # noqa: E402
from fltrack.build.compiled_calls import SharedCalls  # noqa: E402
from fltrack.build.compiled_trace import tracing  # noqa: E402


class _Gain:
    def __init__(self, k):
        self.k = k

    def __call__(self, v):  # a callable object holding a constant: still swapped
        return self.k * v


class _Core:
    TRACED_CALLS = ("rhs",)

    def __init__(self, p):
        self.a = p[0] * p[1]           # a constant of the core (an SX of the parameters)
        self.gain = _Gain(p[2] + 1.0)  # one held by an object
        self.terms = (p[0], 2.0)       # a tuple with a Python number

    def rhs(self, s, y, c):
        """c: a constant from the caller (0.0 in one stage, an SX elsewhere)."""
        out = [self.a * y[0] + s, self.gain(y[1]) - c * y[0], y[1] - y[1],
               self.terms[1] * y[0], 0.0, c * self.terms[0]]
        return out

    def step(self, s, y):  # four "stages", as a substep's
        k1 = self.rhs(s, y, 0.0)
        k2 = self.rhs(s + 1.0, [v + 0.5 * d for v, d in zip(y, k1)], y[0])
        k3 = self.rhs(s + 1.0, [v + 0.5 * d for v, d in zip(y, k2)], y[0])
        k4 = self.rhs(s, [v + d for v, d in zip(y, k3)], k3[4])  # k3[4]: the constant 0.0
        return [a + b + c + d for a, b, c, d in zip(k1, k2, k3, k4)]


def _trace(shared):
    p, s, y = ca.SX.sym("p", 3), ca.SX.sym("s"), ca.SX.sym("y", 2)
    with tracing(ca):
        core = _Core(p)
        calls = SharedCalls(ca, geometry.OPS, core, "test")
        if shared:
            with calls.installed():
                out = core.step(s, [y[0], y[1]])
        else:
            out = core.step(s, [y[0], y[1]])
    f = ca.Function("f", [p, s, y], [ca.vertcat(*out)], {"cse": True})
    return f, calls, core


def _bits(values):
    return [struct.pack("<d", v) if not math.isnan(v) else b"nan" for v in values]


def test_the_shared_method_gives_the_inlined_numbers_bit_for_bit():
    """Points with -0.0, inf and nan among the operands (where a simplification made only
    one way, x - x -> 0 or c * y with c = 0, would show): every result bit equal."""
    inline, _, _ = _trace(False)
    called, calls, core = _trace(True)
    points = [([1.5, -2.0, 0.25], 0.5, [3.0, -1.0]), ([-0.0, 2.0, -1.0], -0.0, [-0.0, 0.0]),
              ([math.inf, 1.0, 0.0], 1.0, [1.0, math.inf]), ([1.0, math.nan, 2.0], 2.0, [0.5, 1.0]),
              ([1e300, 1e10, -3.0], 1e-300, [-1e-300, 7.0])]
    for p, s, y in points:
        a = [float(v) for v in ca.DM(inline(p, s, y)).full().ravel()]
        b = [float(v) for v in ca.DM(called(p, s, y)).full().ravel()]
        assert _bits(a) == _bits(b), (p, s, y, a, b)
    assert "rhs" not in core.__dict__  # the core's own method again after the trace


def test_one_function_per_pattern_of_constants_and_its_c_once():
    """The stages with an SX argument share one function; the stage with the constant 0.0
    gets its own (CasADi simplifies 0.0 * y there as when inlined); the generated C holds
    each once, the caller calls them."""
    called, calls, _ = _trace(True)
    functions = sorted(called.get_function())
    assert functions == ["blk_rhs_call", "blk_rhs_call_1"]
    code = ca.CodeGenerator("t.c")
    code.add(called)
    text = code.dump()
    for name in functions:
        assert text.count(f"/* {name}:(") == 1
    assert called.n_instructions() < sum(called.get_function(n).n_instructions() for n in functions) * 2


def test_the_core_constants_are_inputs_computed_by_the_caller():
    """The parameter-derived constants (a = p0 p1, the held gain) enter the shared
    function as values the caller computes, not as the parameters: the function has no
    parameter symbol."""
    called, calls, _ = _trace(True)
    f = called.get_function("blk_rhs_call_1")
    assert f.name_in() == ["k", "a"]
    assert not any("p_" in str(s) for s in ca.symvar(f.sx_in(0)))


def test_a_guard_in_a_traced_call_is_refused():
    class _Guarded(_Core):
        def rhs(self, s, y, c):
            geometry.guard("abs_floor", (y[0], 0.1, s), "a %g", "b %g")
            return [y[0]]

        def step(self, s, y):
            return self.rhs(s, y, 1.0)

    with tracing(ca):
        core = _Guarded(ca.SX.sym("p", 3))
        calls = SharedCalls(ca, geometry.OPS, core, "blk")
        with calls.installed(), pytest.raises(CBuildError, match="blk: rhs makes a run-time guard"):
            core.step(ca.SX.sym("s"), [ca.SX.sym("y")])


def test_traced_calls_must_name_a_method():
    class _Wrong(_Core):
        TRACED_CALLS = ("no_such_method",)

    with tracing(ca), pytest.raises(CBuildError, match="TRACED_CALLS names 'no_such_method'"):
        SharedCalls(ca, geometry.OPS, _Wrong(ca.SX.sym("p", 3)), "blk")


def test_the_exosystem_writes_its_traced_calls_once_and_calls_them():
    """The exosystem's TRACED_CALLS (the attitude and offset rates): one function each in
    blk_gen.c, called by the substep's four stages and by blk_derivatives (its gcc run
    was minutes while every stage inlined them; docs/compiled.md "Build time")."""
    from fltrack.build.compiled_c import generated_sources
    from fltrack.build.compiled_trace import trace
    from fltrack.exosystem.core import ExosystemCore
    fns, _, _ = trace("exosystem")
    names = [f"blk_{n.strip('_')}_call" for n in ExosystemCore.TRACED_CALLS]
    for f in ("blk_substep", "blk_derivatives"):
        assert sorted(fns[f].get_function()) == sorted(names), f
    code = generated_sources("exosystem")["blk_gen.c"].decode()
    for name in names:
        assert code.count(f"/* {name}:(") == 1, name
