"""The shared base of the vehicle loops: the :class:`Vehicle` entry, the generic wiring and
system generators, and the registry of vehicle classes that each vehicle module
(``fltrack/ssp/<vehicle>.py``) fills with :func:`register`.  The vehicle modules import
this one, never the reverse; the table in the order it is generated and documented is
fltrack/ssp/vehicles.py (which imports the vehicle modules)."""
import re
from dataclasses import dataclass, field
from pathlib import Path

from .. import blocks
from ..contract import Interface
from .files import ComponentDef, Connection, Connector, Parameter, SystemDef, ssd_bytes, ssv_bytes
from .sets import COMPILED, FMU_SETS, PYTHON, fmu_source, set_folder

#: the component names of every vehicle loop, in SSD order
COMPONENTS = ("plant", "exosystem", "controller")
#: the exosystem's target groups, in derivative order (3-vectors)
TARGET = ("target_pos", "target_vel", "target_acc", "target_jerk", "target_snap")


@dataclass(frozen=True)
class Vehicle:
    """One vehicle class's loop: blocks, wiring, and the values common to its cases."""
    name: str                  #: "quadrotor", "pvtol", "unicycle", "rigidbody"
    plant: str                 #: plant block name (fltrack/blocks.py)
    controller: str            #: controller block name
    dimension: int             #: 3 or 2: the exosystem's ``dimension`` parameter
    measurements: tuple        #: plant output groups wired to the controller inputs of the same name
    commands: tuple            #: controller output groups wired to the plant inputs of the same name
    target: tuple              #: exosystem output groups the controller reads
    force: str                 #: the controller output group of the force command(s)
    torque: str                #: ... of the torque command(s)
    #: {"plant": {...}, "exosystem": {...}, "controller": {...}}: values common to the cases
    defaults: dict = field(default_factory=dict)
    description: str = ""
    #: the scenario (a name under scenarios/) of the nominal loop: the benchmark runs it
    nominal: str = ""
    #: the plant parameter of the initial position (a formation places each agent by it)
    start_position: str = "o0_world"

    @property
    def blocks(self):
        """{component: block name} of the loop."""
        return {"plant": self.plant, "exosystem": "exosystem", "controller": self.controller}

    @property
    def interfaces(self):
        """{component: Interface} of the loop."""
        return {comp: blocks.block(b).interface for comp, b in self.blocks.items()}

    @property
    def compiled(self):
        """True if the vehicle has a compiled variant: one of its loop's blocks is compiled
        (the exosystem every loop shares is: so every vehicle has its compiled twins, whose
        blocks without a compiled FMU stay their Python FMUs, sets.fmu_source)."""
        return any(blocks.block(b).compiled for b in self.blocks.values())

    def fmu_sets(self, fmu_sets=FMU_SETS):
        """The sets of fmu_sets this vehicle's systems exist in."""
        return tuple(s for s in fmu_sets if s == PYTHON or (s == COMPILED and self.compiled))


@dataclass(frozen=True)
class Registered:
    """A vehicle class as its module registered it."""
    vehicle: Vehicle
    #: () -> {case: {"component.variable": value}}: the .ssv files ``fltrack systems`` writes
    cases: object
    #: {case: system name}: the cases that run on a system of their own (:func:`vehicle_systems`)
    systems: dict


#: {vehicle name: Registered}, filled by the vehicle modules (:func:`register`), read by the
#: generic code here and by the table (fltrack/ssp/vehicles.py)
REGISTRY = {}


def register(vehicle, cases, systems=None):
    """Called by a vehicle module at import: vehicle (a :class:`Vehicle`), its cases (a
    callable returning {case: {"component.variable": value}}, or that dict) and its
    SYSTEMS ({case: name}); returns vehicle."""
    REGISTRY[vehicle.name] = Registered(vehicle, cases, dict(systems or {}))
    return vehicle


# ------------------------------------------------------------------ values and wiring
def vector_values(name, v):
    """{'name[1]': v[0], ...} for a vector of any length."""
    return {f"{name}[{i + 1}]": float(x) for i, x in enumerate(v)}


def bound(iface, values):
    """values ({name: value}) without the optional variables at their start values: a system
    file binds an extension's variable only where the case sets it away from its start
    value (the contract tiers, fltrack/contract.py), core variables as given."""
    unknown = set(values) - set(iface.index)
    if unknown:
        raise KeyError(f"{iface.model_name}: no variables {sorted(unknown)}")
    return {n: x for n, x in values.items()
            if iface.var(n).extension is None or not iface.var(n).at_start(x)}


def parameters_of(iface, values):
    """{name: Parameter} for iface's core parameters and the variables named in values
    (an optional one only away from its start value, :func:`bound`), in table order, values
    overriding the contract defaults."""
    values = bound(iface, values)
    out = {}
    for v in iface.variables:
        if (v.causality == "parameter" and v.extension is None) or v.name in values:
            out[v.name] = Parameter(v.type, values.get(v.name, v.start), v.unit if v.type == "Real" else "")
    return out


def typed(iface_by_component, values):
    """{"component.variable": Parameter} from plain values, typed by the interfaces; an
    optional variable at its start value is left out (:func:`bound`)."""
    out = {}
    for full, val in values.items():
        comp, _, var = full.partition(".")
        iface = iface_by_component[comp]
        v = iface.var(var)
        if v.extension is not None and v.at_start(val):
            continue
        out[full] = Parameter(v.type, val, v.unit if v.type == "Real" else "")
    return out


def connectors_of(iface: Interface, used=None):
    """The connectors of iface's core variables and of the optional ones named in used (those
    a system binds or connects), in table order; used None: every variable."""
    return [Connector(v.name, v.causality, v.type, v.unit if v.type == "Real" else "")
            for v in iface.variables
            if used is None or v.extension is None or v.name in used]


def optional_used(iface_by_component, values):
    """{component: {variable}} of the optional variables that values ({"component.variable":
    value}) set away from their start values."""
    out = {}
    for full, val in values.items():
        comp, _, var = full.partition(".")
        v = iface_by_component[comp].var(var)
        if v.extension is not None and not v.at_start(val):
            out.setdefault(comp, set()).add(var)
    return out


def _names(iface, group):
    names = [v.name for v in iface.variables if v.group == group]
    if not names:
        raise KeyError(f"{iface.model_name}: no variable group {group!r}")
    return names


_SUBSCRIPT = re.compile(r"\[([0-9, ]+)\]$")


def _subscript(name):
    m = _SUBSCRIPT.search(name)
    return tuple(int(s) for s in m.group(1).split(",")) if m else ()


def wire(src, src_iface, dst, dst_iface, groups):
    """Connections src.g -> dst.g for each named group, element by element: each element of
    dst's group from the element of src's with the same subscript (x[2] from x[2], R[1,2]
    from R[1,2]).  dst's group may be the smaller (a 2D controller's target_pos[1..2] reads
    the first two elements of the exosystem's 3-vector); an element of dst that src lacks is
    an error naming both."""
    out = []
    for g in groups:
        by_sub = {_subscript(n): n for n in _names(src_iface, g)}
        for b in _names(dst_iface, g):
            a = by_sub.get(_subscript(b))
            if a is None:
                raise KeyError(f"{dst_iface.model_name}.{b}: {src_iface.model_name} has no element "
                               f"{_subscript(b) or '(scalar)'} in group {g!r}")
            out.append(Connection(src, a, dst, b))
    return out


def loop_connections(vehicle, plant="plant", exo="exosystem", ctrl="controller"):
    """The loop's connections for components named plant, exo, ctrl (a formation's agents
    prefix them)."""
    ifaces = vehicle.interfaces
    P, E, C = ifaces["plant"], ifaces["exosystem"], ifaces["controller"]
    return (wire(plant, P, ctrl, C, vehicle.measurements)
            + wire(exo, E, ctrl, C, vehicle.target)
            + wire(ctrl, C, plant, P, vehicle.commands))


def component_values(vehicle, comp):
    """The bound values of one component: the vehicle's defaults, and the exosystem's
    ``dimension`` when the vehicle is planar."""
    values = dict(vehicle.defaults.get(comp, {}))
    if comp == "exosystem" and vehicle.dimension != 3:
        values.setdefault("dimension", vehicle.dimension)
    return values


def vehicle_system(vehicle, fmu_dir="../../fmus", fmu_set=PYTHON, stop=40.0, used=None):
    """The vehicle's loop as a SystemDef; its components' sources are the FMUs of fmu_set
    (sets.py: the compiled FMU of each compiled block, the Python FMU of the others).  Each
    component declares connectors for its core variables and for the optional ones it binds
    (the vehicle's values away from their start values), connects, or that used ({component:
    {variable}}: what the system's parameter sets bind) names; it binds the core parameters
    and those optional values.  Each component names its block contract (block, version)."""
    cons = loop_connections(vehicle)
    connected = {}
    for c in cons:
        connected.setdefault(c.start_element, set()).add(c.start_connector)
        connected.setdefault(c.end_element, set()).add(c.end_connector)
    comps = []
    for comp, iface in vehicle.interfaces.items():
        values = bound(iface, component_values(vehicle, comp))
        names = set(values) | connected.get(comp, set()) | set((used or {}).get(comp, ()))
        block = vehicle.blocks[comp]
        comps.append(ComponentDef(comp, fmu_source(fmu_dir, block, fmu_set), Path(),
                                  connectors_of(iface, names), parameters_of(iface, values),
                                  contract=(block, iface.version)))
    return SystemDef(vehicle.name, comps, cons, {}, 0.0, stop, description=vehicle.description)


def declared(system):
    """{component: {connector name}} of a SystemDef."""
    return {c.name: {con.name for con in c.connectors} for c in system.components}


def vehicle_systems(vehicle, cases):
    """{system folder name: (used, [case])}: the systems the vehicle's cases run on.  A case
    that binds only what the vehicle's own system declares (its core, and the optional
    variables of the vehicle's values) runs on the system named after the vehicle; a case
    that sets another optional variable away from its start value runs on a system of its
    own, <vehicle>_<name> with name from the vehicle module's SYSTEMS ({case: name}; cases
    of one name share the system, which declares what any of them binds).  used: {component:
    {optional variable}} the system declares beyond the vehicle's."""
    names = registered(vehicle.name).systems
    base = declared(vehicle_system(vehicle))
    out = {vehicle.name: ({}, [])}
    for case, values in cases.items():
        extra = {comp: vs - base[comp]
                 for comp, vs in optional_used(vehicle.interfaces, values).items()}
        extra = {comp: vs for comp, vs in extra.items() if vs}
        if not extra:
            out[vehicle.name][1].append(case)
            continue
        if case not in names:
            what = "; ".join(f"{comp}.{v} ({vehicle.interfaces[comp].var(v).extension})"
                             for comp, vs in sorted(extra.items()) for v in sorted(vs))
            raise KeyError(f"vehicle {vehicle.name!r}: case {case!r} sets optional variables "
                           f"the vehicle's system does not declare ({what}); name its system "
                           f"in SYSTEMS of fltrack/ssp/{vehicle.name}.py")
        used, members = out.setdefault(f"{vehicle.name}_{names[case]}", ({}, []))
        for comp, vs in extra.items():
            used.setdefault(comp, set()).update(vs)
        members.append(case)
    return out


def vehicle_files(folder, vehicle, cases, fmu_dir="../../fmus", fmu_sets=FMU_SETS):
    """{path: bytes}: folder/SystemStructure.ssd and, for every system of
    :func:`vehicle_systems` (folder's, and <vehicle>_<name>/ beside it), its SSD and one
    <case>.ssv per case it runs ({case: {"component.variable": value}}); for every other set
    the vehicle exists in each system's SSD in the folder beside (quadrotor_compiled/); the
    .ssv are shared."""
    folder = Path(folder)
    files = {}
    for name, (used, members) in vehicle_systems(vehicle, cases).items():
        sysdir = folder if name == vehicle.name else folder.with_name(
            folder.name + name[len(vehicle.name):])
        files[sysdir / "SystemStructure.ssd"] = ssd_bytes(
            vehicle_system(vehicle, fmu_dir, used=used))
        for case in members:
            files[sysdir / f"{case}.ssv"] = ssv_bytes(case, typed(vehicle.interfaces, cases[case]))
        for fmu_set in vehicle.fmu_sets(fmu_sets):
            if fmu_set != PYTHON:
                files[set_folder(sysdir, fmu_set) / "SystemStructure.ssd"] = ssd_bytes(
                    vehicle_system(vehicle, fmu_dir, fmu_set, used=used))
    return files


def write_vehicle(folder, vehicle, cases, fmu_dir="../../fmus", fmu_sets=FMU_SETS):
    """Write :func:`vehicle_files`; returns the paths."""
    files = vehicle_files(folder, vehicle, cases, fmu_dir, fmu_sets)
    for path, data in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    return list(files)


def write_vehicle_scenarios(scenario_dir, vehicle, source_dir=blocks.SCENARIO_DIR, fmu_sets=FMU_SETS):
    """The set twins (<case>_compiled.toml) of source_dir's hand-written scenario TOMLs on
    the vehicle's systems (<vehicle>/SystemStructure.ssd, <vehicle>_<name>/...), into
    scenario_dir, for the sets the vehicle exists in; returns the paths."""
    from .sets import scenarios_on, write_set_scenarios
    others = [s for s in vehicle.fmu_sets(fmu_sets) if s != PYTHON]
    if not others:
        return []
    paths = []
    for name in vehicle_systems(vehicle, vehicle_cases(vehicle)):
        paths += write_set_scenarios(scenarios_on(source_dir, name), name, out_dir=scenario_dir,
                                     fmu_sets=others, used=tuple(vehicle.blocks.values()))
    return paths


def registered(name):
    """The :class:`Registered` entry of the vehicle called name, or a KeyError saying that no
    vehicle module registered it."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"vehicle {name!r}: no vehicle module registered it (fltrack/ssp/"
                       f"{name}.py calls vehicle_base.register; fltrack.ssp.vehicles imports "
                       "the vehicle modules)") from None


def vehicle_cases(v):
    """The cases of vehicle v: those its module registered (:func:`register`)."""
    entry = registered(v.name)
    return entry.cases() if callable(entry.cases) else entry.cases
