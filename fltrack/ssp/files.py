"""Read and write SSP 1.0 system structures: SystemStructure.ssd, .ssv parameter sets,
packed .ssp archives.

The subset used: one flat ``ssd:System`` of FMU components with ``ssd:Connectors``,
``ssd:ParameterBindings`` (inline ``ssv:ParameterSet`` or a ``source`` .ssv file, at
component or system level) and ``ssd:Connections``, plus ``ssd:Units`` and
``ssd:DefaultExperiment``.  Errors name the file, the line and the element at fault.

Deliberately stricter than SSP 1.0 in one respect: the standard ignores a parameter whose
name matches nothing; fltrack reports it (a misspelt parameter silently ignored is a wrong
simulation).  The check happens in the master, against the FMUs' model descriptions.

This module reads; the system as data is system_def.py and the writing is writing.py, both
re-exported here.
"""
import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from urllib.parse import unquote, urlparse

from lxml import etree

from ..blocks import FMU_DIR, shipped_fmu

# the data and the writing side, re-exported (fltrack.ssp.files is where users import them)
from .system_def import (CONTRACT_ANNOTATION, CONTRACT_NS, FMU_MIME, NSMAP, PARAMETER_TYPES,  # noqa: F401
                         SSC, SSD, SSV, ComponentDef, Connection, Connector, Parameter,
                         SspError, SystemDef, component_parameters, qname)
from .writing import OSP, packed, ssd_bytes, ssv_bytes, write_files, write_ssp  # noqa: F401


# ------------------------------------------------------------------ reading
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
    if root.tag != qname("ssv", "ParameterSet"):
        raise SspError(f"{_origin(path, root)}: expected an ssv:ParameterSet element, found "
                       f"{etree.QName(root).localname}")
    out = {}
    params = root.find(qname("ssv", "Parameters"))
    if params is None:
        return out
    for pel in params.findall(qname("ssv", "Parameter")):
        name, p = _parse_value(path, pel)
        if name in out:   # which one was meant cannot be told: not the last silently
            raise SspError(f"{_origin(path, pel)}: parameter '{name}' is listed twice in one "
                           f"parameter set (first at {out[name].origin}): keep one")
        out[name] = p
    return out


def _read_bindings(path, el, base_dir, roots=None, where=""):
    """Parameters from all ParameterBinding children of element el, in order (later wins)."""
    out = {}
    pbs = el.find(qname("ssd", "ParameterBindings"))
    if pbs is None:
        return out
    for pb in pbs.findall(qname("ssd", "ParameterBinding")):
        mime = pb.get("type", "application/x-ssp-parameter-set")
        if mime != "application/x-ssp-parameter-set":
            raise SspError(f"{_origin(path, pb)}: parameter binding of type {mime!r} is not supported")
        if pb.find(qname("ssd", "ParameterMapping")) is not None:
            raise SspError(f"{_origin(path, pb)}: ssd:ParameterMapping is not supported")
        prefix = pb.get("prefix", "")
        source = pb.get("source")
        inline = pb.find(qname("ssd", "ParameterValues"))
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


def _confinement(path, from_archive, allow_external):
    """(folders a source must lie in, or None for anywhere; what to call them)."""
    if allow_external is True:
        return None, ""
    extra = [] if allow_external in (False, None) else [Path(f).resolve() for f in allow_external]
    if from_archive:
        return [path.parent.resolve()] + extra, "the .ssp archive (a packed system names its own resources)"
    return ([path.parent.resolve()] + [Path(f).resolve() for f in TRUSTED_FOLDERS] + extra,
            f"the system file's folder {path.parent}, fltrack's {FMU_DIR.name}/ folder"
            + (f" and {', '.join(str(f) for f in extra)}" if extra else ""))


#: the shared config of a folder of scenarios ``fltrack init`` wrote, beside its TOMLs: where
#: the FMUs its system files name ``../../fmus/<file>`` are (a system file in
#: <folder>/<system>/ names <folder>/fmus.toml's folder, as the shipped scenarios in
#: scenarios/<system>/ name fltrack's fmus/): nothing in the folder is an absolute path
FOLDER_CONFIG = "fmus.toml"
SHARED_PREFIX = "../../fmus/"
FOLDER_CONFIG_TEXT = """\
# Written by fltrack init: the shared config of this folder of scenarios.  Its system files
# (<system>/SystemStructure.ssd) name their FMUs ../../fmus/<file>, as fltrack's shipped
# scenarios do; fltrack reads those from the folder below.  "fltrack": the FMU folder of the
# fltrack that runs them (where 'fltrack build' writes; 'fltrack list fmus' names it), so this
# folder keeps working when it is moved, copied or run by another installation.  Or a
# folder of your own, relative to this file (or absolute; a folder outside this one and
# fltrack's needs --allow-external, as any source from elsewhere).
folder = "fltrack"
"""


def folder_fmu_dir(ssd_path, source):
    """The FMU folder that a system file of a folder written by fltrack init means by
    ``../../fmus/`` (its FOLDER_CONFIG's ``folder``), or None: not such a source, or no
    such folder.  SspError for a config that cannot be read."""
    if not source.startswith(SHARED_PREFIX):
        return None
    config = Path(ssd_path).parent.parent / FOLDER_CONFIG
    if not config.is_file():
        return None
    import tomllib
    try:
        folder = tomllib.loads(config.read_text()).get("folder", "fltrack")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SspError(f"{config}: cannot read the folder's FMU setting: {exc}") from None
    if not isinstance(folder, str) or not folder:
        raise SspError(f"{config}: folder must be \"fltrack\" (fltrack's FMU folder) or a "
                       f"folder's path, not {folder!r}")
    return FMU_DIR if folder == "fltrack" else (config.parent / folder)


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
        shared = folder_fmu_dir(path, source)
        if shared is not None:    # a folder of fltrack init: ../../fmus/ is its fmus.toml's
            target = shared / source[len(SHARED_PREFIX):]
            folder = Path(path).parent.parent.resolve()
            if roots is not None and shared.resolve().is_relative_to(folder):
                roots = [*roots, folder]    # its own FMUs, named by its own config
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
    from_archive = False
    if path.is_dir():
        path = path / "SystemStructure.ssd"
    elif path.suffix == ".ssp":
        if not path.is_file():
            raise SspError(f"system file {path} not found")
        path = _extract_ssp(path) / "SystemStructure.ssd"
        from_archive = True
    if not path.is_file():
        raise SspError(f"system file {path} not found")
    root = _parse(path)
    if root.tag != qname("ssd", "SystemStructureDescription"):
        raise SspError(f"{_origin(path, root)}: root element must be "
                       "ssd:SystemStructureDescription (SSP 1.0)")
    if root.get("version") != "1.0":
        raise SspError(f"{_origin(path, root)}: SSP version {root.get('version')!r}, expected '1.0'")
    sysel = root.find(qname("ssd", "System"))
    if sysel is None:
        raise SspError(f"{path}: no ssd:System element")
    base = path.parent
    roots, where = _confinement(path, from_archive, allow_external)
    resolved = {}   # source -> path: many components of one FMU resolve it once
    components = []
    seen = set()
    elements = sysel.find(qname("ssd", "Elements"))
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
        cons = el.find(qname("ssd", "Connectors"))
        for c in ([] if cons is None else cons.findall(qname("ssd", "Connector"))):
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
    cons = sysel.find(qname("ssd", "Connections"))
    for c in ([] if cons is None else cons.findall(qname("ssd", "Connection"))):
        missing = [a for a in ("startElement", "startConnector", "endElement", "endConnector")
                   if not c.get(a)]
        if missing:
            raise SspError(f"{_origin(path, c)}: connection without {', '.join(missing)} (connections "
                           "to connectors of the system itself are not supported)")
        connections.append(Connection(c.get("startElement"), c.get("startConnector"),
                                      c.get("endElement"), c.get("endConnector"), _origin(path, c)))
    de = root.find(qname("ssd", "DefaultExperiment"))
    start = stop = None
    if de is not None:
        start = float(de.get("startTime")) if de.get("startTime") else None
        stop = float(de.get("stopTime")) if de.get("stopTime") else None
    return SystemDef(sysel.get("name") or root.get("name"), components, connections,
                     _read_bindings(path, sysel, base, roots, where), start, stop, path,
                     sysel.get("description", ""))


def _read_contract(path, el, name):
    """(block, version) of the component element's contract annotation, or None."""
    anns = el.find(qname("ssd", "Annotations"))
    for ann in ([] if anns is None else anns.findall(qname("ssc", "Annotation"))):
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


