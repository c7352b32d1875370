"""Compliance gates on every FMU, and proof that the gates fail when they should."""
import re
import zipfile

import pytest

from fltrack.blocks import NAMES
from fltrack.toolchains.compliance import audit, fmutool_problems


@pytest.mark.parametrize("block", NAMES)
def test_every_fmu_passes_every_gate(fmus, block):
    assert audit(fmus[block]) == []


def _broken(src, dst, edit):
    """A copy of an FMU whose modelDescription.xml went through edit(text)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


@pytest.mark.parametrize("edit, expect", [
    (lambda s: re.sub(r"<InitialUnknowns>.*?</InitialUnknowns>", "", s, flags=re.S),
     "InitialUnknowns"),
    (lambda s: s.replace('providesDirectionalDerivative="false"', 'providesDirectionalDerivative="true"'),
     "declares providesDirectionalDerivative"),
    (lambda s: s.replace('canInterpolateInputs="false"', 'canInterpolateInputs="true"'),
     "declares canInterpolateInputs"),
    (lambda s: s.replace('maxOutputDerivativeOrder="0"', 'maxOutputDerivativeOrder="1"'),
     "declares maxOutputDerivativeOrder"),
    (lambda s: s.replace('description="actual mass M_A of the vehicle"', 'description=""', 1),
     "variable 'M' has no description"),
    (lambda s: s.replace('<Real start="1.0" unit="kg" />', '<Real start="1.0" />', 1),
     "variable 'M' (Real) has no unit"),
])
def test_the_gates_catch_a_broken_model_description(fmus, tmp_path, edit, expect):
    broken = _broken(fmus["plant"], tmp_path / "broken.fmu", edit)
    problems = audit(broken)
    assert any(expect in p for p in problems), problems


def test_fmutool_reports_a_schema_violation(fmus, tmp_path):
    broken = _broken(fmus["plant"], tmp_path / "broken.fmu",
                     lambda s: s.replace('causality="parameter"', 'causality="sometimes"', 1))
    assert fmutool_problems(broken)
