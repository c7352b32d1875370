"""FMUs of fltrack's blocks exported by other tools (exporters.py), built at test time.

For each: it builds; fmpy's validation finds exactly what it is known to find; the
modelDescription is what that tool writes; it has exactly fltrack's variables (names,
causalities, types, start values); and one derivative evaluation (CasADi ME) or a few steps
(pythonfmu / pythonfmu3 CS) agree with fltrack's core.  Plus the defects of the stock
pythonfmu/pythonfmu3 binaries these FMUs carry (fltrack's own FMUs compensate them).

The pythonfmu and pythonfmu3 FMUs are only ever loaded in subprocesses: their binaries
touch freed memory at process exit (test_exit_time_use_after_free), which has aborted test
processes with many FMU libraries loaded (docs/architecture.md).  The CasADi FMU is plain C
and is loaded here.

A missing exporter package skips its tests, unless FLTRACK_REQUIRE_ALL is set (then fails).
"""
import ast
import ctypes
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("fltrack_foreign_exporters", HERE / "exporters.py")
exporters = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = exporters
_spec.loader.exec_module(exporters)

CASADI = exporters.CASADI_PLANT_ID
PFMU = exporters.PYTHONFMU_PLANT_ID
PFMU3 = exporters.PYTHONFMU3_CONTROLLER_ID
ALL = [CASADI, PFMU, PFMU3]
BLOCK = {CASADI: "plant", PFMU: "plant", PFMU3: "controller"}
REQUIRE_ALL = bool(os.environ.get("FLTRACK_REQUIRE_ALL"))
FMI3_TYPES = {"Float64": "Real", "Boolean": "Boolean", "Int32": "Integer"}


# ------------------------------------------------------------------------------ building

@pytest.fixture(scope="session")
def build(tmp_path_factory):
    """build(fmu_id, **kw) -> path: each FMU built once per session (by its own tool)."""
    cache = {}

    def get(fmu_id, **kw):
        key = (fmu_id, tuple(sorted(kw.items())))
        if key not in cache:
            t0 = time.perf_counter()
            try:
                path = exporters.BUILDERS[fmu_id](tmp_path_factory.mktemp(fmu_id), **kw)
                cache[key] = (path, time.perf_counter() - t0)
            except exporters.ExporterMissing as exc:
                cache[key] = (exc, 0.0)
        result, _ = cache[key]
        if isinstance(result, exporters.ExporterMissing):
            if REQUIRE_ALL:
                pytest.fail(f"{fmu_id}: {result} (FLTRACK_REQUIRE_ALL is set)")
            pytest.skip(f"{fmu_id}: {result}")
        return result

    get.seconds = lambda fmu_id, **kw: cache[(fmu_id, tuple(sorted(kw.items())))][1]
    return get


def _xml(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def _md(fmu):
    from fmpy import read_model_description
    return read_model_description(str(fmu), validate=False)


@pytest.mark.parametrize("fmu_id", ALL)
def test_builds(build, fmu_id, record_property):
    fmu = build(fmu_id)
    assert fmu.name == f"{fmu_id}.fmu" and fmu.is_file()
    record_property("build_seconds", round(build.seconds(fmu_id), 3))
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        assert z.testzip() is None
    assert "modelDescription.xml" in names
    if fmu_id == CASADI:
        assert f"binaries/x86_64-linux/{CASADI}.so" in names
        assert {f"sources/{CASADI}.c", f"sources/{CASADI}_wrap.c", f"sources/{CASADI}.h",
                "sources/buildDescription.xml"} <= names
        assert not any(n.startswith("resources/") for n in names)
    elif fmu_id == PFMU:
        assert {f"binaries/linux64/{PFMU}.so", f"binaries/win64/{PFMU}.dll",
                f"resources/{PFMU}.py", "resources/slavemodule.txt",
                "resources/pythonfmu/fmi2slave.py"} <= names
    else:
        assert {f"binaries/x86_64-linux/{PFMU3}.so", f"binaries/x86_64-windows/{PFMU3}.dll",
                f"resources/{PFMU3}.py", "resources/slavemodule.txt",
                "resources/pythonfmu3/fmi3slave.py"} <= names


@pytest.mark.parametrize("fmu_id, package, module", [
    (PFMU, "foreign_plant_core", "fltrack.plant.core"),
    (PFMU3, "foreign_controller_core", "fltrack.controller.core")])
def test_bundled_core_is_fltracks_own(build, fmu_id, package, module):
    """The FMU carries byte-identical copies of the core and of every fltrack module it
    imports (nothing else of fltrack), under a package name no fltrack FMU uses."""
    fmu = build(fmu_id)
    expected = {}
    for name, src in exporters.core_closure(module).items():
        parts = name.split(".")[1:]
        if not parts:
            continue
        rel = "/".join(parts) + ("/__init__.py" if src.name == "__init__.py" else ".py")
        expected[f"resources/{package}/{rel}"] = src.read_bytes()
    with zipfile.ZipFile(fmu) as z:
        bundled = {n for n in z.namelist() if n.startswith(f"resources/{package}/")}
        assert bundled == set(expected) | {f"resources/{package}/__init__.py"}
        for name, data in expected.items():
            assert z.read(name) == data, name
        assert z.read("resources/slavemodule.txt").decode().strip() == fmu_id


# ------------------------------------------------------------------------------ the interface

@pytest.mark.parametrize("fmu_id", ALL)
def test_same_interface_as_fltrack(build, fmu_id):
    """Same parameter/input/output names, causalities, types and start values as fltrack's
    table; anything else the tool adds is local or the independent variable."""
    iface = exporters._interface(BLOCK[fmu_id])
    md = _md(build(fmu_id))
    got = {}
    extra = {}
    for v in md.modelVariables:
        typ = FMI3_TYPES.get(v.type, v.type)
        if v.causality in ("parameter", "input", "output"):
            got[v.name] = (v.causality, typ, v.start)
        else:
            extra[v.name] = v.causality
    want = {v.name: (v.causality, v.type) for v in iface.variables}
    assert {n: g[:2] for n, g in got.items()} == want
    for v in iface.variables:
        start = got[v.name][2]
        if v.start is None:
            assert start is None, v.name
        elif v.type == "Boolean":
            # CasADi writes a Boolean start as 0/1
            assert str(start).lower() in ({"true", "1"} if v.start else {"false", "0"}), v.name
        else:
            assert float(start) == v.start, v.name
    if fmu_id == CASADI:
        states = [exporters.STATE_PREFIX + n for n in exporters.plant_state_names()]
        assert extra.pop("time") == "independent"
        assert all(extra.pop(s) == "local" for s in states)
        assert all(extra.pop(f"der({s})") == "local" for s in states)
        # CasADi's helpers for each equation (see test_fmpy_validation)
        assert set(extra) == ({f"__assign__der({s})__" for s in states}
                              | {f"__assign__{n}__" for n in iface.outputs})
        assert set(extra.values()) == {"local"}
    elif fmu_id == PFMU:
        assert extra == {}
    else:
        assert extra == {"time": "independent"}     # added by the slave (FMI 3 needs one)


# ------------------------------------------------------------------------------ fmpy validation

def _validate(fmu):
    from fmpy.validation import validate_fmu
    return validate_fmu(str(fmu))


def test_fmpy_validation_casadi(build):
    """CasADi names the helper variable of each equation '__assign__<lhs>__', which is not
    a legal name under the 'structured' convention it declares: 18 derivatives + 26 outputs
    (two of them, '__assign__orthonormality_error__' and '__assign__thrust_applied__', happen
    to be legal: no brackets)."""
    problems = _validate(build(CASADI))
    assert len(problems) == 18 + 24, problems
    assert all("is not a legal variable name for naming convention \"structured\"" in p
               and p.startswith('"__assign__') for p in problems)


def test_fmpy_validation_casadi_with_units(build):
    """With fltrack's unit names written as unit attributes (units=True), every one is an
    undefined unit (CasADi writes no UnitDefinitions) -- and then fmpy's default
    read_model_description (validate=True, e.g. in simulate_fmu) refuses the FMU."""
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError
    fmu = build(CASADI, units=True)
    problems = _validate(fmu)
    undefined = [p for p in problems if p.startswith("The unit ") and "is not defined" in p]
    names = [p for p in problems if "is not a legal variable name" in p]
    n_units = 32 + 10 + 26 + 18    # Real parameters (not the Boolean limits), inputs, outputs, states
    assert len(undefined) == n_units and len(names) == 42 and len(problems) == n_units + 42
    with pytest.raises(ValidationError, match="is not defined"):
        read_model_description(str(fmu))
    assert not any(e.tag == "UnitDefinitions" for e in _xml(fmu))


def test_fmpy_validation_pythonfmu(build):
    """pythonfmu writes no ModelStructure/InitialUnknowns (FMI 2 requires them for outputs
    with initial=calculated): fmpy's one finding."""
    problems = _validate(build(PFMU))
    assert len(problems) == 1, problems
    assert problems[0].startswith("ModelStructure/InitialUnknowns does not contain the "
                                  "expected set of variables")
    assert problems[0].endswith("but was {}.")


def test_fmpy_validation_pythonfmu3(build):
    """Valid -- because the slave registers a 'time' independent variable (pythonfmu3 adds
    none; without it fmpy reports 'Exactly one independent variable must be defined.')."""
    assert _validate(build(PFMU3)) == []


# ------------------------------------------------------------------------------ what each tool writes

def test_model_description_casadi(build):
    root = _xml(build(CASADI))
    assert root.get("fmiVersion") == "3.0" and root.get("generationTool") == "CasADi"
    assert root.get("variableNamingConvention") == "structured"
    kinds = [e.tag for e in root if e.tag in ("ModelExchange", "CoSimulation",
                                              "ScheduledExecution")]
    assert kinds == ["ModelExchange"]                       # ME only
    me = root.find("ModelExchange")
    assert dict(me.attrib) == {"modelIdentifier": CASADI, "providesAdjointDerivatives": "true",
                               "providesDirectionalDerivatives": "true"}
    # so: canGetAndSetFMUState, canSerializeFMUState, needsExecutionTool,
    # needsCompletedIntegratorStep all default to false
    assert root.find("UnitDefinitions") is None and root.find("LogCategories") is None
    assert not [v for v in root.find("ModelVariables") if "unit" in v.attrib]  # units=False
    by_vr = {v.get("valueReference"): v for v in root.find("ModelVariables")}
    assert by_vr["4294967295"].get("name") == "time"     # CasADi's vr for time: (uint32)-1
    params = [v for v in root.find("ModelVariables") if v.get("causality") == "parameter"]
    assert {v.get("variability") for v in params} == {"tunable"}   # 'fixed' = compiled in
    ms = root.find("ModelStructure")
    outputs = ms.findall("Output")
    ders = ms.findall("ContinuousStateDerivative")
    assert len(outputs) == len(exporters._interface("plant").outputs) == 26 and len(ders) == 18
    # CasADi writes exact dependencies: the plant's outputs depend on states only, never on
    # an input, but for the applied commands, which depend on their own command only (the
    # direct feedthrough fltrack's table declares)
    iface = exporters._interface("plant")
    inputs = {v.get("valueReference") for v in root.find("ModelVariables")
              if v.get("causality") == "input"}
    vr_of = {v.get("name"): v.get("valueReference") for v in root.find("ModelVariables")}
    states = {v.get("derivative") for v in root.find("ModelVariables") if v.get("derivative")}
    for o in outputs:
        deps = set(o.get("dependencies").split())
        name = by_vr[o.get("valueReference")].get("name")
        feed = iface.var(name).feedthrough
        if feed:
            assert deps == {vr_of[n] for n in feed}, name
        else:
            assert deps and deps <= states, name
    assert all(set(d.get("dependencies", "").split()) <= states | inputs for d in ders)
    # states start at 0 (exact): the deviations from the initial-value parameters
    for s in states:
        assert by_vr[s].get("initial") == "exact" and float(by_vr[s].get("start")) == 0.0


def test_model_description_pythonfmu(build):
    root = _xml(build(PFMU))
    assert root.get("fmiVersion") == "2.0" and root.get("generationTool") == "PythonFMU 0.7.0"
    assert root.find("ModelExchange") is None                 # CS only
    cs = root.find("CoSimulation")
    assert dict(cs.attrib) == {
        "modelIdentifier": PFMU, "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false", "canNotUseMemoryManagementFunctions": "true"}
    assert root.find("UnitDefinitions") is None               # pythonfmu's Real has no unit
    assert not [r for r in root.iter("Real") if "unit" in r.attrib]
    ms = root.find("ModelStructure")
    unknowns = ms.find("Outputs").findall("Unknown")
    assert len(unknowns) == len(exporters._interface("plant").outputs)
    assert all("dependencies" not in u.attrib for u in unknowns)   # = depends on everything
    assert ms.find("InitialUnknowns") is None and ms.find("Derivatives") is None
    params = [v for v in root.find("ModelVariables") if v.get("causality") == "parameter"]
    assert {v.get("variability") for v in params} == {"fixed"}


def test_model_description_pythonfmu3(build):
    root = _xml(build(PFMU3))
    assert root.get("fmiVersion") == "3.0" and root.get("generationTool") == "PythonFMU3 0.3.4"
    assert root.find("ModelExchange") is None                 # CS only
    cs = root.find("CoSimulation")
    assert dict(cs.attrib) == {
        "modelIdentifier": PFMU3, "needsExecutionTool": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "false",
        "canSerializeFMUState": "false", "canHandleVariableCommunicationStepSize": "true"}
    # pythonfmu3 can write units: the slave registers fltrack's (contract.UNITS exponents)
    from fltrack.contract import UNITS
    units = {u.get("name"): {k: int(x) for k, x in u.find("BaseUnit").attrib.items()}
             for u in root.find("UnitDefinitions")}
    assert units == {n: UNITS[n] for n in units}
    iface = exporters._interface("controller")
    assert set(units) == {v.unit for v in iface.variables if v.unit} | {"s"}
    ms = root.find("ModelStructure")
    outputs = ms.findall("Output")
    assert len(outputs) == 11 and all("dependencies" not in o.attrib for o in outputs)
    initial = ms.findall("InitialUnknown")
    assert len(initial) == 11 and all("dependencies" not in o.attrib for o in initial)


@pytest.mark.parametrize("fmu_id", ALL)
def test_deterministic_but_for_the_tools_stamps(build, tmp_path, fmu_id):
    """A second build has the same files with the same contents, except that each tool
    stamps modelDescription.xml with the time and a fresh token (CasADi: random
    instantiationToken; pythonfmu/pythonfmu3: uuid1 guid/instantiationToken)."""
    first = build(fmu_id)
    second = exporters.BUILDERS[fmu_id](tmp_path)
    stamps = ("generationDateAndTime", "guid", "instantiationToken")
    with zipfile.ZipFile(first) as a, zipfile.ZipFile(second) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            if name != "modelDescription.xml":
                assert a.read(name) == b.read(name), name
        ra, rb = ET.fromstring(a.read("modelDescription.xml")), \
            ET.fromstring(b.read("modelDescription.xml"))
        differ = [k for k in stamps if ra.get(k) != rb.get(k)]
        for k in stamps:
            ra.attrib.pop(k, None), rb.attrib.pop(k, None)
        assert ET.tostring(ra) == ET.tostring(rb)
        assert "instantiationToken" in differ or "guid" in differ


# ------------------------------------------------------------------------------ CasADi ME vs the core

def _plant_params(seed):
    from fltrack.geometry import exp_so3
    from fltrack.plant.interface import INTERFACE
    rng = np.random.default_rng(seed)
    p = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    p.update({"M": 1.3, "I[1,1]": 0.9, "I[2,2]": 1.1, "I[3,3]": 1.7, "I[1,2]": 0.05,
              "I[1,3]": -0.02, "I[2,3]": 0.03, "g": 9.81})
    R0 = exp_so3(tuple(rng.normal(size=3)))
    for i in range(3):
        for j in range(3):
            p[f"R0[{i + 1},{j + 1}]"] = R0[3 * i + j]
    for k, name in enumerate(("o0_world", "V0_body", "Omega0_body")):
        for c in range(3):
            p[f"{name}[{c + 1}]"] = float(rng.normal())
    return p


def test_casadi_derivatives_and_outputs_agree_with_the_core(build, record_property):
    """fmi3GetContinuousStateDerivatives and the outputs of CasADi's ME plant against
    PlantCore.derivatives / .outputs at the same state, inputs and (non-default) parameters,
    at the initial state and at three perturbed states."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Model
    from fltrack.plant.core import PlantCore
    from fltrack.plant.interface import INTERFACE
    fmu = build(CASADI)
    md = _md(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu))
    worst_der = worst_out = 0.0
    try:
        for seed in (1, 2):
            params = _plant_params(seed)
            rng = np.random.default_rng(100 + seed)
            m = FMU3Model(guid=md.guid, unzipDirectory=unzipped,
                          modelIdentifier=md.modelExchange.modelIdentifier,
                          instanceName=f"casadi{seed}")
            m.instantiate(loggingOn=True)
            m.setFloat64([vr[n] for n in params], list(params.values()))
            m.enterInitializationMode(startTime=0.0)
            m.exitInitializationMode()
            update = m.updateDiscreteStates()
            assert update[0] is False and update[1] is False          # no events, no stop
            m.enterContinuousTimeMode()
            nx = m.getNumberOfContinuousStates()
            assert nx == 18 and m.getNumberOfEventIndicators() == 0
            xs = (ctypes.c_double * nx)()
            m.getContinuousStates(xs, nx)
            assert list(xs) == [0.0] * nx                              # deviations start at 0
            # the core at x = x0 + dx, x0 from the parameters as given (the FMU does not
            # re-project R0 as PlantCore does; the same doubles are added in both)
            core = PlantCore(params)
            x0 = [params[n] for n in exporters._plant_initial_parameters()]
            for k in range(4):
                dx = [0.0] * nx if k == 0 else list(rng.normal(scale=0.2, size=nx))
                u = list(rng.normal(size=len(INTERFACE.inputs)))
                u[0] += 12.0
                t = 0.1 * k
                m.setTime(t)
                m.setContinuousStates((ctypes.c_double * nx)(*dx), nx)
                m.setFloat64([vr[n] for n in INTERFACE.inputs], u)
                der = (ctypes.c_double * nx)()
                m.getContinuousStateDerivatives(der, nx)
                y = m.getFloat64([vr[n] for n in INTERFACE.outputs])
                x = [a + b for a, b in zip(x0, dx)]
                ref_der = np.array(core.derivatives(t, x, u))
                ref_y = np.array(core.outputs(t, x, u))
                worst_der = max(worst_der, float(np.max(np.abs(np.array(der) - ref_der))
                                                 / np.max(np.abs(ref_der))))
                worst_out = max(worst_out, float(np.max(np.abs(np.array(y) - ref_y)
                                                        / (1.0 + np.abs(ref_y)))))
            m.terminate()
            m.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    record_property("max_rel_derivative_error", worst_der)
    record_property("max_rel_output_error", worst_out)
    assert worst_der <= 1e-12 and worst_out <= 1e-12, (worst_der, worst_out)


# ------------------------------------------------------------------------------ pythonfmu(3) CS vs the core

_COMMON = r'''
import json, sys
import numpy as np
from fmpy import extract, read_model_description
path, seed = sys.argv[1], int(sys.argv[2])
md = read_model_description(path, validate=False)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(path)
'''

_PLANT_PROBE = _COMMON + r'''
from fmpy.fmi2 import FMU2Slave
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE
params = json.loads(sys.argv[3])
rng = np.random.default_rng(seed)
worst, n = 0.0, 0
for k in range(2):                      # two instances, one after the other
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"p{k}")
    s.instantiate(loggingOn=True)
    s.setReal([vr[n] for n in params if n != "limits"],
              [v for n, v in params.items() if n != "limits"])
    s.setBoolean([vr["limits"]], [params["limits"]])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode(); s.exitInitializationMode()
    core = PlantCore(params)
    x, t = core.initial_state(), 0.0
    u = [1.0] + [0.0] * 9
    y = s.getReal([vr[n] for n in INTERFACE.outputs])
    worst = max(worst, max(abs(a - b) for a, b in zip(y, core.outputs(t, x, u))))
    for h in (0.01, 0.01, 0.035, 0.002, 0.05):
        u = list(rng.normal(size=10)); u[0] += 12.0
        s.setReal([vr[n] for n in INTERFACE.inputs], u)
        s.doStep(t, h)
        x = core.step(t, h, x, u); t += h
        y = s.getReal([vr[n] for n in INTERFACE.outputs])
        worst = max(worst, max(abs(a - b) for a, b in zip(y, core.outputs(t, x, u))))
        n += 1
    s.terminate(); s.freeInstance()
print(json.dumps({"worst": worst, "steps": n}))
'''

_CONTROLLER_PROBE = _COMMON + r'''
from fmpy.fmi3 import FMU3Slave
from fltrack.controller.core import ControllerCore
from fltrack.controller.interface import INTERFACE
from fltrack.geometry import exp_so3
params = json.loads(sys.argv[3])
rng = np.random.default_rng(seed)
real = [n for n in params if INTERFACE.var(n).type == "Real"]
boolean = [n for n in params if INTERFACE.var(n).type == "Boolean"]
worst, n = 0.0, 0
for k in range(2):                      # two instances, one after the other
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"c{k}")
    s.instantiate(loggingOn=True)
    s.setFloat64([vr[n] for n in real], [params[n] for n in real])
    s.setBoolean([vr[n] for n in boolean], [params[n] for n in boolean])
    s.enterInitializationMode(startTime=0.0); s.exitInitializationMode()
    core = ControllerCore(params)
    x, t = core.initial_state(), 0.0
    for h in (0.01, 0.01, 0.035, 0.002, 0.05):
        u = list(0.3 * rng.normal(size=len(INTERFACE.inputs)))
        u[3:12] = exp_so3(tuple(0.3 * rng.normal(size=3)))
        s.setFloat64([vr[n] for n in INTERFACE.inputs], u)
        # torque depends directly on the inputs: read before the step, then after it
        y = s.getFloat64([vr[n] for n in INTERFACE.outputs])
        worst = max(worst, max(abs(a - b) for a, b in zip(y, core.outputs(t, x, u))))
        s.doStep(t, h)
        x = core.step(t, h, x, u); t += h
        y = s.getFloat64([vr[n] for n in INTERFACE.outputs])
        worst = max(worst, max(abs(a - b) for a, b in zip(y, core.outputs(t, x, u))))
        n += 1
    s.terminate(); s.freeInstance()
print(json.dumps({"worst": worst, "steps": n}))
'''


def _probe(code, *args, timeout=300):
    """Run a probe script in a fresh process; its last stdout line is JSON."""
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                       text=True, timeout=timeout)
    assert r.returncode == 0, f"rc {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_pythonfmu_plant_steps_agree_with_the_core(build, record_property):
    """doStep of the pythonfmu plant (two instances, 5 steps each, changing inputs, step
    sizes that need 1..5 substeps) against PlantCore.step: bit-identical outputs."""
    out = _probe(_PLANT_PROBE, build(PFMU), 7, json.dumps(_plant_params(3)))
    record_property("max_abs_output_difference", out["worst"])
    assert out["steps"] == 10 and out["worst"] == 0.0, out


def test_pythonfmu3_controller_steps_agree_with_the_core(build, record_property):
    """doStep and the outputs of the pythonfmu3 controller (two instances, 5 steps each,
    outputs read before and after each step since the torques depend directly on the
    inputs) against ControllerCore.step/outputs: bit-identical."""
    from fltrack.controller.interface import INTERFACE
    params = {n: INTERFACE.var(n).start for n in INTERFACE.parameters}
    params.update({"M0": 1.2, "g": 9.81, "pole": 3.0, "f0": 11.0, "f0_rate": 0.4,
                   "I0[1,2]": 0.05, "yI0[2]": 0.01})
    out = _probe(_CONTROLLER_PROBE, build(PFMU3), 11, json.dumps(params))
    record_property("max_abs_output_difference", out["worst"])
    assert out["steps"] == 10 and out["worst"] == 0.0, out
    # with Hurwitz coefficients instead of the pole
    params.update({"use_coefficients": True, "a0": 1.0, "a1": 5.0, "a2": 10.0, "a3": 10.0,
                   "a4": 5.0})
    out = _probe(_CONTROLLER_PROBE, build(PFMU3), 12, json.dumps(params))
    assert out["steps"] == 10 and out["worst"] == 0.0, out


# ------------------------------------------------------------------------------ the stock binaries' defects

_INSTANTIATE_PROBE = _COMMON + r'''
import gc
fmi = int(sys.argv[3]); n = int(sys.argv[4])
if fmi == 2:
    from fmpy.fmi2 import FMU2Slave as Slave
else:
    from fmpy.fmi3 import FMU3Slave as Slave
module = open(f"{unzipped}/resources/slavemodule.txt").read().strip()
path0 = len(sys.path)
counts, live = [], []
def instance(k):
    s = Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=f"i{k}",
              modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate(loggingOn=True)
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
    s.enterInitializationMode(); s.exitInitializationMode()
    s.doStep(0.0, 0.01)
    return s
for k in range(n):                       # one after the other
    s = instance(k)
    s.terminate(); s.freeInstance()
    gc.collect()
    counts.append(sys.getrefcount(sys.modules[module].__dict__))
for k in range(3):                       # three alive at once
    live.append(instance(n + k))
for s in live:
    s.terminate(); s.freeInstance()
print(json.dumps({"refcounts": counts, "sys_path_growth": len(sys.path) - path0}))
'''


def _methods_of_slave(fmu, fmu_id):
    with zipfile.ZipFile(fmu) as z:
        tree = ast.parse(z.read(f"resources/{fmu_id}.py").decode())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef))
    return sum(isinstance(n, ast.FunctionDef) for n in cls.body)


def test_pythonfmu_repeated_instantiation(build):
    """pythonfmu 0.7.0's findClass re-executes the entry module in its namespace on every
    fmi2Instantiate and Py_DECREFs that namespace, which it only borrowed.  Here that does
    not crash: the re-executed class stays alive (the MRO list built to inspect it is never
    released) and its methods hold the namespace as __globals__, so each instantiation adds
    (methods - 1) references instead of removing one -- a leak of one class per instance.
    (An entry module that defines no function would lose one reference per instantiation and
    crash at the second one: what fltrack's own FMUs compensate.)  The binary also inserts
    the resources folder into sys.path at every instantiation."""
    fmu = build(PFMU)
    n = 12
    out = _probe(_INSTANTIATE_PROBE, fmu, 0, 2, n)
    growth = np.diff(out["refcounts"])
    assert list(growth) == [_methods_of_slave(fmu, PFMU) - 1] * (n - 1), out["refcounts"]
    assert out["sys_path_growth"] == n + 3


def test_pythonfmu3_repeated_instantiation(build):
    """pythonfmu3 0.3.4 imports the entry module once and takes the class by attribute: the
    namespace's reference count stays constant.  sys.path still grows by one per instance."""
    fmu = build(PFMU3)
    n = 12
    out = _probe(_INSTANTIATE_PROBE, fmu, 0, 3, n)
    assert len(set(out["refcounts"])) == 1, out["refcounts"]
    assert out["sys_path_growth"] == n + 3


_VALGRIND_PROBE = r'''
import sys
from fmpy import extract, read_model_description
path, fmi = sys.argv[1], int(sys.argv[2])
md = read_model_description(path, validate=False)
if fmi == 2:
    from fmpy.fmi2 import FMU2Slave as Slave
else:
    from fmpy.fmi3 import FMU3Slave as Slave
s = Slave(guid=md.guid, unzipDirectory=extract(path), instanceName="probe",
          modelIdentifier=md.coSimulation.modelIdentifier)
s.instantiate()
if fmi == 2:
    s.setupExperiment(startTime=0.0)
s.enterInitializationMode(); s.exitInitializationMode(); s.doStep(0.0, 0.01)
s.terminate(); s.freeInstance()
'''

VALGRIND = shutil.which("valgrind")


@pytest.mark.skipif(VALGRIND is None and not REQUIRE_ALL, reason="valgrind not installed")
@pytest.mark.parametrize("fmu_id, fmi, reads", [(PFMU, 2, ["4"]), (PFMU3, 3, ["8", "4"])])
def test_exit_time_use_after_free(build, tmp_path, fmu_id, fmi, reads):
    """The stock binaries' library destructor finalizePythonInterpreter assigns to a static
    shared_ptr that the C++ static destructors have already destroyed: valgrind reports
    invalid reads 8 bytes inside a freed 128-byte block at every process exit, one (size 4)
    for pythonfmu 0.7.0, two (sizes 8 and 4) for pythonfmu3 0.3.4 (fltrack patches this out
    of its own FMUs; these carry it).  The process still exits with 0 here."""
    assert VALGRIND, "valgrind is required (FLTRACK_REQUIRE_ALL)"
    script = tmp_path / "probe.py"
    script.write_text(_VALGRIND_PROBE)
    r = subprocess.run([VALGRIND, "--error-limit=no", sys.executable, str(script),
                        str(build(fmu_id)), str(fmi)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    blocks = r.stderr.split("Invalid ")[1:]     # one per invalid read/write report
    in_finalize = [b for b in blocks if "finalizePythonInterpreter" in b.split("Address")[0]]
    assert [b.split()[3] for b in in_finalize] == reads, r.stderr[-3000:]   # "read of size N"
    assert all("8 bytes inside a block of size 128 free'd" in b for b in in_finalize)
