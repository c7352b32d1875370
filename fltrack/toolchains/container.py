"""One-file closed loop: a container FMU of a whole SSP system, on fmpy's container binary.

fmpy ships a generic container FMU (``fmpy/container_fmu/binaries``: it loads the nested
FMUs from its resources/ and runs them from ``resources/container.json``), but its Python
writer (``fmpy.container_fmu.write_configuration``, fmpy 0.3.32) writes FMI 2 connections
with variableType "Real" (the binary only knows "Float64") and variable mappings as pairs
where the binary reads {"component", "valueReference"} objects, so the container it makes
fails.  This module writes the configuration itself, from the same checked coupling the
master uses.

How the container runs the loop (read from the binary's source, checked by a test): every
component steps from t to t + h (a Jacobi step), then the connections are applied in their
listed order, each reading its source's outputs and setting its destination's inputs.  We
list first the connections into components with direct feedthrough, in feedthrough order,
then the others, so the exchange at t + h resolves feedthrough exactly as the master's Jacobi
exchange does: the container reproduces ``--algorithm jacobi``.

The container exposes the bound parameters (start values from the SSP, applied at
initialization) and the recorded outputs, named component.variable.
"""
import json
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .. import __version__
from ..master import CoSimulation, MasterError

_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _container_binary():
    import fmpy.container_fmu
    path = Path(fmpy.container_fmu.__file__).parent / "binaries" / "x86_64-linux" / "container_fmu.so"
    if not path.is_file():
        raise MasterError(f"fmpy's container binary not found at {path}")
    return path


def build_container(system, parameter_sets, step, out_path, record=(), start=0.0, stop=None):
    """Write a FMI 2.0 CS container FMU of the system; returns its path."""
    from .c_host import refuse_unsupported
    sim = CoSimulation(system, parameter_sets, list(record))
    refuse_unsupported(sim, "fmpy's container FMU", MasterError)
    cp, infos = sim.coupling, sim.infos
    order = cp.order
    index = {n: i for i, n in enumerate(order)}
    md_vars, cfg_vars = [], []
    for comp in order:
        for var, p in cp.parameters.get(comp, {}).items():
            v = infos[comp].variables[var]
            if v.type not in _TYPES:
                raise MasterError(f"container: parameter '{comp}.{var}' of type {v.type} is not supported")
            value = p.value
            text = ("true" if value else "false") if v.type == "Boolean" else (
                str(int(value)) if v.type == "Integer" else repr(float(value)))
            md_vars.append((f"{comp}.{var}", "parameter", v.type, v.unit, text))
            cfg_vars.append({"variableType": _TYPES[v.type],
                             "mappings": [{"component": index[comp], "valueReference": v.vr}],
                             "start": [text]})  # Boolean: "true"/"false" (Rust's bool parser)
    for comp, var in cp.record:
        v = infos[comp].variables[var]
        md_vars.append((f"{comp}.{var}", "output", v.type, v.unit, None))
        cfg_vars.append({"variableType": _TYPES[v.type],
                         "mappings": [{"component": index[comp], "valueReference": v.vr}]})
    # connections into feedthrough components first (in order), then the rest; as in the
    # master, only the outputs read (connected or recorded) count
    feeds = {n: infos[n].feeding_inputs(set(cp.fetch[n])) for n in order}
    early, late = [], []
    for n in order:
        for link in cp.links[n]:
            conn = {"variableType": "Float64", "srcComponent": index[link.src],
                    "srcValueReferences": [infos[link.src].variables[link.src_var].vr],
                    "dstComponent": index[n],
                    "dstValueReferences": [infos[n].variables[link.dst_var].vr]}
            (early if link.dst_var in feeds[n] else late).append(conn)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, json.dumps([cfg_vars, early + late, order],
                                                               sort_keys=True))) + "}"
    components = []
    for n in order:
        info = infos[n]
        components.append({"fmiMajorVersion": "2", "name": n, "instantiationToken": info.guid,
                           "modelIdentifier": info.model_identifier, "path": n})
    config = {"containerVersion": "0.1.0", "instantiationToken": token, "fixedStepSize": step,
              "parallelDoStep": False, "variables": cfg_vars, "components": components,
              "connections": early + late}
    out_path = Path(out_path)
    from ..studies.console import phase
    size = sum(Path(c.path).stat().st_size for c in sim.system.components)
    phase(f"container: unpacking the {len(components)} FMUs of {sim.system.name} ({size / 1e6:.1f} "
          f"MB zipped) and packing them with fmpy's container binary into {out_path} ...")
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        for comp in sim.system.components:
            with zipfile.ZipFile(comp.path) as zf:
                zf.extractall(root / "resources" / comp.name)
        (root / "resources" / "container.json").write_text(json.dumps(config, indent=2))
        (root / "binaries" / "linux64").mkdir(parents=True)
        shutil.copy(_container_binary(), root / "binaries" / "linux64" / "container_fmu.so")
        (root / "modelDescription.xml").write_bytes(_model_description(
            sim.system.name, token, md_vars, step, start, stop))
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out_path, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(root.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(root).as_posix())
    return out_path


def _model_description(name, token, variables, step, start, stop):
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": f"{name}_container", "guid": token,
        "description": f"The whole {name} system as one FMU (fmpy container binary)",
        "generationTool": f"fltrack {__version__}", "variableNamingConvention": "flat"})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": "container_fmu",
                                         "canHandleVariableCommunicationStepSize": "false"})
    units = sorted({u for _, _, _, u, _ in variables if u} | {"s"})
    ud = ET.SubElement(root, "UnitDefinitions")
    for u in units:
        ET.SubElement(ud, "Unit", {"name": u})
    attrs = {"startTime": repr(float(start)), "stepSize": repr(float(step))}
    if stop is not None:
        attrs["stopTime"] = repr(float(stop))
    ET.SubElement(root, "DefaultExperiment", attrs)
    mv = ET.SubElement(root, "ModelVariables")
    # the binary reserves value reference 0 for time; variable k of the configuration is vr k+1
    sv = ET.SubElement(mv, "ScalarVariable", {"name": "time", "valueReference": "0",
                                             "causality": "independent", "variability": "continuous",
                                             "description": "simulation time"})
    ET.SubElement(sv, "Real", {"unit": "s"})
    outputs = []
    for vr, (vname, causality, typ, unit, start_text) in enumerate(variables, start=1):
        a = {"name": vname, "valueReference": str(vr), "causality": causality,
             "description": f"{vname} of the nested FMU"}
        if causality == "parameter":
            a.update(variability="fixed", initial="exact")
        else:
            a.update(variability="continuous" if typ == "Real" else "discrete", initial="calculated")
            outputs.append(vr + 1)  # 1-based index in ModelVariables; time is index 1
        sv = ET.SubElement(mv, "ScalarVariable", a)
        t = {}
        if start_text is not None:
            t["start"] = start_text
        if typ == "Real" and unit:
            t["unit"] = unit
        ET.SubElement(sv, typ, t)
    ms = ET.SubElement(root, "ModelStructure")
    o = ET.SubElement(ms, "Outputs")
    iu = ET.SubElement(ms, "InitialUnknowns")
    for i in outputs:
        ET.SubElement(o, "Unknown", {"index": str(i), "dependencies": ""})
        ET.SubElement(iu, "Unknown", {"index": str(i)})
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"
