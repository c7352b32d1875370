"""The strict fixture (system_tests/fixtures/strict/, issue 26): a C FMU, FMI 2.0 and FMI 3.0,
Model Exchange and Co-Simulation in one binary, that returns fmi2Error / fmi3Error on every
call its current state does not allow under the standards' state machines -- including a
variable set with a causality / variability / initial the state does not allow -- and logs
"<function>: illegal ..." naming the rule.  First the fixture itself through fmpy's raw
functions (it really refuses), then every master and command of fltrack running it in every
mode and FMI version with the log checked clean and the numbers checked against the exact
solution.

The model (strict.h): x' = -k x + u, x(0) = x0; z = x - x_th a state event (`below` flips,
`crossings` counts); time events at j*period (`ticks` counts; y_held := ud there); o_world =
w x element-wise (an array in FMI 3); a terminate request at t_end unless request_terminate
is false.  With u = 0: x = x0 e^(-k t), the crossing at t* = ln(x0/x_th)/k.  The parameters
below put no time event, crossing or t_end on the 0.1 s output grid, so every recorded row
has one exact value (no left/right-limit ambiguity).

Bounds: Co-Simulation integrates in closed form (u held), so its rows are exact to
rounding: 1e-12 (20 steps of a product of exponentials, ~1e-15 each).  The masters' ME
integrations are DOP853: a stable scalar linear ODE's global error stays within a small
multiple of the tolerance per integration interval (the solver restarts at every event, 8
intervals over 2 s), so 100 x the tolerance: 1e-8 at fltrack's --model-exchange default
rtol = atol = 1e-10, 1e-6 at the ME-in-co-simulation default rtol = atol = 1e-8.
"""
import ctypes
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (FMU2Model, fmi2Boolean, fmi2EventInfo, fmi2Integer, fmi2ModelExchange,
                       fmi2Real, fmi2ValueReference)
from fmpy import fmi3
from fmpy.fmi3 import fmi3Float64, fmi3InstanceEnvironment, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from fltrack.cli import main
from fltrack.master.fmi_log import FmiLogger
from fltrack.ssp import ComponentDef, Connection, Parameter, SystemDef
from fltrack.ssp.files import ssd_bytes
from fltrack.studies.results import Results
from fltrack.testing import Fmu3Runner, FmuRunner, build_fixture

FIXTURE = Path(__file__).parent / "fixtures" / "strict"
K, X0, X_TH, PERIOD, T_END, UD = 1.5, 2.0, 0.5, 0.37, 1.25, 0.25
T_CROSS = math.log(X0 / X_TH) / K          # 0.924 s
STOP, H = 2.0, 0.1
PARAMS = {"k": K, "x0": X0, "period": PERIOD, "request_terminate": False}
MODES = ("cs", "me_in_cs", "model_exchange")
VERSIONS = ("2", "3")
BOUND = {"cs": 1e-12, "me_in_cs": 1e-6, "model_exchange": 1e-8}


def x_exact(t):
    return X0 * np.exp(-K * np.asarray(t, float))


def ticks_exact(t):
    return np.floor(np.asarray(t, float) / PERIOD + 1e-12)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="session")
def strict_fmus(tmp_path_factory):
    """{"2": strict.fmu, "3": strict3.fmu}, compiled once per session (-Wall -Wextra -Werror)."""
    folder = tmp_path_factory.mktemp("strict")
    return {"2": build_fixture(FIXTURE, folder), "3": build_fixture(FIXTURE, folder, fmi3=True)}


@pytest.fixture(scope="session")
def scenario(strict_fmus, tmp_path_factory):
    """scenario(version, name, comps={"s": PARAMS}, connections=(), record=(), me=()) -> the
    path of a scenario TOML whose system holds the strict FMU of that FMI version once per
    entry of comps (with those parameters), connected as given; me: components stepped
    through their Model Exchange interface in the co-simulation."""
    folder = tmp_path_factory.mktemp("strict-scenarios")
    for fmu in strict_fmus.values():
        shutil.copyfile(fmu, folder / fmu.name)

    def make(version, name, comps=None, connections=(), record=(), me=()):
        fmu = folder / strict_fmus[version].name
        comps = comps or {"s": PARAMS}
        types = {bool: "Boolean", int: "Integer", float: "Real"}
        sysdef = SystemDef(name, [ComponentDef(c, fmu.name, fmu, parameters={
            k: Parameter(types[type(v)], v) for k, v in p.items()}) for c, p in comps.items()],
            [Connection(*c) for c in connections])
        (folder / f"{name}.ssd").write_bytes(ssd_bytes(sysdef))
        text = (f'description = "strict fixture"\nsystem = "{name}.ssd"\n\n[experiment]\n'
                f"start = 0.0\nstop = {STOP}\nstep = {H}\noutput_interval = {H}\n\n"
                f"[record]\nvariables = {json.dumps(list(record))}\n")
        for c in me:
            text += f'\n[components.{c}]\ninterface = "me"\n'
        toml = folder / f"{name}.toml"
        toml.write_text(text)
        return toml

    return make


@pytest.fixture
def fmu_log(monkeypatch):
    """Every message any FMU logs into fltrack's loggers during the test (instance, status,
    text): the masters' FmiLogger.record, spied on."""
    seen = []
    record = FmiLogger.record

    def spy(self, instance, status, message):
        seen.append((instance.decode(errors="replace") if instance else "", status,
                     message.decode(errors="replace") if message else ""))
        return record(self, instance, status, message)

    monkeypatch.setattr(FmiLogger, "record", spy)
    return seen


def assert_clean(log, text=""):
    """No FMU message of status error or worse, none naming a broken rule, and no refusal or
    traceback in the command's output."""
    bad = [m for m in log if m[1] >= 3 or "illegal" in m[2]]
    assert not bad, bad
    assert "illegal" not in text and "Traceback" not in text, text[-3000:]


def run_cli(capsys, *args):
    """(exit status, stdout + stderr) of `fltrack ARGS` in this process."""
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out + out.err


def run_mode(capsys, toml, mode, out):
    """`fltrack run` of toml in one of MODES into out: (exit status, output text, summary)."""
    args = ["run", toml, "--out", out, "--no-plots", "--force"]
    if mode == "model_exchange":
        args.append("--model-exchange")
    rc, text = run_cli(capsys, *args)
    summary = json.loads((Path(out) / "summary.json").read_text())
    return rc, text, summary


def scenario_for(scenario, version, mode, name, record, comps=None):
    return scenario(version, f"{name}_{mode}_{version}", comps=comps, record=record,
                    me=("s",) if mode == "me_in_cs" else ())


# ------------------------------------------------------------------ the fixture itself
@pytest.mark.parametrize("version", VERSIONS)
def test_the_fixture_is_a_valid_fmu_and_fmpy_runs_it_exactly(strict_fmus, version):
    """fmpy validates both model descriptions, and fmpy's own simulate_fmu (an importer
    outside fltrack) runs both interfaces without one refused call: CS to rounding, CVode at
    rtol 1e-8 to 1e-5 (its global error over 2 s of a decaying exponential)."""
    fmu = strict_fmus[version]
    assert validate_fmu(str(fmu)) == []
    for fmi_type, bound in (("CoSimulation", 1e-12), ("ModelExchange", 1e-5)):
        msgs = []
        r = simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=STOP, output_interval=H,
                         relative_tolerance=1e-8, start_values=PARAMS,
                         output=["x", "ticks", "crossings", "below", "y_held"],
                         logger=lambda *a: msgs.append(a[-1]))
        assert not [m for m in msgs if b"illegal" in m], msgs
        grid = np.abs(r["time"] / H - np.round(r["time"] / H)) < 1e-9  # fmpy adds event rows
        t = r["time"][grid]
        assert t[-1] == pytest.approx(STOP) and len(t) >= 21
        assert np.abs(r["x"][grid] - x_exact(t)).max() <= bound * X0, fmi_type
        assert np.array_equal(r["ticks"][grid], ticks_exact(t)), fmi_type
        assert np.array_equal(r["below"][grid], t > T_CROSS)
        assert np.array_equal(r["crossings"][grid], (t > T_CROSS).astype(int))
        assert np.all(r["y_held"] == UD)


class Fmi2Me:
    """A raw FMI 2 Model Exchange instance of the strict FMU (every status returned, every
    message kept in an FmiLogger)."""

    def __init__(self, fmu, name="me2"):
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu)),
                             modelIdentifier="strict", instanceName=name)
        self.f, self.name, self.logger = self.fmu._functions, name, FmiLogger()
        self.logger.ensure()
        self.c = self.f["fmi2Instantiate"](name.encode(), fmi2ModelExchange, md.guid.encode(),
                                           b"", ctypes.byref(self.logger.callbacks), 0, 1)
        assert self.c

    def __call__(self, fname, *args):
        return self.f[fname](self.c, *args)

    def set_real(self, name, value):
        return self("fmi2SetReal", (fmi2ValueReference * 1)(self.vr[name]), 1, (fmi2Real * 1)(value))

    def vec(self, fname, n=1):
        buf = (fmi2Real * n)()
        return self(fname, buf, n), list(buf)

    def update(self):
        info = fmi2EventInfo()
        return self("fmi2NewDiscreteStates", ctypes.byref(info)), info

    def errors(self):
        return " | ".join(m for _, m in self.logger.messages(self.name, "error"))


def test_fmi2_model_exchange_refuses_every_call_its_state_does_not_allow(strict_fmus):
    """Each wrong call returns fmi2Error and logs the rule; the right calls in between return
    fmi2OK (so the refusals are about the state, not a broken instance)."""
    m = Fmi2Me(strict_fmus["2"])
    ok, err = 0, 3

    def refused(status, *words):
        text = m.errors()
        m.logger.clear()
        assert status == err and all(w in text for w in words), (status, text)

    refused(m("fmi2EnterInitializationMode"), "fmi2EnterInitializationMode",
            "before fmi2SetupExperiment")
    refused(m("fmi2GetReal", (fmi2ValueReference * 1)(m.vr["x"]), 1, (fmi2Real * 1)()),
            "fmi2GetReal: illegal call in state Instantiated")
    refused(m.set_real("x", 3.0), "illegal to set 'x'", "initial calculated")
    assert m("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == ok
    assert m.set_real("k", K) == ok and m.set_real("x0", X0) == ok
    assert m("fmi2EnterInitializationMode") == ok
    refused(m.vec("fmi2GetDerivatives")[0], "fmi2GetDerivatives: illegal call in state "
            "Initialization Mode (allowed: Event Mode, Continuous-Time Mode, Terminated)")
    refused(m("fmi2SetTime", 0.0), "fmi2SetTime: illegal call in state Initialization Mode")
    assert m.vec("fmi2GetContinuousStates") == (ok, [X0])
    assert m("fmi2ExitInitializationMode") == ok                       # -> Event Mode
    refused(m.set_real("k", 2.0), "illegal to set 'k' (causality parameter, variability "
            "fixed) in state Event Mode (settable there: inputs and tunable parameters)")
    refused(m("fmi2EnterContinuousTimeMode"), "no fmi2NewDiscreteStates since entering Event Mode")
    do_step = m.fmu.dll.fmi2DoStep       # not bound by fmpy's FMU2Model
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    refused(do_step(m.c, 0.0, 0.1, 1), "fmi2DoStep: illegal call for a Model Exchange instance")
    assert m.update()[0] == ok
    assert m.set_real("ud", 0.75) == ok                                # discrete input, Event Mode
    refused(m("fmi2EnterContinuousTimeMode"), "'ud' was changed after the last fmi2NewDiscreteStates")
    status, info = m.update()
    assert status == ok and info.nextEventTimeDefined and info.nextEventTime == 0.5  # the default period
    assert m("fmi2EnterContinuousTimeMode") == ok                      # -> Continuous-Time Mode
    refused(m.set_real("ud", 1.0), "illegal to set 'ud' (causality input, variability discrete) "
            "in state Continuous-Time Mode (settable there: continuous inputs only)")
    assert m.set_real("u", 0.5) == ok                                  # continuous input
    refused(m.update()[0], "fmi2NewDiscreteStates: illegal call in state Continuous-Time Mode")
    n = fmi2Integer()
    refused(m("fmi2SetInteger", (fmi2ValueReference * 1)(m.vr["ticks"]), 1, ctypes.byref(n)),
            "fmi2SetInteger: illegal call in state Continuous-Time Mode")
    assert m("fmi2SetTime", 0.6) == ok and m("fmi2SetContinuousStates", (fmi2Real * 1)(1.0), 1) == ok
    enter, term = fmi2Boolean(), fmi2Boolean()
    refused(m("fmi2CompletedIntegratorStep", 1, ctypes.byref(enter), ctypes.byref(term)),
            "passed the time event at t = 0.5")
    assert m("fmi2SetTime", 0.5) == ok and m("fmi2EnterEventMode") == ok
    assert m.update()[0] == ok and m("fmi2Terminate") == ok
    refused(m("fmi2SetTime", 0.5), "illegal call in state Terminated")
    refused(m.set_real("u", 0.0), "fmi2SetReal: illegal call in state Terminated")  # continuous input
    assert m.vec("fmi2GetDerivatives") == (ok, [pytest.approx(-K * 1.0 + 0.5)])    # gets: fine
    m("fmi2FreeInstance")


def test_fmi2_co_simulation_refuses_parameters_after_initialization_and_ends_at_t_end(strict_fmus):
    """fmi2SetReal on a parameter after initialization is refused (rule logged); the terminate
    request: fmi2DoStep across t_end integrates to t_end and returns fmi2Discard,
    fmi2Terminated is true, fmi2LastSuccessfulTime is t_end, and another fmi2DoStep is
    refused (Step Failed allows none)."""
    r = FmuRunner(strict_fmus["2"], "cs2")
    assert r.init(k=K, x0=X0) == [0, 0, 0, 0, 0]
    assert r.set(k=3.0) == [3]
    text = " ".join(m for _, m in r.messages("error"))
    assert "fmi2SetReal: illegal to set 'k' (causality parameter, variability fixed) in state " \
           "Step Complete (settable there: inputs and tunable parameters)" in text, text
    assert r.set(u=0.0, ud=0.5) == [0, 0]                                 # inputs: fine
    for _ in range(12):
        assert r.step(H) == 0
    assert r.step(H) == 2                                               # 1.2 -> 1.3 crosses 1.25
    assert r.terminated() == (0, True)
    last = fmi2Real()
    assert r.f["fmi2GetRealStatus"](r.c, 2, ctypes.byref(last)) == 0    # fmi2LastSuccessfulTime
    assert last.value == pytest.approx(T_END, abs=1e-12)
    assert r.get("x") == [pytest.approx(x_exact(T_END), rel=1e-12)]
    assert r.f["fmi2DoStep"](r.c, T_END, H, 1) == 3
    assert "fmi2DoStep: illegal call in state Step Failed" in " ".join(m for _, m in r.messages("error"))
    r.free()


def test_fmi3_refuses_set_time_in_initialization_and_wrong_variables(strict_fmus):
    """fmi3SetTime in Initialization Mode -> fmi3Error with the rule; a parameter set after
    initialization, a discrete input in Continuous-Time Mode, an array read with the wrong
    number of values, fmi3DoStep in ME and fmi3SetTime in CS are refused; Event Mode in
    Co-Simulation and Scheduled Execution cannot be instantiated (named)."""
    m = Fmu3Runner(strict_fmus["3"], "me3", me=True)
    assert m.set({"k": K, "x0": X0}) == [0, 0]
    assert m.f["fmi3EnterInitializationMode"](m.c, False, 0.0, 0.0, False, 0.0) == 0
    assert m.f["fmi3SetTime"](m.c, 0.0) == 3
    assert m.errors()[-1] == ("fmi3SetTime: illegal call in state Initialization Mode "
                              "(allowed: Event Mode, Continuous-Time Mode)")
    assert m.f["fmi3ExitInitializationMode"](m.c) == 0
    assert m.update_discrete_states() == (0, False)
    assert m.f["fmi3EnterContinuousTimeMode"](m.c) == 0
    assert m.set({"x0": 1.0}) == [3] and "illegal to set 'x0'" in m.errors()[-1]
    assert m.set({"ud": 1.0}) == [3]
    assert "'ud' (causality input, variability discrete) in state Continuous-Time Mode" in m.errors()[-1]
    vr = (ctypes.c_uint32 * 1)(m.vr["o_world"])
    buf = (fmi3Float64 * 3)()
    assert m.f["fmi3GetFloat64"](m.c, vr, 1, buf, 1) == 3
    assert "nValues = 1, but the 1 variables have 3 values" in m.errors()[-1]
    assert m.f["fmi3GetFloat64"](m.c, vr, 1, buf, 3) == 0
    assert list(buf) == pytest.approx([X0, 2 * X0, 3 * X0], rel=1e-15)
    flags = [ctypes.c_bool() for _ in range(3)]
    assert m.f["fmi3DoStep"](m.c, 0.0, 0.1, True, *[ctypes.byref(b) for b in flags],
                             ctypes.byref(fmi3Float64())) == 3
    assert "fmi3DoStep: illegal call for a Model Exchange instance" in m.errors()[-1]
    m.free()
    cs = Fmu3Runner(strict_fmus["3"], "cs3")
    assert cs.f["fmi3SetTime"](cs.c, 0.0) == 3
    assert "fmi3SetTime: illegal call for a Co-Simulation instance" in cs.errors()[-1]
    cs.free()
    msgs = []
    cb = fmi3LogMessageCallback(lambda env, st, cat, msg: msgs.append(msg.decode()))
    md = read_model_description(str(strict_fmus["3"]))
    f = cs.f
    assert not f["fmi3InstantiateCoSimulation"](b"ev", md.guid.encode(), b"", False, True, True,
                                                False, None, 0, fmi3InstanceEnvironment(), cb,
                                                fmi3.fmi3IntermediateUpdateCallback())
    assert not f["fmi3InstantiateScheduledExecution"](b"se", md.guid.encode(), b"", False, True,
                                                      fmi3InstanceEnvironment(), cb,
                                                      fmi3.fmi3ClockUpdateCallback(),
                                                      fmi3.fmi3LockPreemptionCallback(),
                                                      fmi3.fmi3UnlockPreemptionCallback())
    assert "eventModeUsed = true" in msgs[0] and "no ScheduledExecution interface" in msgs[1]


def test_fmi3_co_simulation_terminate_request(strict_fmus):
    """fmi3DoStep across t_end stops there: terminateSimulation, lastSuccessfulTime = t_end,
    x exact; the next fmi3DoStep is refused naming the request."""
    r = Fmu3Runner(strict_fmus["3"], "cs3t")
    assert r.init({"k": K, "x0": X0}) == [0, 0, 0, 0]
    for _ in range(12):
        assert r.step(H) == (0, False)
    assert r.step(H) == (0, True)
    assert r.get("x") == [pytest.approx(x_exact(T_END), rel=1e-12)]
    assert r.get("time") == [pytest.approx(T_END, abs=1e-12)]
    assert r.step(H)[0] == 3
    assert "requested the end of the simulation at t = 1.25" in r.errors()[-1]
    r.free()


# ------------------------------------------------------------------ fltrack's masters and commands
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode", MODES)
def test_run_follows_the_standard_and_meets_the_exact_solution(scenario, capsys, fmu_log,
                                                               tmp_path, mode, version):
    """`fltrack run` in each mode: exit 0, status completed, no refused call, x against
    x0 e^(-k t) within the mode's bound, y_held = ud (the discrete input, unconnected)."""
    toml = scenario_for(scenario, version, mode, "plain", ["s.x", "s.y_held"])
    rc, text, summary = run_mode(capsys, toml, mode, tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "completed", text[-2000:]
    if mode == "model_exchange":
        assert "model exchange (DOP853, rtol 1e-10, atol 1e-10)" in text
    else:      # the interface the mode is about was the one stepped
        assert summary["components"] == {"s": {"cs": f"cs{version}", "me_in_cs": "me"}[mode]}
    res = Results(tmp_path / "out" / "results.csv")
    assert len(res.time) == 21 and res.time[-1] == pytest.approx(STOP)
    assert np.abs(res["s.x"] - x_exact(res.time)).max() <= BOUND[mode] * X0
    assert np.all(res["s.y_held"] == UD)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode", MODES)
def test_integer_and_boolean_outputs_are_recorded(scenario, capsys, fmu_log, tmp_path, mode,
                                                  version):
    """The Integer counters (time events, state events) and the Boolean output are recorded
    exactly: ticks = floor(t / period), one crossing at t* = ln(x0/x_th)/k, below = t > t*."""
    toml = scenario_for(scenario, version, mode, "discrete", ["s.ticks", "s.crossings", "s.below"])
    rc, text, summary = run_mode(capsys, toml, mode, tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "completed", text[-2000:]
    res = Results(tmp_path / "out" / "results.csv")
    t = res.time
    assert len(t) == 21
    assert np.array_equal(res["s.ticks"], ticks_exact(t))
    assert np.array_equal(res["s.crossings"], (t > T_CROSS).astype(float))
    assert np.array_equal(res["s.below"], (t > T_CROSS).astype(float))


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode", MODES)
def test_array_parameter_set_and_array_output_recorded_element_wise(scenario, capsys, fmu_log,
                                                                    tmp_path, mode, version):
    """w[2] = -4 set by name (FMI 3: one element of the array parameter w), o_world[1..3]
    recorded (FMI 3: the elements of the array output): o_world[i] = w[i] x."""
    w = (1.0, -4.0, 3.0)
    toml = scenario_for(scenario, version, mode, "arrays",
                        [f"s.o_world[{i}]" for i in (1, 2, 3)], comps={"s": {**PARAMS, "w[2]": w[1]}})
    rc, text, summary = run_mode(capsys, toml, mode, tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "completed", text[-2000:]
    res = Results(tmp_path / "out" / "results.csv")
    for i in (1, 2, 3):
        err = np.abs(res[f"s.o_world[{i}]"] - w[i - 1] * x_exact(res.time)).max()
        assert err <= BOUND[mode] * X0 * abs(w[i - 1]), (i, err)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode", MODES)
def test_a_terminate_request_ends_the_run_normally(scenario, capsys, fmu_log, tmp_path, mode,
                                                   version):
    """request_terminate (t_end = 1.25 s, inside the step 1.2 -> 1.3): exit 0, status
    "terminated" with the time and the FMU's message, every completed row kept (the last at
    1.2 s, or at t_end), each exact."""
    toml = scenario_for(scenario, version, mode, "terminate", ["s.x"],
                        comps={"s": {**PARAMS, "request_terminate": True}})
    rc, text, summary = run_mode(capsys, toml, mode, tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "terminated", text[-2000:]
    said = text + json.dumps(summary)
    assert "1.25" in said and "t_end" in said      # the time, and the FMU's message (both
                                                   # of its messages name t_end)
    res = Results(tmp_path / "out" / "results.csv")
    assert 1.2 - 1e-9 <= res.time[-1] <= T_END + 1e-9 and len(res.time) >= 13, res.time[-3:]
    assert np.abs(res["s.x"] - x_exact(res.time)).max() <= BOUND[mode] * X0


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_two_in_series(scenario, capsys, fmu_log, tmp_path, version):
    """`fltrack run --model-exchange`: a.x drives b's discrete input ud and a.o_world[1]
    (= a.x, w[1] = 1; FMI 3: an array element) b's continuous input u.  Then x_b' = -k x_b +
    x0 e^(-k t): x_b = x0 (1 + t) e^(-k t); b.y_held = a.x at b's last time event (x0 from
    initialization, before the first), which b sees only if its discrete input is set in
    Event Mode.  Only Real variables recorded: the Integer/Boolean ones have their own test."""
    toml = scenario(version, f"series_{version}", comps={"a": PARAMS, "b": PARAMS},
                    connections=[("a", "x", "b", "ud"), ("a", "o_world[1]", "b", "u")],
                    record=["a.x", "b.x", "b.y_held"])
    rc, text, summary = run_mode(capsys, toml, "model_exchange", tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "completed", text[-2000:]
    res = Results(tmp_path / "out" / "results.csv")
    t = res.time
    assert len(t) == 21
    bound = BOUND["model_exchange"] * X0
    assert np.abs(res["a.x"] - x_exact(t)).max() <= bound
    assert np.abs(res["b.x"] - x_exact(t) * (1 + t)).max() <= bound
    last_tick = ticks_exact(t) * PERIOD
    assert np.abs(res["b.y_held"] - x_exact(last_tick)).max() <= bound


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("mode", ("cs", "me_in_cs"))
def test_co_simulation_two_in_series(scenario, capsys, fmu_log, tmp_path, mode, version):
    """The same series in the co-simulation (Gauss-Seidel, a stepped first; with me_in_cs
    both through their ME interface): over each step t_k -> t_k+1 b's inputs hold a's
    outputs at t_k+1, so x_b follows the exact zero-order-hold recursion x <- c + (x - c)
    e^(-k h), c = a.x(t_k+1) / k, and b's tick inside a step samples the held ud = a.x at
    that step's end.  Bounds: the mode's (the recursion is exact for held inputs)."""
    toml = scenario(version, f"cs_series_{mode}_{version}", comps={"a": PARAMS, "b": PARAMS},
                    connections=[("a", "x", "b", "ud"), ("a", "o_world[1]", "b", "u")],
                    record=["a.x", "b.x", "b.y_held"], me=("a", "b") if mode == "me_in_cs" else ())
    rc, text, summary = run_mode(capsys, toml, mode, tmp_path / "out")
    assert_clean(fmu_log, text)
    assert rc == 0 and summary["status"] == "completed", text[-2000:]
    res = Results(tmp_path / "out" / "results.csv")
    t = res.time
    assert len(t) == 21
    xa = x_exact(t)
    xb = [X0]
    for k in range(len(t) - 1):
        c = xa[k + 1] / K
        xb.append(c + (xb[-1] - c) * math.exp(-K * H))
    bound = BOUND[mode] * X0
    assert np.abs(res["a.x"] - xa).max() <= bound
    assert np.abs(res["b.x"] - np.array(xb)).max() <= bound
    step_end = np.ceil(ticks_exact(t) * PERIOD / H - 1e-9) * H     # 0 before the first tick
    assert np.abs(res["b.y_held"] - x_exact(step_end)).max() <= bound


@pytest.mark.parametrize("version", VERSIONS)
def test_verify_against_coupled_model_exchange(scenario, capsys, fmu_log, tmp_path, version):
    """`fltrack verify`: the co-simulation (exact) against the coupled-ME reference (DOP853 at
    1e-10): the deviation on o_world is the reference's own error, within 1e-8 * |w| x0 at
    every step and algorithm."""
    toml = scenario(version, f"verify_{version}")
    rc, text = run_cli(capsys, "verify", toml, "--out", tmp_path / "v", "--steps", 0.1, 0.05,
                       "--force")
    assert_clean(fmu_log, text)
    assert rc == 0, text[-2000:]
    report = json.loads((tmp_path / "v" / "verify.json").read_text())
    assert report["reference"]["kind"] == "model_exchange"
    devs = [row["max_dev_o"] for rows in report["table"].values() for row in rows]
    assert len(devs) == 4 and all(row["stable"] for rows in report["table"].values() for row in rows)
    assert max(devs) <= 1e-8 * 3 * X0, devs


def _cs_scenario(scenario, name):
    return scenario("2", name, record=["s.x", "s.o_world[3]"])


def _check_cs_csv(csv_path, n=21):
    res = Results(csv_path)
    assert len(res.time) == n and res.time[-1] == pytest.approx(STOP)
    assert np.abs(res["s.x"] - x_exact(res.time)).max() <= 1e-12 * X0
    assert np.abs(res["s.o_world[3]"] - 3 * x_exact(res.time)).max() <= 3e-12 * X0


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_fmi2_cs_packed_and_run_by_libcosim_and_ecos(scenario, capsys, tmp_path, tool):
    """`fltrack pack` then libcosim / ecos (FMI 2.0 CS only) step the packed fixture: they
    finish (libcosim stops on an FMU error; ecos discards statuses, so its numbers are the
    check) and every step equals the exact solution."""
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_libcosim
    toml = _cs_scenario(scenario, f"pack_{tool}")
    rc, text = run_cli(capsys, "pack", toml, "--out", tmp_path / "s.ssp", "--force")
    assert rc == 0 and "illegal" not in text, text
    run = run_libcosim if tool == "libcosim" else run_ecos
    run(tmp_path / "s.ssp", H, STOP, ["s.x", "s.o_world[3]"], tmp_path / "r.csv")
    _check_cs_csv(tmp_path / "r.csv")


def test_fmi2_cs_in_the_c_host(scenario, tmp_path):
    """fltrack's plain-C FMI 2 host: exit 0 (it fails on any error status or error message),
    nothing refused on its stderr, every row exact."""
    from fltrack.toolchains.c_host import compile_host, run_host, write_plan
    toml = _cs_scenario(scenario, "c_host")
    plan, _ = write_plan(toml, tmp_path / "plan.txt", tmp_path / "unzipped", step=H, stop=STOP)
    run = run_host(compile_host(tmp_path), plan, tmp_path / "host.csv")
    assert run.returncode == 0 and "illegal" not in run.stderr, run.stderr
    _check_cs_csv(tmp_path / "host.csv")


def test_fmi2_cs_in_the_container(scenario, tmp_path):
    """The container FMU (fltrack container) of the one-component system, run by fmpy: no
    message of the nested fixture names a broken rule, every row exact."""
    from fltrack.studies.scenario import load_scenario
    from fltrack.toolchains.container import build_container
    sc = load_scenario(str(_cs_scenario(scenario, "container")))
    path = build_container(sc.system, sc.parameter_sets(), H, tmp_path / "c.fmu",
                           record=["s.x", "s.o_world[3]"], stop=STOP)
    msgs = []
    r = simulate_fmu(str(path), stop_time=STOP, output_interval=H,
                     logger=lambda *a: msgs.append(a[-1]), debug_logging=True)
    assert not [m for m in msgs if b"illegal" in m or b"rror" in m], msgs
    assert len(r) == 21
    assert np.abs(r["s.x"] - x_exact(r["time"])).max() <= 1e-12 * X0
    assert np.abs(r["s.o_world[3]"] - 3 * x_exact(r["time"])).max() <= 3e-12 * X0
