"""What the masters know of a model before loading it: its variables and which inputs each
output depends on directly, read from an FMU's modelDescription.xml (FMI 2.0 or 3.0) or
from one of fltrack's interface tables."""
import dataclasses
import os
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from ..blocks import not_a_file
from .errors import MasterError
from .units import UnitDef, contract_unit, unit_definitions, variable_unit


@dataclass
class ModelVar:
    name: str
    vr: int
    causality: str
    type: str
    unit: str = ""
    variability: str = ""
    start: object = None
    #: the unit by its definition (exponents, factor, offset), None if none is declared
    unit_def: UnitDef | None = None
    #: the type as the FMU names it (FMI 3: Float64, Int32, ...; FMI 2 as type)
    fmi_type: str = ""
    #: an element of an FMI 3 array: the array's name and shape and this element's position
    #: in it (row-major, from 0); the element's name is array[i] or array[i,j] (from 1)
    array: str = ""
    shape: tuple = ()
    index: int = -1
    #: the variable's description attribute ("" if it has none)
    description: str = ""


@dataclass
class ArrayVar:
    """An FMI 3 array variable (<Dimension>): its elements are ModelVars named array[i, ...]
    (elements, row-major) in ModelInfo.variables; the array itself is set and read whole."""
    name: str
    vr: int
    causality: str
    type: str
    fmi_type: str
    shape: tuple
    elements: tuple
    #: per element, its start value (None if the array declares none)
    start: tuple
    #: the structural parameters (Dimension valueReference) that fix the shape, by name
    structural: tuple = ()


@dataclass
class ModelInfo:
    """What the master needs to know of one model: its variables and which inputs each
    output depends on directly (None: not declared, assume all)."""
    model_name: str
    variables: dict
    feedthrough: dict = field(default_factory=dict)
    fmi_version: str = "2.0"
    guid: str = ""
    model_identifier: str = ""
    can_cs: bool = True
    can_me: bool = False
    me_model_identifier: str = ""
    n_states: int = 0
    n_event_indicators: int = 0
    #: FMU state get/set (fmi2GetFMUstate / fmi3GetFMUState) declared by the interface used
    can_get_state: bool = False
    #: outputs whose ModelStructure entry gives no dependencies (FMI rule: all inputs)
    undeclared: frozenset = frozenset()
    #: the continuous states' names in state-vector order (ModelStructure/Derivatives) and
    #: the value references of the states and of their derivatives
    state_names: tuple = ()
    state_vrs: tuple = ()
    derivative_vrs: tuple = ()
    #: Model Exchange: providesDirectionalDerivative (FMI 2) / providesDirectionalDerivatives
    #: (FMI 3) -- fmi2/fmi3GetDirectionalDerivative gives exact partial derivatives
    me_directional_derivatives: bool = False
    #: FMI 3 arrays by name (their elements are in variables)
    arrays: dict = field(default_factory=dict)
    #: FMI 3: the Clock variables, and the structural parameters (Dimension valueReference)
    clocks: tuple = ()
    structural: frozenset = frozenset()
    #: FMI 3: the FMU has a ScheduledExecution interface
    can_se: bool = False
    #: the model description's generationTool (a known tool's defects are worked around)
    generation_tool: str = ""

    def depends(self, output: str) -> set:
        deps = self.feedthrough.get(output)
        if deps is None:
            return {n for n, v in self.variables.items() if v.causality == "input"}
        return deps

    def feeding_inputs(self, outputs=None) -> set:
        """The inputs some output (of ``outputs``, if given: the ones a master reads)
        depends on directly (at the same instant)."""
        out = set()
        for name, v in self.variables.items():
            if v.causality == "output" and (outputs is None or name in outputs):
                out |= self.depends(name)
        return out


#: limits of what a master reads from an FMU before fmpy parses its model description (a
#: parsed variable costs about 2 kB: 10^6 of them took 2.2 GB); environment variables raise them
LIMITS = {"FLTRACK_MAX_MODEL_DESCRIPTION_MB": 64, "FLTRACK_MAX_VARIABLES": 200_000}

#: the start of a variable element: FMI 2 ScalarVariable, FMI 3 the type-named elements
_VARIABLE_TAGS = {
    "2": re.compile(rb"<ScalarVariable[\s>/]"),
    "3": re.compile(rb"<(?:Float32|Float64|Int8|UInt8|Int16|UInt16|Int32|UInt32|Int64|UInt64"
                    rb"|Boolean|String|Binary|Enumeration|Clock)[\s>/]")}


def _limit(name):
    raw = os.environ.get(name)
    if raw is None:
        return LIMITS[name]
    try:
        value = int(raw)
    except ValueError:
        raise MasterError(f"environment variable {name} = {raw!r} is not a whole number") from None
    if value <= 0:
        raise MasterError(f"environment variable {name} = {raw!r} must be > 0")
    return value


def check_model_description_size(path: Path):
    """Refuse an FMU whose modelDescription.xml is larger than the limit (read, not taken
    from the zip header) or declares more variables than the limit (counted in the bytes,
    before anything is parsed).  Errors name the FMU, the figure, the limit and the
    environment variable that raises it.  A file that is no zip is left to fmpy."""
    max_mb = _limit("FLTRACK_MAX_MODEL_DESCRIPTION_MB")
    max_vars = _limit("FLTRACK_MAX_VARIABLES")
    max_bytes = max_mb << 20
    try:
        with zipfile.ZipFile(path) as zf:
            try:
                info = zf.getinfo("modelDescription.xml")
            except KeyError:
                return
            if info.file_size > max_bytes:
                size = info.file_size
                data = None
            else:
                with zf.open(info) as fh:
                    data = fh.read(max_bytes + 1)
                size = len(data)
    except (zipfile.BadZipFile, OSError):
        return
    if size > max_bytes:
        raise MasterError(f"FMU {path}: modelDescription.xml has {size / 2 ** 20:.1f} MB, more "
                          f"than the limit of {max_mb} MB (FLTRACK_MAX_MODEL_DESCRIPTION_MB "
                          "raises it)")
    version = "3" if re.search(rb'fmiVersion\s*=\s*["\']3', data[:65536]) else "2"
    n = sum(1 for _ in _VARIABLE_TAGS[version].finditer(data))   # no list of 10^6 matches
    if n > max_vars:
        raise MasterError(f"FMU {path}: modelDescription.xml declares {n} variables, more than "
                          f"the limit of {max_vars} (FLTRACK_MAX_VARIABLES raises it)")


#: the root element's start tag up to the next element (an attribute value holds no '<',
#: but may hold a '>')
_ROOT_TAG = re.compile(rb"<fmiModelDescription[\s>/]([^<]*)")
_VERSION = re.compile(rb"""\bfmiVersion\s*=\s*["']([^"']*)["']""")


def description_problem(path, zip_errors=True) -> str | None:
    """What makes a file no FMU the masters can read, said before fmpy parses it (whose
    errors for these are a KeyError or a NoneType message), or None: no zip archive (with
    zip_errors), no modelDescription.xml, no fmiVersion, an FMI version other than 2.0 or
    3.x, or a version whose variable elements are the other version's."""
    try:
        with zipfile.ZipFile(path) as zf:
            try:
                with zf.open("modelDescription.xml") as fh:
                    head = fh.read(1 << 20)
            except KeyError:
                return "no modelDescription.xml in the archive (not an FMU)"
    except (zipfile.BadZipFile, OSError) as exc:
        return f"not an FMU (not a zip archive: {exc})" if zip_errors else None
    root = _ROOT_TAG.search(head)
    if root is None:
        return "modelDescription.xml has no <fmiModelDescription> element"
    version = _VERSION.search(root.group(1))
    if version is None:
        return "modelDescription.xml declares no fmiVersion (FMI 2.0 and 3.0 FMUs do)"
    v = version.group(1).decode(errors="replace")
    if v != "2.0" and not v.startswith("3."):
        return f"FMI {v}: fltrack's masters run FMI 2.0 and 3.0 FMUs only"
    fmi2, fmi3 = (bool(_VARIABLE_TAGS[k].search(head)) for k in ("2", "3"))
    if v == "2.0" and fmi3 and not fmi2:
        return ("modelDescription.xml declares fmiVersion=\"2.0\" but its variables are FMI 3.0 "
                "elements (<Float64>, <Int32>, ...; FMI 2.0 has <ScalarVariable>): the version "
                "and the content disagree")
    if v != "2.0" and fmi2 and not fmi3:
        return (f"modelDescription.xml declares fmiVersion=\"{v}\" but its variables are FMI "
                "2.0 <ScalarVariable> elements: the version and the content disagree")
    return None


def model_info_from_fmu(path: str | Path) -> ModelInfo:
    """ModelInfo from an FMU's modelDescription.xml (via fmpy), after the size limits
    (:func:`check_model_description_size`)."""
    from fmpy import read_model_description
    path = Path(path)
    if not path.is_file():
        raise MasterError(not_a_file(path, "FMU"))
    check_model_description_size(path)
    problem = description_problem(path, zip_errors=False)
    if problem:
        raise MasterError(f"FMU {path}: {problem}")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise MasterError(f"FMU {path} cannot be read (corrupt or not an FMU): {exc}") from None
    units = unit_definitions(md)
    variables, arrays = {}, {}
    by_vr = {v.valueReference: v for v in md.modelVariables}
    structural = set()
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType else "") or ""
        var = ModelVar(v.name, v.valueReference, v.causality, TYPE_NAMES.get(v.type, v.type),
                       unit, v.variability, v.start, variable_unit(units, v), v.type,
                       description=v.description or "")
        if not getattr(v, "dimensions", None):
            variables[v.name] = var
            continue
        sizes = [by_vr[d.valueReference] if d.start is None else None for d in v.dimensions]
        by = tuple(d.name for d in sizes if d is not None)
        structural.update(by)
        shape = tuple(getattr(v, "shape", ()) or ())
        names = element_names(v.name, shape)
        starts = _array_start(v.start, len(names))
        for k, n in enumerate(names):
            variables.setdefault(n, dataclasses.replace(var, name=n, start=starts[k],
                                                        array=v.name, shape=shape, index=k))
        arrays[v.name] = ArrayVar(v.name, v.valueReference, v.causality, var.type, v.type,
                                  shape, tuple(names), starts, by)
    feed = {}
    for u in md.outputs:
        deps = (None if u.dependencies is None
                else {e for d in u.dependencies if d.causality == "input"
                      for e in (arrays[d.name].elements if d.name in arrays else (d.name,))})
        for name in (arrays[u.variable.name].elements if u.variable.name in arrays
                     else (u.variable.name,)):
            feed[name] = deps
    outputs = [n for n, v in variables.items() if v.causality == "output"]
    undeclared = frozenset(n for n in outputs if feed.get(n) is None)
    cs, me = md.coSimulation, md.modelExchange
    main = cs if cs is not None else me
    state = bool(main and (getattr(main, "canGetAndSetFMUstate", False)
                           or getattr(main, "canGetAndSetFMUState", False)))
    ders = [d.variable for d in md.derivatives]
    states = [d.derivative for d in ders]
    clocks = tuple(v.name for v in md.modelVariables if v.type == "Clock")
    info = ModelInfo(md.modelName, variables, feed, md.fmiVersion, md.guid,
                     cs.modelIdentifier if cs else "", cs is not None, me is not None,
                     me.modelIdentifier if me else "", len(md.derivatives),
                     int(md.numberOfEventIndicators or 0), state, undeclared,
                     tuple(n for v in states for n in (
                         ("",) if v is None else arrays[v.name].elements if v.name in arrays
                         else (v.name,))),
                     tuple(v.valueReference if v is not None else -1 for v in states),
                     tuple(v.valueReference for v in ders),
                     me is not None and _provides_directional_derivatives(path, md), arrays,
                     clocks, frozenset(structural),
                     getattr(md, "scheduledExecution", None) is not None)
    info.generation_tool = md.generationTool or ""
    return info


def unsupported(info: ModelInfo) -> str | None:
    """Why the masters cannot run an FMU at all (None if they can): FMI 3 Scheduled
    Execution without Co-Simulation or Model Exchange, or Clock variables (the masters
    never activate a clock: no fmi3SetClock/fmi3GetClock, no clocked partitions)."""
    if not (info.can_cs or info.can_me):
        if info.can_se:
            return ("has only the FMI 3 Scheduled Execution interface, which fltrack's masters "
                    "do not run (they need Co-Simulation or Model Exchange)")
        return "declares neither Co-Simulation nor Model Exchange"
    if info.clocks:
        shown = ", ".join(f"'{n}'" for n in info.clocks[:5])
        more = f" and {len(info.clocks) - 5} more" if len(info.clocks) > 5 else ""
        return (f"declares Clock variable(s) {shown}{more}, which fltrack's masters cannot "
                "tick (no clock activation, no clocked partitions)")
    return None


def element_names(name, shape):
    """The names of an array's elements, row-major (the FMI 3 order of their values):
    u[1], u[2], ... and A[1,1], A[1,2], ..., A[2,1], ... (indices from 1)."""
    import itertools
    return [f"{name}[{','.join(str(i + 1) for i in idx)}]"
            for idx in itertools.product(*(range(n) for n in shape))]


def _array_start(start, n):
    """An array's start attribute (values separated by white space) as one value per
    element: one value stands for every element; None if none (or not n) are declared."""
    values = str(start).split() if start is not None else []
    if len(values) == 1:
        values = values * n
    return tuple(values) if len(values) == n else (None,) * n


def _provides_directional_derivatives(path, md):
    """The ModelExchange element's providesDirectionalDerivative(s) attribute (fmpy reads
    FMI 2's; FMI 3's plural spelling is read from the XML here)."""
    if md.fmiVersion == "2.0":
        return bool(md.modelExchange.providesDirectionalDerivative)
    import zipfile
    import xml.etree.ElementTree as ET
    try:
        with zipfile.ZipFile(path) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return False
    me = root.find("ModelExchange")
    return me is not None and me.get("providesDirectionalDerivatives") in ("true", "1")


#: FMI 3 type names as the checks (written for FMI 2 and SSP) know them
TYPE_NAMES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer",
               "Int16": "Integer", "Int8": "Integer", "UInt32": "Integer", "UInt64": "Integer",
               "UInt16": "Integer", "UInt8": "Integer"}


def model_info_from_interface(iface) -> ModelInfo:
    """ModelInfo of an interface table (fltrack.contract.Interface): value references are
    table positions, dependencies the declared feedthrough."""
    variables = {v.name: ModelVar(v.name, i, v.causality, v.type, v.unit,
                                  "fixed" if v.causality == "parameter" else "continuous", v.start,
                                  contract_unit(v.unit), description=v.description)
                 for i, v in enumerate(iface.variables)}
    feed = {n: set(iface.var(n).feedthrough) for n in iface.outputs}
    return ModelInfo(iface.model_name, variables, feed, can_get_state=True)
