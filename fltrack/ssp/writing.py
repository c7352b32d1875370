"""Write SSP 1.0 system structures (files.py reads them): SystemStructure.ssd
(:func:`ssd_bytes`), .ssv parameter sets (:func:`ssv_bytes`), packed .ssp archives
(:func:`write_ssp`, :func:`packed`), and files written only where their content changes
(:func:`write_files`)."""
import zipfile
from pathlib import Path

from lxml import etree

from .. import __version__
from ..contract import UNITS
from .system_def import (CONTRACT_ANNOTATION, CONTRACT_NS, FMU_MIME, NSMAP, SSV, Connector,
                         SspError, component_parameters, qname)


# ------------------------------------------------------------------ writing
def _e(parent, ns, tag, **attrs):
    return etree.SubElement(parent, qname(ns, tag), {k: str(v) for k, v in attrs.items()})


def _fmt_value(typ, value):
    if typ == "Real":
        return repr(float(value))
    if typ == "Integer":
        return str(int(value))
    if typ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _fill_parameters(ps, params):
    pars = _e(ps, "ssv", "Parameters")
    for pname, p in params.items():
        pel = _e(pars, "ssv", "Parameter", name=pname)
        attrs = {"value": _fmt_value(p.type, p.value)}
        if p.type == "Real" and p.unit:
            attrs["unit"] = p.unit
        _e(pel, "ssv", p.type, **attrs)
    return ps


def _parameter_set(parent, name, params):
    return _fill_parameters(_e(parent, "ssv", "ParameterSet", version="1.0", name=name), params)


def _tostring(root):
    etree.indent(root, space="  ")
    return (b'<?xml version="1.0" encoding="UTF-8"?>\n'
            + etree.tostring(root, encoding="UTF-8", pretty_print=True))


def ssv_bytes(name, params):
    """An SSV file with {name: Parameter}."""
    root = etree.Element(qname("ssv", "ParameterSet"), {"version": "1.0", "name": name},
                         nsmap={"ssv": SSV})
    return _tostring(_fill_parameters(root, params))


OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"


def ssd_bytes(system, system_bindings=(), step=None):
    """The SSD of a SystemDef.  system_bindings: extra system-level ParameterBindings, each
    ("source.ssv", None) for a reference or (name, {"component.variable": Parameter}) inline.
    step: a fixed communication step, written as the Open Simulation Platform annotation
    that OSP masters (libcosim, ecos) read (SSP 1.0 itself has no step size).

    Two choices made for the OSP masters (docs/toolchains.md): the osp namespace is declared
    on the root element (libcosim rejects any attribute on osp:Algorithm, even xmlns), and
    every component's inline parameter set carries the system's name (ecos applies exactly
    one named set, across all components: ``--parameterSet <system name>``)."""
    nsmap = dict(NSMAP, osp=OSP) if step is not None else NSMAP
    root = etree.Element(qname("ssd", "SystemStructureDescription"),
                         {"version": "1.0", "name": system.name,
                          "generationTool": f"fltrack {__version__}"}, nsmap=nsmap)
    sysel = _e(root, "ssd", "System", name=system.name)
    if system.description:
        sysel.set("description", system.description)
    if system_bindings:
        pbs = _e(sysel, "ssd", "ParameterBindings")
        for source, params in system_bindings:
            if params is None:
                _e(pbs, "ssd", "ParameterBinding", source=source)
            else:
                pv = _e(_e(pbs, "ssd", "ParameterBinding"), "ssd", "ParameterValues")
                _parameter_set(pv, source, params)
    elements = _e(sysel, "ssd", "Elements")
    units = set()
    for comp in system.components:
        cel = _e(elements, "ssd", "Component", name=comp.name, type=FMU_MIME, source=comp.source)
        if comp.connectors:
            cons = _e(cel, "ssd", "Connectors")
            for c in comp.connectors:
                con = _e(cons, "ssd", "Connector", name=c.name, kind=c.kind)
                attrs = {"unit": c.unit} if (c.type == "Real" and c.unit) else {}
                _e(con, "ssc", c.type, **attrs)
                if c.unit:
                    units.add(c.unit)
        if comp.parameters:
            pv = _e(_e(_e(cel, "ssd", "ParameterBindings"), "ssd", "ParameterBinding"),
                    "ssd", "ParameterValues")
            _parameter_set(pv, system.name, comp.parameters)
            units.update(p.unit for p in comp.parameters.values() if p.unit)
        if comp.contract is not None:
            ann = _e(_e(cel, "ssd", "Annotations"), "ssc", "Annotation", type=CONTRACT_ANNOTATION)
            etree.SubElement(ann, f"{{{CONTRACT_NS}}}Contract",
                             {"block": comp.contract[0], "version": str(comp.contract[1])},
                             nsmap={"fltrack": CONTRACT_NS})
    cons = _e(sysel, "ssd", "Connections")
    for c in system.connections:
        _e(cons, "ssd", "Connection", startElement=c.start_element, startConnector=c.start_connector,
           endElement=c.end_element, endConnector=c.end_connector)
    if units:
        uel = _e(root, "ssd", "Units")
        for u in sorted(units):
            unit = _e(uel, "ssc", "Unit", name=u)
            _e(unit, "ssc", "BaseUnit", **{k: e for k, e in UNITS.get(u, {}).items()})
    if system.start_time is not None or system.stop_time is not None:
        attrs = {}
        if system.start_time is not None:
            attrs["startTime"] = repr(float(system.start_time))
        if system.stop_time is not None:
            attrs["stopTime"] = repr(float(system.stop_time))
        de = _e(root, "ssd", "DefaultExperiment", **attrs)
        if step is not None:
            ann = _e(_e(de, "ssd", "Annotations"), "ssc", "Annotation",
                     type="com.opensimulationplatform")
            alg = etree.SubElement(ann, f"{{{OSP}}}Algorithm")
            etree.SubElement(alg, f"{{{OSP}}}FixedStepAlgorithm", {"baseStepSize": repr(float(step))})
    return _tostring(root)


def write_files(files, force=False, unchanged=None):
    """Write {path: bytes} and return the paths.  A file that exists with other content
    (a tracked file, an earlier result) is overwritten only with force: otherwise nothing is
    written and SspError names every such file.  A file that exists with the same content
    is left as it is (and appended to the list unchanged, if given)."""
    files = {Path(p): data for p, data in files.items()}
    changed = [p for p, data in files.items() if p.is_file() and p.read_bytes() != data]
    if changed and not force:
        raise SspError("would overwrite " + ", ".join(str(p) for p in changed) + " (they exist "
                       "with other content): pass --force to overwrite them, or choose "
                       "another folder or prefix")
    for p, data in files.items():
        if p.is_file() and p.read_bytes() == data:
            if unchanged is not None:
                unchanged.append(p)
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    return list(files)


def write_ssp(path, ssd, resources, extra_files=None):
    """Pack an .ssp: SystemStructure.ssd (bytes) plus {archive name: source path}."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        info = zipfile.ZipInfo("SystemStructure.ssd", date_time=(1980, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        zf.writestr(info, ssd)
        for name, data in sorted((extra_files or {}).items()):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
        for name, src in sorted(resources.items()):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED
            zf.writestr(info, Path(src).read_bytes())
    return path


def packed(system, parameter_sets=(), start=None, stop=None):
    """A copy of system for packing: every component's final parameter values (its own
    bindings, the system's, then the extra sets) inline at component level, and sources
    pointing into resources/.  Returns (SystemDef, {archive name: FMU path})."""
    from copy import deepcopy
    params = component_parameters(system, parameter_sets)
    out = deepcopy(system)
    out.parameters = {}
    resources = {}
    for comp in out.components:
        name = f"resources/{comp.path.name}"
        if name in resources and resources[name] != comp.path:
            raise SspError(f"two different FMUs are both named {comp.path.name}")
        resources[name] = comp.path
        comp.source = name
        comp.parameters = params[comp.name]
        declared = {c.name for c in comp.connectors}
        for var, p in comp.parameters.items():
            if var not in declared:
                kind = "parameter"
                comp.connectors.append(Connector(var, kind, p.type, p.unit))
    if start is not None:
        out.start_time = start
    if stop is not None:
        out.stop_time = stop
    return out, resources
