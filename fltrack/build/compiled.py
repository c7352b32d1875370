"""Build fmus/compiled/<block>.fmu: a block as a compiled FMI 2.0 FMU (Model Exchange and
Co-Simulation) that needs no Python at run time, generated from the block's Python core; and
fmus/compiled/fmi3/<block>.fmu, the same generated C as an FMI 3.0 FMU (ME and CS).

Generation (docs/compiled.md):

1. **Trace the core.**  The core's functions are run once on CasADi SX symbols instead of
   floats: ``_setup(p)`` + ``initial_state()`` (the initial state from the parameters),
   ``substep(t, h, x, u)`` (one integration substep; the C layer repeats it
   ceil(h/max_substep) times, the count being a value branch), ``derivatives(t, x, u)``
   and ``outputs(t, x, u)``.  The parameters are symbols (inputs of every generated
   function), not numbers.  While tracing, ``fltrack.geometry.OPS`` is swapped for
   :class:`SxOps` (``if_else``, ``fmax``, ...), so the explicit guards of the core
   (``geometry.branch/select/fails``) become SX conditionals.
2. **Record the parameter checks.**  The core's ``__init__`` checks its parameters through
   ``contract.Params`` methods (``require_finite``, ``positive``, ``inertia``,
   ``rotation``).  :class:`RecordingParams` runs that ``__init__`` with symbols and records
   each check with its message parts and the traced quantities it tests; the C layer
   evaluates them in the same order and writes the same messages.
   A check under one value of a Boolean parameter (``Params.choose``) carries that
   condition.  The run-time checks of the traced equations (``geometry.guard``: the
   controller's thrust floor and zero crossing) are recorded per traced function as a
   second output ``g`` and a guard table; the C layer makes them after each call.
3. **Generate C.**  casadi.CodeGenerator writes the six functions (blk_init, blk_checks,
   blk_substep, blk_derivatives, blk_outputs, blk_jacobian = d(dx, y)/d(x, u) for
   fmi2GetDirectionalDerivative) to blk_gen.c; block.h holds the interface
   table (names, causalities, start values, value references = table order) and the
   check table; fltrack/build/c/fmi2_block.c is the one FMI 2.0 layer for every block,
   fmi3_block.c the FMI 3.0 one, both on block_core.c (what does not depend on the version).
4. **Compile and zip** (gcc -std=c99 -O2 -fPIC -shared, -lm; fixed zip dates and order).

CasADi is imported only here (host side); the generated C needs only libc and libm.
"""
import functools
import hashlib
import inspect

import json
import os
import re
import shutil
import subprocess
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path
from xml.etree import ElementTree as ET

from .. import __version__, blocks, geometry
from ..contract import Params
from ..fmi3_runtime import expand_states
from .c_plant import CBuildError, compiler_version, fmi2_header_dir, zip_bytes
from .fmi2 import model_description
from .fmi3 import derivative_unit

C_DIR = Path(__file__).parent / "c"
C_LAYER = C_DIR / "fmi2_block.c"
#: the C both FMI layers share (block_core.h: the state, the checks, the step, the Jacobian)
C_CORE = (C_DIR / "block_core.h", C_DIR / "block_core.c")
DEFAULT_OUT = blocks.FMU_DIR / "compiled"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wno-unused-parameter",
          "-Werror")
#: the blocks this build generates (the registry's compiled flag, fltrack/blocks.py)
COMPILED_BLOCKS = tuple(b.name for b in blocks.BLOCKS if b.compiled)
#: the parameter that sets the substep of the co-simulation step
SUBSTEP_PARAMETER = "max_substep"

def require_casadi():
    try:
        import casadi
    except ImportError:
        raise CBuildError("the compiled FMUs are generated with CasADi, which is not "
                          "installed (pip install casadi==3.8.2)") from None
    return casadi

def model_identifier(interface):
    """modelIdentifier and binary name: not the Python FMU's (a library's name is its id)."""
    return f"{interface.model_name}_compiled"

# ------------------------------------------------------------------ tracing
class SxOps:
    """geometry.OPS for CasADi SX symbols (a plain value passes through as for floats)."""

    def __init__(self, ca):
        self.ca = ca
        self.sqrt, self.sin, self.cos, self.abs = ca.sqrt, ca.sin, ca.cos, ca.fabs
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
        dx = core.derivatives(t, xs, us)
        guards["derivatives"] = ops.guards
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
                                       [vc(*dx), gvec("derivatives")],
                                       ["p", "x", "u", "t"], ["dx", "g"]),
        "blk_outputs": ca.Function("blk_outputs", [p, x, u, t], [vc(*y), gvec("outputs")],
                                   ["p", "x", "u", "t"], ["y", "g"]),
        # d(dx, y)/d(x, u), dense and column-major: fmi2GetDirectionalDerivative
        "blk_jacobian": ca.Function(
            "blk_jacobian", [p, x, u, t],
            [ca.densify(ca.jacobian(vc(vc(*dx), vc(*y)), vc(x, u)))],
            ["p", "x", "u", "t"], ["J"]),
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

# ------------------------------------------------------------------ C sources
def _c_str(s):
    """A C string literal (ASCII, no % formatting: the layer prints it with %s)."""
    return json.dumps(s, ensure_ascii=True)

def _c_double(v):
    return repr(float(v))

GUARD_KINDS = {"abs_floor": 2, "same_sign": 2}  # kind: number of message texts


def _guard_table(name, guards):
    rows = []
    for g in guards:
        if g["kind"] not in GUARD_KINDS or len(g["texts"]) != GUARD_KINDS[g["kind"]]:
            raise CBuildError(f"guard {g['kind']!r} with {len(g['texts'])} texts is not generated")
        texts = list(g["texts"]) + [""] * (2 - len(g["texts"]))
        rows.append(f"{{GUARD_{g['kind'].upper()}, {g['offset']}, {len(g['values'])}, "
                    f"{_c_str(texts[0])}, {_c_str(texts[1])}}}")
    return [f"#define N_{name.upper()}_GUARDS {len(guards)}",
            f"#define N_{name.upper()}_G {sum(len(g['values']) for g in guards) + 1}",
            f"static const Guard {name.upper()}_GUARDS[{max(1, len(guards))}] = {{"
            + (", ".join(rows) if rows else "{0, 0, 0, 0, 0}") + "};"]


BLOCK_H_FORMAT = """/* block.h -- the tables of one block for the FMI layers of fltrack's compiled FMUs
 * (fmi2_block.c; any other layer reads the same names).  Generated by fltrack.build.compiled.
 *   MODEL_NAME, N_VARS (the interface table's rows = value references 0 .. N_VARS-1),
 *   N_PAR, N_IN, N_OUT (parameters, inputs, outputs), N_X (continuous states);
 *   VAR_NAMES, VAR_CAUSALITY (0 parameter, 1 input, 2 output), VAR_START (every value is
 *   kept as a double), VAR_BOOLEAN / VAR_INTEGER (1: the variable is a Boolean / an Integer,
 *   0: a Real; Booleans and Integers are parameters, stored as 0.0/1.0 and whole numbers);
 *   PAR_VR, IN_VR, OUT_VR: the value references of the parameters, inputs, outputs in the
 *   order of the generated functions' p, u, y;
 *   SUBSTEP_PAR: the index in p of the substep parameter (max_substep);
 *   NONFINITE_TEXT: printf format of (t, h), the message of a non-finite state after a step;
 *   CHECKS[N_CHECKS]: the core's parameter checks in its order (Check: kind CHECK_*, par =
 *   index in p, name, text, tol, offset of its values in blk_checks' output, the names of a
 *   CHECK_FINITE, when_par/when_value: made only if p[when_par] != 0 is when_value, show:
 *   a CHECK_CONDITION's message also gives the parameter's value (%d for an Integer, else
 *   Python's repr) and then after);
 *   <F>_GUARDS[N_<F>_GUARDS], N_<F>_G: the run-time checks of the traced function F
 *   (SUBSTEP, DERIVATIVES, OUTPUTS) and the length of its guard output g;
 *   HAS_EXACT_STEP: 1 if the block has an exact step mode (blk_step_mode(p) -> exact,
 *   blk_exact_prep(p, h) -> (c[N_EXACT_C], ok), blk_exact_step(p, x, u, t, h, c) -> x1:
 *   one call over the whole step when exact != 0, c depends on p and h only);
 *   EXACT_RANGE_TEXT: printf format of (t, h), the message when ok is 0.
 * The generated functions (blk_gen.h): blk_init(p) -> x0, blk_checks(p) -> c,
 *   blk_substep(p, x, u, t, h, t0) -> (x1, g) (a substep over [t, t + h] of the step from
 *   t0), blk_derivatives(p, x, u, t) -> (dx, g), blk_outputs(p, x, u, t) -> (y, g),
 *   blk_jacobian(p, x, u, t) -> d(dx, y)/d(x, u) (dense, column-major). */"""


def block_header(block, checks, guards, n_exact=0, exact_text=""):
    """block.h: the interface table and the check and guard tables for the FMI layers
    (format: BLOCK_H_FORMAT, its header comment)."""
    iface = blocks.block(block).core_class.interface
    vr = {v.name: i for i, v in enumerate(iface.variables)}
    pindex = {n: k for k, n in enumerate(iface.parameters)}
    caus = {"parameter": 0, "input": 1, "output": 2}
    lines = [BLOCK_H_FORMAT,
             f"/* generated by fltrack.build.compiled from {block}/interface.py and {block}/core.py */",
             "#ifndef FLTRACK_BLOCK_H", "#define FLTRACK_BLOCK_H",
             f"#define MODEL_NAME {_c_str(iface.model_name)}",
             f"#define N_VARS {len(iface.variables)}",
             f"#define N_PAR {len(iface.parameters)}",
             f"#define N_IN {len(iface.inputs)}",
             f"#define N_OUT {len(iface.outputs)}",
             f"#define N_X {iface.n_states}",
             f"#define SUBSTEP_PAR {pindex[SUBSTEP_PARAMETER]}",
             f"#define N_CHECK_VALUES {sum(len(c.get('values', ())) for c in checks)}",
             f"#define N_CHECKS {len(checks)}",
             "static const char *const VAR_NAMES[N_VARS] = {"
             + ", ".join(_c_str(v.name) for v in iface.variables) + "};",
             "static const int VAR_CAUSALITY[N_VARS] = {"
             + ", ".join(str(caus[v.causality]) for v in iface.variables) + "};",
             "static const double VAR_START[N_VARS] = {"
             + ", ".join(_c_double(v.start if v.start is not None else 0.0)
                         for v in iface.variables) + "};",
             "static const int VAR_BOOLEAN[N_VARS] = {"
             + ", ".join("1" if v.type == "Boolean" else "0" for v in iface.variables) + "};",
             "static const int VAR_INTEGER[N_VARS] = {"
             + ", ".join("1" if v.type == "Integer" else "0" for v in iface.variables) + "};",
             "static const char *const STATE_NAMES[N_X] = {"
             + ", ".join(_c_str(name) for name, _, _ in expand_states(iface.states)) + "};",
             "static const int PAR_VR[N_PAR] = {" + ", ".join(str(vr[n]) for n in iface.parameters) + "};",
             "static const int IN_VR[N_IN] = {" + ", ".join(str(vr[n]) for n in iface.inputs) + "};",
             "static const int OUT_VR[N_OUT] = {" + ", ".join(str(vr[n]) for n in iface.outputs) + "};",
             "/* the model error of a non-finite state after a step (the core's ModelError) */",
             "#define NONFINITE_TEXT " + _c_str(nonfinite_text(block)),
             f"#define HAS_EXACT_STEP {1 if n_exact else 0}",
             f"#define N_EXACT_C {max(1, n_exact)}",
             "#define EXACT_RANGE_TEXT " + _c_str(exact_text),
             "enum { CHECK_FINITE, CHECK_POSITIVE, CHECK_INERTIA, CHECK_ROTATION, "
             "CHECK_ABS_AT_LEAST, CHECK_HURWITZ, CHECK_CONDITION };",
             "/* a check is made only if when_par < 0 or (parameter when_par != 0) == when_value */",
             "typedef struct { int kind; int par; const char *name; const char *text; double tol; "
             "int offset; int n_names; const int *names; int when_par; int when_value; int show; "
             "const char *after; } Check;",
             "/* the run-time checks of the traced functions (geometry.guard), in call order */",
             "enum { GUARD_ABS_FLOOR, GUARD_SAME_SIGN };",
             "/* a substep whose same_sign guard failed only at a stage is halved at most this "
             "often (geometry.STAGE_HALVINGS) */",
             f"#define STAGE_HALVINGS {geometry.STAGE_HALVINGS}",
             "typedef struct { int kind; int offset; int n; const char *text_a; const char *text_b; } Guard;"]
    for name in ("substep", "derivatives", "outputs"):
        lines += _guard_table(name, guards[name])
    rows = []
    for k, c in enumerate(checks):
        kind = "CHECK_" + c["kind"].upper()
        when = c.get("when")
        when = f"{pindex[when[0]]}, {int(when[1])}" if when else "-1, 0"
        if c["kind"] == "finite":
            idx = [pindex[n] for n in c["names"]]
            lines.append(f"static const int CHECK{k}_NAMES[{len(idx)}] = {{"
                         + ", ".join(map(str, idx)) + "};")
            rows.append(f"{{{kind}, -1, 0, 0, 0.0, 0, {len(idx)}, CHECK{k}_NAMES, {when}, 0, 0}}")
        else:
            rows.append(f"{{{kind}, {pindex.get(c['name'], -1)}, {_c_str(c['name'])}, "
                        f"{_c_str(c['text'])}, {_c_double(c.get('tol', 0.0))}, {c['offset']}, 0, 0, "
                        f"{when}, {int(c.get('show', False))}, {_c_str(c.get('after', ''))}}}")
    lines.append("static const Check CHECKS[N_CHECKS] = {" + ", ".join(rows) + "};")
    lines.append("#endif")
    return ("\n".join(lines) + "\n").encode()

#: the compiled exact step's refusal (the traced exp(A h) scales by at most 2^-TRACED_SQUARINGS)
EXACT_RANGE_TEXT = ("cannot make the exact step from t = %.6g s with h = %g s: |A h| is beyond "
                    "the range of the compiled exp(A h) (2^62)")


def nonfinite_text(block):
    """The core's message for a state that became non-finite in a step, as a printf format
    of (t, h): its ``NONFINITE_TEXT`` (plant: 'the vehicle state became non-finite in the
    step from t = %.6g s with h = %g s', fltrack.rigid_body's), else read from its step."""
    core = blocks.block(block).core_class
    if getattr(core, "NONFINITE_TEXT", None):   # the core names its printf format
        return core.NONFINITE_TEXT
    src = inspect.getsource(core.step)
    m = re.search(r'ModelError\(f"(the [a-z ]+ state became non-finite in the step from t = )'
                  r'\{t:\.6g\} s "\s*f"(with h = )\{h:g\} s"\)', src)
    if not m:  # the core has none: the Python FMU's runtime (fltrack/fmi2_runtime.py) says
        return ("the state became non-finite in the step from t = %.6g s (h = %g s); "
                "keeping the last finite outputs")
    return f"{m.group(1)}%.6g s {m.group(2)}%g s"

def generated_sources(block):
    """{name: bytes}: blk_gen.c/.h (CasADi), block.h (tables), block_core.c/.h and
    fmi2_block.c (the layer).  Traced once per block and process (the FMI 2 and the FMI 3
    FMU share them): a fresh dict each call."""
    return dict(_generated_sources(block))


@functools.lru_cache(maxsize=None)
def _generated_sources(block):
    ca = require_casadi()
    fns, checks, guards = trace(block)
    n_exact = fns["blk_exact_prep"].size1_out(0) if "blk_exact_prep" in fns else 0
    with tempfile.TemporaryDirectory(prefix="fltrack_gen_") as tmp:
        cg = ca.CodeGenerator("blk_gen.c", {"with_header": True})
        for f in fns.values():
            cg.add(f)
        cg.generate(tmp + os.sep)
        out = {n: (Path(tmp) / n).read_bytes() for n in ("blk_gen.c", "blk_gen.h")}
    out["block.h"] = block_header(block, checks, guards, n_exact, EXACT_RANGE_TEXT)
    for f in C_CORE:
        out[f.name] = f.read_bytes()
    out["fmi2_block.c"] = C_LAYER.read_bytes()
    return out

def instruction_counts(block):
    fns, _, _ = trace(block)
    return {n: f.n_instructions() for n, f in fns.items()}

# ------------------------------------------------------------------ model description
def compiled_model_description(block, guid):
    """modelDescription.xml: the FMI 2 CS description of the interface table (same value
    references) with the ModelExchange element, the states (value references after the
    table) and their derivatives."""
    iface = blocks.block(block).core_class.interface
    root = ET.fromstring(model_description(iface, guid))
    mid = model_identifier(iface)
    root.set("generationTool", f"fltrack {__version__} (fltrack.build.compiled, CasADi-generated C)")
    cs = root.find("CoSimulation")
    cs.set("modelIdentifier", mid)
    cs.set("needsExecutionTool", "false")
    cs.set("providesDirectionalDerivative", "true")
    me = ET.Element("ModelExchange", {
        "modelIdentifier": mid, "needsExecutionTool": "false",
        "completedIntegratorStepNotNeeded": "true", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true", "providesDirectionalDerivative": "true"})
    root.insert(list(root).index(cs), me)
    states = expand_states(iface.states)
    n_table, n = len(iface.variables), len(states)
    units = root.find("UnitDefinitions")
    have = {u.get("name") for u in units}
    mv = root.find("ModelVariables")
    for k, (name, unit, desc) in enumerate(states):
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": name, "valueReference": str(n_table + k),
            "description": f"continuous state {k + 1} of {n} (Model Exchange): {desc}",
            "causality": "local", "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": unit})
    for k, (name, unit, desc) in enumerate(states):
        dunit, exps = derivative_unit(unit)
        if dunit not in have:
            have.add(dunit)
            el = ET.SubElement(units, "Unit", {"name": dunit})
            if exps:
                ET.SubElement(el, "BaseUnit", {a: str(e) for a, e in exps.items()})
        sv = ET.SubElement(mv, "ScalarVariable", {
            "name": f"der({name})", "valueReference": str(n_table + n + k),
            "description": f"derivative of {name}", "causality": "local",
            "variability": "continuous", "initial": "calculated"})
        ET.SubElement(sv, "Real", {"unit": dunit, "derivative": str(n_table + k + 1)})
    units[:] = sorted(units, key=lambda u: u.get("name"))
    ms = root.find("ModelStructure")
    outs, iu = ms.find("Outputs"), ms.find("InitialUnknowns")
    index = {v.name: i + 1 for i, v in enumerate(iface.variables)}
    params = sorted(index[p] for p in iface.parameters)
    inputs = sorted(index[p] for p in iface.inputs)
    state_idx = [n_table + k + 1 for k in range(n)]
    # ME: an output depends on the states (and its feedthrough inputs)
    for el in outs:
        deps = sorted(set(state_idx) | {int(d) for d in el.get("dependencies").split()})
        el.set("dependencies", " ".join(map(str, deps)))
    der = ET.Element("Derivatives")
    for k in range(n):
        ET.SubElement(der, "Unknown", {"index": str(n_table + n + k + 1),
                                       "dependencies": " ".join(map(str, state_idx + inputs))})
    ms.insert(1, der)
    for k in range(n):  # the states (from the parameters) and their derivatives
        ET.SubElement(iu, "Unknown", {"index": str(n_table + k + 1),
                                      "dependencies": " ".join(map(str, params))})
    for k in range(n):
        ET.SubElement(iu, "Unknown", {"index": str(n_table + n + k + 1),
                                      "dependencies": " ".join(map(str, params + inputs))})
    iu[:] = sorted(iu, key=lambda e: int(e.get("index")))
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"

DOCUMENTATION = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name} (compiled)</title></head>
<body><h1>{name} (compiled)</h1>
<p>{description}</p>
<p>FMI 2.0 Model Exchange and Co-Simulation in C, generated by fltrack.build.compiled from
the block's Python core (traced with CasADi SX); no Python at run time.  A communication
step h makes ceil(h/max_substep) substeps of the core's integrator.  See docs/compiled.md
in the fltrack repository.</p></body></html>
"""

# ------------------------------------------------------------------ build
def compile_library(sources, out_path, cc="gcc", layer="fmi2_block.c"):
    """gcc the FMI layer (fmi2_block.c or fmi3_block.c: fmpy's c-code/ has both standards'
    headers), block_core.c and blk_gen.c into the shared library out_path."""
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the compiled FMUs need gcc")
    headers = fmi2_header_dir()
    with tempfile.TemporaryDirectory(prefix="fltrack_cc_") as tmp:
        for n, data in sources.items():
            (Path(tmp) / n).write_bytes(data)
        obj = Path(tmp) / "blk_gen.o"
        obj.write_bytes(_generated_object(cc, sources["blk_gen.c"], sources["blk_gen.h"]))
        _run_cc([cc, *CFLAGS, f"-I{headers}", f"-I{tmp}", str(Path(tmp) / layer),
                 str(Path(tmp) / "block_core.c"), str(obj), "-o", str(out_path), "-lm"])
    return Path(out_path)


def _run_cc(cmd):
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CBuildError(f"compiling the generated sources failed:\n{' '.join(cmd)}\n{proc.stderr}")


def clear_caches():
    """Forget the traced sources and compiled objects of this process (a test of the build's
    reproducibility traces and compiles again)."""
    _generated_sources.cache_clear()
    _generated_object.cache_clear()


@functools.lru_cache(maxsize=8)
def _generated_object(cc, gen_c, gen_h):
    """blk_gen.o (bytes) of the generated functions, compiled once per process for the FMI 2
    and the FMI 3 layer (the exosystem's blk_gen.c takes gcc minutes at -O2)."""
    with tempfile.TemporaryDirectory(prefix="fltrack_cc_") as tmp:
        (Path(tmp) / "blk_gen.c").write_bytes(gen_c)
        (Path(tmp) / "blk_gen.h").write_bytes(gen_h)
        obj = Path(tmp) / "blk_gen.o"
        _run_cc([cc, *(f for f in CFLAGS if f != "-shared"), "-c", f"-I{tmp}",
                 str(Path(tmp) / "blk_gen.c"), "-o", str(obj)])
        return obj.read_bytes()

def build_notes(cc, mid, layer="fmi2_block.c", standard="2.0"):
    return (f"{mid}.so was built with {compiler_version(cc)}:\n\n"
            f"    {cc} {' '.join(CFLAGS)} -I<FMI {standard} headers> {layer} block_core.c blk_gen.c "
            f"-o {mid}.so -lm\n\nblk_gen.c/.h: CasADi-generated from the block's Python core; "
            "block.h: the interface and check tables (fltrack.build.compiled).\n").encode()

def fmu_files(block, cc="gcc", reuse=None):
    """The FMU's members; reuse: an FMU built before, whose binary is kept if it was built
    from the same sources with the same compiler (_previous_binary)."""
    iface = blocks.block(block).core_class.interface
    return _fmu_files(block, cc, reuse, model_identifier(iface), generated_sources(block),
                      C_LAYER.name, "2.0", DOCUMENTATION, compiled_model_description, "linux64")


def _fmu_files(block, cc, reuse, mid, src, layer, standard, documentation, description,
               platform):
    """{archive path: bytes} of a compiled FMU of either standard: the generated sources src
    with the FMI layer `layer`, the build notes, the documentation, the model description
    (description(block, guid or token), the GUID hashing every other member but the
    binary), and binaries/<platform>/<mid>.so (compiled, or the one of reuse: fmu_files)."""
    iface = blocks.block(block).core_class.interface
    files = {f"sources/{n}": data for n, data in src.items()}
    files["sources/build.txt"] = build_notes(cc, mid, layer, standard)
    files["documentation/index.html"] = documentation.format(
        name=iface.model_name, description=iface.description).encode()
    digest = hashlib.sha256()
    for n in sorted(files):
        digest.update(n.encode() + b"\0" + files[n] + b"\0")
    guid = "{" + str(uuid.UUID(hex=digest.hexdigest()[:32])) + "}"
    files["modelDescription.xml"] = description(block, guid)
    binary = f"binaries/{platform}/{mid}.so"
    old = _previous_binary(reuse, files, binary)
    if old is not None:
        files[binary] = old
        return files
    with tempfile.TemporaryDirectory(prefix="fltrack_so_") as tmp:
        so = compile_library(src, Path(tmp) / f"{mid}.so", cc, layer=layer)
        files[binary] = so.read_bytes()
    return files


def _previous_binary(fmu, files, binary):
    """The binary of an FMU built before from the same sources (every other member the
    same bytes: the sources, the build notes with the compiler's version and flags, the
    model description whose GUID hashes them), else None: gcc is deterministic, so
    compiling again would give the same bytes (test_the_build_is_reproducible)."""
    import zipfile
    if fmu is None or not Path(fmu).is_file():
        return None
    try:
        with zipfile.ZipFile(fmu) as zf:
            if sorted(zf.namelist()) != sorted([*files, binary]):
                return None
            if any(zf.read(n) != data for n, data in files.items()):
                return None
            return zf.read(binary)
    except (OSError, zipfile.BadZipFile):
        return None

def build_compiled(block, out_dir=DEFAULT_OUT, cc="gcc", files=None):
    """Write out_dir/<block>.fmu; returns its path (CBuildError without casadi or gcc).
    files: the function giving the FMU's files (fmu_files, the FMI 2 FMU; fmu3_files)."""
    require_casadi()
    if shutil.which(cc) is None:
        raise CBuildError(f"C compiler {cc!r} not found on PATH: the compiled FMUs need gcc")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{block}.fmu"
    data = zip_bytes((files or fmu_files)(block, cc, reuse=path))
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return path

def build_all_compiled(out_dir=DEFAULT_OUT, cc="gcc"):
    return [build_compiled(b, out_dir, cc) for b in COMPILED_BLOCKS]

# ------------------------------------------------------------------ FMI 3.0
#: fmus/compiled/fmi3/<block>.fmu: the same generated functions under the FMI 3.0 layer
DEFAULT_OUT3 = DEFAULT_OUT / "fmi3"
C_LAYER3 = C_DIR / "fmi3_block.c"


def model_identifier3(interface):
    """modelIdentifier of the compiled FMI 3 FMU (neither the Python FMI 3 FMU's nor the
    compiled FMI 2 FMU's)."""
    return f"{interface.model_name}_compiled_fmi3"


def compiled_model_description3(block, token):
    """modelDescription.xml of the compiled FMI 3.0 FMU: the Python FMI 3 FMU's description
    (fltrack.build.fmi3.model_description3, from the same interface table: same variables,
    value references, units, states, ModelStructure) with this FMU's modelIdentifier, no
    execution tool, and the derivatives of the traced Jacobian (directional and adjoint)."""
    from .fmi3 import instance_class, model_description3
    iface = blocks.block(block).core_class.interface
    root = ET.fromstring(model_description3(iface, instance_class(block), token))
    root.set("generationTool", f"fltrack {__version__} (fltrack.build.compiled, CasADi-generated C)")
    for kind in ("ModelExchange", "CoSimulation"):
        el = root.find(kind)
        el.set("modelIdentifier", model_identifier3(iface))
        el.set("needsExecutionTool", "false")
        el.set("providesDirectionalDerivatives", "true")
        el.set("providesAdjointDerivatives", "true")
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


DOCUMENTATION3 = DOCUMENTATION.replace("FMI 2.0 Model Exchange", "FMI 3.0 Model Exchange")


def fmu3_files(block, cc="gcc", reuse=None):
    """{archive path: bytes} of the compiled FMI 3 FMU: the FMI 2 FMU's generated sources
    with fmi3_block.c for fmi2_block.c; reuse as for fmu_files."""
    iface = blocks.block(block).core_class.interface
    src = generated_sources(block)
    del src[C_LAYER.name]
    src[C_LAYER3.name] = C_LAYER3.read_bytes()
    return _fmu_files(block, cc, reuse, model_identifier3(iface), src, C_LAYER3.name, "3.0",
                      DOCUMENTATION3, compiled_model_description3, "x86_64-linux")


def build_compiled3(block, out_dir=DEFAULT_OUT3, cc="gcc"):
    """Write out_dir/<block>.fmu, the compiled FMI 3.0 ME + CS FMU; returns its path
    (CBuildError without casadi or gcc)."""
    return build_compiled(block, out_dir, cc, files=fmu3_files)


def build_all_compiled3(out_dir=DEFAULT_OUT3, cc="gcc"):
    return [build_compiled3(b, out_dir, cc) for b in COMPILED_BLOCKS]


if __name__ == "__main__":  # python -m fltrack.build.compiled [OUT_DIR]
    import sys
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_OUT
    for p in build_all_compiled(out) + build_all_compiled3(out / "fmi3"):
        print(p)
