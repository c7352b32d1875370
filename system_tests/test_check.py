"""`fltrack check` on fltrack's FMUs and on other tools' FMUs: every finding graded error or
warning, the verdict "runs in fltrack's masters", the exit status.

The foreign FMUs are built here by pythonfmu's and pythonfmu3's own builders (in a child
process, as users build them); the broken ones are small zips written here.  Every probe
of an FMU runs in a child process (fltrack.toolchains.compliance.probe_findings), so an
FMU that crashes cannot take this process down: one fixture crashes on purpose.
"""
import subprocess
import sys
import textwrap
import zipfile

import pytest

from fltrack.cli import main
from fltrack.toolchains.compliance import ERROR, WARNING, errors, findings, report, verdict

YES = "runs in fltrack's masters: yes"
NO = "runs in fltrack's masters: no, because "

#: an FMI 2 slave as pythonfmu's README writes them: Real inputs and outputs, no units,
#: no descriptions (pythonfmu writes no dependencies and no InitialUnknowns)
GAIN2 = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Gain2(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.u1, self.u2, self.y1, self.y2 = 2.0, 0.0, 0.0, 0.0, 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        for name in ("u1", "u2"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("y1", "y2"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))
%(init_extra)s
    def do_step(self, current_time, step_size):
        self.y1, self.y2 = self.k * self.u1, self.k * self.u2
        return True
'''

#: the same with pythonfmu3 (FMI 3 needs the independent variable, which it does not add)
GAIN3 = '''
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64


class Gain3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time, self.k, self.u1, self.u2, self.y1, self.y2 = 0.0, 2.0, 0.0, 0.0, 0.0, 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter,
                                       variability=Fmi3Variability.tunable))
        for name in ("u1", "u2"):
            self.register_variable(Float64(name, causality=Fmi3Causality.input))
        for name in ("y1", "y2"):
            self.register_variable(Float64(name, causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        self.y1, self.y2 = self.k * self.u1, self.k * self.u2
        self.time = current_time + step_size
        return True
'''

#: a fixture that segfaults in its second instantiation in a process (the count survives
#: pythonfmu's re-execution of the module in sys)
CRASH_ON_SECOND = '''
        import ctypes
        import sys
        count = sys.__dict__.setdefault("_gain2_instances", [0])
        count[0] += 1
        if count[0] == 2:
            ctypes.string_at(0)  # SIGSEGV
'''


def build_with(tool, script_text, model, folder):
    """folder/<model>.fmu built by `python -m <tool> build -f script` in a child process."""
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / f"{model.lower()}.py"
    script.write_text(script_text)
    r = subprocess.run([sys.executable, "-m", tool, "build", "-f", str(script), "-d", str(folder)],
                       cwd=folder, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return folder / f"{model}.fmu"


@pytest.fixture(scope="module")
def gain2(tmp_path_factory):
    return build_with("pythonfmu", GAIN2 % {"init_extra": ""}, "Gain2",
                      tmp_path_factory.mktemp("pythonfmu"))


@pytest.fixture(scope="module")
def gain3(tmp_path_factory):
    return build_with("pythonfmu3", GAIN3, "Gain3", tmp_path_factory.mktemp("pythonfmu3"))


def fmu_zip(path, xml, files=()):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", textwrap.dedent(xml).strip())
        for name in files:
            zf.writestr(name, b"")
    return path


def run_check(capsys, target):
    code = main(["check", str(target)])
    return code, capsys.readouterr().out


def kinds(found, severity=WARNING):
    return {f.kind for f in found if f.severity == severity}


# ---------------------------------------------------------------------- fltrack's FMUs

def last_verdict(out):
    """The verdict line of an FMU's report ("runs in fltrack's masters: ..."), the last line
    but the platforms line fltrack check ends each report with."""
    lines = [ln for ln in out.rstrip().splitlines() if not ln.startswith("  platforms:")]
    return lines[-1].strip()

def test_fltracks_fmus_have_no_finding_and_run(fmus, fmus3, c_plant_fmu, compiled_fmus,
                                               compiled3, capsys):
    """All of them (FMI 2 CS, FMI 3 ME + CS, the C plant, the compiled FMU of every block
    the registry marks compiled, in FMI 2 and FMI 3): zero errors, zero warnings -- fmpy
    validate and fmutool -check among the gates (fmutool not installed would be a warning)."""
    code, out = run_check(capsys, c_plant_fmu.parent)
    assert code == 0, out
    paths = (sorted(fmus.values()) + sorted(fmus3.values()) + [c_plant_fmu]
             + sorted(compiled_fmus.values()) + sorted(compiled3.values()))
    for path in paths:
        assert f"{path}: 0 errors, 0 warnings\n  {YES}\n" in out, out
    assert "warning:" not in out and "error:" not in out
    # every block in FMI 2 and FMI 3, the C plant, the compiled blocks in FMI 2 and FMI 3
    assert out.count(YES) == len(paths) == 2 * len(fmus) + 1 + 2 * len(compiled_fmus)
    from fltrack.build.compiled import COMPILED_BLOCKS
    assert set(compiled_fmus) == set(COMPILED_BLOCKS) >= {
        "plant", "exosystem", "controller", "pvtol_plant", "pvtol_controller", "unicycle_plant",
        "unicycle_controller", "rigidbody_plant", "rigidbody_controller"}
    assert {"plant", "exosystem", "controller"} <= set(fmus)


def test_the_compiled_set_passes_the_gates_on_its_own(compiled_fmus, capsys):
    """`fltrack check fmus/compiled` (the folder alone, as a toolchain would receive it):
    fmpy validate, fmutool -check, the audit and the probe find nothing."""
    from fltrack.toolchains.compliance import fmpy_findings, fmutool_findings
    folder = next(iter(compiled_fmus.values())).parent
    code, out = run_check(capsys, folder)
    assert code == 0 and out.count(YES) == 2 * len(compiled_fmus), out   # and fmi3/
    for path in compiled_fmus.values():
        assert fmpy_findings(path) == [] and fmutool_findings(path) == [], path


# ---------------------------------------------------------------------- other tools' FMUs
def test_a_pythonfmu_fmu_without_units_or_dependencies_runs_with_warnings(gain2, capsys):
    found = findings(gain2)
    assert errors(found) == [], found
    assert {"no unit", "no description", "no dependencies", "initial unknowns"} <= kinds(found)
    assert {f.subject for f in found if f.kind == "no unit"} == {"k", "u1", "u2", "y1", "y2"}
    assert {f.subject for f in found if f.kind == "no dependencies"} == {"y1", "y2"}
    assert verdict(found) == YES
    code, out = run_check(capsys, gain2)
    assert code == 0
    assert f"{gain2}: 0 errors, {len(found)} warnings" in out
    assert "  warning: audit: 5 Real variables have no unit: k, u1, u2, y1, y2\n" in out
    assert "  warning: masters: 2 outputs declare no dependencies: y1, y2 -- by the FMI rule" in out
    assert last_verdict(out) == YES


def test_a_pythonfmu3_fmu_without_units_or_dependencies_runs_with_warnings(gain3, capsys):
    found = findings(gain3)
    assert errors(found) == [], found
    assert {"no unit", "no dependencies"} <= kinds(found)
    assert {f.subject for f in found if f.kind == "no dependencies"} == {"y1", "y2"}
    assert any("no canGetAndSetFMUState" in f.message for f in found)  # FMI 3 spelling
    assert verdict(found) == YES
    code, out = run_check(capsys, gain3)
    assert code == 0 and "0 errors" in out and last_verdict(out) == YES
    # six variables with no unit, grouped, the first five named
    assert "6 Real variables have no unit: time, k, u1, u2, y1, ... (first 5)" in out


def test_units_named_without_definitions_are_warnings(fmus, tmp_path):
    """fltrack's plant with its UnitDefinitions dropped (as exporters that write unit names
    only do): each such unit is a warning, and the masters still run it."""
    src, dst = fmus["plant"], tmp_path / "plant_no_unit_definitions.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                start, end = text.index("<UnitDefinitions>"), text.index("</UnitDefinitions>")
                data = (text[:start] + text[end + len("</UnitDefinitions>"):]).encode()
            zout.writestr(item, data)
    found = findings(dst)
    assert errors(found) == [], found
    assert kinds(found) == {"undefined unit"}
    assert "M (kg)" in {f.subject for f in found}
    assert verdict(found) == YES
    lines = report(dst, found)
    assert any("variables declare a unit without a UnitDefinitions entry: " in line
               and "first 5" in line for line in lines), lines


def test_an_fmu_that_crashes_when_instantiated_twice_is_an_error(tmp_path, capsys):
    """The probe runs in a child process: the crash is a finding, this process lives on,
    and the probe is repeated without the step that crashed, so the later steps still run
    (here the re-instantiation after freeing, which crashes as well)."""
    fmu = build_with("pythonfmu", GAIN2 % {"init_extra": CRASH_ON_SECOND}, "Gain2", tmp_path)
    found = findings(fmu)
    crashes = [f.message for f in errors(found)]
    assert crashes == ["Co-Simulation: instantiating twice in one process crashed (signal 11)",
                       "Co-Simulation: instantiating again after freeing the first instance "
                       "crashed (signal 11)"], found
    assert all(f.stops_run for f in errors(found))
    assert verdict(found).startswith(NO + "Co-Simulation: instantiating twice in one process "
                                          "crashed (signal 11)")
    code, out = run_check(capsys, fmu)
    assert code == 1
    assert f"{fmu}: 2 errors, " in out
    assert "  error: probe: Co-Simulation: instantiating twice in one process crashed (signal 11)" in out


# ---------------------------------------------------------------------- broken ones
NO_INTERFACE = """
    <?xml version="1.0" encoding="UTF-8"?>
    <fmiModelDescription fmiVersion="2.0" modelName="nothing" guid="{0}" description="a test fixture">
      <ModelVariables>
        <ScalarVariable name="y" valueReference="0" causality="output" description="an output">
          <Real unit="m"/>
        </ScalarVariable>
      </ModelVariables>
      <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
    </fmiModelDescription>
"""

FMI1 = """
    <?xml version="1.0" encoding="UTF-8"?>
    <fmiModelDescription fmiVersion="1.0" modelName="old" modelIdentifier="old" guid="{1}"
        numberOfContinuousStates="0" numberOfEventIndicators="0">
      <ModelVariables>
        <ScalarVariable name="y" valueReference="0" causality="output" description="an output">
          <Real/>
        </ScalarVariable>
      </ModelVariables>
    </fmiModelDescription>
"""


@pytest.mark.parametrize("xml, files, because", [
    (NO_INTERFACE, (), "no Co-Simulation and no Model Exchange interface"),
    (FMI1, ("binaries/linux64/old.so",), "FMI 1.0: fltrack's masters run FMI 2.0 and 3.0 FMUs only"),
])
def test_an_fmu_the_masters_cannot_run_is_an_error(tmp_path, capsys, xml, files, because):
    fmu = fmu_zip(tmp_path / "broken.fmu", xml, files)
    found = findings(fmu)
    stops = [f for f in found if f.stops_run]
    assert [f.source for f in stops] == ["masters"] and because in stops[0].message
    assert stops[0].severity == ERROR
    assert verdict(found).startswith(NO + because)
    code, out = run_check(capsys, fmu)
    assert code == 1
    assert f"  error: masters: {because}" in out
    assert last_verdict(out).startswith(NO + because)


def test_an_fmu_without_a_binary_for_this_platform_is_an_error(gain2, tmp_path):
    dst = tmp_path / "windows_only.fmu"
    with zipfile.ZipFile(gain2) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/linux64/"):
                zout.writestr(item, zin.read(item.filename))
    found = findings(dst)
    assert verdict(found) == (NO + "no binary for this platform: binaries/linux64/Gain2.so is not "
                              "in the FMU (binaries for: win64)")


def test_a_mixed_folder_exits_1(gain2, tmp_path, capsys):
    folder = tmp_path / "mixed"
    folder.mkdir()
    (folder / "good.fmu").write_bytes(gain2.read_bytes())
    fmu_zip(folder / "bad.fmu", NO_INTERFACE)
    code, out = run_check(capsys, folder)
    assert code == 1
    assert f"{folder / 'good.fmu'}: 0 errors" in out and f"{folder / 'bad.fmu'}: " in out
    assert out.count(YES) == 1 and out.count(NO) == 1
    assert out.rstrip().endswith("2 FMUs, 1 with errors")


# ---------------------------------------------------------------------- FMI 2 Model Exchange
def ticker_fmu(folder, edit=lambda s: s):
    """The hand-written FMI 2 ME-only fixture system_tests/fixtures/ticker, compiled by gcc,
    its modelDescription through edit(text)."""
    from pathlib import Path
    from fltrack.build.c_plant import compile_shared_library
    src = Path(__file__).parent / "fixtures" / "ticker"
    folder.mkdir(parents=True, exist_ok=True)
    so = compile_shared_library(folder / "ticker.so", src=src)
    path = folder / "ticker.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", edit((src / "modelDescription.xml").read_text()))
        zf.writestr("binaries/linux64/ticker.so", so.read_bytes())
    return path


def test_a_model_exchange_only_fmi2_fmu_is_probed_and_runs(tmp_path):
    found = findings(ticker_fmu(tmp_path / "ok"))
    assert errors(found) == [], found
    assert {"no unit", "no description"} <= kinds(found)
    assert any(f.message.startswith("Model Exchange: no canGetAndSetFMUstate") for f in found)
    assert verdict(found) == YES
    # a capability it declares but does not have is found on the live ME instance
    liar = ticker_fmu(tmp_path / "liar", lambda s: s.replace('canGetAndSetFMUstate="false"',
                                                             'canGetAndSetFMUstate="true"'))
    bad = errors(findings(liar))
    assert [f.source for f in bad] == ["probe"], bad
    assert bad[0].message.startswith("Model Exchange: declares canGetAndSetFMUstate (serialize: "
                                     "False) but it failed: ")
    assert "no FMU state" in bad[0].message  # what the FMU logged
    assert not bad[0].stops_run  # fixed steps still run
