"""Helpers for FMU-level tests: drive one FMU instance through fmpy, see every status and
every logged message."""
import ctypes
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2Boolean, fmi2CoSimulation, fmi2Integer, fmi2Real,
                       fmi2ValueReference)

from ..master.fmi_log import FmiLogger

STATUS = ["ok", "warning", "discard", "error", "fatal"]


class FmuRunner:
    """One FMI 2 CS instance with raw status codes (nothing raises)."""

    _unzipped = {}

    def __init__(self, path, name="instance", logger=None):
        path = str(Path(path))
        self.md = read_model_description(path)
        if path not in FmuRunner._unzipped:
            FmuRunner._unzipped[path] = extract(path)
        self.unzipdir = FmuRunner._unzipped[path]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.logger = logger or FmiLogger()
        self.name = name
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.f = self.fmu._functions
        uri = Path(self.unzipdir, "resources").as_uri()
        self.logger.ensure()
        self.c = self.f["fmi2Instantiate"](name.encode(), fmi2CoSimulation, self.md.guid.encode(),
                                           uri.encode(), ctypes.byref(self.logger.callbacks), 0, 1)
        assert self.c, "fmi2Instantiate failed"
        self.t = 0.0

    def messages(self, min_status="warning"):
        return self.logger.messages(self.name, min_status)

    def setup(self, start=0.0):
        self.t = start
        return self.f["fmi2SetupExperiment"](self.c, 0, 0.0, start, 0, 0.0)

    def set(self, **values):
        """Set variables by name (use set_many for names with brackets); returns statuses."""
        return self.set_many(values)

    def set_many(self, values):
        out = []
        for name, value in values.items():
            v = self.vars[name]
            vr = (fmi2ValueReference * 1)(v.valueReference)
            if v.type == "Real":
                out.append(self.f["fmi2SetReal"](self.c, vr, 1, (fmi2Real * 1)(value)))
            elif v.type == "Integer":
                out.append(self.f["fmi2SetInteger"](self.c, vr, 1, (fmi2Integer * 1)(value)))
            else:
                out.append(self.f["fmi2SetBoolean"](self.c, vr, 1, (fmi2Boolean * 1)(int(value))))
        return out

    def get(self, *names):
        vrs = (fmi2ValueReference * len(names))(*[self.vars[n].valueReference for n in names])
        vals = (fmi2Real * len(names))()
        st = self.f["fmi2GetReal"](self.c, vrs, len(names), vals)
        assert st == 0, f"fmi2GetReal returned {STATUS[st]}"
        return list(vals)

    def init(self, start=0.0, **params):
        st = [self.setup(start)]
        st += self.set_many(params)
        st.append(self.f["fmi2EnterInitializationMode"](self.c))
        st.append(self.f["fmi2ExitInitializationMode"](self.c))
        return st

    def step(self, h):
        st = self.f["fmi2DoStep"](self.c, self.t, h, 1)
        if st == 0:
            self.t += h
        return st

    def terminated(self):
        val = (fmi2Boolean * 1)()
        st = self.f["fmi2GetBooleanStatus"](self.c, 3, val)  # fmi2Terminated
        return st, bool(val[0])

    def free(self):
        if self.c:
            self.f["fmi2Terminate"](self.c)
            self.f["fmi2FreeInstance"](self.c)
            self.c = None


def refused_initialization(fmu, values, name="bad_param"):
    """An FMI 2 CS instance of fmu initialized with the parameter values `values`, then asked
    for one 10 ms step, then freed: (the error messages it logged, joined; the step's
    status; terminated() before the free).  For the tests that a bad parameter is named
    and the FMU then refuses to step."""
    r = FmuRunner(fmu, name)
    r.init(**values)
    msgs = " ".join(m for _, m in r.messages("error"))
    status = r.step(0.01)
    terminated = r.terminated()
    r.free()
    return msgs, status, terminated


def companion(a):
    """State matrix of y_I^(n) + a_(n-1) y_I^(n-1) + ... + a0 y_I = 0 for (y_I, y, y', ...)
    with a = (a0, ..., a_(n-1)): n = 5 for the quadrotor, 3 for a relative-degree-2 vehicle."""
    n = len(a)
    A = np.zeros((n, n))
    A[:n - 1, 1:] = np.eye(n - 1)
    A[n - 1] = [-c for c in a]
    return A


def linear_response(a, init, times):
    """y(t) of the closed-loop linear error dynamics from (y_I, y, y', ...)(0) = init."""
    from scipy.linalg import expm
    A = companion(a)
    times = np.asarray(times, float)
    steps = np.diff(times)
    if len(times) > 2 and np.abs(steps - steps[0]).max() <= 1e-9 * max(1.0, abs(steps[0])):
        # a uniform grid (a co-simulation's rows): one transition matrix, stepped along it
        # (rounding grows ~1e-16 a step; one expm per point took seconds for 8000 rows)
        phi = expm(A * steps[0])
        z = expm(A * times[0]) @ np.asarray(init, float)
        out = np.empty(len(times))
        for k in range(len(times)):
            out[k] = z[1]
            z = phi @ z
        return out
    return np.array([(expm(A * t) @ init)[1] for t in times])


#: valgrind is missing and not required (under FLTRACK_REQUIRE_ALL=1, .ci/run, it is)
VALGRIND_MISSING = shutil.which("valgrind") is None and not os.environ.get("FLTRACK_REQUIRE_ALL")


def exit_errors_under_valgrind(fmu, binary_name, original, probe, folder, timeout=600):
    """(errors with the binary as shipped, errors with fmu's own): valgrind's reports inside
    finalizePythonInterpreter when the Python script probe (source text; it gets the FMU's
    path as argv[1]) runs on a copy of fmu whose binary_name holds original, then on fmu."""
    assert shutil.which("valgrind"), "valgrind is required here (FLTRACK_REQUIRE_ALL)"
    folder = Path(folder)
    script = folder / "probe.py"
    script.write_text(probe)
    unpatched = folder / "unpatched.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(unpatched, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, original if item.filename == binary_name else src.read(item))

    def errors_at_exit(path):
        r = subprocess.run(["valgrind", "--error-limit=no", sys.executable, str(script), str(path)],
                           capture_output=True, text=True, timeout=timeout)
        assert r.returncode == 0, r.stderr[-2000:]
        return r.stderr.count("finalizePythonInterpreter")

    return errors_at_exit(unpatched), errors_at_exit(fmu)


def build_fixture(src, folder, fmi3=False):
    """A test fixture FMU from C sources: src/*.c compiled by gcc (FMI headers from fmpy) and
    zipped with src/modelDescription.xml as folder/<name>.fmu, or with fmi3 with
    src/modelDescription3.xml (and the same library) as folder/<name>3.fmu; name is the
    folder's name (and the modelIdentifier)."""
    from ..build.c_plant import compile_shared_library, zip_bytes
    src, folder = Path(src), Path(folder)
    name = src.name
    so = compile_shared_library(folder / f"{name}.so", src=src)
    md, platform = ("modelDescription3.xml", "x86_64-linux") if fmi3 else ("modelDescription.xml", "linux64")
    path = folder / f"{name}{'3' if fmi3 else ''}.fmu"
    path.write_bytes(zip_bytes({"modelDescription.xml": (src / md).read_bytes(),
                                f"binaries/{platform}/{name}.so": so.read_bytes()}))
    return path


def swapped_scenario(folder, block, fmu, case="case_iii"):
    """A copy of the paper's scenario `case` in folder whose system has fltrack's FMU of
    `block` replaced by `fmu` -- only that component's source in the system file changes
    (the other sources point at fltrack's fmus/).  Returns the scenario TOML's path."""
    return scenario_with_fmus(folder, {block: fmu}, case, f"{case}_foreign_{block}.toml")


def _source_beside(folder, fmu):
    """The source attribute for fmu in a system file in folder: an FMU from outside fmus/
    is copied beside the system file (component sources are confined to its folder and
    fmus/: fltrack.master.system)."""
    import shutil
    from ..blocks import FMU_DIR
    fmu = Path(fmu)
    if fmu.resolve().is_relative_to(FMU_DIR.resolve()):
        return fmu
    if fmu.resolve() != (folder / fmu.name).resolve():
        shutil.copyfile(fmu, folder / fmu.name)
    return Path(fmu.name)


def scenario_with_fmus(folder, fmus, case="case_iii", name=None):
    """A copy of the paper's scenario `case` in folder whose system takes the FMU of each
    block in `fmus` ({block: path}) instead of fltrack's fmus/<block>.fmu -- only those
    components' sources in the system file change (the others point at fltrack's fmus/).
    Returns the scenario TOML's path (folder/name, default <case>_with_<blocks>.toml)."""
    import re
    import tomllib
    from ..blocks import FMU_DIR, SCENARIO_DIR
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = (SCENARIO_DIR / f"{case}.toml").read_text()
    # the case's own system (quadrotor/, or quadrotor_limited/ etc. for a case that uses
    # optional extensions: fltrack.ssp.vehicles.vehicle_systems)
    system = tomllib.loads(text)["system"]
    ssd = (SCENARIO_DIR / system).read_text()
    for block, fmu in fmus.items():
        old = f'source="../../fmus/{block}.fmu"'
        assert ssd.count(old) == 1, old
        ssd = ssd.replace(old, f'source="{_source_beside(folder, fmu)}"')
    ssd = ssd.replace('source="../../fmus/', f'source="{FMU_DIR}/')
    (folder / "SystemStructure.ssd").write_text(ssd)
    text = text.replace(f'"{system}"', f'"{folder / "SystemStructure.ssd"}"')
    # the parameter sets, relative to scenarios/, made absolute
    text = re.sub(r'"(quadrotor[a-z_]*)/', lambda m: f'"{SCENARIO_DIR / m.group(1)}/', text)
    toml = folder / (name or f"{case}_with_{'_'.join(fmus)}.toml")
    toml.write_text(text)
    return toml


def swap_second(toml, block, fmu):
    """Swap a second block into a scenario of swapped_scenario: its source in that
    scenario's system file becomes fmu (the way swapped_scenario swaps the first)."""
    from ..blocks import FMU_DIR
    ssd = Path(toml).parent / "SystemStructure.ssd"
    text = ssd.read_text()
    old = f'source="{FMU_DIR}/{block}.fmu"'
    assert text.count(old) == 1, old
    ssd.write_text(text.replace(old, f'source="{_source_beside(ssd.parent, fmu)}"'))
    return toml


def compiled_scenario(folder, case="case_iii"):
    """The paper's scenario `case` with the compiled plant and controller
    (fmus/compiled/, FMI 2.0 ME + CS with exact directional derivatives) in place of the
    Python FMUs; the exosystem stays fltrack's Python FMU.  Returns the TOML's path."""
    from ..blocks import FMU_DIR
    toml = swapped_scenario(folder, "plant", FMU_DIR / "compiled" / "plant.fmu", case)
    return swap_second(toml, "controller", FMU_DIR / "compiled" / "controller.fmu")


def cli(*args, timeout=900):
    """`python -m fltrack.cli ARGS` in a subprocess (for FMUs that must not be loaded into
    the test process): (returncode, stdout + stderr)."""
    from ..blocks import ROOT
    r = subprocess.run([sys.executable, "-m", "fltrack.cli", *map(str, args)],
                       capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    return r.returncode, r.stdout + r.stderr


def serialized_state_replay(runner, outputs, h=0.01, n=10):
    """The FMU state round trip of an initialized FmuRunner: n steps of h, the state saved
    and serialized, n more steps (the outputs then: `after`), the state restored from the
    serialized bytes into a fresh state object (serializing that again gives the same
    bytes), n steps again (the outputs then: `replayed`).  Every status must be OK; a
    serialized state one byte short must be refused.  Returns (after, replayed)."""
    from fmpy.fmi2 import fmi2FMUstate
    r, f, c = runner, runner.f, runner.c
    for _ in range(n):
        assert r.step(h) == 0
    state = fmi2FMUstate()
    assert f["fmi2GetFMUstate"](c, ctypes.byref(state)) == 0
    size = ctypes.c_size_t()
    assert f["fmi2SerializedFMUstateSize"](c, state, ctypes.byref(size)) == 0
    buf = (ctypes.c_char * size.value)()
    assert f["fmi2SerializeFMUstate"](c, state, buf, size) == 0
    t0 = r.t
    for _ in range(n):
        assert r.step(h) == 0
    after = r.get(*outputs)
    state2 = fmi2FMUstate()
    assert f["fmi2DeSerializeFMUstate"](c, buf, size, ctypes.byref(state2)) == 0
    assert f["fmi2SetFMUstate"](c, state2) == 0
    r.t = t0
    buf2 = (ctypes.c_char * size.value)()
    assert f["fmi2SerializeFMUstate"](c, state2, buf2, size) == 0
    assert bytes(buf2) == bytes(buf)
    for _ in range(n):
        assert r.step(h) == 0
    replayed = r.get(*outputs)
    assert f["fmi2DeSerializeFMUstate"](c, buf, ctypes.c_size_t(size.value - 1),
                                        ctypes.byref(state2)) > 1
    f["fmi2FreeFMUstate"](c, ctypes.byref(state))
    f["fmi2FreeFMUstate"](c, ctypes.byref(state2))
    return after, replayed


def shared_library_imports(fmu, member, folder):
    """(undefined dynamic symbols, NEEDED libraries, nm's text) of the shared library
    `member` of an FMU, extracted into folder (nm -D --undefined-only, readelf -d)."""
    with zipfile.ZipFile(fmu) as zf:
        libs = [n for n in zf.namelist() if n.endswith(".so")]
        assert libs == [member], libs
        path = Path(folder) / "lib.so"
        path.write_bytes(zf.read(member))
    out = subprocess.run(["nm", "-D", "--undefined-only", str(path)], capture_output=True,
                         text=True, check=True).stdout
    undefined = [line.split()[-1] for line in out.splitlines() if line.split()[0] == "U"]
    dyn = subprocess.run(["readelf", "-d", str(path)], capture_output=True, text=True).stdout
    needed = sorted(w.strip("[]") for line in dyn.splitlines() if "(NEEDED)" in line
                    for w in line.split() if w.startswith("["))
    return undefined, needed, out


def assert_needs_only_libc_and_libm(fmu, member, folder):
    """The FMU's shared library `member` imports symbols of glibc only and needs libc and
    libm only (nm, readelf: binutils must be there), nothing of Python."""
    import pytest
    if shutil.which("nm") is None:
        pytest.fail("nm (binutils) is needed to check the binary's undefined symbols")
    undefined, needed, out = shared_library_imports(fmu, member, folder)
    assert undefined and all("@GLIBC_" in s for s in undefined), out
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert "python" not in out.lower()


def model_exchange_evaluation(m, vr, iface, t, xs, u):
    """(derivatives, outputs) of an ME instance m at time t, states xs and inputs u (set
    by the interface's input names, vr: {name: value reference})."""
    n = len(xs)
    m.setTime(t)
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    m.setReal([vr[k] for k in iface.inputs], u)
    dx = (fmi2Real * n)()
    m.getDerivatives(dx, n)
    return list(dx), m.getReal([vr[k] for k in iface.outputs])


def directional_derivative_gap(m, unknowns, knowns, f, z0, eps=1e-6, relative=False):
    """The largest difference between fmi2GetDirectionalDerivative of an ME instance m
    (unknowns by knowns, one unit seed per known) and central differences (step eps) of
    f(z) = the core's (derivatives + outputs) at z0 = (states, inputs); relative: each
    difference divided by max(1, |the difference quotient|)."""
    worst = 0.0
    for j in range(len(knowns)):
        seed = [0.0] * len(knowns)
        seed[j] = 1.0
        got = list(m.getDirectionalDerivative(unknowns, knowns, seed))
        zp, zm = list(z0), list(z0)
        zp[j] += eps
        zm[j] -= eps
        fd = [(a - b) / (2 * eps) for a, b in zip(f(zp), f(zm))]
        worst = max(worst, max(abs(a - b) / (max(1.0, abs(b)) if relative else 1.0)
                               for a, b in zip(got, fd)))
    return worst


def model_exchange_instance(fmu, name, params):
    """An FMI 2.0 ME instance (fmpy's FMU2Model) of fmu with params ({name: value}, each set
    by its variable's type) in continuous-time mode after initialization at t = 0:
    (model description, instance, {name: value reference})."""
    from fmpy.fmi2 import FMU2Model
    md = read_model_description(str(fmu))
    m = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
    m.instantiate()
    variables = {v.name: v for v in md.modelVariables}
    vr = {n: v.valueReference for n, v in variables.items()}
    m.setupExperiment(startTime=0.0)
    reals = [n for n in params if variables[n].type == "Real"]
    bools = [n for n in params if variables[n].type == "Boolean"]
    ints = [n for n in params if variables[n].type == "Integer"]
    assert len(reals) + len(bools) + len(ints) == len(params), "Real, Integer, Boolean only"
    if reals:
        m.setReal([vr[n] for n in reals], [params[n] for n in reals])
    if bools:
        m.setBoolean([vr[n] for n in bools], [bool(params[n]) for n in bools])
    if ints:
        m.setInteger([vr[n] for n in ints], [int(params[n]) for n in ints])
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    return md, m, vr


class Fmu3Runner:
    """One FMI 3.0 instance (Co-Simulation, or Model Exchange with me=True) through fmpy's raw
    functions: every call returns its status (nothing raises), every logged message is kept
    (`messages`: [(status, category, message)]).  Instantiated with loggingOn = true."""

    _unzipped = {}

    def __init__(self, path, name="instance", me=False):
        from fmpy.fmi3 import (FMU3Model, FMU3Slave, fmi3InstanceEnvironment,
                               fmi3IntermediateUpdateCallback, fmi3LogMessageCallback)
        path = str(Path(path))
        self.md = read_model_description(path)
        if path not in Fmu3Runner._unzipped:
            Fmu3Runner._unzipped[path] = extract(path)
        unzipdir = Fmu3Runner._unzipped[path]
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.vars.items()}
        self.me = me
        iface = self.md.modelExchange if me else self.md.coSimulation
        self.fmu = (FMU3Model if me else FMU3Slave)(
            guid=self.md.guid, unzipDirectory=unzipdir, modelIdentifier=iface.modelIdentifier,
            instanceName=name)
        self.f = self.fmu._functions
        self.messages = []
        self._cb = fmi3LogMessageCallback(self._log)
        res = (str(Path(unzipdir, "resources")) + "/").encode()
        if me:
            self.c = self.f["fmi3InstantiateModelExchange"](
                name.encode(), self.md.guid.encode(), res, False, True,
                fmi3InstanceEnvironment(), self._cb)
        else:
            self.c = self.f["fmi3InstantiateCoSimulation"](
                name.encode(), self.md.guid.encode(), res, False, True, False, False, None, 0,
                fmi3InstanceEnvironment(), self._cb, fmi3IntermediateUpdateCallback())
        assert self.c, "fmi3Instantiate failed"
        self.fmu.component = self.c
        self.nx = self.md.numberOfContinuousStates
        self.t = 0.0
        self.terminate_requested = False

    def _log(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self):
        return [m for s, _, m in self.messages if s >= 3]

    def _vrs(self, names_or_vrs):
        from fmpy.fmi3 import fmi3ValueReference
        vrs = [self.vr[n] if isinstance(n, str) else n for n in names_or_vrs]
        return (fmi3ValueReference * len(vrs))(*vrs), len(vrs)

    def set(self, values):
        """Set variables by name (each by its type); returns the statuses."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Int32
        out = []
        for name, value in values.items():
            v = self.vars[name]
            vrs, n = self._vrs([name])
            if v.type == "Float64":
                out.append(self.f["fmi3SetFloat64"](self.c, vrs, n, (fmi3Float64 * 1)(value), 1))
            elif v.type == "Int32":
                out.append(self.f["fmi3SetInt32"](self.c, vrs, n, (fmi3Int32 * 1)(int(value)), 1))
            else:
                out.append(self.f["fmi3SetBoolean"](self.c, vrs, n, (fmi3Boolean * 1)(bool(value)), 1))
        return out

    def get_status(self, fname, ctype, names_or_vrs):
        """(status, values) of fmi3Get<type> for names or value references."""
        vrs, n = self._vrs(names_or_vrs)
        buf = (ctype * n)()
        st = self.f[fname](self.c, vrs, n, buf, n)
        return st, list(buf)

    def get(self, *names):
        from fmpy.fmi3 import fmi3Float64
        st, values = self.get_status("fmi3GetFloat64", fmi3Float64, names)
        assert st == 0, f"fmi3GetFloat64 returned {STATUS[st]}: {self.errors()}"
        return values

    def init(self, params=(), start=0.0):
        """Parameters, initialization (and for ME the event update and continuous-time
        mode): the statuses of the sets, fmi3EnterInitializationMode, fmi3ExitInitializationMode."""
        st = self.set(dict(params))
        st.append(self.f["fmi3EnterInitializationMode"](self.c, False, 0.0, start, False, 0.0))
        st.append(self.f["fmi3ExitInitializationMode"](self.c))
        self.t = start
        if self.me:
            self.terminate_requested = self.update_discrete_states()[1]
            self.f["fmi3EnterContinuousTimeMode"](self.c)
        return st

    def update_discrete_states(self):
        """(status, terminateSimulation) of fmi3UpdateDiscreteStates."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        flags = [fmi3Boolean() for _ in range(5)]
        nxt = fmi3Float64()
        st = self.f["fmi3UpdateDiscreteStates"](self.c, *[ctypes.byref(b) for b in flags],
                                                ctypes.byref(nxt))
        return st, bool(flags[1].value)

    def step(self, h):
        """(status, terminateSimulation) of fmi3DoStep from the current time."""
        from fmpy.fmi3 import fmi3Boolean, fmi3Float64
        event, term, early, last = fmi3Boolean(), fmi3Boolean(), fmi3Boolean(), fmi3Float64()
        st = self.f["fmi3DoStep"](self.c, self.t, h, True, ctypes.byref(event), ctypes.byref(term),
                                  ctypes.byref(early), ctypes.byref(last))
        if st == 0:
            self.t += h
        return st, bool(term.value)

    def states(self, fname="fmi3GetContinuousStates"):
        """(status, values) of fmi3GetContinuousStates or fmi3GetContinuousStateDerivatives."""
        from fmpy.fmi3 import fmi3Float64
        buf = (fmi3Float64 * self.nx)()
        st = self.f[fname](self.c, buf, self.nx)
        return st, list(buf)

    def set_states(self, x):
        from fmpy.fmi3 import fmi3Float64
        return self.f["fmi3SetContinuousStates"](self.c, (fmi3Float64 * self.nx)(*x), self.nx)

    def free(self):
        if self.c:
            self.f["fmi3Terminate"](self.c)
            self.f["fmi3FreeInstance"](self.c)
            self.c = None


def staircase(inp):
    """A sampled input table (structured array with 'time') as a zero-order hold: fmpy treats
    the duplicated time stamps as input events (it stops, applies the new value, resets
    CVode), so Model Exchange sees exactly the held inputs.  (With the plain table fmpy
    applies continuous inputs only at output points and does not reset CVode, which makes
    the input timing solver-dependent.)"""
    out = np.zeros(2 * len(inp) - 1, dtype=inp.dtype)
    out[0::2] = inp
    out[1::2] = inp[:-1]
    out["time"][1::2] = inp["time"][1:]
    return out
def core_parameter_message(core_class, params):
    """The message a block's FMU logs for bad parameters: '<model name>: ' and the
    ParameterError the core raises for them (AssertionError if it accepts them)."""
    from ..contract import ParameterError
    try:
        core_class(params)
    except ParameterError as exc:
        return f"{core_class.interface.model_name}: {exc}"
    raise AssertionError(f"the core accepted {params}")


def assert_fmu_set(sim, fmu_set):
    """Fail unless every component of a loaded CoSimulation ``sim`` that is one of fltrack's
    blocks runs the FMU of ``fmu_set`` (fltrack/ssp/sets.py): the compiled FMU
    (modelIdentifier ``<model name>_compiled``) for a block the registry marks compiled in the
    compiled set, the Python FMU otherwise -- so that a test of the compiled set cannot pass
    on the Python FMUs by accident."""
    from ..blocks import by_model_name
    from ..ssp.sets import COMPILED
    seen = 0
    for name, info in sim.infos.items():
        block = by_model_name(info.model_name)
        if block is None:
            continue
        want = block.model_name + ("_compiled" if fmu_set == COMPILED and block.compiled else "")
        assert info.model_identifier == want, (
            f"component '{name}' runs {info.model_identifier}, not {want} ({fmu_set} set)")
        seen += 1
    assert seen, f"no component of fltrack's blocks in the system ({fmu_set} set)"


#: formations: the closest pair of vehicles stays above this [m], half the 10 m spacing
#: (system_tests/test_formation.py, docs/formation.md)
FORMATION_SAFETY = 5.0


def check_consensus_decay(t, shape, final):
    """A formation's shape error decays at least like e^(-0.25 t) (the virtual structure's
    slowest mode, real part -0.25, once the followers' estimates have converged) from its
    value at 10 s, with a factor 2 of margin for the oscillating envelope, and is below
    final over the last 10 s (t >= 30 s)."""
    import numpy as np
    s10 = shape[np.argmin(np.abs(t - 10.0))]
    after = t >= 10.0
    bound = 2.0 * s10 * np.exp(-0.25 * (t[after] - 10.0))
    assert np.all(shape[after] <= bound + 1e-4), (shape[after] / bound).max()
    assert shape[t >= 30.0].max() < final


def loop_blocks(vehicle="quadrotor"):
    """The registry's Blocks of one vehicle's loop (plant, exosystem, controller; the
    vehicle table, fltrack/ssp/vehicles.py): the blocks a test of that loop is about, not
    every block of fltrack.blocks.BLOCKS."""
    from ..blocks import block
    from ..ssp.vehicles import vehicle as entry
    return [block(n) for n in entry(vehicle).blocks.values()]


def core_only_fmu(src, dest, block="plant", keep=(), drop=(), me_only=False):
    """A copy of fltrack's FMU src at dest whose modelDescription.xml declares only the core
    of `block`'s contract (every variable of an optional extension deleted, except the names
    in keep; plus the names in drop deleted too, e.g. a core variable): a stand-in for a
    core-only FMU another tool exported.  FMI 2 and 3; the ModelStructure is rewritten (FMI
    2 indices renumbered, deleted dependencies removed).  The binary is unchanged: fltrack's
    FMUs (Python and compiled) map variables by value reference, so the variables left work
    as before and the deleted ones stay at their start values.  me_only: the CoSimulation
    element deleted too (an FMU with both interfaces becomes Model-Exchange-only).  Returns
    dest."""
    import re
    import xml.etree.ElementTree as ET
    from ..blocks import block as get_block
    iface = get_block(block).interface
    gone = {v.name for v in iface.variables if v.extension is not None} - set(keep) | set(drop)
    with zipfile.ZipFile(src) as zf:
        files = {i.filename: zf.read(i) for i in zf.infolist()}
    root = ET.fromstring(files["modelDescription.xml"])
    mv = root.find("ModelVariables")
    if me_only:
        if root.find("ModelExchange") is None:
            raise ValueError(f"{src} has no Model Exchange interface")
        root.remove(root.find("CoSimulation"))
    if root.get("fmiVersion") == "2.0":
        old = list(mv)
        index = {}
        for pos, el in enumerate(old, 1):
            if el.get("name") in gone:
                mv.remove(el)
            else:
                index[str(pos)] = str(len(index) + 1)
        for parent, unknown in [(p, u) for p in root.iter() for u in list(p)
                                if u.tag == "Unknown"]:
            if unknown.get("index") not in index:
                parent.remove(unknown)
                continue
            unknown.set("index", index[unknown.get("index")])
            deps = unknown.get("dependencies")
            if deps:
                kept = [index[d] for d in deps.split() if d in index]
                unknown.set("dependencies", " ".join(kept))
                kinds = unknown.get("dependenciesKind")
                if kinds:
                    kinds = [k for d, k in zip(deps.split(), kinds.split()) if d in index]
                    unknown.set("dependenciesKind", " ".join(kinds))
    else:
        vrs = set()
        for el in list(mv):
            if el.get("name") in gone:
                vrs.add(el.get("valueReference"))
                mv.remove(el)
        ms = root.find("ModelStructure")
        for el in list(ms):
            if el.get("valueReference") in vrs:
                ms.remove(el)
                continue
            deps = el.get("dependencies")
            if deps:
                kept = [d for d in deps.split() if d not in vrs]
                kinds = el.get("dependenciesKind")
                el.set("dependencies", " ".join(kept))
                if kinds:
                    el.set("dependenciesKind", " ".join(
                        k for d, k in zip(deps.split(), kinds.split()) if d not in vrs))
    text = ET.tostring(root, encoding="unicode")
    files["modelDescription.xml"] = ('<?xml version="1.0" encoding="UTF-8"?>\n'
                                     + re.sub(r"ns\d+:", "", text)).encode()
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return dest
