"""The parts of modelDescription.xml and documentation/index.html that the FMI 2.0 and
FMI 3.0 Python FMUs write alike, from a block's interface table."""
from xml.etree import ElementTree as ET

from ..fmi2_runtime import LOG_CATEGORIES


def fmt_value(value, typ):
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
        tattrs["start"] = fmt_value(v.start, v.type)
    if v.type == "Real":
        tattrs["unit"] = v.unit
    if v.items:
        tattrs["min"] = str(min(v.items))
        tattrs["max"] = str(max(v.items))
    return attrs, tattrs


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


def documentation_html(interface):
    rows = "".join(
        f"<tr><td>{v.name}</td><td>{v.causality}</td><td>{v.type}</td><td>{v.unit}</td>"
        f"<td>{'' if v.start is None else fmt_value(v.start, v.type)}</td>"
        f"<td>{html_escape(v.full_description)}</td></tr>\n" for v in interface.variables)
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{interface.model_name}"
            f"</title></head><body>\n<h1>{interface.model_name}</h1>\n<p>{html_escape(interface.description)}"
            "</p>\n<table border='1'><tr><th>name</th><th>causality</th><th>type</th><th>unit</th>"
            f"<th>start</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n").encode()


def html_escape(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
