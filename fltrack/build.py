"""Build the blocks into standalone FMI 2.0 Co-Simulation FMUs.

For each block the build

* collects the block's FMU adapter and every module it imports (relatively) from the block
  and from fltrack, refusing any import outside the standard library,
* renames that bundle to a package name unique to the FMU (``fltrack_<block>_<hash>``) so
  FMUs sharing one interpreter never read each other's modules,
* writes modelDescription.xml from the block's interface table (with ModelStructure
  Outputs and InitialUnknowns and their dependencies, unit definitions, no time stamp, and a
  GUID that is a hash of everything in the FMU),
* adds pythonfmu's FMI binaries (the Python side is ``fltrack.fmi2_runtime``), the Linux
  one with its exit-time use-after-free fixed (``fltrack.elf_patch``),
* zips it all with fixed time stamps and order: the same sources give the same bytes.
"""
import ast
import hashlib
import importlib
import io
import sys
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from . import __version__
from .contract import UNITS
from .elf_patch import ElfPatchError, patch_pythonfmu_binary
from .fmi2_runtime import LOG_CATEGORIES

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = ("plant", "exosystem", "controller")
DEFAULT_OUT = ROOT / "fmus"


class BuildError(RuntimeError):
    pass


def block_module(block, name):
    if block not in BLOCKS:
        raise BuildError(f"unknown block {block!r}; the blocks are {', '.join(BLOCKS)}")
    return importlib.import_module(f"fltrack.{block}.{name}")


# ------------------------------------------------------------------ bundle
def _source_dirs():
    return {"fltrack": ROOT / "fltrack", **{b: ROOT / b for b in BLOCKS}}


def bundle_sources(block, adapter="fmi2"):
    """{path inside the bundle package: source bytes} for the block's FMU adapter
    (<block>/fmi2.py, or fmi3.py for fltrack.build3) and everything it imports.  Paths are
    relative to the package root, e.g. 'plant/core.py'."""
    dirs = _source_dirs()
    stdlib = set(sys.stdlib_module_names)
    todo = [(block, adapter)]
    out = {}
    while todo:
        pkg, mod = todo.pop()
        rel = f"{mod}.py" if pkg == "fltrack" else f"{pkg}/{mod}.py"
        if rel in out:
            continue
        path = dirs[pkg] / f"{mod}.py"
        if not path.is_file():
            raise BuildError(f"{block}: bundled module {path} does not exist")
        src = path.read_bytes()
        out[rel] = src
        for node in ast.walk(ast.parse(src, filename=str(path))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    top = alias.name.split(".")[0]
                    if top not in stdlib:
                        raise BuildError(f"{path}: imports {alias.name!r}, which is not in the "
                                         "standard library; FMU code must need nothing else")
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    top = (node.module or "").split(".")[0]
                    if top not in stdlib:
                        raise BuildError(f"{path}: imports from {node.module!r}, which is not in "
                                         "the standard library; FMU code must need nothing else")
                    continue
                base = pkg if node.level == 1 else "fltrack"
                if node.level > 2 or (node.level == 2 and pkg == "fltrack"):
                    raise BuildError(f"{path}: relative import beyond the fltrack package")
                if node.module:
                    todo.append((base, node.module.split(".")[0]))
                else:
                    todo.extend((base, a.name) for a in node.names)
    for pkg in {r.split("/")[0] for r in out if "/" in r}:
        out[f"{pkg}/__init__.py"] = (dirs[pkg] / "__init__.py").read_bytes()
    out["__init__.py"] = b'"""fltrack model code bundled into one FMU (standard library only)."""\n'
    return dict(sorted(out.items()))


def slave_class_name(block):
    mod = block_module(block, "fmi2")
    from .fmi2_runtime import BlockSlave
    names = [n for n, obj in vars(mod).items()
             if isinstance(obj, type) and issubclass(obj, BlockSlave) and obj is not BlockSlave]
    if len(names) != 1:
        raise BuildError(f"{block}/fmi2.py must define exactly one BlockSlave subclass, found {names}")
    return names[0]


# ------------------------------------------------------------------ model description
def _fmt(value, typ):
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Integer":
        return str(int(value))
    return repr(float(value))


def variable_attributes(vr, v):
    """(variable attributes, type attributes) of interface variable v at value reference vr,
    the same for FMI 2 (a ScalarVariable with a typed child) and FMI 3 (one typed element):
    name, valueReference, description, causality, variability, initial; start, unit, min,
    max."""
    attrs = {"name": v.name, "valueReference": str(vr), "description": v.full_description,
             "causality": v.causality}
    if v.causality == "parameter":
        attrs.update(variability="fixed", initial="exact")
    else:
        attrs["variability"] = "continuous" if v.type == "Real" else "discrete"
        if v.causality == "output":
            attrs["initial"] = "calculated"
    tattrs = {}
    if v.start is not None:
        tattrs["start"] = _fmt(v.start, v.type)
    if v.type == "Real":
        tattrs["unit"] = v.unit
    if v.items:
        tattrs["min"] = str(min(v.items))
        tattrs["max"] = str(max(v.items))
    return attrs, tattrs


def model_description(interface, guid="{00000000-0000-0000-0000-000000000000}"):
    """modelDescription.xml (bytes) for an FMI 2.0 Co-Simulation FMU of the interface."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0",
        "modelName": interface.model_name,
        "guid": guid,
        "description": interface.description,
        "generationTool": f"fltrack {__version__} (FMI binary of pythonfmu 0.7.0)",
        "variableNamingConvention": "structured",
        "numberOfEventIndicators": "0",
    })
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": interface.model_name,
        "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false",
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    header_elements(root, interface, {u: UNITS[u] for u in {v.unit for v in interface.variables
                                                                if v.unit}})
    mv = ET.SubElement(root, "ModelVariables")
    for vr, v in enumerate(interface.variables):
        attrs, tattrs = variable_attributes(vr, v)
        ET.SubElement(ET.SubElement(mv, "ScalarVariable", attrs), v.type, tattrs)
    ms = ET.SubElement(root, "ModelStructure")
    index = {v.name: i + 1 for i, v in enumerate(interface.variables)}  # 1-based
    params = [index[n] for n in interface.parameters]
    outs = ET.SubElement(ms, "Outputs")
    for name in interface.outputs:
        deps = sorted(index[d] for d in interface.var(name).feedthrough)
        ET.SubElement(outs, "Unknown", {"index": str(index[name]),
                                        "dependencies": " ".join(map(str, deps))})
    iu = ET.SubElement(ms, "InitialUnknowns")
    for name in interface.outputs:
        deps = sorted(params + [index[d] for d in interface.var(name).feedthrough])
        ET.SubElement(iu, "Unknown", {"index": str(index[name]),
                                      "dependencies": " ".join(map(str, deps))})
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def documentation_html(interface):
    rows = "".join(
        f"<tr><td>{v.name}</td><td>{v.causality}</td><td>{v.type}</td><td>{v.unit}</td>"
        f"<td>{'' if v.start is None else _fmt(v.start, v.type)}</td>"
        f"<td>{_html(v.full_description)}</td></tr>\n" for v in interface.variables)
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{interface.model_name}"
            f"</title></head><body>\n<h1>{interface.model_name}</h1>\n<p>{_html(interface.description)}"
            "</p>\n<table border='1'><tr><th>name</th><th>causality</th><th>type</th><th>unit</th>"
            f"<th>start</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n").encode()


def _html(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


# ------------------------------------------------------------------ binaries and zip
def pythonfmu_binaries():
    """{platform folder: binary path} of pythonfmu's FMI 2 binaries."""
    try:
        import pythonfmu
    except ImportError as exc:  # pragma: no cover - a build-time dependency
        raise BuildError("the build needs pythonfmu 0.7.0 (its FMI binary): pip install "
                         "pythonfmu==0.7.0") from exc
    base = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    out = {}
    for f in sorted(base.glob("*/*")):
        if f.suffix in (".so", ".dll", ".dylib"):
            out[f.parent.name] = f
    if "linux64" not in out:
        raise BuildError(f"no linux64 binary found under {base}")
    return out


_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

#: The entry module named in resources/slavemodule.txt.  pythonfmu 0.7.0's binary executes
#: this file's code in the module's namespace on every fmi2Instantiate and then calls
#: Py_DECREF on that namespace, a borrowed reference (findClass in PySlaveInstance.cpp):
#: without compensation the second instantiation in a process reads a freed dict and the
#: host crashes.  Each execution therefore stores one more reference to the namespace.
SLAVE_MODULE = '''"""Entry module read by the FMI binary: the {block} slave class."""
globals().setdefault("_fltrack_refs", []).append(globals())  # see fltrack/build.py SLAVE_MODULE
from {pkg}.{block}.fmi2 import {cls}
'''



def _write_zip(path, files):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    data = buf.getvalue()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
    return data


def header_elements(root, interface, units, categories=LOG_CATEGORIES):
    """UnitDefinitions ({unit: SI exponents}, sorted), LogCategories and DefaultExperiment:
    the parts of modelDescription.xml that FMI 2.0 and 3.0 write alike."""
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in sorted(units):
        el = ET.SubElement(ud, "Unit", {"name": u})
        if units[u]:
            ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in units[u].items()})
    cats = ET.SubElement(root, "LogCategories")
    for name, desc in categories.items():
        ET.SubElement(cats, "Category", {"name": name, "description": desc})
    de = interface.default_experiment
    if de:
        ET.SubElement(root, "DefaultExperiment", {k: repr(float(v)) for k, v in de.items()})


def fmu_files(block):
    """{archive path: bytes} of the block's FMU, modelDescription.xml included."""
    interface = block_module(block, "interface").INTERFACE
    sources = bundle_sources(block)
    digest = hashlib.sha256()
    for name, data in sources.items():
        digest.update(name.encode() + b"\0" + data + b"\0")
    pkg = f"fltrack_{block}_{digest.hexdigest()[:10]}"
    slave_module = f"{pkg}_fmi2"
    cls = slave_class_name(block)
    files = {f"resources/{pkg}/{name}": data for name, data in sources.items()}
    files[f"resources/{slave_module}.py"] = SLAVE_MODULE.format(block=block, pkg=pkg, cls=cls).encode()
    files["resources/slavemodule.txt"] = slave_module.encode()
    for platform, binary in pythonfmu_binaries().items():
        data = binary.read_bytes()
        if platform == "linux64":  # no heap corruption at process exit: see fltrack/elf_patch.py
            try:
                data = patch_pythonfmu_binary(data)
            except ElfPatchError as exc:
                raise BuildError(f"{binary}: {exc}") from None
        files[f"binaries/{platform}/{interface.model_name}{binary.suffix}"] = data
    files["documentation/index.html"] = documentation_html(interface)
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + files[name] + b"\0")
    digest.update(model_description(interface))
    guid = "{" + str(uuid.UUID(hex=digest.hexdigest()[:32])) + "}"
    files["modelDescription.xml"] = model_description(interface, guid)
    return files


def build_fmu(block, out_dir=DEFAULT_OUT, reference=True):
    """Build fmus/<block>.fmu; returns its path.  With reference=True the FMU is run once
    on its reference experiment and the results are added in the FMI-LS-REF layout
    (fltrack/reference_runs.py); the GUID does not depend on them."""
    path = Path(out_dir) / f"{block}.fmu"
    files = fmu_files(block)
    _write_zip(path, files)
    if reference:
        from .reference_runs import ls_ref_files
        files.update(ls_ref_files(block, path))
        _write_zip(path, files)
    return path


def build_all(out_dir=DEFAULT_OUT, reference=True):
    return [build_fmu(b, out_dir, reference) for b in BLOCKS]
