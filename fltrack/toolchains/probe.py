"""The probe gate of compliance.py: every capability flag that is true is exercised on a live
instance, for every interface the FMU has, in a child process (:func:`probe_findings`;
the child is ``python -m fltrack.toolchains.compliance probe ...``, :func:`probe_child`),
so an FMU that crashes cannot take the caller down."""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from .findings import (FMI3_FLAGS, SEVERAL, Finding, capability_flag, error_finding,
                       warning_finding)


# ---------------------------------------------------------------------- the probe (parent)
def probe_findings(path, timeout=120, retries=4):
    """The live probe of one FMU (:func:`probe_child`) in a child process.

    The child writes a line before and after each probe step; when it dies, the step it was
    in is named: "instantiating twice in one process crashed (signal 11)" is an error (a
    formation and the studies need several instances; stock pythonfmu 0.7.0 FMUs whose
    entry module defines nothing do this, docs/architecture.md).  The probe is then run
    again without that step, so the later steps still run (up to ``retries`` crashes;
    after a crash in an essential step -- instantiation, initialization -- nothing else can
    run).  A child that finished every step but died at exit gives a warning (results of a
    run are written before; the host process ends with a crash)."""
    crashes, skip = [], []
    for _ in range(retries + 1):
        status, lines, stderr = _run_child(path, skip, timeout)
        found = [Finding(**line["finding"]) for line in lines if "finding" in line]
        begun = {line["begin"]: line for line in lines if "begin" in line}
        ended = {line["end"] for line in lines if "end" in line}
        done = any("done" in line for line in lines)
        if status == 0 and done:
            return crashes + found
        open_steps = [begun[k] for k in begun if k not in ended]
        how = _how(status, timeout)
        if done:
            return crashes + found + [warning_finding("probe", f"the probe process {how} at exit, after "
                                                        "every probe step had finished (a host "
                                                        "using this FMU may end with a crash)")]
        if not open_steps:
            return crashes + found + [error_finding("probe", f"the probe process {how} outside a probe "
                                                      f"step: {stderr.strip()[-1500:] or 'no output'}")]
        step = open_steps[-1]
        crashes.append(error_finding("probe", f"{step['label']} {how}", stops_run=step["stops"]))
        if step["essential"]:
            return crashes + found
        skip.append(step["begin"])
    return crashes


def _how(status, timeout):
    if status is None:
        return f"did not answer in {timeout} s (killed)"
    if status < 0:
        return f"crashed (signal {-status})"
    return f"exited with status {status}"


def _run_child(path, skip, timeout):
    """(exit status or None on timeout, [JSON lines], stderr) of one child probe run."""
    with tempfile.TemporaryDirectory(prefix="fltrack_probe_") as tmp:
        out = Path(tmp) / "probe.jsonl"
        cmd = [sys.executable, "-m", "fltrack.toolchains.compliance", "probe", str(path),
               str(out), ",".join(skip)]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            status, stderr = proc.returncode, proc.stderr
        except subprocess.TimeoutExpired as exc:
            status, stderr = None, exc.stderr or ""
        lines = []
        if out.exists():
            for line in out.read_text(errors="replace").splitlines():
                try:
                    lines.append(json.loads(line))
                except ValueError:
                    pass  # a line cut by the crash
        return status, lines, stderr if isinstance(stderr, str) else stderr.decode(errors="replace")


# ---------------------------------------------------------------------- the probe (child)
class _Recorder:
    """The child's side of the protocol: one JSON object a line, flushed at once."""

    def __init__(self, out, skip):
        self.fh = open(out, "w", buffering=1)
        self.skip = set(skip)

    def emit(self, **obj):
        self.fh.write(json.dumps(obj) + "\n")
        self.fh.flush()

    def finding(self, f):
        self.emit(finding=f.to_json())


class _Step:
    """One probe step: announced before it runs (so that a crash names it), ended after.
    An exception inside is a failure of the step (an error finding); so is an error the FMU
    logged during the step while its calls returned OK (fltrack's masters stop there)."""

    def __init__(self, rec, api, key, label, stops=False, essential=False):
        self.rec, self.api, self.key, self.label = rec, api, f"{api.kind_key}.{key}", label
        self.stops, self.essential = stops, essential
        self.failed = False

    def __enter__(self):
        self.rec.emit(begin=self.key, label=self.label, stops=self.stops, essential=self.essential)
        self._mark = len(self.api.log_errors())
        return self

    def fail(self, message):
        self.failed = True
        self.rec.finding(error_finding("probe", message, stops_run=self.stops))

    def __exit__(self, typ, exc, tb):
        if isinstance(exc, Exception):
            self.fail(f"{self.label} failed: {exc}{self.api.log_text(self._mark)}")
        new = self.api.log_errors()[self._mark:]
        if new and not self.failed:
            self.fail(f"{self.label}: the FMU logged errors although its calls returned OK "
                      f"(fltrack's masters stop at a logged error): {new[:3]}")
        self.rec.emit(end=self.key)
        return isinstance(exc, Exception)


class _Api:
    """The calls of one interface of one FMU (FMI 2 or 3, CS or ME) behind one protocol."""

    def __init__(self, md, unzipdir, me):
        self.md, self.unzipdir, self.me = md, unzipdir, me
        self.v3 = md.fmiVersion.startswith("3.")
        self.iface = md.modelExchange if me else md.coSimulation
        self.kind = "Model Exchange" if me else "Co-Simulation"
        self.kind_key = "me" if me else "cs"
        real = ("Float64",) if self.v3 else ("Real",)
        scalars = [v for v in md.modelVariables if not getattr(v, "dimensions", None)]
        self.outs = [v.valueReference for v in scalars if v.causality == "output" and v.type in real]
        self.ins = [v.valueReference for v in scalars if v.causality == "input" and v.type in real]
        self.nx = md.numberOfContinuousStates if self.v3 else len(md.derivatives)
        self.flags = self._flags3(unzipdir) if self.v3 else None
        self._logs = []
        if not self.v3:
            from ..master.fmi_log import FmiLogger
            self.logger = FmiLogger()
        self.instances = []
        self.names = []

    def _flags3(self, unzipdir):
        """The interface's attributes read from the XML itself (fmpy keeps some FMI 3
        capability flags under their FMI 2 names and drops others)."""
        from xml.etree import ElementTree as ET
        root = ET.parse(Path(unzipdir) / "modelDescription.xml").getroot()
        tag = "ModelExchange" if self.me else "CoSimulation"
        return next((dict(el.attrib) for el in root if el.tag == tag), {})

    def name(self, flag):
        """A capability flag's name in this FMI version (given its FMI 2 name)."""
        return FMI3_FLAGS.get(flag, flag) if self.v3 else flag

    def flag(self, name):
        """A capability flag by its FMI 2 name (FMI 3: ...FMUState, ...Derivatives)."""
        if self.v3:
            return self.flags.get(self.name(name), "false") in ("true", "1")
        return capability_flag(self.iface, name)

    def max_output_derivative_order(self):
        if self.v3:
            return int(self.flags.get("maxOutputDerivativeOrder", 0) or 0)
        return int(getattr(self.iface, "maxOutputDerivativeOrder", 0) or 0)

    # logging
    def log_errors(self):
        if self.v3:
            return [m for log in self._logs for s, m in log.messages if s >= 3]
        return [m for name in self.names for _, m in self.logger.messages(name, "error")]

    def log_text(self, mark=0):
        new = self.log_errors()[mark:]
        return f" (logged: {new[:3]})" if new else ""

    # instances
    def new(self, name):
        """An instantiated instance."""
        if self.v3:
            from fmpy.fmi3 import FMU3Model, FMU3Slave
            log = _Log3()
            self._logs.append(log)
            fmu = (FMU3Model if self.me else FMU3Slave)(
                guid=self.md.guid, unzipDirectory=self.unzipdir,
                modelIdentifier=self.iface.modelIdentifier, instanceName=name)
            fmu.instantiate(loggingOn=True, logMessage=log)
        else:
            from fmpy.fmi2 import FMU2Model, FMU2Slave
            fmu = (FMU2Model if self.me else FMU2Slave)(
                guid=self.md.guid, unzipDirectory=self.unzipdir,
                modelIdentifier=self.iface.modelIdentifier, instanceName=name)
            self.logger.ensure()
            fmu.instantiate(callbacks=self.logger.callbacks, loggingOn=True)
        self.instances.append(fmu)
        self.names.append(name)
        return fmu

    def initialize(self, fmu):
        if self.v3:
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            if self.me:
                for _ in range(100):
                    if not fmu.updateDiscreteStates()[0]:
                        break
                fmu.enterContinuousTimeMode()
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            if self.me:
                for _ in range(100):
                    if not fmu.newDiscreteStates()[0]:
                        break
                fmu.enterContinuousTimeMode()

    def close(self, fmu):
        fmu.terminate()
        fmu.freeInstance()
        self.instances.remove(fmu)

    # values
    def outputs(self, fmu):
        if not self.outs:
            return []
        return list(fmu.getFloat64(self.outs) if self.v3 else fmu.getReal(self.outs))

    def states(self, fmu):
        """(states, derivatives) of an ME instance."""
        from ctypes import c_double
        n = max(self.nx, 1)
        x, dx = (c_double * n)(), (c_double * n)()
        if self.nx:
            fmu.getContinuousStates(x, self.nx)
            (fmu.getContinuousStateDerivatives if self.v3 else fmu.getDerivatives)(dx, self.nx)
        return list(x)[:self.nx], list(dx)[:self.nx]

    def snapshot(self, fmu):
        values = self.outputs(fmu)
        if self.me and self.nx:
            x, dx = self.states(fmu)
            values += x + dx
        return values

    def advance(self, fmu, t, h):
        """From t to t + h: a step (CS), or an explicit Euler step of the states (ME)."""
        if not self.me:
            fmu.doStep(t, h)
            return
        from ctypes import c_double
        fmu.setTime(t + h)
        if self.nx:
            x, dx = self.states(fmu)
            fmu.setContinuousStates((c_double * self.nx)(*[a + h * b for a, b in zip(x, dx)]),
                                    self.nx)

    def get_state(self, fmu):
        return fmu.getFMUState() if self.v3 else fmu.getFMUstate()

    def set_state(self, fmu, state):
        return fmu.setFMUState(state) if self.v3 else fmu.setFMUstate(state)

    def free_state(self, fmu, state):
        return fmu.freeFMUState(state) if self.v3 else fmu.freeFMUstate(state)

    def roundtrip(self, fmu, state):
        if self.v3:
            return fmu.deserializeFMUState(fmu.serializeFMUState(state))
        return fmu.deSerializeFMUstate(fmu.serializeFMUstate(state))

    def directional(self, fmu):
        if self.v3:
            return fmu.getDirectionalDerivative([self.outs[0]], [self.ins[0]], [1.0], 1)
        return fmu.getDirectionalDerivative([self.outs[0]], [self.ins[0]], [1.0])


class _Log3:
    """Collects an FMI 3 instance's log messages (the callback must outlive the instance)."""

    def __init__(self):
        self.messages = []

    def __call__(self, env, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace")))


def _probe_interface(rec, api):
    """The probe steps of one interface; findings and step marks go to rec.  Steps in
    rec.skip (they crashed in an earlier run) are left out."""
    import math
    k = api.kind
    h = 0.01

    def step(key, label, **kw):
        return _Step(rec, api, key, f"{k}: {label}", **kw)

    def wanted(key):
        return f"{api.kind_key}.{key}" not in rec.skip

    with step("instantiate", "instantiating", stops=True, essential=True) as s:
        fmu = api.new(f"probe_{api.kind_key}")
    if s.failed:
        return
    initialized = False
    try:
        with step("initialize", "initializing with the start values", stops=True,
                  essential=True) as s:
            api.initialize(fmu)
        if s.failed:
            return
        initialized = True
        t = 0.0
        if api.me:
            if wanted("states"):
                with step("states", "the continuous states and derivatives at the start",
                          stops=True) as s:
                    x, dx = api.states(fmu)
                    if not all(math.isfinite(a) for a in x + dx):
                        s.fail(f"{k}: the continuous states or their derivatives at the start "
                               f"are not finite{api.log_text()}")
        elif wanted("step"):
            with step("step", f"a first step of {h} s", stops=True) as s:
                api.advance(fmu, t, h)
                t += h
            if api.flag("canHandleVariableCommunicationStepSize") and not s.failed \
                    and wanted("variable-step"):
                with step("variable-step", "steps of 0.005 s and 0.02 s (declared "
                                           "canHandleVariableCommunicationStepSize)") as s:
                    for hv in (0.005, 0.02):
                        try:
                            api.advance(fmu, t, hv)
                            t += hv
                        except Exception as exc:
                            s.fail(f"{k}: declares canHandleVariableCommunicationStepSize but a "
                                   f"step of {hv} s failed: {exc}{api.log_text()}")
                            break
        if api.flag("canGetAndSetFMUstate") and wanted("fmu-state"):
            sk = api.flag("canSerializeFMUstate")
            get_set, ser = api.name("canGetAndSetFMUstate"), api.name("canSerializeFMUstate")
            fn = "fmi3SetFMUState" if api.v3 else "fmi2SetFMUstate"
            with step("fmu-state", "saving and restoring the FMU state (declared "
                                   f"{get_set}{', ' + ser if sk else ''})") as s:
                try:
                    state = api.get_state(fmu)
                    before = api.snapshot(fmu)
                    api.advance(fmu, t, h)
                    api.set_state(fmu, state)
                    if api.snapshot(fmu) != before:
                        s.fail(f"{k}: declares {get_set} but {fn} does not "
                               "restore the outputs (and states): fltrack's adaptive step would "
                               "compute wrong results")
                    if sk:
                        copy = api.roundtrip(fmu, state)
                        api.advance(fmu, t, h)
                        api.set_state(fmu, copy)
                        if api.snapshot(fmu) != before:
                            s.fail(f"{k}: declares {ser} but a deserialized state "
                                   "does not restore the outputs")
                    api.free_state(fmu, state)
                except Exception as exc:
                    s.fail(f"{k}: declares {get_set} (serialize: {sk}) but it failed: "
                           f"{exc}{api.log_text()} (fltrack's adaptive step would fail)")
        if not api.flag("canBeInstantiatedOnlyOncePerProcess") and wanted("second-instance"):
            with step("second-instance", "instantiating twice in one process", stops=True) as s:
                try:
                    other = api.new(f"probe_{api.kind_key}_2")
                    api.initialize(other)
                    api.close(other)
                except Exception as exc:
                    s.fail(f"{k}: does not declare canBeInstantiatedOnlyOncePerProcess but a "
                           f"second instance failed: {exc}{api.log_text()} ({SEVERAL})")
        if api.flag("providesDirectionalDerivative") and api.outs and api.ins \
                and wanted("directional"):
            with step("directional", "directional derivatives") as s:
                try:
                    api.directional(fmu)
                except Exception as exc:
                    s.fail(f"{k}: declares {api.name('providesDirectionalDerivative')} but it "
                           f"failed: {exc}")
        if not api.me and not api.v3 and capability_flag(api.iface, "canInterpolateInputs") and api.ins \
                and wanted("input-derivatives"):
            with step("input-derivatives", "fmi2SetRealInputDerivatives") as s:
                try:
                    fmu.setRealInputDerivatives([api.ins[0]], [1], [0.0])
                except Exception as exc:
                    s.fail(f"declares canInterpolateInputs but fmi2SetRealInputDerivatives "
                           f"failed: {exc}")
        order = api.max_output_derivative_order()
        if not api.me and order > 0 and api.outs and wanted("output-derivatives"):
            with step("output-derivatives", "output derivatives") as s:
                try:
                    if api.v3:
                        fmu.getOutputDerivatives([api.outs[0]], [1])
                    else:
                        fmu.getRealOutputDerivatives([api.outs[0]], [1])
                except Exception as exc:
                    fname = "fmi3GetOutputDerivatives" if api.v3 else "fmi2GetRealOutputDerivatives"
                    s.fail(f"declares maxOutputDerivativeOrder = {order} but {fname} failed: {exc}")
    finally:
        if not initialized:  # after a failed initialization only free, quietly
            for inst in list(api.instances):
                try:
                    inst.freeInstance()
                except Exception:
                    pass
        elif wanted("free"):
            with step("free", "terminating and freeing the instances"):
                for inst in list(api.instances):
                    api.close(inst)
    if initialized and not api.flag("canBeInstantiatedOnlyOncePerProcess") and wanted("again"):
        with step("again", "instantiating again after freeing the first instance",
                  stops=True) as s:
            try:
                again = api.new(f"probe_{api.kind_key}_3")
                api.initialize(again)
                api.advance(again, 0.0, h)
                api.close(again)
            except Exception as exc:
                s.fail(f"{k}: instantiating again after freeing the first instance failed: "
                       f"{exc}{api.log_text()} ({SEVERAL})")


def probe_child(path, out, skip=()):
    """The child: probe every interface of the FMU at path, writing to the file out."""
    from fmpy import extract, read_model_description
    rec = _Recorder(out, skip)
    md = read_model_description(str(path), validate=False)
    unzipdir = extract(str(path))
    for me, iface in ((False, md.coSimulation), (True, md.modelExchange)):
        if iface is not None:
            _probe_interface(rec, _Api(md, unzipdir, me))
    rec.emit(done=True)
    rec.fh.close()
