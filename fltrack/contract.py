"""Interface contracts: the one table of a block's variables and states, and the protocol
of a model core.

Each block (plant, exosystem, controller) declares its interface once, as an
:class:`Interface` built from :class:`Var` rows and :class:`State` rows.  The same table

* fixes the value references and the order of inputs, outputs and parameters
  seen by the model core (``Interface.inputs`` etc.), and the layout of its state vector
  (``Interface.states``, ``Interface.state_offsets``),
* is written into the FMU's modelDescription.xml by the build (FMI 3: the states too),
* is what the master checks connections against (via that modelDescription),
* generates the interface tables in docs/interfaces.md.

Every block's core implements :class:`ModelCore`.

Standard library only: this module is bundled into the FMUs.
"""
import math
from collections.abc import Sequence
from typing import NamedTuple, Protocol

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean")

#: SI units used by the contracts, as exponents of the SI base units
#: (kg, m, s, rad).  Every unit a Var names must be listed here.
UNITS = {
    "1": {},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "1/s4": {"s": -4},
    "1/s5": {"s": -5},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/s": {"kg": 1, "s": -1},
    "m": {"m": 1},
    "m.s": {"m": 1, "s": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/s": {"kg": 1, "m": 1, "s": -3},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
}


class ContractError(ValueError):
    """An interface table that contradicts itself."""


class Var:
    """One scalar variable of a block interface.

    causality: 'parameter' (fixed, set before initialization), 'input' or 'output'.
    unit: an SI unit from :data:`UNITS` ('1' for dimensionless) or '' where none applies.
    frame: 'world', 'body' or '' -- written into the description.
    feedthrough: for outputs, the input names the output depends on directly
        (algebraically, at the same instant); () means it depends only on the state.
    items: for an Integer parameter that enumerates choices, {value: label}.
    extension: None for a variable of the block's *core* contract (what the paper's block
        needs: every FMU that implements the block has it), else the name of the optional
        :class:`Extension` it belongs to (an FMU may lack it; at its start value it is inert).
    read_when: for an input the block reads only under a setting (:func:`read_when`),
        (parameter, value): read while that parameter equals value (value None: while it is
        away from its start value); None: always read.  An input nothing drives is a fault
        only where it is read (fltrack.master.undriven).
    """

    __slots__ = ("name", "causality", "type", "unit", "description", "start", "frame",
                 "feedthrough", "items", "group", "extension", "read_when")

    def __init__(self, name, causality, unit, description, start=None, type="Real", frame="",
                 feedthrough=(), items=None, group=None, extension=None):
        self.name = name
        self.causality = causality
        self.type = type
        self.unit = unit
        self.description = description
        self.start = start
        self.frame = frame
        self.feedthrough = tuple(feedthrough)
        self.items = dict(items) if items else None
        self.group = group or name
        self.extension = extension
        self.read_when = None

    def at_start(self, value) -> bool:
        """True if value is this variable's start value: a Boolean by truth (the texts
        "true"/"1" and "false"/"0" too), a number by value; False for what is neither."""
        try:
            if self.type == "Boolean":
                given = value.strip().lower() in ("true", "1") if isinstance(value, str) else value
                return bool(given) == bool(self.start)
            return float(value) == float(self.start)
        except (TypeError, ValueError):
            return False

    @property
    def full_description(self):
        if self.frame:
            return f"{self.description} [{self.frame} frame]"
        return self.description

    def __repr__(self):
        return f"Var({self.name!r}, {self.causality!r}, unit={self.unit!r})"


def vector(name, causality, unit, description, start=(0.0, 0.0, 0.0), frame="", feedthrough=(),
           size=None, extension=None):
    """Vars name[1] .. name[n] for one n-vector: n = size, else len(start), else 3 (a planar
    vehicle's vectors have 2 components)."""
    n = size if size is not None else (3 if start is None else len(start))
    if start is not None and len(start) != n:
        raise ContractError(f"{name}: {len(start)} start values for a {n}-vector")
    return [Var(f"{name}[{i + 1}]", causality, unit, f"{description}, component {i + 1}",
                start=None if start is None else float(start[i]), frame=frame,
                feedthrough=feedthrough, group=name, extension=extension)
            for i in range(n)]


def matrix3(name, causality, unit, description, start=None, frame="", feedthrough=(),
            extension=None):
    """Nine Vars name[i,j] for one 3x3 matrix (row-major)."""
    out = []
    for i in range(3):
        for j in range(3):
            s = None if start is None else float(start[3 * i + j])
            out.append(Var(f"{name}[{i + 1},{j + 1}]", causality, unit,
                           f"{description}, entry ({i + 1},{j + 1})", start=s, frame=frame,
                           feedthrough=feedthrough, group=name, extension=extension))
    return out


def symmetric3(name, causality, unit, description, start, extension=None):
    """Six Vars name[1,1], name[2,2], name[3,3], name[1,2], name[1,3], name[2,3] of a
    symmetric 3x3 matrix; start is (xx, yy, zz, xy, xz, yz)."""
    idx = ((1, 1), (2, 2), (3, 3), (1, 2), (1, 3), (2, 3))
    return [Var(f"{name}[{i},{j}]", causality, unit, f"{description}, entry ({i},{j}) = ({j},{i})",
                start=float(s), group=name, extension=extension)
            for (i, j), s in zip(idx, start)]


class Extension(NamedTuple):
    """An optional extension of a block's contract (actuator limits, anti-windup, formation
    inputs, ...): variables an FMU implementing only the block's core may lack.

    The extension is *inert* -- the block behaves as its core alone -- when its ``switch``
    parameter (if it has one) is at its start value, whatever its other variables hold;
    without a switch, when every one of its parameters and inputs is at its start value.
    Its outputs are then either absent or equal to what the core gives (each extension's
    description says which)."""
    name: str
    description: str
    switch: str = ""


def read_when(variables, parameter, value=None):
    """Mark inputs as read only while the parameter equals value (None: while it is away
    from its start value): :attr:`Var.read_when`.  Returns them, in place."""
    for v in ([variables] if isinstance(variables, Var) else variables):
        v.read_when = (parameter, value)
    return variables


def tagged(variables, extension):
    """variables (a list of Var, or one Var), each marked as belonging to the optional
    extension (an :class:`Extension` or its name); returns them, in place and in order (the
    table's order, hence the value references, does not change)."""
    name = extension if isinstance(extension, str) else extension.name
    for v in (variables if isinstance(variables, list) else [variables]):
        v.extension = name
    return variables


#: the optional extension of a block whose one numerical setting is its integrator's substep
#: limit (the parameter max_substep, start 0.01 s): the plants' and the exosystem's
SUBSTEP_NUMERICS = Extension(
    "numerics",
    "the integrator's substep limit max_substep: inert at its start value 0.01 s (an FMU "
    "without it integrates by its own numerics; a scenario that sets another value needs "
    "an FMU that has it); no outputs")


class State(NamedTuple):
    """A group of continuous states of a core, in state-vector order: size 1 (a scalar), 9
    (a row-major 3x3 matrix) or n (an n-vector), a unit of :data:`UNITS` and a description."""
    name: str
    size: int
    unit: str
    description: str


class Interface:
    """The ordered variable table of one block, and the layout of its core's state vector.

    The value reference of a variable is its position in ``variables``; the core
    sees inputs and outputs as flat lists in table order, and its continuous states as one
    flat list, ``states`` in order (``state_offsets[name]`` is where a group starts).
    """

    def __init__(self, model_name, description, variables, default_experiment=None, states=(),
                 extensions=(), version=1):
        self.model_name = model_name
        #: the version of the core contract: it never grows without a new version
        self.version = version
        #: {name: Extension}, the optional extensions in table order
        self.extensions = {e.name: e for e in extensions}
        self.description = description
        self.variables = []
        for v in variables:
            self.variables.extend(v if isinstance(v, list) else [v])
        self.default_experiment = default_experiment or {}
        self.index = {}
        for vr, v in enumerate(self.variables):
            if v.name in self.index:
                raise ContractError(f"{model_name}: variable {v.name!r} declared twice")
            self.index[v.name] = vr
        self._check()
        self._check_extensions()
        self.parameters = [v.name for v in self.variables if v.causality == "parameter"]
        self.inputs = [v.name for v in self.variables if v.causality == "input"]
        self.outputs = [v.name for v in self.variables if v.causality == "output"]
        self.input_vrs = [self.index[n] for n in self.inputs]
        self.output_vrs = [self.index[n] for n in self.outputs]
        self.parameter_vrs = [self.index[n] for n in self.parameters]
        self.has_feedthrough = any(v.feedthrough for v in self.variables)
        self.states = tuple(State(*row) for row in states)
        self.state_offsets = {}
        n = 0
        for st in self.states:
            where = f"{model_name}: state {st.name!r}"
            if st.name in self.state_offsets:
                raise ContractError(f"{where} declared twice")
            if not isinstance(st.size, int) or st.size < 1:
                raise ContractError(f"{where}: size {st.size!r}, not a whole number >= 1")
            if st.unit not in UNITS:
                raise ContractError(f"{where}: unit {st.unit!r} is not in contract.UNITS")
            if not st.description:
                raise ContractError(f"{where}: no description")
            self.state_offsets[st.name] = n
            n += st.size
        self.n_states = n

    def _check(self):
        for v in self.variables:
            where = f"{self.model_name}.{v.name}"
            if v.causality not in CAUSALITIES:
                raise ContractError(f"{where}: unknown causality {v.causality!r}")
            if v.type not in TYPES:
                raise ContractError(f"{where}: unknown type {v.type!r}")
            if v.unit and v.unit not in UNITS:
                raise ContractError(f"{where}: unit {v.unit!r} is not in contract.UNITS")
            if v.type == "Real" and not v.unit:
                raise ContractError(f"{where}: a Real needs a unit ('1' if dimensionless)")
            if not v.description:
                raise ContractError(f"{where}: no description")
            if v.causality in ("parameter", "input"):
                if v.start is None:
                    raise ContractError(f"{where}: a {v.causality} needs a start value")
                if v.type == "Real" and not math.isfinite(v.start):
                    raise ContractError(f"{where}: start value must be finite")
            elif v.start is not None:
                raise ContractError(f"{where}: an output is calculated and has no start value")
            for dep in v.feedthrough:
                if v.causality != "output":
                    raise ContractError(f"{where}: only outputs have feedthrough")
                if dep not in self.index or self.variables[self.index[dep]].causality != "input":
                    raise ContractError(f"{where}: feedthrough from {dep!r}, which is not an input")

    def _check_extensions(self):
        used = {}
        for v in self.variables:
            if v.extension is not None:
                if v.extension not in self.extensions:
                    raise ContractError(f"{self.model_name}.{v.name}: extension {v.extension!r} "
                                        "is not declared in the interface's extensions")
                used.setdefault(v.extension, []).append(v)
        for e in self.extensions.values():
            where = f"{self.model_name}: extension {e.name!r}"
            if e.name not in used:
                raise ContractError(f"{where} has no variables")
            if not e.description:
                raise ContractError(f"{where}: no description")
            if e.switch and not any(v.name == e.switch and v.causality == "parameter"
                                    for v in used[e.name]):
                raise ContractError(f"{where}: switch {e.switch!r} is not one of its parameters")

    def var(self, name):
        return self.variables[self.index[name]]

    @property
    def core(self):
        """The variables of the core contract, in table order."""
        return [v for v in self.variables if v.extension is None]

    def extension_variables(self, name):
        """The variables of the optional extension name, in table order."""
        return [v for v in self.variables if v.extension == name]

    def is_core(self, name):
        """True if the variable name belongs to the core contract."""
        return self.var(name).extension is None

    def inert(self, extension, values):
        """True if the optional extension is inert with values ({variable: value}, missing
        ones at their start values): its switch at its start value, or (no switch) every
        parameter and input of it at its start value."""
        e = self.extensions[extension]
        def at_start(v):
            return v.name not in values or v.at_start(values[v.name])
        if e.switch:
            return at_start(self.var(e.switch))
        return all(at_start(v) for v in self.extension_variables(extension)
                   if v.causality in ("parameter", "input"))

    def groups(self, causality):
        """Ordered (group name, [Var]) pairs of one causality: vectors stay together."""
        out = {}
        for v in self.variables:
            if v.causality == causality:
                out.setdefault(v.group, []).append(v)
        return list(out.items())

    def start_values(self):
        return {v.name: v.start for v in self.variables if v.start is not None}


class Params:
    """Read access to parameter values by name, with vector and matrix helpers."""

    def __init__(self, values):
        self.values = dict(values)

    def __getitem__(self, name):
        return self.values[name]

    #: how an entry of a vector or matrix is read (fltrack.build.compiled reads symbols as
    #: they are)
    number = staticmethod(float)

    def vec(self, name):
        num = self.number
        return tuple(num(self.values[f"{name}[{i}]"]) for i in (1, 2, 3))

    def mat(self, name):
        num = self.number
        return tuple(num(self.values[f"{name}[{i},{j}]"]) for i in (1, 2, 3) for j in (1, 2, 3))

    def sym(self, name):
        """A symmetric matrix given by its six entries, as a flat 3x3 tuple."""
        num = self.number
        g = lambda i, j: num(self.values[f"{name}[{i},{j}]"])
        xx, yy, zz, xy, xz, yz = g(1, 1), g(2, 2), g(3, 3), g(1, 2), g(1, 3), g(2, 3)
        return (xx, xy, xz, xy, yy, yz, xz, yz, zz)

    def positive(self, name, what, unit="", why=""):
        """The value of name, which must be > 0 (else a ParameterError naming it)."""
        v = self.values[name]
        if not v > 0.0:
            raise ParameterError(name, f"{what} must be > 0{' ' + unit if unit else ''}{why}, "
                                 f"got {v!r}")
        return v

    def inertia(self, name, what):
        """A symmetric positive-definite tensor from its six entries (else a ParameterError)."""
        from .geometry import is_positive_definite_sym3
        S = self.sym(name)
        if not is_positive_definite_sym3(S):
            rows = "; ".join(" ".join(f"{S[3 * i + j]:g}" for j in range(3)) for i in range(3))
            raise ParameterError(name, f"{what} [{rows}] is not positive definite")
        return S

    def rotation(self, name, what, tol):
        """The rotation matrix name (9 entries), orthonormal to within tol with det +1
        (else a ParameterError naming it)."""
        from .geometry import rotation_problem
        R = self.mat(name)
        why = rotation_problem(R, tol)
        if why:
            raise ParameterError(name, f"{what} is not a rotation matrix: {why}")
        return R

    def abs_at_least(self, name, floor, floor_name, what, unit, why):
        """The value of name, whose magnitude must be >= floor (else a ParameterError)."""
        v = self.values[name]
        if abs(v) < floor:
            raise ParameterError(name, f"{what} |{v!r}| {unit} is below {floor_name} = "
                                 f"{floor!r} {unit}{why}")
        return v

    def require(self, name, problem, *args):
        """problem(*args) is None, else a ParameterError naming name with its text (a problem
        fltrack.build.compiled can generate has ``kind`` and ``traced`` attributes: the C
        check and the traced quantities it tests)."""
        why = problem(*args)
        if why:
            raise ParameterError(name, why)

    def check(self, name, failed, text, show=False, after=""):
        """A ParameterError naming name if failed (a condition on the parameters, computed
        by the caller with comparisons and geometry.OPS.all/any so that it traces); its
        message is text, followed by repr of name's value and after if show."""
        if failed:
            raise ParameterError(name, f"{text}{self.values[name]!r}{after}" if show else text)

    def choose(self, name, if_true, if_false):
        """if_true() if the Boolean parameter name is true, else if_false() (only the one
        taken runs; fltrack.build.compiled runs both and records their checks as made only
        under that value of name)."""
        return if_true() if self.values[name] else if_false()

    def require_finite(self, names):
        """Every parameter in names is finite (else a ParameterError naming the first that
        is not)."""
        require_finite(self, names)


class ParameterError(ValueError):
    """A parameter value the model cannot run with; the message names the parameter."""

    def __init__(self, name, message):
        super().__init__(f"parameter '{name}': {message}")
        self.name = name


class ModelError(RuntimeError):
    """The model cannot continue (e.g. a singular control law); the message says why."""


def require_finite(params, names):
    for n in names:
        v = params[n]
        if not math.isfinite(v):
            raise ParameterError(n, f"value {v!r} is not finite")


class ModelCore(Protocol):
    """What every block's core provides (plant/quadrotor/core.py, exosystem/core.py, controller/quadrotor/core.py):
    the equations, no FMI.  The adapters (fmi2_runtime, fmi3_runtime), the in-process
    instances of the masters and the monolithic solution use only this.

    ``interface`` is the block's :class:`Interface`; states, inputs and outputs are flat
    sequences of floats in the orders it fixes.  Construction checks the parameters
    (``{name: value}``, every parameter of the interface) and raises :class:`ParameterError`
    naming the one at fault; the methods raise :class:`ModelError` where the model cannot
    go on (e.g. a singular control law)."""

    interface: Interface
    n_states: int

    def __init__(self, params: dict) -> None: ...

    def initial_state(self) -> list:
        """x(t0) from the parameters."""

    def derivatives(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """dx/dt at (t, x) with inputs u (the continuous-time model, for Model Exchange)."""

    def outputs(self, t: float, x: Sequence[float], u: Sequence[float]) -> list:
        """The outputs at (t, x, u), in ``interface.outputs`` order."""

    def step(self, t: float, h: float, x: Sequence[float], u: Sequence[float]) -> list:
        """x(t + h) from x(t) with u held over the step (the Co-Simulation step)."""
