"""The frozen foreign FMUs (exporters.py) one by one: what each tool writes, and that their
equations -- written in this folder, independently of fltrack -- agree with fltrack's cores.

For each: it builds and carries no fltrack file; fmpy's validation finds exactly what it is
known to find; the modelDescription is what that tool writes; one evaluation (CasADi ME) or a
few steps (pythonfmu CS) agree with fltrack's core within what two independent
implementations of the same equations can differ by.  Plus the defects of the stock pythonfmu
binaries these FMUs carry (fltrack's own FMUs compensate them).  The interface itself is
test_paper_interface.py's.

The pythonfmu FMUs are only ever loaded in subprocesses: their binaries touch freed memory at
process exit (test_exit_time_use_after_free).  The CasADi FMU is plain C and is loaded here.
"""
import ast
import ctypes
import json
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from foreign_common import REQUIRE_ALL, exporters, model_description

CASADI, PFMU, PCTRL, PCTRL3 = (exporters.CASADI_PLANT_ID, exporters.PYTHONFMU_PLANT_ID,
                               exporters.PYTHONFMU_CONTROLLER_ID,
                               exporters.PYTHONFMU3_CONTROLLER_ID)
ALL = list(exporters.BUILDERS)
paper = exporters.local("paper_interface")


# ------------------------------------------------------------------------------ building

@pytest.mark.parametrize("fmu_id", ALL)
def test_builds_and_carries_no_fltrack_file(foreign_fmu, fmu_id, record_property):
    """The archive is what the tool writes, plus (pythonfmu) this folder's equation files,
    byte-identical, in a package of the FMU's own name; nothing of fltrack."""
    fmu = foreign_fmu(fmu_id)
    assert fmu.name == f"{fmu_id}.fmu" and fmu.is_file()
    record_property("build_seconds", round(foreign_fmu.seconds(fmu_id), 3))
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        assert z.testzip() is None
        assert not [n for n in names if "fltrack" in n], names
        if fmu_id == CASADI:
            assert {f"binaries/x86_64-linux/{CASADI}.so", f"sources/{CASADI}.c",
                    f"sources/{CASADI}_wrap.c", f"sources/{CASADI}.h",
                    "sources/buildDescription.xml", "modelDescription.xml"} <= names
            assert not any(n.startswith("resources/") for n in names)
        else:
            lib = f"resources/{fmu_id}_lib/"
            assert {f"resources/{fmu_id}.py", "resources/slavemodule.txt",
                    f"{lib}__init__.py"} <= names
            if fmu_id == PCTRL3:
                assert {f"binaries/x86_64-linux/{fmu_id}.so",
                        f"binaries/x86_64-windows/{fmu_id}.dll",
                        "resources/pythonfmu3/fmi3slave.py"} <= names
            else:
                assert {f"binaries/linux64/{fmu_id}.so", f"binaries/win64/{fmu_id}.dll",
                        "resources/pythonfmu/fmi2slave.py"} <= names
            bundled = {n[len(lib):] for n in names if n.startswith(lib)}
            assert bundled == {"__init__.py"} | {f"{m}.py" for m in exporters.BUNDLES[fmu_id]}
            for m in exporters.BUNDLES[fmu_id]:
                assert z.read(f"{lib}{m}.py") == (exporters.HERE / f"{m}.py").read_bytes()
            assert z.read(f"resources/{fmu_id}.py") == \
                (exporters.HERE / "slaves" / f"{fmu_id}.py").read_bytes()
            assert z.read("resources/slavemodule.txt").decode().strip() == fmu_id


# ------------------------------------------------------------------------------ fmpy validation

def _validate(fmu):
    from fmpy.validation import validate_fmu
    return validate_fmu(str(fmu))


def test_fmpy_validation_casadi(foreign_fmu):
    """CasADi names the helper variable of each equation '__assign__<lhs>__', which is not a
    legal name under the 'structured' convention it declares: 18 state derivatives + the 21
    outputs (all with brackets)."""
    problems = _validate(foreign_fmu(CASADI))
    assert len(problems) == 18 + 21, problems
    assert all("is not a legal variable name for naming convention \"structured\"" in p
               and p.startswith('"__assign__') for p in problems)


@pytest.mark.parametrize("fmu_id", [PFMU, PCTRL])
def test_fmpy_validation_pythonfmu(foreign_fmu, fmu_id):
    """pythonfmu writes no ModelStructure/InitialUnknowns (FMI 2 requires them for outputs
    with initial=calculated): fmpy's one finding."""
    problems = _validate(foreign_fmu(fmu_id))
    assert len(problems) == 1, problems
    assert problems[0].startswith("ModelStructure/InitialUnknowns does not contain the "
                                  "expected set of variables")
    assert problems[0].endswith("but was {}.")


def test_fmpy_validation_pythonfmu3(foreign_fmu):
    """Valid -- because the slave registers a 'time' independent variable (pythonfmu3 adds
    none; without it fmpy reports 'Exactly one independent variable must be defined.')."""
    assert _validate(foreign_fmu(PCTRL3)) == []


# ------------------------------------------------------------------------------ what each tool writes

def test_model_description_casadi(foreign_fmu):
    root = model_description(foreign_fmu(CASADI))
    assert root.get("fmiVersion") == "3.0" and root.get("generationTool") == "CasADi"
    kinds = [e.tag for e in root if e.tag in ("ModelExchange", "CoSimulation",
                                              "ScheduledExecution")]
    assert kinds == ["ModelExchange"]                       # ME only
    assert dict(root.find("ModelExchange").attrib) == {
        "modelIdentifier": CASADI, "providesAdjointDerivatives": "true",
        "providesDirectionalDerivatives": "true"}
    assert root.find("UnitDefinitions") is None and root.find("LogCategories") is None
    variables = root.find("ModelVariables")
    assert not [v for v in variables if "unit" in v.attrib]
    by_vr = {v.get("valueReference"): v for v in variables}
    assert by_vr["4294967295"].get("name") == "time"     # CasADi's vr for time: (uint32)-1
    params = [v for v in variables if v.get("causality") == "parameter"]
    assert {v.get("variability") for v in params} == {"tunable"}   # 'fixed' = compiled in
    assert {v.tag for v in variables} == {"Float64"}       # no Boolean: fmi3SetBoolean is fatal
    ms = root.find("ModelStructure")
    outputs, ders = ms.findall("Output"), ms.findall("ContinuousStateDerivative")
    assert len(outputs) == len(paper.names(paper.PLANT, "output")) == 21 and len(ders) == 18
    # exact dependencies: the outputs depend on states only (no feedthrough)
    states = {v.get("derivative") for v in variables if v.get("derivative")}
    inputs = {v.get("valueReference") for v in variables if v.get("causality") == "input"}
    for o in outputs:
        deps = set(o.get("dependencies").split())
        assert deps and deps <= states, by_vr[o.get("valueReference")].get("name")
    assert all(set(d.get("dependencies", "").split()) <= states | inputs for d in ders)
    for s in states:      # the deviations from the initial-value parameters start at 0
        assert by_vr[s].get("initial") == "exact" and float(by_vr[s].get("start")) == 0.0


@pytest.mark.parametrize("fmu_id", [PFMU, PCTRL])
def test_model_description_pythonfmu(foreign_fmu, fmu_id):
    root = model_description(foreign_fmu(fmu_id))
    assert root.get("fmiVersion") == "2.0" and root.get("generationTool") == "PythonFMU 0.7.0"
    assert root.find("ModelExchange") is None                 # CS only
    assert dict(root.find("CoSimulation").attrib) == {
        "modelIdentifier": fmu_id, "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false", "canNotUseMemoryManagementFunctions": "true"}
    assert root.find("UnitDefinitions") is None               # pythonfmu's Real has no unit
    assert not [r for r in root.iter("Real") if "unit" in r.attrib]
    ms = root.find("ModelStructure")
    unknowns = ms.find("Outputs").findall("Unknown")
    rows = paper.blocks()[exporters.BLOCK[fmu_id]]
    assert len(unknowns) == len(paper.names(rows, "output"))
    assert all("dependencies" not in u.attrib for u in unknowns)   # = depends on everything
    assert ms.find("InitialUnknowns") is None and ms.find("Derivatives") is None


def test_model_description_pythonfmu3(foreign_fmu):
    root = model_description(foreign_fmu(PCTRL3))
    assert root.get("fmiVersion") == "3.0" and root.get("generationTool") == "PythonFMU3 0.3.4"
    assert root.find("ModelExchange") is None                 # CS only
    assert dict(root.find("CoSimulation").attrib) == {
        "modelIdentifier": PCTRL3, "needsExecutionTool": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "false",
        "canSerializeFMUState": "false", "canHandleVariableCommunicationStepSize": "true"}
    assert root.find("UnitDefinitions") is None
    assert not [v for v in root.find("ModelVariables") if "unit" in v.attrib]
    ms = root.find("ModelStructure")
    outputs, initial = ms.findall("Output"), ms.findall("InitialUnknown")
    assert len(outputs) == len(initial) == 4
    assert all("dependencies" not in o.attrib for o in outputs + initial)


@pytest.mark.parametrize("fmu_id", ALL)
def test_deterministic_but_for_the_tools_stamps(foreign_fmu, tmp_path, fmu_id):
    """A second build has the same files with the same contents, except that each tool stamps
    modelDescription.xml with the time and a fresh token (CasADi: random instantiationToken;
    pythonfmu: uuid1 guid) and pythonfmu its zip entries with the build time."""
    import xml.etree.ElementTree as ET
    first = foreign_fmu(fmu_id)
    second = exporters.BUILDERS[fmu_id](tmp_path)
    stamps = ("generationDateAndTime", "guid", "instantiationToken")
    with zipfile.ZipFile(first) as a, zipfile.ZipFile(second) as b:
        assert a.namelist() == b.namelist()
        for name in a.namelist():
            if name != "modelDescription.xml":
                assert a.read(name) == b.read(name), name
        ra, rb = (ET.fromstring(z.read("modelDescription.xml")) for z in (a, b))
        differ = [k for k in stamps if ra.get(k) != rb.get(k)]
        for k in stamps:
            ra.attrib.pop(k, None), rb.attrib.pop(k, None)
        assert ET.tostring(ra) == ET.tostring(rb)
        assert "instantiationToken" in differ or "guid" in differ


# ------------------------------------------------------------------------------ against fltrack's cores

def _plant_params(seed):
    """Non-default plant parameters with a random initial state (R0 a random rotation)."""
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(seed)
    p = paper.starts(paper.PLANT)
    p = {n: v for n, v in p.items() if n in paper.names(paper.PLANT, "parameter")}
    p.update({"M": 1.3, "I[1,1]": 0.9, "I[2,2]": 1.1, "I[3,3]": 1.7, "I[1,2]": 0.05,
              "I[1,3]": -0.02, "I[2,3]": 0.03, "g": 9.81})
    R0 = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    for i in range(3):
        for j in range(3):
            p[f"R0[{i + 1},{j + 1}]"] = float(R0[i, j])
    for name in ("o0_world", "V0_body", "Omega0_body"):
        for c in range(3):
            p[f"{name}[{c + 1}]"] = float(rng.normal())
    return p


def _fltrack_plant(params):
    """fltrack's PlantCore for the frozen parameters (the rest of its table at start)."""
    from fltrack.plant.core import PlantCore
    from fltrack.plant.interface import INTERFACE
    return PlantCore(dict(INTERFACE.start_values(), **params))


def test_casadi_derivatives_and_outputs_agree_with_fltracks_core(foreign_fmu, record_property):
    """fmi3GetContinuousStateDerivatives and the outputs of the CasADi plant against fltrack's
    PlantCore.derivatives / .outputs at the same state, inputs and (non-default) parameters:
    two implementations of eqs. (2)-(5) written apart, so only rounding differs (measured
    relative difference 5.9e-16 on the derivatives, 0 on the outputs; bound 1e-12)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Model
    fmu = foreign_fmu(CASADI)
    md = read_model_description(str(fmu), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs, outputs = paper.names(paper.PLANT, "input"), paper.names(paper.PLANT, "output")
    initial = [p0 for _, p0 in exporters.STATES]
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
            m.updateDiscreteStates()
            m.enterContinuousTimeMode()
            nx = m.getNumberOfContinuousStates()
            assert nx == 18 and m.getNumberOfEventIndicators() == 0
            core = _fltrack_plant(params)
            x0 = [params[n] for n in initial]
            for k in range(4):
                dx = [0.0] * nx if k == 0 else list(rng.normal(scale=0.2, size=nx))
                u = list(rng.normal(size=len(inputs)))
                u[0] += 12.0
                m.setTime(0.1 * k)
                m.setContinuousStates((ctypes.c_double * nx)(*dx), nx)
                m.setFloat64([vr[n] for n in inputs], u)
                der = (ctypes.c_double * nx)()
                m.getContinuousStateDerivatives(der, nx)
                y = np.array(m.getFloat64([vr[n] for n in outputs]))
                x = [a + b for a, b in zip(x0, dx)]
                ref_der = np.array(core.derivatives(0.1 * k, x, u))
                ref_y = np.array(core.outputs(0.1 * k, x, u))
                index = [core.interface.outputs.index(n) for n in outputs]
                worst_der = max(worst_der, float(np.max(np.abs(np.array(der) - ref_der))
                                                 / np.max(np.abs(ref_der))))
                worst_out = max(worst_out, float(np.max(np.abs(y - ref_y[index])
                                                        / (1.0 + np.abs(ref_y[index])))))
            m.terminate()
            m.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    record_property("max_rel_derivative_error", worst_der)
    record_property("max_rel_output_error", worst_out)
    assert worst_der <= 1e-12 and worst_out <= 1e-12, (worst_der, worst_out)


_COMMON = r'''
import json, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, seed, params = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
md = read_model_description(path, validate=False)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(path)
rng = np.random.default_rng(seed)
def slave(name):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=name,
                  modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate(loggingOn=True)
    s.setReal([vr[n] for n in params], list(params.values()))
    s.setupExperiment(startTime=0.0)
    return s
'''

_PLANT_PROBE = _COMMON + r'''
from fltrack.plant.core import PlantCore
from fltrack.plant.interface import INTERFACE
inputs = [n for n in INTERFACE.inputs]
outputs = [n for n in INTERFACE.outputs if n in vr]
index = [INTERFACE.outputs.index(n) for n in outputs]
worst, n = 0.0, 0
for k in range(2):                      # two instances, one after the other
    s = slave(f"p{k}")
    s.enterInitializationMode()
    core = PlantCore(dict(INTERFACE.start_values(), **params))
    x, t = core.initial_state(), 0.0
    u = [1.0] + [0.0] * 9
    ref = core.outputs(t, x, u)
    init = s.getReal([vr[n] for n in outputs])        # in initialization mode already
    worst_init = max(abs(init[i] - ref[j]) for i, j in enumerate(index))
    s.exitInitializationMode()
    for h in (0.01, 0.01, 0.035, 0.002, 0.05):
        u = list(rng.normal(size=10)); u[0] += 12.0
        s.setReal([vr[n] for n in inputs], u)
        s.doStep(t, h)
        x = core.step(t, h, x, u); t += h
        y = s.getReal([vr[n] for n in outputs])
        ref = core.outputs(t, x, u)
        worst = max(worst, max(abs(y[i] - ref[j]) for i, j in enumerate(index)))
        n += 1
    s.terminate(); s.freeInstance()
print(json.dumps({"worst": worst, "steps": n, "init": worst_init}))
'''

_CONTROLLER_PROBE = _COMMON + r'''
if md.fmiVersion == "3.0":
    from fmpy.fmi3 import FMU3Slave
    def slave(name):
        s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=name,
                      modelIdentifier=md.coSimulation.modelIdentifier)
        s.instantiate(loggingOn=True)
        s.setFloat64([vr[n] for n in params], list(params.values()))
        s.setReal, s.getReal = s.setFloat64, s.getFloat64
        s.enterInitializationMode = lambda f=s.enterInitializationMode: f(startTime=0.0)
        return s
from scipy.spatial.transform import Rotation
from fltrack.controller.core import ControllerCore
from fltrack.controller.interface import INTERFACE
inputs = list(INTERFACE.inputs)
outputs = [n for n in INTERFACE.outputs if n in vr]
index = [INTERFACE.outputs.index(n) for n in outputs]
worst_cmd = worst_step = 0.0
n = 0
for k in range(2):                      # two instances, one after the other
    s = slave(f"c{k}")
    s.enterInitializationMode(); s.exitInitializationMode()
    core = ControllerCore(dict(INTERFACE.start_values(), **params))
    x, t = core.initial_state(), 0.0
    for h in (0.01, 0.01, 0.035, 0.002, 0.05):
        u = list(0.3 * rng.normal(size=len(inputs)))
        u[3:12] = Rotation.from_rotvec(0.3 * rng.normal(size=3)).as_matrix().ravel().tolist()
        s.setReal([vr[n] for n in inputs], u)
        # the torques depend directly on the inputs: read before the step (at t = 0 the same
        # state: rounding only; later the states differ by the integrators), then after it
        y = s.getReal([vr[n] for n in outputs])
        ref = core.outputs(t, x, u)
        gap = max(abs(y[i] - ref[j]) / (1 + abs(ref[j])) for i, j in enumerate(index))
        if t == 0.0:
            worst_cmd = max(worst_cmd, gap)
        else:
            worst_step = max(worst_step, gap)
        s.doStep(t, h)
        x = core.step(t, h, x, u); t += h
        y = s.getReal([vr[n] for n in outputs])
        ref = core.outputs(t, x, u)
        worst_step = max(worst_step, max(abs(y[i] - ref[j]) / (1 + abs(ref[j]))
                                         for i, j in enumerate(index)))
        n += 1
    s.terminate(); s.freeInstance()
print(json.dumps({"commands": worst_cmd, "step": worst_step, "steps": n}))
'''


def _probe(code, *args, timeout=300):
    """Run a probe script in a fresh process; its last stdout line is JSON."""
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                       text=True, timeout=timeout)
    assert r.returncode == 0, f"rc {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_pythonfmu_plant_steps_agree_with_fltracks_core(foreign_fmu, record_property):
    """doStep of the pythonfmu plant (RK4 at <= 5 ms, R re-orthonormalized) against fltrack's
    PlantCore.step (RKMK4 at <= 10 ms) over 2 instances x 5 steps of 2..50 ms with random
    inputs (thrust ~ 12 N on M = 1.3 kg, rates ~ 1 rad/s): both are 4th order, so they differ
    by their integration errors, measured 2.1e-8 (on outputs of order 1); bound 1e-6.  The
    outputs read in initialization mode are the initial state's (a master reads them before
    exitInitializationMode): rounding only, bound 1e-12."""
    out = _probe(_PLANT_PROBE, foreign_fmu(PFMU), 7, json.dumps(_plant_params(3)))
    record_property("max_abs_output_difference", out["worst"])
    assert out["steps"] == 10 and out["worst"] <= 1e-6 and out["init"] <= 1e-12, out


@pytest.mark.parametrize("fmu_id", [PCTRL, PCTRL3])
def test_pythonfmu_controller_agrees_with_fltracks_core(foreign_fmu, record_property, fmu_id):
    """The pythonfmu and pythonfmu3 controllers (eqs. (21)-(25) written apart) against fltrack's
    ControllerCore: the commands at the same state (t = 0) and inputs agree to rounding
    (measured 3.9e-16 relative, bound 1e-12); after steps (the 3/8-rule RK against classical
    RK4, both at <= 10 ms; y is constant while the inputs are held, so int y is exact in both)
    they differ by the two methods' different h^5 terms, measured 4.4e-8 relative over 5 steps
    of up to 50 ms with random inputs; bound 1e-5."""
    params = {n: v for n, v in paper.starts(paper.CONTROLLER).items()
              if n in paper.names(paper.CONTROLLER, "parameter")}
    params.update({"M0": 1.2, "g": 9.81, "pole": 3.0, "f0": 11.0, "f0_rate": 0.4,
                   "I0[1,2]": 0.05, "yI0[2]": 0.01})
    out = _probe(_CONTROLLER_PROBE, foreign_fmu(fmu_id), 11, json.dumps(params))
    record_property("max_rel_command_difference", out["commands"])
    record_property("max_rel_step_difference", out["step"])
    assert out["steps"] == 10 and out["commands"] <= 1e-12 and out["step"] <= 1e-5, out


# ------------------------------------------------------------------------------ the stock binary's defects

_INSTANTIATE_PROBE = r'''
import gc, json, sys
from fmpy import extract, read_model_description
path, n = sys.argv[1], int(sys.argv[2])
md = read_model_description(path, validate=False)
fmi3 = md.fmiVersion == "3.0"
if fmi3:
    from fmpy.fmi3 import FMU3Slave as Slave
else:
    from fmpy.fmi2 import FMU2Slave as Slave
unzipped = extract(path)
module = open(f"{unzipped}/resources/slavemodule.txt").read().strip()
path0 = len(sys.path)
counts, live = [], []
def instance(k):
    s = Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=f"i{k}",
              modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate(loggingOn=True)
    if fmi3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    s.exitInitializationMode()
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


def _methods_of_slave(fmu_id):
    tree = ast.parse((exporters.HERE / "slaves" / f"{fmu_id}.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef))
    return sum(isinstance(n, ast.FunctionDef) for n in cls.body)


@pytest.mark.parametrize("fmu_id", [PFMU, PCTRL])
def test_pythonfmu_repeated_instantiation(foreign_fmu, fmu_id):
    """pythonfmu 0.7.0's findClass re-executes the entry module in its namespace on every
    fmi2Instantiate and Py_DECREFs that namespace, which it only borrowed.  Here that does
    not crash: the re-executed class stays alive (the MRO list built to inspect it is never
    released) and its methods hold the namespace as __globals__, so each instantiation adds
    (methods - 1) references instead of removing one -- a leak of one class per instance.
    (An entry module that defines no function would lose one reference per instantiation and
    crash at the second one: what fltrack's own FMUs compensate.)  The binary also inserts
    the resources folder into sys.path at every instantiation."""
    n = 12
    out = _probe(_INSTANTIATE_PROBE, foreign_fmu(fmu_id), n)
    growth = np.diff(out["refcounts"])
    assert list(growth) == [_methods_of_slave(fmu_id) - 1] * (n - 1), out["refcounts"]
    assert out["sys_path_growth"] == n + 3


def test_pythonfmu3_repeated_instantiation(foreign_fmu):
    """pythonfmu3 0.3.4 imports the entry module once and takes the class by attribute: the
    namespace's reference count stays constant.  sys.path still grows by one per instance."""
    n = 12
    out = _probe(_INSTANTIATE_PROBE, foreign_fmu(PCTRL3), n)
    assert len(set(out["refcounts"])) == 1, out["refcounts"]
    assert out["sys_path_growth"] == n + 3


_VALGRIND_PROBE = r'''
import sys
from fmpy import extract, read_model_description
path = sys.argv[1]
md = read_model_description(path, validate=False)
if md.fmiVersion == "3.0":
    from fmpy.fmi3 import FMU3Slave as Slave
else:
    from fmpy.fmi2 import FMU2Slave as Slave
s = Slave(guid=md.guid, unzipDirectory=extract(path), instanceName="probe",
          modelIdentifier=md.coSimulation.modelIdentifier)
s.instantiate()
if md.fmiVersion == "3.0":
    s.enterInitializationMode(startTime=0.0)
else:
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
s.exitInitializationMode(); s.doStep(0.0, 0.01)
s.terminate(); s.freeInstance()
'''

VALGRIND = shutil.which("valgrind")


@pytest.mark.skipif(VALGRIND is None and not REQUIRE_ALL, reason="valgrind not installed")
@pytest.mark.parametrize("fmu_id, reads", [(PFMU, ["4"]), (PCTRL3, ["8", "4"])])
def test_exit_time_use_after_free(foreign_fmu, tmp_path, fmu_id, reads):
    """The stock binary's library destructor finalizePythonInterpreter assigns to a static
    shared_ptr that the C++ static destructors have already destroyed: valgrind reports
    invalid reads 8 bytes inside a freed 128-byte block at every process exit, one (size 4)
    for pythonfmu 0.7.0, two (sizes 8 and 4) for pythonfmu3 0.3.4 (fltrack patches this out
    of its own FMUs; these carry it).  The process
    still exits with 0 here."""
    assert VALGRIND, "valgrind is required (FLTRACK_REQUIRE_ALL)"
    script = tmp_path / "probe.py"
    script.write_text(_VALGRIND_PROBE)
    r = subprocess.run([VALGRIND, "--error-limit=no", sys.executable, str(script),
                        str(foreign_fmu(fmu_id))], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    blocks = r.stderr.split("Invalid ")[1:]     # one per invalid read/write report
    in_finalize = [b for b in blocks if "finalizePythonInterpreter" in b.split("Address")[0]]
    assert [b.split()[3] for b in in_finalize] == reads, r.stderr[-3000:]
    assert all("8 bytes inside a block of size 128 free'd" in b for b in in_finalize)
