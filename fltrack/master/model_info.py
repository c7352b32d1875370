"""What the masters know of a model before loading it: its variables and which inputs each
output depends on directly, read from an FMU's modelDescription.xml (FMI 2.0 or 3.0) or
from one of fltrack's interface tables."""
from dataclasses import dataclass, field
from pathlib import Path

from ..blocks import not_found
from .errors import MasterError
from .units import BASE, UnitDef, unit_definitions, variable_unit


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

    def depends(self, output: str) -> set:
        deps = self.feedthrough.get(output)
        if deps is None:
            return {n for n, v in self.variables.items() if v.causality == "input"}
        return deps

    def feeding_inputs(self) -> set:
        """The inputs some output depends on directly (at the same instant)."""
        out = set()
        for name, v in self.variables.items():
            if v.causality == "output":
                out |= self.depends(name)
        return out


def model_info_from_fmu(path: str | Path) -> ModelInfo:
    """ModelInfo from an FMU's modelDescription.xml (via fmpy)."""
    from fmpy import read_model_description
    path = Path(path)
    if not path.is_file():
        raise MasterError(not_found(path, "FMU"))
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        raise MasterError(f"FMU {path} cannot be read (corrupt or not an FMU): {exc}") from None
    units = unit_definitions(md)
    variables = {}
    for v in md.modelVariables:
        if getattr(v, "dimensions", None):
            continue  # FMI 3 arrays: not connectable here (the contracts use scalars)
        variables[v.name] = ModelVar(v.name, v.valueReference, v.causality,
                                     TYPE_NAMES.get(v.type, v.type),
                                     v.unit or (v.declaredType.unit if v.declaredType else "") or "",
                                     v.variability, v.start, variable_unit(units, v), v.type)
    feed = {}
    for u in md.outputs:
        feed[u.variable.name] = (None if u.dependencies is None
                                 else {d.name for d in u.dependencies if d.causality == "input"})
    outputs = [n for n, v in variables.items() if v.causality == "output"]
    undeclared = frozenset(n for n in outputs if feed.get(n) is None)
    cs, me = md.coSimulation, md.modelExchange
    main = cs if cs is not None else me
    state = bool(main and (getattr(main, "canGetAndSetFMUstate", False)
                           or getattr(main, "canGetAndSetFMUState", False)))
    ders = [d.variable for d in md.derivatives]
    states = [d.derivative for d in ders]
    return ModelInfo(md.modelName, variables, feed, md.fmiVersion, md.guid,
                     cs.modelIdentifier if cs else "", cs is not None, me is not None,
                     me.modelIdentifier if me else "", len(md.derivatives),
                     int(md.numberOfEventIndicators or 0), state, undeclared,
                     tuple(v.name if v is not None else "" for v in states),
                     tuple(v.valueReference if v is not None else -1 for v in states),
                     tuple(v.valueReference for v in ders),
                     me is not None and _provides_directional_derivatives(path, md))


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
    from ..contract import UNITS
    variables = {v.name: ModelVar(v.name, i, v.causality, v.type, v.unit,
                                  "fixed" if v.causality == "parameter" else "continuous", v.start,
                                  UnitDef(v.unit, tuple(UNITS[v.unit].get(b, 0) for b in BASE))
                                  if v.unit else None)
                 for i, v in enumerate(iface.variables)}
    feed = {n: set(iface.var(n).feedthrough) for n in iface.outputs}
    return ModelInfo(iface.model_name, variables, feed, can_get_state=True)
