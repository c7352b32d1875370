"""Shared parts of a traced function as CasADi functions of their own (compiled_trace.py,
docs/compiled.md, "Build time"): a core method named in the core's ``TRACED_CALLS`` (the
exosystem's attitude and offset rates, which each of the substep's four RKMK4 stages and
the derivatives call) is traced once as a casadi.Function and each call in the traced
substep and derivatives becomes a call node, so that the CodeGenerator writes its C once
and they call it.

The same operations on the same numbers as the inlined trace:

* the core's constants (the SX values ``_setup`` left on the core and on the objects it
  holds: the reference, the attitude reference, the gains, ...) are inputs of the shared
  function, computed once per substep by the caller as before (not once per stage), and
  so is what depends on them only and calls libm or divides (``extract_parametric``);
* an argument the method does not read is not passed;
* a value the caller knows as a constant (a Python number, None, a Boolean, a constant SX)
  is baked into the shared function, one function per pattern of constants, so that
  CasADi simplifies with it exactly as when inlined (0 * x, x + 0); the same for the
  shared function's constant results;
* one symbol per distinct SX node: where the inlined trace sees the same node twice (and
  CasADi simplifies x - x), the shared function does too.
"""
import types
from contextlib import contextmanager

from .c_plant import CBuildError

#: values whose attributes are not the core's constants (code, not data)
_CODE = (types.FunctionType, types.MethodType, types.BuiltinFunctionType, types.ModuleType, type)


def _flatten(value, leaves, index, ca):
    """The spec of value (nested lists/tuples) with each non-constant SX replaced by
    ('sx', k) (k: its slot, one per distinct node) and every other leaf kept as it is."""
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, [_flatten(v, leaves, index, ca) for v in value])
    if isinstance(value, ca.SX):
        if value.numel() != 1:
            raise CBuildError("a traced call with a non-scalar SX argument is not generated")
        if value.is_constant():
            return ("const", value)
        key = value.element_hash()
        if key not in index:
            index[key] = len(leaves)
            leaves.append(value)
        return ("sx", index[key])
    return ("py", value)


def _key(spec):
    """A hashable form of a spec (the constants by their repr: -0.0 and 0.0 differ)."""
    kind, v = spec
    if kind in ("list", "tuple"):
        return (kind, tuple(_key(s) for s in v))
    if kind == "const":
        return (kind, repr(float(v)))
    if kind == "py":
        return (kind, type(v).__name__, repr(v))
    return spec


def _build(spec, values):
    kind, v = spec
    if kind == "list":
        return [_build(s, values) for s in v]
    if kind == "tuple":
        return tuple(_build(s, values) for s in v)
    if kind == "sx":
        return values[v]
    return v


class _Constants:
    """The SX values on an object graph (the core's attributes, recursively through
    lists, tuples, dicts and the objects it holds) swapped for symbols while a shared
    function is traced, and put back after."""

    def __init__(self, ca, core):
        self.ca, self.core = ca, core
        self.syms, self.values, self._index, self._undo = [], [], {}, []

    def _swap(self, value, seen):
        ca = self.ca
        if isinstance(value, ca.SX):
            if value.numel() != 1 or value.is_constant():
                return value
            key = value.element_hash()
            if key not in self._index:
                self._index[key] = len(self.syms)
                self.syms.append(ca.SX.sym(f"k{len(self.syms)}"))
                self.values.append(value)
            return self.syms[self._index[key]]
        if isinstance(value, (list, tuple)):
            new = [self._swap(v, seen) for v in value]
            return value if all(a is b for a, b in zip(new, value)) else type(value)(new)
        if isinstance(value, dict):
            self._object(value, value, seen)
            return value
        if (hasattr(value, "__dict__") and not isinstance(value, (_CODE, SharedCall))
                and id(value) not in seen):
            seen.add(id(value))
            self._object(value.__dict__, value, seen)
        return value

    def _object(self, attrs, owner, seen):
        for name, old in list(attrs.items()):
            new = self._swap(old, seen)
            if new is not old:
                self._undo.append((attrs, name, old))
                attrs[name] = new

    def __enter__(self):
        self._object(self.core.__dict__, self.core, {id(self.core)})
        return self

    def __exit__(self, *exc):
        for attrs, name, old in reversed(self._undo):
            attrs[name] = old
        self._undo = []


class SharedCall:
    """core.<name> replaced, for one trace, by calls of a casadi.Function traced once per
    pattern of constant arguments (module docstring)."""

    def __init__(self, ca, ops, core, name, block):
        self.ca, self.ops, self.core, self.name, self.block = ca, ops, core, name, block
        self.method = getattr(core, name)
        self.functions = {}  # key of the argument spec -> (Function, captured values, out spec)

    def __call__(self, *args):
        ca = self.ca
        leaves = []
        spec = _flatten(args, leaves, {}, ca)
        key = _key(spec)
        entry = self.functions.get(key)
        if entry is None:
            entry = self.functions[key] = self._trace(spec, len(leaves), len(self.functions))
        f, captured, used, out_spec = entry
        res = f.call([ca.vertcat(*captured), ca.vertcat(*[leaves[k] for k in used])],
                     False, True)[0]
        return _build(out_spec, [res[k] for k in range(res.numel())])

    def _trace(self, spec, n, number):
        ca = self.ca
        a = ca.SX.sym("a", n)
        args = _build(spec, [a[k] for k in range(n)])
        n_guards = len(self.ops.guards)
        with _Constants(ca, self.core) as consts:
            out = self.method(*args)
        if len(self.ops.guards) != n_guards:
            raise CBuildError(f"{self.block}: {self.name} makes a run-time guard: a traced "
                              "call (TRACED_CALLS) with guards is not generated")
        leaves = []
        out_spec = _flatten(out, leaves, {}, ca)
        result = ca.vertcat(*leaves, 0)
        # what depends on the core's constants only (pow(T, k) of the offset's duration,
        # ...) is computed by the caller, once, as it is inlined: inputs of the function
        k = ca.vertcat(*consts.syms)
        extracted, values = [], ca.SX.zeros(1)
        if consts.syms:
            result, found, parametric = ca.extract_parametric(result, k)
            costly = [_costly(ca, e) for e in parametric]
            cheap = [j for j, c in enumerate(costly) if not c]
            if cheap:  # a product of two constants: a copy would cost what it saves
                result = ca.substitute([result], [ca.vertcat(*[found[j] for j in cheap])],
                                       [ca.vertcat(*[parametric[j] for j in cheap])])[0]
            keep = [j for j, c in enumerate(costly) if c]
            extracted = [found[j] for j in keep]
            values = ca.substitute([ca.vertcat(*[parametric[j] for j in keep], 0)], [k],
                                   [ca.vertcat(*consts.values)])[0]
        known = {s.element_hash(): v for s, v in zip(consts.syms, consts.values)}
        known.update((e.element_hash(), values[j]) for j, e in enumerate(extracted))
        # the symbols the results depend on: the arguments the method reads (the others
        # are not passed), the constants (passed as their values) and any outer symbol the
        # method reads (passed as itself)
        depends = ca.symvar(result)
        slot = {a[j].element_hash(): j for j in range(n)}
        used = sorted(slot[s.element_hash()] for s in depends if s.element_hash() in slot)
        inner = [s for s in depends if s.element_hash() not in slot]
        captured = [known.get(s.element_hash(), s) for s in inner]
        suffix = f"_{number}" if number else ""
        f = ca.Function(f"blk_{self.name.strip('_')}_call{suffix}",
                        [ca.vertcat(*inner), ca.vertcat(*[a[j] for j in used])],
                        [result[:len(leaves)]], ["k", "a"], ["r"], {"cse": True})
        return f, captured, used, out_spec


def _costly(ca, expr):
    """Whether expr (of the constants) calls a function of libm or divides: worth
    computing once in the caller and passing (a cheap one is left in the function)."""
    f = ca.Function("e", ca.symvar(expr), [expr])
    return any(f.instruction_id(j) in _COSTLY_OPS(ca) for j in range(f.n_instructions()))


def _COSTLY_OPS(ca):  # noqa: N802  (a table, built once casadi is imported)
    return {ca.OP_POW, ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_SQRT, ca.OP_DIV, ca.OP_EXP,
            ca.OP_LOG, ca.OP_ATAN2, ca.OP_ASIN, ca.OP_ACOS, ca.OP_ATAN}


class SharedCalls:
    """The core's TRACED_CALLS as SharedCall instances, one function cache for every trace
    of the block (the substep's stages and the derivatives call the same function)."""

    def __init__(self, ca, ops, core, block):
        self.core = core
        self.calls = {}
        for name in getattr(type(core), "TRACED_CALLS", ()):
            if not callable(getattr(core, name, None)):
                raise CBuildError(f"{block}: TRACED_CALLS names {name!r}, not a method of "
                                  "the core")
            self.calls[name] = SharedCall(ca, ops, core, name, block)

    def __bool__(self):
        return bool(self.calls)

    @contextmanager
    def installed(self):
        """The core's methods replaced by the calls on the instance for the duration."""
        for name, call in self.calls.items():
            setattr(self.core, name, call)
        try:
            yield
        finally:
            for name in self.calls:
                self.core.__dict__.pop(name, None)
