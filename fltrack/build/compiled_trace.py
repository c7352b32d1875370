"""Steps 1 and 2 of the compiled generator (compiled.py, docs/compiled.md): trace a block's
core on CasADi SX symbols (:func:`trace`, with :class:`SxOps` swapped in by :func:`tracing`)
and record its parameter checks (:class:`RecordingParams`)."""
import functools
import inspect
from contextlib import contextmanager

from .. import blocks, geometry
from ..contract import Params
from .c_plant import CBuildError
from .compiled_calls import SharedCalls


#: the parameter that sets the substep of the co-simulation step
SUBSTEP_PARAMETER = "max_substep"


def require_casadi():
    try:
        import casadi
    except ImportError:
        raise CBuildError("the compiled FMUs are generated with CasADi, which is not "
                          "installed: pip install 'fltrack[compiled]' (CasADi 3.8.2)") from None
    return casadi


# ------------------------------------------------------------------ tracing
class SxOps:
    """geometry.OPS for CasADi SX symbols (a plain value passes through as for floats)."""

    def __init__(self, ca):
        self.ca = ca
        self.sqrt, self.sin, self.cos, self.abs = ca.sqrt, ca.sin, ca.cos, ca.fabs
        self.tanh = ca.tanh
        self.guards = []  # the run-time checks of the function being traced, in call order

    def guard(self, kind, values, texts):
        if not any(self._symbolic(v) for v in values):
            return geometry.GUARDS[kind](*values)
        self.guards.append({"kind": kind, "values": list(values), "texts": list(texts)})
        return False  # the C layer makes the check after the traced function

    def _symbolic(self, v):
        return isinstance(v, self.ca.SX)

    def max(self, *args):
        return functools.reduce(self.ca.fmax, args)

    def pow(self, x, n):
        """x ** n as C's pow(x, n), which Python's float power calls: CasADi would expand a
        constant whole exponent into products (x*sq(sq(x)) for n = 5, not bit-identical), so
        the exponent is made non-constant: fmin(n, |x| + n) = n (also for nan/inf x)."""
        if not self._symbolic(x):
            return x ** n
        if not n > 0:
            raise CBuildError(f"OPS.pow with exponent {n!r} is not generated")
        return self.ca.power(x, self.ca.fmin(n, self.ca.fabs(x) + n))

    def all(self, conds):
        conds = list(conds)
        if not any(self._symbolic(c) for c in conds):
            return all(conds)
        return functools.reduce(self.ca.logic_and, conds)

    def any(self, conds):
        conds = list(conds)
        if not any(self._symbolic(c) for c in conds):
            return any(conds)
        return functools.reduce(self.ca.logic_or, conds)

    def not_(self, cond):
        return self.ca.logic_not(cond) if self._symbolic(cond) else not cond

    def _merge(self, cond, a, b):
        """if_else per component, through nested tuples and lists (jets, (r, r', ...))."""
        if isinstance(a, (tuple, list)):
            if len(a) != len(b):
                raise CBuildError(f"a traced branch gives {len(a)} and {len(b)} values")
            return type(a)(self._merge(cond, p, q) for p, q in zip(a, b))
        if a is None or b is None:
            if a is not b:
                raise CBuildError("a traced branch gives None on one side only")
            return None
        return self.ca.if_else(cond, a, b)

    def select(self, cond, a, b):
        if not self._symbolic(cond):
            return a if cond else b
        return self._merge(cond, a, b)

    def branch(self, cond, f, g, *args):
        if not self._symbolic(cond):
            return f(*args) if cond else g(*args)
        return self._merge(cond, f(*args), g(*args))

    def fails(self, cond):
        if not self._symbolic(cond):
            return bool(cond)
        if cond.is_constant():
            return bool(float(cond))
        return False  # a check of the parameters: the C layer makes it before the call


@contextmanager
def tracing(ca):
    """geometry.OPS = SxOps for the duration (the cores call geometry's functions)."""
    saved = geometry.OPS
    geometry.OPS = SxOps(ca)
    try:
        yield
    finally:
        geometry.OPS = saved


class RecordingParams(Params):
    """contract.Params on symbols: reads entries as they are and records every check the
    core's __init__ makes (kind, parameter, message parts, traced quantities) instead of
    making it."""
    number = staticmethod(lambda v: v)

    def __init__(self, values):
        super().__init__(values)
        self.checks = []
        self._when = None  # (Boolean parameter, value) under which the checks are made

    def _record(self, check):
        check["when"] = self._when
        self.checks.append(check)

    def choose(self, name, if_true, if_false):
        if self._when is not None:
            raise CBuildError(f"nested Params.choose on {name!r} is not generated")
        try:
            self._when = (name, True)
            a = if_true()
            self._when = (name, False)
            b = if_false()
        finally:
            self._when = None
        if a is None and b is None:  # checks only
            return None
        return geometry.select(self.values[name] != 0, a, b)

    def check(self, name, failed, text, show=False, after=""):
        self._record({"kind": "condition", "name": name, "values": [failed], "text": text,
                      "show": bool(show), "after": after})

    def require_finite(self, names):
        self._record({"kind": "finite", "names": list(names)})

    def abs_at_least(self, name, floor, floor_name, what, unit, why):
        v = self.values[name]
        esc = lambda text: text.replace("%", "%%")
        self._record({"kind": "abs_at_least", "name": name, "values": [v, floor],
                      "text": f"{esc(what)} |%s| {esc(unit)} is below {esc(floor_name)} = %s "
                              f"{esc(unit)}{esc(why)}"})
        return v

    def require(self, name, problem, *args):
        kind = getattr(problem, "kind", None)
        if kind not in ("hurwitz",):
            raise CBuildError(f"parameter check {problem.__name__} of {name!r} has no C kind")
        self._record({"kind": kind, "name": name, "values": list(problem.traced(*args)),
                      "text": problem.text})

    def positive(self, name, what, unit="", why=""):
        v = self.values[name]
        self._record({"kind": "positive", "name": name, "values": [v],
                            "text": f"{what} must be > 0{' ' + unit if unit else ''}{why}, got "})
        return v

    def inertia(self, name, what):
        S = self.sym(name)
        ok = geometry.is_positive_definite_sym3(S)
        self._record({"kind": "inertia", "name": name, "values": [ok, *S],
                            "text": what})
        return S

    def rotation(self, name, what, tol):
        R = self.mat(name)
        self._record({"kind": "rotation", "name": name, "tol": float(tol),
                            "values": [geometry.orthonormality_error(R), geometry.det(R)],
                            "text": f"{what} is not a rotation matrix: "})
        return R


def trace(block):
    """(casadi Functions {name: Function}, recorded checks) of the block's core."""
    ca = require_casadi()
    core_class = blocks.block(block).core_class
    iface = core_class.interface
    p = ca.SX.sym("p", len(iface.parameters))
    x = ca.SX.sym("x", iface.n_states)
    u = ca.SX.sym("u", len(iface.inputs))
    t = ca.SX.sym("t")
    h = ca.SX.sym("h")
    t0 = ca.SX.sym("t0")  # the step's start (the substep at t is one of the step from t0)
    v = ca.SX.sym("v", iface.n_states + len(iface.inputs))  # a seed of (x, u)
    params = RecordingParams({n: p[k] for k, n in enumerate(iface.parameters)})
    xs = [x[k] for k in range(iface.n_states)]
    us = [u[k] for k in range(len(iface.inputs))]
    guards = {}
    with tracing(ca):
        ops = geometry.OPS
        core = core_class(params)  # records the checks, then _setup on symbols
        x0 = core.initial_state()
        if ops.guards:
            raise CBuildError(f"{block}: a run-time guard in _setup/initial_state is not generated")
        takes_t0 = "t0" in inspect.signature(core.substep).parameters
        calls = SharedCalls(ca, ops, core, block)  # TRACED_CALLS: called, not inlined
        with calls.installed():
            x1 = core.substep(t, h, xs, us, t0) if takes_t0 else core.substep(t, h, xs, us)
        guards["substep"] = ops.guards
        ops.guards = []
        exact = hasattr(core, "exact_step")
        if exact:  # a step mode: one exact_step over the whole step (core.exact)
            mode = core.exact
            ec, ec_ok = core.exact_constants(h)
            cs = ca.SX.sym("c", len(ec))
            xe = core.exact_step(t, h, xs, us, [cs[k] for k in range(len(ec))])
            if ops.guards:
                raise CBuildError(f"{block}: a run-time guard in exact_step is not generated")
        dx = core.derivatives(t, xs, us)  # inlined: the jvp's (AD through no call)
        guards["derivatives"] = ops.guards
        ops.guards = []
        dx_called = dx
        if calls:  # blk_derivatives calls what the substep's stages call
            with calls.installed():
                dx_called = core.derivatives(t, xs, us)
            if len(ops.guards) != len(guards["derivatives"]):
                raise CBuildError(f"{block}: the derivatives' guards differ with TRACED_CALLS")
            ops.guards = []
        y = core.outputs(t, xs, us)
        guards["outputs"] = ops.guards
    checks = params.checks
    cvals = [v if isinstance(v, ca.SX) else float(v) for c in checks for v in c.get("values", ())]
    offset = 0
    for c in checks:
        c["offset"] = offset
        offset += len(c.get("values", ()))
    vc = ca.vertcat

    def gvec(name):  # the guards' values in call order (one 0 when there is none)
        for k, g in enumerate(guards[name]):
            g["offset"] = sum(len(q["values"]) for q in guards[name][:k])
        return vc(*[v for g in guards[name] for v in g["values"]], 0)

    fns = {
        "blk_init": ca.Function("blk_init", [p], [vc(*x0)], ["p"], ["x0"]),
        "blk_checks": ca.Function("blk_checks", [p], [vc(*cvals)], ["p"], ["c"]),
        "blk_substep": ca.Function("blk_substep", [p, x, u, t, h, t0], [vc(*x1), gvec("substep")],
                                   ["p", "x", "u", "t", "h", "t0"], ["x1", "g"]),
        "blk_derivatives": ca.Function("blk_derivatives", [p, x, u, t],
                                       [vc(*dx_called), gvec("derivatives")],
                                       ["p", "x", "u", "t"], ["dx", "g"]),
        "blk_outputs": ca.Function("blk_outputs", [p, x, u, t], [vc(*y), gvec("outputs")],
                                   ["p", "x", "u", "t"], ["y", "g"]),
        # d(dx, y)/d(x, u) v, forward mode (fmi2GetDirectionalDerivative; the adjoint one
        # column at a time): a quarter of the dense Jacobian's instructions
        "blk_jvp": ca.Function(
            "blk_jvp", [p, x, u, t, v],
            [ca.densify(ca.jtimes(vc(vc(*dx), vc(*y)), vc(x, u), v))],
            ["p", "x", "u", "t", "v"], ["Jv"]),
    }
    if exact:
        fns["blk_step_mode"] = ca.Function("blk_step_mode", [p], [vc(mode)], ["p"], ["exact"])
        fns["blk_exact_prep"] = ca.Function("blk_exact_prep", [p, h], [vc(*ec), vc(ec_ok)],
                                            ["p", "h"], ["c", "ok"])
        fns["blk_exact_step"] = ca.Function("blk_exact_step", [p, x, u, t, h, cs], [vc(*xe)],
                                            ["p", "x", "u", "t", "h", "c"], ["x1"])
    # common subexpressions computed once (the same operations on the same operands: the
    # numbers do not change; about 25 % fewer instructions, a shorter gcc run)
    fns = {name: ca.Function(name, f.sx_in(), f.call(f.sx_in()), f.name_in(), f.name_out(),
                             {"cse": True})
           for name, f in fns.items()}
    for name, f in fns.items():
        if f.has_free():
            raise CBuildError(f"{block}: the traced {name} has free symbols {f.get_free()}")
    return fns, checks, guards
