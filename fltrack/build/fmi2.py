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
  one with its exit-time use-after-free fixed (``fltrack.build.elf_patch``),
* zips it all with fixed time stamps and order: the same sources give the same bytes.
"""
import hashlib
import uuid
from pathlib import Path
from xml.etree import ElementTree as ET

from .. import __version__, blocks
from ..contract import UNITS
from ..fmi2_runtime import BlockSlave
from .bundle import BuildError, bundle_sources, get_block, write_zip
from .description import documentation_html, header_elements, variable_attributes
from .elf_patch import ElfPatchError, patch_pythonfmu_binary

DEFAULT_OUT = blocks.FMU_DIR


def slave_class_name(name):
    """The FMI 2 adapter class the registry names for the block, checked to be the one
    BlockSlave subclass of <kind>/<vehicle>/fmi2.py."""
    b = get_block(name)
    mod = b.module("fmi2")
    names = [n for n, obj in vars(mod).items()
             if isinstance(obj, type) and issubclass(obj, BlockSlave) and obj is not BlockSlave]
    if names != [b.fmi2]:
        raise BuildError(f"{b.path}/fmi2.py must define exactly one BlockSlave subclass, the "
                         f"registry's {b.fmi2!r} (fltrack/blocks.py); found {names}")
    return names[0]


# ------------------------------------------------------------------ model description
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


# ------------------------------------------------------------------ binaries and files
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



#: The entry module named in resources/slavemodule.txt.  pythonfmu 0.7.0's binary executes
#: this file's code in the module's namespace on every fmi2Instantiate and then calls
#: Py_DECREF on that namespace, a borrowed reference (findClass in PySlaveInstance.cpp):
#: without compensation the second instantiation in a process reads a freed dict and the
#: host crashes.  Each execution therefore stores one more reference to the namespace.
SLAVE_MODULE = '''"""Entry module read by the FMI binary: the {block} slave class."""
globals().setdefault("_fltrack_refs", []).append(globals())  # see fltrack/build/fmi2.py SLAVE_MODULE
from {pkg}.{block}.fmi2 import {cls}
'''


def fmu_files(block: str) -> dict[str, bytes]:
    """{archive path: bytes} of the block's FMU, modelDescription.xml included."""
    interface = get_block(block).interface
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
        if platform == "linux64":  # no heap corruption at process exit: see fltrack/build/elf_patch.py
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


def build_fmu(block: str, out_dir: str | Path = DEFAULT_OUT, reference: bool = True) -> Path:
    """Build fmus/<block>.fmu; returns its path.  With reference=True the FMU is run once
    on its reference experiment and the results are added in the FMI-LS-REF layout
    (fltrack/build/ref_results.py); the GUID does not depend on them."""
    path = Path(out_dir) / f"{block}.fmu"
    files = fmu_files(block)
    write_zip(path, files)
    if reference:
        from .ref_results import ls_ref_files
        files.update(ls_ref_files(block, path))
        write_zip(path, files)
    return path


def build_all(out_dir: str | Path = DEFAULT_OUT, reference: bool = True) -> list[Path]:
    return [build_fmu(b.name, out_dir, reference) for b in blocks.BLOCKS]
