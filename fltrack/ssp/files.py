"""Read and write SSP 1.0 system structures: SystemStructure.ssd, .ssv parameter sets,
packed .ssp archives.

The subset used: one flat ``ssd:System`` of FMU components with ``ssd:Connectors``,
``ssd:ParameterBindings`` (inline ``ssv:ParameterSet`` or a ``source`` .ssv file, at
component or system level) and ``ssd:Connections``, plus ``ssd:Units`` and
``ssd:DefaultExperiment``.  Errors name the file, the line and the element at fault.

Deliberately stricter than SSP 1.0 in one respect: the standard ignores a parameter whose
name matches nothing; fltrack reports it (a misspelt parameter silently ignored is a wrong
simulation).  The check happens in the master, against the FMUs' model descriptions.
"""
import hashlib
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

from lxml import etree

from .. import __version__
from ..blocks import FMU_DIR, shipped_fmu
from ..contract import UNITS

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
NSMAP = {"ssd": SSD, "ssc": SSC, "ssv": SSV}
FMU_MIME = "application/x-fmu-sharedlibrary"
#: the SSP annotation (ssc:Annotation type) naming the block contract a component implements:
#: <fltrack:Contract block="plant" version="1"/>, in the component's ssd:Annotations
CONTRACT_ANNOTATION = "org.fltrack.contract"
CONTRACT_NS = "urn:fltrack:ssp:contract"
PARAMETER_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


class SspError(ValueError):
    """A system file that cannot be used; the message names file, line and element."""


@dataclass
class Connector:
    name: str
    kind: str
    type: str = "Real"
    unit: str = ""


@dataclass
class Parameter:
    type: str
    value: object
    unit: str = ""
    origin: str = ""  # file:line, for error messages


@dataclass
class ComponentDef:
    name: str
    source: str
    path: Path
    connectors: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)  # variable name -> Parameter
    origin: str = ""
    #: (block name, core contract version) the component implements, from the
    #: CONTRACT_ANNOTATION; None where the system file names none
    contract: tuple = None


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    origin: str = ""

    def __str__(self):
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}")


@dataclass
class SystemDef:
    name: str
    components: list
    connections: list
    parameters: dict = field(default_factory=dict)  # "component.variable" -> Parameter
    start_time: float = None
    stop_time: float = None
    path: Path = None
    description: str = ""

    def component(self, name):
        for c in self.components:
            if c.name == name:
                return c
        return None


# ------------------------------------------------------------------ reading
def _q(ns, tag):
    return f"{{{NSMAP[ns]}}}{tag}"


def _origin(path, el):
    return f"{Path(path).name}:{el.sourceline}"


def _parse(path):
    try:
        return etree.parse(str(path)).getroot()
    except OSError as exc:
        raise SspError(f"cannot read {path}: {exc}") from None
    except etree.XMLSyntaxError as exc:
        raise SspError(f"{path}: not well-formed XML: {exc}") from None


def _parse_value(path, pel):
    name = pel.get("name")
    if not name:
        raise SspError(f"{_origin(path, pel)}: ssv:Parameter without a name")
    for child in pel:
        if not isinstance(child.tag, str):
            continue
        tag = etree.QName(child).localname
        if tag not in PARAMETER_TYPES:
            continue
        raw = child.get("value")
        if raw is None:
            raise SspError(f"{_origin(path, child)}: parameter '{name}' has no value attribute")
        try:
            if tag == "Real":
                value = float(raw)
            elif tag == "Integer":
                value = int(raw)
            elif tag == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    raise ValueError(raw)
                value = raw in ("true", "1")
            else:
                value = raw
        except ValueError:
            raise SspError(f"{_origin(path, child)}: parameter '{name}': {raw!r} is not a valid "
                           f"{tag}") from None
        return name, Parameter(tag, value, child.get("unit", ""), _origin(path, child))
    raise SspError(f"{_origin(path, pel)}: parameter '{name}' has no Real/Integer/Boolean/String "
                   "value element")


def read_ssv(path):
    """{name: Parameter} of an SSV parameter-set file (or of an ssv:ParameterSet element)."""
    path = Path(path)
    root = _parse(path)
    return _read_parameter_set(path, root)


def _read_parameter_set(path, root):
    if root.tag != _q("ssv", "ParameterSet"):
        raise SspError(f"{_origin(path, root)}: expected an ssv:ParameterSet element, found "
                       f"{etree.QName(root).localname}")
    out = {}
    params = root.find(_q("ssv", "Parameters"))
    if params is None:
        return out
    for pel in params.findall(_q("ssv", "Parameter")):
        name, p = _parse_value(path, pel)
        out[name] = p
    return out


def _read_bindings(path, el, base_dir, roots=None, where=""):
    """Parameters from all ParameterBinding children of element el, in order (later wins)."""
    out = {}
    pbs = el.find(_q("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for pb in pbs.findall(_q("ssd", "ParameterBinding")):
        mime = pb.get("type", "application/x-ssp-parameter-set")
        if mime != "application/x-ssp-parameter-set":
            raise SspError(f"{_origin(path, pb)}: parameter binding of type {mime!r} is not supported")
        if pb.find(_q("ssd", "ParameterMapping")) is not None:
            raise SspError(f"{_origin(path, pb)}: ssd:ParameterMapping is not supported")
        prefix = pb.get("prefix", "")
        source = pb.get("source")
        inline = pb.find(_q("ssd", "ParameterValues"))
        if source and inline is not None:
            raise SspError(f"{_origin(path, pb)}: a ParameterBinding has either a source or "
                           "inline ParameterValues, not both")
        if source:
            if pb.get("sourceBase", "SSD") != "SSD":
                raise SspError(f"{_origin(path, pb)}: sourceBase='component' is not supported")
            ssv = _local_source(path, pb, "a parameter binding", source, base_dir, roots, where)
            if not ssv.is_file():
                raise SspError(f"{_origin(path, pb)}: parameter file {source!r} not found "
                               f"(looked for {ssv})")
            values = read_ssv(ssv)
        elif inline is not None:
            sets = [c for c in inline if isinstance(c.tag, str)]
            if len(sets) != 1:
                raise SspError(f"{_origin(path, inline)}: ParameterValues must hold one "
                               "ssv:ParameterSet")
            values = _read_parameter_set(path, sets[0])
        else:
            raise SspError(f"{_origin(path, pb)}: ParameterBinding without source or values")
        for name, p in values.items():
            out[prefix + name] = p
    return out


def _private_dir(*parts):
    """A folder under the temporary directory that only this user can write:
    <tmp>/fltrack-<uid>/<parts> (created with mode 0700; refused if another user owns it or
    others can write it, since a planted cache entry would be loaded as ours)."""
    root = Path(tempfile.gettempdir()) / f"fltrack-{os.getuid()}"
    try:
        root.mkdir(mode=0o700, exist_ok=True)
    except OSError as exc:
        raise SspError(f"cannot create the cache folder {root}: {exc}") from None
    st = root.lstat()
    import stat
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise SspError(f"the cache folder {root} is not a private folder of this user "
                       "(owner, permissions or a link): remove it")
    folder = root.joinpath(*parts)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def content_key(path, chunk=1 << 20):
    """The SHA-256 of a file's bytes (hex): the cache key of its unpacked contents."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            block = fh.read(chunk)
            if not block:
                return h.hexdigest()
            h.update(block)


def _extract_ssp(path):
    """Unpack an .ssp archive once into the cache, keyed by its contents (the same archive
    anywhere, in any process, unpacks once); returns the folder."""
    path = Path(path).resolve()
    try:
        key = content_key(path)
    except OSError as exc:
        raise SspError(f"cannot read {path}: {exc}") from None
    parent = _private_dir("ssp")
    cache = parent / key[:40]
    if not (cache / "SystemStructure.ssd").is_file():
        tmp = Path(tempfile.mkdtemp(prefix="unpacking-", dir=parent))
        try:
            with zipfile.ZipFile(path) as zf:
                zf.extractall(tmp)
        except zipfile.BadZipFile:
            shutil.rmtree(tmp, ignore_errors=True)
            raise SspError(f"{path}: not a valid .ssp (zip) archive") from None
        if cache.exists():   # incomplete: not unpacked by this code (renames are atomic)
            shutil.rmtree(cache, ignore_errors=True)
        try:
            os.replace(tmp, cache)
        except OSError:      # another process unpacked the same archive meanwhile
            shutil.rmtree(tmp, ignore_errors=True)
    return cache


#: where a component source may come from besides the system file's own folder: fltrack's
#: own FMU folder (what `fltrack build` wrote; the project's scenarios use it)
TRUSTED_FOLDERS = (FMU_DIR,)


def _confinement(path, packed, allow_external):
    """(folders a source must lie in, or None for anywhere; what to call them)."""
    if allow_external is True:
        return None, ""
    extra = [] if allow_external in (False, None) else [Path(f).resolve() for f in allow_external]
    if packed:
        return [path.parent.resolve()] + extra, "the .ssp archive (a packed system names its own resources)"
    return ([path.parent.resolve()] + [Path(f).resolve() for f in TRUSTED_FOLDERS] + extra,
            f"the system file's folder {path.parent}, fltrack's {FMU_DIR.name}/ folder"
            + (f" and {', '.join(str(f) for f in extra)}" if extra else ""))


def _local_source(path, el, what, source, base, roots, where):
    """The resolved local path of a source attribute (a component's FMU, a parameter file):
    URLs refused, file: URIs taken as paths, and a path outside roots (None: anywhere)
    refused, each with a named error."""
    parsed = urlparse(source)
    if parsed.scheme == "file":
        if parsed.netloc not in ("", "localhost"):
            raise SspError(f"{_origin(path, el)}: {what} has source {source!r}: a file URI of "
                           f"another host ({parsed.netloc}); only local files are read")
        target = base / unquote(parsed.path)
    elif len(parsed.scheme) > 1:    # one letter: a Windows drive
        raise SspError(f"{_origin(path, el)}: {what} has source {source!r}: a {parsed.scheme}: "
                       "URL; fltrack reads local files only (fetch it yourself and name the file)")
    else:
        target = base / source
    # the shipped scenarios' ../../fmus/ is the user's FMU folder in an installed tree
    target = shipped_fmu(target.resolve())
    if roots is not None and not any(target.is_relative_to(r) for r in roots):
        raise SspError(f"{_origin(path, el)}: {what} has source {source!r}, which resolves to "
                       f"{target}, outside {where}; sources from elsewhere load only when "
                       "allowed: allow_external in the scenario, or --allow-external")
    return target


def read_system(path, allow_external=False):
    """Read a system from an .ssd file, an .ssp archive or a folder holding
    SystemStructure.ssd.  Component sources (and parameter files) are resolved relative to
    the SSD and must lie inside its folder or fltrack's fmus/ folder -- for an .ssp, inside
    the archive -- unless allow_external is True (anywhere) or a list of further folders;
    URL sources are refused (SspError naming the component and the source)."""
    path = Path(path)
    packed = False
    if path.is_dir():
        path = path / "SystemStructure.ssd"
    elif path.suffix == ".ssp":
        if not path.is_file():
            raise SspError(f"system file {path} not found")
        path = _extract_ssp(path) / "SystemStructure.ssd"
        packed = True
    if not path.is_file():
        raise SspError(f"system file {path} not found")
    root = _parse(path)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise SspError(f"{_origin(path, root)}: root element must be "
                       "ssd:SystemStructureDescription (SSP 1.0)")
    if root.get("version") != "1.0":
        raise SspError(f"{_origin(path, root)}: SSP version {root.get('version')!r}, expected '1.0'")
    sysel = root.find(_q("ssd", "System"))
    if sysel is None:
        raise SspError(f"{path}: no ssd:System element")
    base = path.parent
    roots, where = _confinement(path, packed, allow_external)
    resolved = {}   # source -> path: many components of one FMU resolve it once
    components = []
    seen = set()
    elements = sysel.find(_q("ssd", "Elements"))
    for el in ([] if elements is None else elements):
        if not isinstance(el.tag, str):
            continue
        tag = etree.QName(el).localname
        if tag == "System":
            raise SspError(f"{_origin(path, el)}: nested systems are not supported")
        if tag != "Component":
            continue
        name = el.get("name")
        if not name:
            raise SspError(f"{_origin(path, el)}: component without a name")
        if name in seen:
            raise SspError(f"{_origin(path, el)}: duplicate component name {name!r}")
        seen.add(name)
        mime = el.get("type", FMU_MIME)
        if mime != FMU_MIME:
            raise SspError(f"{_origin(path, el)}: component {name!r} has type {mime!r}; only FMUs "
                           f"({FMU_MIME}) are supported")
        source = el.get("source")
        if not source:
            raise SspError(f"{_origin(path, el)}: component {name!r} has no source")
        fmu = resolved.get(source)
        if fmu is None:
            fmu = resolved[source] = _local_source(path, el, f"component {name!r}", source,
                                                   base, roots, where)
        connectors = []
        cons = el.find(_q("ssd", "Connectors"))
        for c in ([] if cons is None else cons.findall(_q("ssd", "Connector"))):
            typ, unit = "Real", ""
            for t in c:
                if isinstance(t.tag, str) and etree.QName(t).namespace == SSC:
                    typ = etree.QName(t).localname
                    unit = t.get("unit", "")
            connectors.append(Connector(c.get("name"), c.get("kind", "unspecified"), typ, unit))
        comp = ComponentDef(name, source, fmu, connectors,
                            _read_bindings(path, el, base, roots, where), _origin(path, el),
                            _read_contract(path, el, name))
        components.append(comp)
    connections = []
    cons = sysel.find(_q("ssd", "Connections"))
    for c in ([] if cons is None else cons.findall(_q("ssd", "Connection"))):
        missing = [a for a in ("startElement", "startConnector", "endElement", "endConnector")
                   if not c.get(a)]
        if missing:
            raise SspError(f"{_origin(path, c)}: connection without {', '.join(missing)} (connections "
                           "to connectors of the system itself are not supported)")
        connections.append(Connection(c.get("startElement"), c.get("startConnector"),
                                      c.get("endElement"), c.get("endConnector"), _origin(path, c)))
    de = root.find(_q("ssd", "DefaultExperiment"))
    start = stop = None
    if de is not None:
        start = float(de.get("startTime")) if de.get("startTime") else None
        stop = float(de.get("stopTime")) if de.get("stopTime") else None
    return SystemDef(sysel.get("name") or root.get("name"), components, connections,
                     _read_bindings(path, sysel, base, roots, where), start, stop, path,
                     sysel.get("description", ""))


def _read_contract(path, el, name):
    """(block, version) of the component element's contract annotation, or None."""
    anns = el.find(_q("ssd", "Annotations"))
    for ann in ([] if anns is None else anns.findall(_q("ssc", "Annotation"))):
        if ann.get("type") != CONTRACT_ANNOTATION:
            continue
        c = ann.find(f"{{{CONTRACT_NS}}}Contract")
        block, version = (None, None) if c is None else (c.get("block"), c.get("version"))
        if not block or not (version or "").isdigit():
            raise SspError(f"{_origin(path, ann)}: component {name!r}: annotation "
                           f"{CONTRACT_ANNOTATION} needs <fltrack:Contract block=\"...\" "
                           f"version=\"N\"/> (xmlns:fltrack=\"{CONTRACT_NS}\")")
        return (block, int(version))
    return None


def component_parameters(system, extra=()):
    """{component: {variable: Parameter}} after applying, in increasing priority, the
    component-level bindings, the system-level bindings and the extra parameter sets
    (each {"component.variable": Parameter}).  Names that match no component raise."""
    out = {c.name: dict(c.parameters) for c in system.components}
    for params in (system.parameters,) + tuple(extra):
        for full, p in params.items():
            comp, dot, var = full.partition(".")
            if not dot or comp not in out:
                names = ", ".join(sorted(out))
                raise SspError(f"{p.origin or 'parameters'}: parameter '{full}' names no component "
                               f"(components: {names}); system-level names are component.variable")
            out[comp][var] = p
    return out


# ------------------------------------------------------------------ writing
def _e(parent, ns, tag, **attrs):
    return etree.SubElement(parent, _q(ns, tag), {k: str(v) for k, v in attrs.items()})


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
    root = etree.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name},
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
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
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
