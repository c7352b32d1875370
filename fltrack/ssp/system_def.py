"""The SSP 1.0 subset fltrack reads and writes (files.py reads, writing.py writes): the
namespaces, the contract annotation, and the system as data (:class:`SystemDef` of
:class:`ComponentDef`, :class:`Connector`, :class:`Parameter`, :class:`Connection`)."""
from dataclasses import dataclass, field
from pathlib import Path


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


# ------------------------------------------------------------------ helpers
def qname(ns, tag):
    return f"{{{NSMAP[ns]}}}{tag}"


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
