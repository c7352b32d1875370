"""Build the blocks into FMI 3.0 FMUs, each one FMU with Model Exchange and Co-Simulation.

Same cores, same interface tables, same bundling as the FMI 2.0 FMUs (``fltrack.build.fmi2``),
with pythonfmu3 0.3.4's FMI 3 binary instead of pythonfmu's.  For each block the build

* bundles ``<block>/fmi3.py`` and everything it imports (``build.bundle.bundle_sources``: standard
  library only) as the package ``fltrack_<block>_fmi3_<hash>``, a name no FMI 2 FMU uses;
* writes an entry module the binary can find its class in (it reads the module's file for
  a line ``class <Name>(... Fmi3Slave ...):``);
* writes the FMI 3.0 modelDescription.xml from the interface table: the table's variables
  with the value references of the FMI 2 FMU, then ``time`` (independent), the core's
  continuous states (local Float64) and their derivatives (``derivative=``), ModelStructure
  (Output, ContinuousStateDerivative, InitialUnknown with dependencies), unit definitions and
  a Float64Type per unit (variables name it with declaredType, as the Reference-FMUs do),
  log categories, default experiment, and an instantiationToken that is a hash of
  everything in the FMU;
* adds pythonfmu3's binaries, renamed to the modelIdentifier, the Linux one with its
  exit-time use-after-free fixed (``fltrack.build.elf_patch.patch_pythonfmu3_binary``);
* zips with fixed dates and order: the same sources give the same bytes.
"""
import hashlib
import importlib.metadata
import importlib.util
import re
import uuid
from pathlib import Path
from xml.etree import ElementTree as ET

from .. import __version__, blocks
from ..contract import UNITS
from ..fmi3_runtime import FMI3_TYPES, LOG_CATEGORIES, BlockSlave3, expand_states
from .bundle import BuildError, bundle_sources, get_block, write_zip
from .description import documentation_html, header_elements, html_escape, variable_attributes
from .elf_patch import ElfPatchError, patch_pythonfmu3_binary

DEFAULT_OUT3 = blocks.FMU_DIR / "fmi3"
PYTHONFMU3_VERSION = "0.3.4"
#: FMI 3 platform tuple -> (pythonfmu3's file name, extension)
PLATFORMS = {"x86_64-linux": ("libpythonfmu-export.so", ".so"),
             "x86_64-windows": ("pythonfmu-export.dll", ".dll")}


def instance_class(block):
    """The FMI 3 adapter class the registry names for the block, checked to be the one
    BlockSlave3 subclass of <kind>/<vehicle>/fmi3.py, with a core whose state vector its interface
    names in full."""
    b = get_block(block)
    mod = b.module("fmi3")
    found = [obj for obj in vars(mod).values()
             if isinstance(obj, type) and issubclass(obj, BlockSlave3) and obj is not BlockSlave3]
    if [c.__name__ for c in found] != [b.fmi3]:
        raise BuildError(f"{b.path}/fmi3.py must define exactly one BlockSlave3 subclass, the "
                         f"registry's {b.fmi3!r} (fltrack/blocks.py); found "
                         f"{[c.__name__ for c in found]}")
    cls = found[0]
    n = cls.core_class.interface.n_states
    if n != cls.core_class.n_states:
        raise BuildError(f"{b.path}/interface.py names {n} continuous states, the core has "
                         f"{cls.core_class.n_states}")
    return cls


def model_identifier(interface):
    """modelIdentifier (and binary name) of the FMI 3 FMU: not the FMI 2 FMU's."""
    return f"{interface.model_name}_fmi3"


# ------------------------------------------------------------------ units
def derivative_unit(unit):
    """(name, SI exponents) of d(unit)/dt: a unit of contract.UNITS if one has those
    exponents, else a new name ('N/s' -> 'N/s2', 'rad/s3' -> 'rad/s4')."""
    exps = dict(UNITS[unit])
    exps["s"] = exps.get("s", 0) - 1
    exps = {k: v for k, v in exps.items() if v}
    for name, e in UNITS.items():
        if e == exps:
            return name, exps
    m = re.fullmatch(r"(.*)/s(\d*)", unit)
    name = f"{m.group(1)}/s{int(m.group(2) or 1) + 1}" if m else f"{unit}/s"
    return name, exps


# ------------------------------------------------------------------ model description
def variables3(interface, cls):
    """The extra variables after the interface table, as (vr, name, unit, description,
    derivative-of vr or None); time first, then states, then derivatives."""
    n_table = len(interface.variables)
    states = expand_states(cls.core_class.interface.states)
    n = len(states)
    out = [(n_table, "time", "s", "independent variable: simulation time", None)]
    for k, (name, unit, desc) in enumerate(states):
        out.append((n_table + 1 + k, name, unit,
                    f"continuous state {k + 1} of {n} (Model Exchange): {desc}", None))
    for k, (name, unit, desc) in enumerate(states):
        out.append((n_table + 1 + n + k, f"der({name})", derivative_unit(unit)[0],
                    f"derivative of {name}", n_table + 1 + k))
    return out


def model_description3(interface, cls, token="{00000000-0000-0000-0000-000000000000}"):
    """modelDescription.xml (bytes) of the FMI 3.0 ME + CS FMU of the interface."""
    mid = model_identifier(interface)
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0",
        "modelName": interface.model_name,
        "instantiationToken": token,
        "description": interface.description,
        "generationTool": f"fltrack {__version__} (FMI 3 binary of pythonfmu3 {PYTHONFMU3_VERSION})",
        "variableNamingConvention": "structured",
    })
    common = {"modelIdentifier": mid, "needsExecutionTool": "true",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
              "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
              "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false"}
    ET.SubElement(root, "ModelExchange", {**common, "needsCompletedIntegratorStep": "false",
                                          "providesEvaluateDiscreteStates": "false"})
    ET.SubElement(root, "CoSimulation", {**common,
                                         "canHandleVariableCommunicationStepSize": "true",
                                         "maxOutputDerivativeOrder": "0",
                                         "providesIntermediateUpdate": "false",
                                         "mightReturnEarlyFromDoStep": "false",
                                         "canReturnEarlyAfterIntermediateUpdate": "false",
                                         "hasEventMode": "false",
                                         "providesEvaluateDiscreteStates": "false"})
    extra = variables3(interface, cls)
    units = {u: UNITS[u] for u in {v.unit for v in interface.variables if v.unit}}
    for _, _, unit, _, of in extra:
        units[unit] = UNITS[unit] if unit in UNITS else derivative_unit(_unit_of(extra, of))[1]
    header_elements(root, interface, units, LOG_CATEGORIES)
    type_definitions3(root, units)
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(interface.variables):
        attrs, tattrs = variable_attributes(vr, v)
        if "unit" in tattrs:
            attrs["declaredType"] = float64_type(tattrs["unit"])
        attrs.update((k, tattrs[k]) for k in ("min", "max", "start") if k in tattrs)
        ET.SubElement(mv, FMI3_TYPES[v.type], attrs)
    for vr, name, unit, desc, of in extra:
        attrs = {"name": name, "valueReference": str(vr), "description": desc}
        if name == "time":
            attrs.update(causality="independent", variability="continuous")
        else:
            attrs.update(causality="local", variability="continuous", initial="calculated")
        attrs["declaredType"] = float64_type(unit)
        if of is not None:
            attrs["derivative"] = str(of)
        ET.SubElement(mv, "Float64", attrs)
    # ModelStructure: value references.  Outputs depend on their direct-feedthrough inputs
    # (exactly the FMI 2 FMU's dependencies), on the continuous states (Model Exchange) and,
    # unless the adapter says not, on time; derivatives on all knowns (no attribute).
    ms = ET.SubElement(root, "ModelStructure")
    index = interface.index
    params = [index[n] for n in interface.parameters]
    time_vr = len(interface.variables)
    state_vrs = [vr for vr, name, _, _, of in extra if name != "time" and of is None]
    der_vrs = [vr for vr, _, _, _, of in extra if of is not None]
    deps = lambda vrs: " ".join(map(str, sorted(vrs)))
    for name in interface.outputs:
        ft = [index[d] for d in interface.var(name).feedthrough]
        ET.SubElement(ms, "Output", {
            "valueReference": str(index[name]),
            "dependencies": deps(ft + state_vrs + ([time_vr] if cls.time_in_outputs else []))})
    for vr in der_vrs:
        ET.SubElement(ms, "ContinuousStateDerivative", {"valueReference": str(vr)})
    for name in interface.outputs:
        ft = [index[d] for d in interface.var(name).feedthrough]
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(index[name]),
                                             "dependencies": deps(params + ft)})
    for vr in state_vrs:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr), "dependencies": deps(params)})
    for vr in der_vrs:
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr)})
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def float64_type(unit):
    """Name of the <Float64Type> that carries unit (type_definitions3)."""
    return f"Float64_{unit}"


def type_definitions3(root, units):
    """<TypeDefinitions> after <UnitDefinitions> (the schema's order): one <Float64Type> per
    unit, named float64_type(unit), the unit on the type.  Every Float64 variable refers to its
    unit's type with declaredType instead of carrying unit= itself, as the Reference-FMUs do:
    both are valid FMI 3.0, but some parsers (fmi-sim 0.7.0: 'unknown field "unit" in element
    "FmiFloat64"') read a unit only on a type definition."""
    td = ET.Element("TypeDefinitions")
    for u in sorted(units):
        ET.SubElement(td, "Float64Type", {"name": float64_type(u), "unit": u})
    root.insert(list(root).index(root.find("UnitDefinitions")) + 1, td)


def _unit_of(extra, vr):
    return next(unit for v, _, unit, _, _ in extra if v == vr)


def documentation_html3(interface, cls):
    """The FMI 2 FMU's variable table plus the FMI 3 time, states and derivatives."""
    base = documentation_html(interface).decode()
    rows = "".join(f"<tr><td>{vr}</td><td>{name}</td><td>{unit}</td><td>{html_escape(desc)}</td></tr>\n"
                   for vr, name, unit, desc, _ in variables3(interface, cls))
    extra = ("<h2>FMI 3.0: independent variable, continuous states, derivatives</h2>\n"
             "<table border='1'><tr><th>value reference</th><th>name</th><th>unit</th>"
             f"<th>description</th></tr>\n{rows}</table>\n")
    return base.replace("</body>", extra + "</body>").encode()


# ------------------------------------------------------------------ binaries and files
def pythonfmu3_binaries():
    """{platform tuple: binary path} of pythonfmu3's FMI 3 binaries (the package is not
    imported: only its files are used)."""
    try:
        version = importlib.metadata.version("pythonfmu3")
    except importlib.metadata.PackageNotFoundError:
        version = None
    if version != PYTHONFMU3_VERSION:
        raise BuildError(f"the FMI 3 build needs pythonfmu3 {PYTHONFMU3_VERSION} (its FMI binary), "
                         f"found {version}: pip install pythonfmu3=={PYTHONFMU3_VERSION}")
    base = Path(importlib.util.find_spec("pythonfmu3").submodule_search_locations[0])
    out = {}
    for platform, (fname, _) in PLATFORMS.items():
        f = base / "resources" / "binaries" / platform / fname
        if f.is_file():
            out[platform] = f
    if "x86_64-linux" not in out:
        raise BuildError(f"no x86_64-linux binary in {base}")
    return out


#: The entry module named in resources/slavemodule.txt.  pythonfmu3's binary imports it
#: (once per process: unlike pythonfmu 0.7.0 it does not re-execute it) and finds the class
#: by reading this file for the first line 'class <Name>(... Fmi3Slave ...):'.
ENTRY_MODULE = '''"""Entry module read by pythonfmu3's FMI 3 binary: the {block} instance class.

The binary looks for the class by reading this file for a line that declares a class with
Fmi3Slave among its bases; the (redundant) explicit base is for that search."""
from {pkg}.fmi3_runtime import Fmi3Slave
from {pkg}.{block}.fmi3 import {cls}


class {cls}Instance({cls}, Fmi3Slave):
    pass
'''


def fmu3_files(block):
    """{archive path: bytes} of the block's FMI 3 FMU, modelDescription.xml included."""
    interface = get_block(block).interface
    cls = instance_class(block)
    mid = model_identifier(interface)
    sources = bundle_sources(block, adapter="fmi3")
    digest = hashlib.sha256()
    for name, data in sources.items():
        digest.update(name.encode() + b"\0" + data + b"\0")
    pkg = f"fltrack_{block}_fmi3_{digest.hexdigest()[:10]}"
    entry = f"{pkg}_entry"
    files = {f"resources/{pkg}/{name}": data for name, data in sources.items()}
    files[f"resources/{entry}.py"] = ENTRY_MODULE.format(block=block, pkg=pkg, cls=cls.__name__).encode()
    files["resources/slavemodule.txt"] = entry.encode()
    for platform, binary in pythonfmu3_binaries().items():
        data = binary.read_bytes()
        if platform == "x86_64-linux":  # no heap corruption at process exit: fltrack/build/elf_patch.py
            try:
                data = patch_pythonfmu3_binary(data)
            except ElfPatchError as exc:
                raise BuildError(f"{binary}: {exc}") from None
        files[f"binaries/{platform}/{mid}{PLATFORMS[platform][1]}"] = data
    files["documentation/index.html"] = documentation_html3(interface, cls)
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name] + b"\0")
    digest.update(model_description3(interface, cls))
    token = "{" + str(uuid.UUID(hex=digest.hexdigest()[:32])) + "}"
    files["modelDescription.xml"] = model_description3(interface, cls, token)
    return files


def build_fmu3(block, out_dir=DEFAULT_OUT3):
    """Build out_dir/<block>.fmu (FMI 3.0, Model Exchange and Co-Simulation); returns its path."""
    path = Path(out_dir) / f"{block}.fmu"
    write_zip(path, fmu3_files(block))
    return path


def build_all3(out_dir=DEFAULT_OUT3):
    return [build_fmu3(b.name, out_dir) for b in blocks.BLOCKS]
