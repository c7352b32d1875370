"""What the foreign-FMU tests share (imported by conftest.py and the test modules; this folder
is not a package, so conftest.py puts it on sys.path)."""
import os
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import exporters  # noqa: E402,F401  (re-exported)

REQUIRE_ALL = bool(os.environ.get("FLTRACK_REQUIRE_ALL"))

FMI3_TYPES = {"Float64": "Real", "Boolean": "Boolean", "Int32": "Integer"}


def fmu_variables(fmu):
    """{name: (causality, variability, type, unit or '', start or None)} of the FMU's
    parameters, inputs and outputs, read from its modelDescription.xml (fmpy)."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu), validate=False)
    out = {}
    for v in md.modelVariables:
        if v.causality in ("parameter", "input", "output"):
            out[v.name] = (v.causality, v.variability, FMI3_TYPES.get(v.type, v.type),
                           v.unit or (v.declaredType.unit if v.declaredType else None) or "",
                           v.start)
    return out


def model_description(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))
