"""Typed, batched get and set of an FMU's variables by name, for the instances whose read
outputs or connected inputs are not all scalar Real / Float64: FMI 2 Integer, Enumeration
and Boolean; FMI 3 Float32, Int8 .. UInt64, Enumeration and Boolean; FMI 3 array elements.

The masters' stepping paths stay as they are for the all-scalar-Real case (one fmi2GetReal
/ fmi3GetFloat64 on preallocated buffers); an instance with anything else reads through a
:class:`Reader` (one getter call per FMI type, an array's values fetched whole by its one
value reference) and sets inputs through a :class:`Writer` (an array set whole: its other
elements keep their start values or the values given as parameters).

Values as they come back, and as results.csv holds them: Real and Float types as Python
floats, integer and enumeration types as Python ints, Booleans as the ints 0 and 1 (so a
column reads as numbers in numpy and pandas; docs/byo_block.md, *Recording and arrays*).
"""
import ctypes
import math

from .errors import MasterError
from .fmi_log import FMI_WARNING

_FMI2 = {"Real": ("fmi2GetReal", "fmi2SetReal", ctypes.c_double),
         "Integer": ("fmi2GetInteger", "fmi2SetInteger", ctypes.c_int32),
         "Enumeration": ("fmi2GetInteger", "fmi2SetInteger", ctypes.c_int32),
         "Boolean": ("fmi2GetBoolean", "fmi2SetBoolean", ctypes.c_int32)}
_FMI3 = {t: (f"fmi3Get{t}", f"fmi3Set{t}", c) for t, c in (
    ("Float64", ctypes.c_double), ("Float32", ctypes.c_float), ("Int8", ctypes.c_int8),
    ("UInt8", ctypes.c_uint8), ("Int16", ctypes.c_int16), ("UInt16", ctypes.c_uint16),
    ("Int32", ctypes.c_int32), ("UInt32", ctypes.c_uint32), ("Int64", ctypes.c_int64),
    ("UInt64", ctypes.c_uint64), ("Boolean", ctypes.c_bool))}
_FMI3["Enumeration"] = ("fmi3GetInt64", "fmi3SetInt64", ctypes.c_int64)

#: the values an integer type holds (FMI 2 Integer and Enumeration: fmi2Integer, int32; FMI 3
#: by type, its Enumeration an Int64); a value outside is refused before it reaches an FMU
#: (ctypes would wrap it: 4294967297 into an int32 is 1)
INTEGER_RANGES = {t: (-(1 << (n - 1)), (1 << (n - 1)) - 1) if t[0] == "I" else (0, (1 << n) - 1)
                  for t, n in (("Int8", 8), ("UInt8", 8), ("Int16", 16), ("UInt16", 16),
                               ("Int32", 32), ("UInt32", 32), ("Int64", 64), ("UInt64", 64))}
#: the largest finite Real (a C double); a larger integer given for a Real is refused
REAL_MAX = 1.7976931348623157e308


def shown(value) -> str:
    """A value for a message: a long integer by its first digits and its length."""
    text = repr(value)
    return text if len(text) <= 24 else f"{text[:12]}...{text[-4:]} ({len(text)} digits)"


def value_refused(value, var, fmi_version="2.0") -> str | None:
    """Why a number (an int or a float of a parameter value) cannot be given to the variable
    var (a ModelVar: its type and fmi_type), or None: an integer type's value outside the
    type's range, a Real's value beyond a double's (a 400-digit integer) or not finite."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if var.type == "Real":
        if isinstance(value, int):
            return None if abs(value) <= REAL_MAX else (
                f"value {shown(value)} is beyond the range of a Real (|x| <= {REAL_MAX:.6g})")
        return None if math.isfinite(value) else f"value {value!r} is not finite"
    if var.type not in ("Integer", "Enumeration"):
        return None
    if isinstance(value, float) and not value.is_integer():
        return None   # the type check names it
    kind = var.fmi_type if var.fmi_type in INTEGER_RANGES else (
        "Int64" if var.type == "Enumeration" and not fmi_version.startswith("2") else "Int32")
    lo, hi = INTEGER_RANGES[kind]
    if lo <= int(value) <= hi:
        return None
    named = (f"FMI 2 {var.type} (a 32-bit int)" if fmi_version.startswith("2")
             else f"{var.fmi_type or kind}")
    return f"value {shown(value)} is out of the range of {named}: {lo} .. {hi}"


#: the types the masters read and record (ModelVar.type: FMI 2 names, FMI 3 mapped by
#: model_info.TYPE_NAMES); String, Binary and Clock are not
RECORDABLE = ("Real", "Integer", "Enumeration", "Boolean")


def as_recorded(type_, value):
    """A value of a variable of type_ (ModelVar.type) as a typed read gives it: a float for
    Real, an int for Integer and Enumeration, 0 or 1 for Boolean."""
    if type_ == "Boolean":
        return int(bool(value))
    if type_ in ("Integer", "Enumeration"):
        return int(value)
    return float(value)


def _key(v, v3):
    return (v.fmi_type or "Float64") if v3 else v.type


def is_plain(info, names, v3) -> bool:
    """True if every variable named is a scalar Real (FMI 2) / Float64 (FMI 3): the
    masters' fast buffers apply."""
    want = "Float64" if v3 else "Real"
    return all(info.variables[n].index < 0 and _key(info.variables[n], v3) == want
               for n in names)


def _table(v, v3, name):
    entry = (_FMI3 if v3 else _FMI2).get(_key(v, v3))
    if entry is None:
        raise MasterError(f"'{name}' is of type {v.fmi_type or v.type}, which the masters do not "
                          "read or set", variable=name)
    return entry


def _converter(ctype):
    if ctype in (ctypes.c_double, ctypes.c_float):
        return float
    if ctype is ctypes.c_bool or ctype is ctypes.c_int32:
        return None   # decided by the variable's type (FMI 2 Boolean is an int)
    return int


def _size(v):
    return math.prod(v.shape) if v.index >= 0 else 1


class _Groups:
    """The named variables grouped by FMI function: per group its distinct value
    references (an array once) and, per name, (group, position of its value)."""

    def __init__(self, info, names, v3, setter):
        self.groups = {}     # function name -> [vrs, n values, ctype]
        self.where = []      # per name: (function name, position)
        for n in names:
            v = info.variables[n]
            get, put, ctype = _table(v, v3, n)
            g = self.groups.setdefault(put if setter else get, [[], {}, 0, ctype])
            if v.vr not in g[1]:
                g[1][v.vr] = g[2]
                g[0].append(v.vr)
                g[2] += _size(v)
            self.where.append((put if setter else get, g[1][v.vr] + max(v.index, 0)))

    def calls(self, f, c, v3):
        """[(function name, bound call, values buffer)] of the groups."""
        out = {}
        for fname, (vrs, _, n, ctype) in self.groups.items():
            vr = (ctypes.c_uint32 * len(vrs))(*vrs)
            buf = (ctype * n)()
            fn = f[fname]
            if v3:
                call = (lambda fn=fn, vr=vr, buf=buf, k=len(vrs), n=n: fn(c, vr, k, buf, n))
            else:
                call = (lambda fn=fn, vr=vr, buf=buf, k=len(vrs): fn(c, vr, k, buf))
            out[fname] = (call, buf)
        return out


class Reader:
    """read(t): the values of the named variables, in their order (see the module)."""

    def __init__(self, f, c, info, names, v3, check):
        groups = _Groups(info, names, v3, setter=False)
        self._calls = groups.calls(f, c, v3)
        self._check = check
        self._picks = []
        for n, (fname, pos) in zip(names, groups.where):
            conv = _converter(groups.groups[fname][3])
            if conv is None:
                conv = (lambda x: int(bool(x))) if info.variables[n].type == "Boolean" else int
            self._picks.append((self._calls[fname][1], pos, conv))

    def read(self, t=None) -> list:
        for fname, (call, _) in self._calls.items():
            st = call()
            if st > FMI_WARNING:
                self._check(st, fname, t)
        return [conv(buf[pos]) for buf, pos, conv in self._picks]


class Writer:
    """write(values, t): the named (Real) inputs set to values, each FMI type with one call;
    an array's elements not named keep the values of known ({element: value}: parameters
    given) or their start values (0.0 if none)."""

    def __init__(self, f, c, info, names, v3, check, known=None):
        groups = _Groups(info, names, v3, setter=True)
        self._calls = groups.calls(f, c, v3)
        self._check = check
        known = known or {}
        for fname, (vrs, at, n, ctype) in groups.groups.items():
            buf = self._calls[fname][1]
            for arr in info.arrays.values():
                if arr.vr in at:
                    for k, (name, start) in enumerate(zip(arr.elements, arr.start)):
                        value = known.get(name, start)
                        try:
                            buf[at[arr.vr] + k] = _number(value, ctype)
                        except (TypeError, ValueError):
                            buf[at[arr.vr] + k] = _number(0, ctype)
        self._puts = [(self._calls[fname][1], pos) for fname, pos in groups.where]

    def write(self, values, t=None):
        for (buf, pos), value in zip(self._puts, values):
            buf[pos] = value
        for fname, (call, _) in self._calls.items():
            st = call()
            if st > FMI_WARNING:
                self._check(st, fname, t)


def _number(x, ctype):
    """A value (a number, a bool, or the text of a start attribute) as ctype takes it."""
    if ctype is ctypes.c_bool:
        return x.strip().lower() in ("true", "1") if isinstance(x, str) else bool(x)
    if ctype in (ctypes.c_double, ctypes.c_float):
        return float(x)
    if isinstance(x, str):
        x = x.strip()
        return int(x) if x.lstrip("+-").isdigit() else int(float(x))
    return int(x)


def array_values(info, values):
    """Parameter values {variable: value} split into (scalars {variable: value}, arrays
    [(ArrayVar, [value per element])]): the elements given of an array, the others at
    the values of the start attribute -- an FMI 3 array is set whole."""
    scalars, arrays = {}, {}
    for var, value in values.items():
        v = info.variables[var]
        if v.index < 0:
            scalars[var] = value
        else:
            arrays.setdefault(v.array, {})[v.index] = value
    out = []
    for name, given in arrays.items():
        arr = info.arrays[name]
        full = []
        for k, start in enumerate(arr.start):
            value = given.get(k, start)
            if value is None:
                raise MasterError(f"parameter '{arr.elements[k]}': array '{name}' declares no "
                                  "start value for it, so every element must be given",
                                  variable=arr.elements[k])
            full.append(value)
        out.append((arr, full))
    return scalars, out


def fmi3_set_array(f, c, arr, values):
    """(status, function name) of setting the whole FMI 3 array arr to values (one per
    element, row-major), by the array's type."""
    _, fname, ctype = _FMI3.get(arr.fmi_type, (None, None, None))
    if fname is None:
        raise MasterError(f"array '{arr.name}' is of type {arr.fmi_type}, which the masters do "
                          "not set", variable=arr.name)
    vals = (ctype * len(values))(*[_number(x, ctype) for x in values])
    st = f[fname](c, (ctypes.c_uint32 * 1)(arr.vr), 1, vals, len(values))
    return st, fname


def attach(inst, raw, component, inputs, outputs, v3, known=None):
    """Give a co-simulation FMU instance (FmuInstance, Fmu3Instance: _check, _out_val,
    _in_val, _n_in) typed reads and writes where its outputs or inputs are not all scalar
    Real: get_outputs then returns the typed values (and fills _out_val with them as
    doubles, the buffer other instances' inputs are copied from), set_buffered_inputs
    sets _in_val through a Writer.  Plain instances keep their class's fast methods."""
    for name in ("get_outputs", "set_buffered_inputs"):
        inst.__dict__.pop(name, None)

    def check(st, fname, t):
        inst._check(st, fname, t)
    if not is_plain(inst.info, outputs, v3):
        reader = Reader(raw, component, inst.info, outputs, v3, check)
        out_val = inst._out_val

        def get_outputs(t):
            values = reader.read(t)
            for k, x in enumerate(values):
                out_val[k] = x
            return values
        inst.get_outputs = get_outputs
    if not is_plain(inst.info, inputs, v3):
        writer = Writer(raw, component, inst.info, inputs, v3, check, known)
        in_val, n = inst._in_val, inst._n_in
        inst.set_buffered_inputs = lambda t: writer.write(in_val[:n], t)
