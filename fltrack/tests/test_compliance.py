"""Compliance gates on every FMU, and proof that the gates fail when they should."""
import re
import zipfile
from pathlib import Path

import pytest

from fltrack.blocks import FMU_DIR, NAMES, ROOT
from fltrack.blocks import not_found
from fltrack.cli import main
from fltrack.toolchains.compliance import (ERROR, WARNING, Finding, grade_fmpy, audit, errors,
                                           fmutool_problems, master_findings, report, verdict)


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


# ---------------------------------------------------------------------- the grading (unit)
@pytest.mark.parametrize("message, severity, kind, subject", [
    ('The unit "kg" of variable "M" (line 12) is not defined.', WARNING, "undefined unit", "M (kg)"),
    ('The display unit "g" of variable "M" (line 12) is not defined.', WARNING,
     "undefined display unit", "M (g)"),
    ('"__assign__x__" (line 40) is not a legal variable name for naming convention "structured". '
     'extraneous input', WARNING, "illegal name", "__assign__x__"),
    ("ModelStructure/InitialUnknowns does not contain the expected set of variables. Expected "
     "{R[1,1], y} but was {}.", WARNING, "initial unknowns", ""),
    ('ModelStructure/Outputs must have exactly one entry for each variable with causality="output".',
     ERROR, "", ""),
    ('Variable "u" (line 9) has no start value.', ERROR, "", ""),
    ('The combination causality="parameter" and variability="continuous" in variable "k" (line 5) '
     'is not allowed.', ERROR, "", ""),
    ("Exactly one independent variable must be defined.", ERROR, "", ""),
    ("Failed to validate modelDescription.xml:\n- Element 'Foo': This element is not expected.",
     ERROR, "", ""),
])
def test_fmpy_messages_are_graded(message, severity, kind, subject):
    f = grade_fmpy(message)
    assert (f.severity, f.source, f.kind, f.subject, f.stops_run) == \
        (severity, "fmpy validate", kind, subject, False)


def test_fmpys_initial_unknowns_message_names_what_differs():
    f = grade_fmpy("ModelStructure/InitialUnknowns does not contain the expected set of "
                    "variables. Expected {R[1,1], R[1,2], a, b, c, d, e} but was {R[1,2], z}.")
    assert f.message.startswith("ModelStructure/InitialUnknowns is not the expected set: misses 6: "
                                "R[1,1], a, b, c, d, ...; lists as well 1: z (FMI 2.0.4")


def _md(tmp_path, xml, files=("binaries/linux64/m.so", "binaries/x86_64-linux/m.so")):
    """(fmpy's model description, the archive names) of a zip holding xml (and empty files)."""
    import textwrap
    from fmpy import read_model_description
    path = tmp_path / "m.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", textwrap.dedent(xml).strip())
        for name in files:
            zf.writestr(name, b"")
    return read_model_description(str(path), validate=False), set(files) | {"modelDescription.xml"}


ME2 = """
    <?xml version="1.0" encoding="UTF-8"?>
    <fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
      <ModelExchange modelIdentifier="m" canBeInstantiatedOnlyOncePerProcess="true"/>
      <ModelVariables>
        <ScalarVariable name="u" valueReference="0" causality="input"><Real start="0"/></ScalarVariable>
        <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
        <ScalarVariable name="n" valueReference="2" causality="output" variability="discrete"><Integer/></ScalarVariable>
        <ScalarVariable name="z" valueReference="3" causality="output"><Real/></ScalarVariable>
      </ModelVariables>
      <ModelStructure><Outputs>
        <Unknown index="2"/><Unknown index="3" dependencies=""/><Unknown index="4" dependencies="1"/>
      </Outputs></ModelStructure>
    </fmiModelDescription>
"""

CS3 = """
    <?xml version="1.0" encoding="UTF-8"?>
    <fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{g}">
      <CoSimulation modelIdentifier="m" canGetAndSetFMUState="true"
                    canHandleVariableCommunicationStepSize="true"/>
      <ModelVariables>
        <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
        <Float32 name="u" valueReference="1" causality="input" start="0"/>
        <Float64 name="y" valueReference="2" causality="output"><Dimension start="3"/></Float64>
        <Float64 name="w" valueReference="3" causality="output"/>
      </ModelVariables>
      <ModelStructure>
        <Output valueReference="2" dependencies="1"/><Output valueReference="3" dependencies="1"/>
      </ModelStructure>
    </fmiModelDescription>
"""


def test_master_rules_an_fmi2_model_exchange_fmu_runs_with_warnings(tmp_path):
    found = master_findings(*_md(tmp_path, ME2))
    assert errors(found) == [] and verdict(found) == "runs in fltrack's masters: yes"
    assert [(f.kind, f.subject) for f in found if f.kind] == [("no dependencies", "y"),
                                                              ("not real", "n (Integer)")]
    text = " | ".join(f.message for f in found)
    assert "Model Exchange: declares canBeInstantiatedOnlyOncePerProcess: a formation" in text
    assert "Model Exchange: no canGetAndSetFMUstate: the adaptive" in text
    assert "canHandleVariableCommunicationStepSize" not in text  # ME: fltrack's integrator steps


def test_master_rules_an_fmi3_array_float32_and_a_missing_binary(tmp_path):
    md, names = _md(tmp_path, CS3, files=("binaries/x86_64-windows/m.dll",))
    found = master_findings(md, names)
    assert [(f.kind, f.subject) for f in found if f.kind] == [("not real", "u (Float32)"),
                                                              ("array", "y")]
    assert not any("canGetAndSetFMUState" in f.message for f in found)
    assert verdict(found) == ("runs in fltrack's masters: no, because no binary for this platform: "
                              "binaries/x86_64-linux/m.so is not in the FMU (binaries for: "
                              "x86_64-windows)")
    assert verdict(master_findings(md)) == "runs in fltrack's masters: yes"  # not asked


@pytest.mark.parametrize("xml, because", [
    ('<fmiModelDescription fmiVersion="1.0" modelName="m" modelIdentifier="m" guid="{g}" '
     'numberOfContinuousStates="0" numberOfEventIndicators="0"><ModelVariables/>'
     '</fmiModelDescription>', "FMI 1.0: fltrack's masters run FMI 2.0 and 3.0 FMUs only"),
    ('<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}"><ModelVariables/>'
     '<ModelStructure/></fmiModelDescription>',
     "no Co-Simulation and no Model Exchange interface: fltrack's masters need one of them"),
    ('<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{g}">'
     '<ScheduledExecution modelIdentifier="m"/><ModelVariables><Float64 name="time" '
     'valueReference="0" causality="independent" variability="continuous"/></ModelVariables>'
     '<ModelStructure/></fmiModelDescription>',
     "no Co-Simulation and no Model Exchange interface (only Scheduled Execution, which they do "
     "not run): fltrack's masters need one of them"),
])
def test_master_rules_what_stops_a_run(tmp_path, xml, because):
    found = master_findings(*_md(tmp_path, xml))
    assert [(f.severity, f.source, f.message, f.stops_run) for f in found] == \
        [(ERROR, "masters", because, True)]
    assert verdict(found) == "runs in fltrack's masters: no, because " + because


def test_master_rules_clocks_stop_a_run(tmp_path):
    """An FMI 3 Co-Simulation FMU with a Clock: the masters activate no clocks (the same
    refusal as model_info.unsupported), named in the error."""
    xml = ('<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{g}">'
           '<CoSimulation modelIdentifier="m"/><ModelVariables><Float64 name="time" '
           'valueReference="0" causality="independent" variability="continuous"/>'
           '<Clock name="tick" valueReference="1" causality="input" '
           'intervalVariability="constant" intervalDecimal="0.1"/></ModelVariables>'
           '<ModelStructure/></fmiModelDescription>')
    found = master_findings(*_md(tmp_path, xml))
    errors = [(f.message, f.stops_run) for f in found if f.severity == ERROR]
    assert errors == [("Clock variable(s) tick: fltrack's masters cannot tick clocks", True)]


def test_the_report_groups_findings_of_one_kind():
    found = ([Finding(WARNING, "audit", f"variable 'v{i}' (Real) has no unit", "no unit", f"v{i}")
              for i in range(7)]
             + [Finding(WARNING, "audit", "variable 'w' has no description", "no description", "w"),
                Finding(ERROR, "probe", "Co-Simulation: instantiating failed: boom", stops_run=True),
                Finding(ERROR, "fmutool", "Variable 'k': a start value is required")])
    assert report("x.fmu", found) == [
        "x.fmu: 2 errors, 8 warnings",
        "  error: probe: Co-Simulation: instantiating failed: boom",
        "  error: fmutool: Variable 'k': a start value is required",
        "  warning: audit: 7 Real variables have no unit: v0, v1, v2, v3, v4, ... (first 5)",
        "  warning: audit: variable 'w' has no description",
        "  runs in fltrack's masters: no, because Co-Simulation: instantiating failed: boom",
    ]
    assert report("y.fmu", found[:1]) == ["y.fmu: 0 errors, 1 warning",
                                          "  warning: audit: variable 'v0' (Real) has no unit",
                                          "  runs in fltrack's masters: yes"]


# ---------------------------------------------------------------------- the CLI's messages (unit)
@pytest.mark.parametrize("path, hint", [
    (FMU_DIR / "plant.fmu", True), (FMU_DIR / "fmi3" / "controller.fmu", True),
    (FMU_DIR / "c_plant.fmu", True), (FMU_DIR, True),
    (FMU_DIR / "acme_plant.fmu", False), (FMU_DIR / "fmi3" / "c_plant.fmu", False),
    (Path("/elsewhere/plant.fmu"), False),
])
def test_the_build_hint_only_for_what_fltrack_builds(path, hint):
    message = not_found(path, "component source")
    assert ("run 'fltrack build' first" in message) == hint
    assert message.startswith(f"{path} not found" if hint else f"component source {path} not found")


def test_pack_names_a_missing_component_source(tmp_path, capsys):
    ssd = (ROOT / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    ssd = ssd.replace('source="../../fmus/plant.fmu"', 'source="vendor/acme_plant.fmu"')
    (tmp_path / "sys").mkdir()
    (tmp_path / "sys" / "SystemStructure.ssd").write_text(
        ssd.replace("../../fmus/", str(FMU_DIR) + "/"))
    (tmp_path / "mine.toml").write_text('system = "sys/SystemStructure.ssd"\n[experiment]\n'
                                        'start = 0.0\nstop = 1.0\nstep = 0.01\n')
    assert main(["pack", str(tmp_path / "mine.toml"), "--out", str(tmp_path / "x.ssp")]) == 2
    err = capsys.readouterr().err
    assert "component 'plant': component source " in err
    assert f"{tmp_path / 'sys' / 'vendor' / 'acme_plant.fmu'} not found" in err
    assert "fltrack build" not in err


def test_check_and_validate_name_what_is_missing(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    for command in ("check", "validate"):
        assert main([command, str(tmp_path / "empty")]) == 1
        assert main([command, str(tmp_path / "none.fmu")]) == 1
    err = capsys.readouterr().err
    assert f"check: no .fmu files in {tmp_path / 'empty'}\n" in err
    assert f"validate: {tmp_path / 'none.fmu'} not found\n" in err
    assert "fltrack build" not in err


def test_a_program_installed_without_the_execute_bit_is_made_executable(tmp_path):
    """ecospy's wheel installs its ecos program with mode 0644; ecos_cli adds r -> x."""
    import os
    from fltrack.toolchains.ecos_cli import ensure_executable
    exe = tmp_path / "ecos"
    exe.write_text("#!/bin/sh\nexit 0\n")
    os.chmod(exe, 0o644)
    said = []
    ensure_executable(exe, said.append)
    assert exe.stat().st_mode & 0o777 == 0o755 and "made" in said[0]
    ensure_executable(exe, said.append)          # already executable: nothing to say
    assert len(said) == 1
