"""Compliance gates for FMUs: tools nobody on this project wrote, and an audit of what the
model description promises.

* ``fmpy validate`` (schema, names, ModelStructure, start values, units),
* ``fmutool -check`` (fmu-manipulation-toolbox: generic conformity and semantic checks),
* ``audit``: every output listed in ModelStructure/Outputs and /InitialUnknowns; every
  variable described, every Real with a unit; and every capability flag that is true is
  probed on a live instance (FMU state get/set/serialize, variable step size, several
  instances per process, directional derivatives, input/output derivatives), so a
  declared capability the FMU does not implement fails.  FMI 2.0 Co-Simulation and FMI 3.0
  (Co-Simulation and Model Exchange) FMUs are probed on a live instance.
"""
import re
import subprocess
import sys
from pathlib import Path

CAPABILITIES = ("canGetAndSetFMUstate", "canSerializeFMUstate",
                "canHandleVariableCommunicationStepSize", "canBeInstantiatedOnlyOncePerProcess",
                "providesDirectionalDerivative", "canInterpolateInputs", "maxOutputDerivativeOrder")


def fmpy_problems(path):
    from fmpy.validation import validate_fmu
    return [f"fmpy validate: {p}" for p in validate_fmu(str(path))]


def fmutool_problems(path):
    """Problems reported by `fmutool -input FMU -check` (fmu-manipulation-toolbox)."""
    exe = Path(sys.executable).with_name("fmutool")
    if not exe.exists():
        return ["fmutool not installed: pip install fmu-manipulation-toolbox"]
    proc = subprocess.run([str(exe), "-input", str(path), "-check"], capture_output=True,
                          text=True, timeout=300)
    text = proc.stdout + proc.stderr
    problems = [f"fmutool: {line.strip()}" for line in text.splitlines()
                if re.search(r"\b(ERROR|CRITICAL)\b", line)]
    if "seems to be compliant" not in text or "No semantic error" not in text:
        problems.append("fmutool: no conformity/semantic verdict in its output:\n" + text[-2000:])
    if proc.returncode != 0:
        problems.append(f"fmutool exited with status {proc.returncode}")
    return problems


def structure_problems(md):
    problems = []
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    listed = {u.variable.name for u in md.outputs}
    initial = {u.variable.name for u in md.initialUnknowns}
    calculated = {v.name for v in md.modelVariables
                  if v.causality == "output" and v.initial in (None, "calculated", "approx")}
    if outputs != listed:
        problems.append(f"ModelStructure/Outputs misses {sorted(outputs - listed)[:5]}")
    if calculated - initial:
        problems.append("ModelStructure/InitialUnknowns misses "
                        f"{sorted(calculated - initial)[:5]} ({len(calculated - initial)} in all)")
    for v in md.modelVariables:
        if not (v.description or "").strip():
            problems.append(f"variable '{v.name}' has no description")
        if v.type in ("Real", "Float64", "Float32") and not (v.unit or (v.declaredType and v.declaredType.unit)):
            problems.append(f"variable '{v.name}' (Real) has no unit")
    return problems


def _instance(path, md, unzipdir, name):
    from fmpy.fmi2 import FMU2Slave
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate(loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def _failure(call, *args):
    """None if call(*args) succeeds, else its error (fmpy raises on error statuses)."""
    try:
        call(*args)
        return None
    except Exception as exc:
        return str(exc)


def capability_problems(path, md, unzipdir):
    """Probe every capability the model description declares (FMI 2 CS)."""
    cs = md.coSimulation
    problems = []
    outs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    ins = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
    fmu = _instance(path, md, unzipdir, "audit")


    try:
        if cs.canHandleVariableCommunicationStepSize:
            for k, h in enumerate((0.01, 0.005, 0.02)):
                why = _failure(fmu.doStep, [0.0, 0.01, 0.015][k], h)
                if why:
                    problems.append(f"declares canHandleVariableCommunicationStepSize but a step "
                                    f"of {h} s failed: {why}")
                    break
        if cs.canGetAndSetFMUstate:
            try:
                state = fmu.getFMUstate()
                before = fmu.getReal([v.valueReference for v in outs])
                fmu.doStep(0.035, 0.01)
                fmu.setFMUstate(state)
                again = fmu.getReal([v.valueReference for v in outs])
                if again != before:
                    problems.append("declares canGetAndSetFMUstate but setFMUstate does not "
                                    "restore the outputs")
                if cs.canSerializeFMUstate:
                    blob = fmu.serializeFMUstate(state)
                    fmu.setFMUstate(fmu.deSerializeFMUstate(blob))
                fmu.freeFMUstate(state)
            except Exception as exc:
                problems.append(f"declares canGetAndSetFMUstate (serialize: "
                                f"{cs.canSerializeFMUstate}) but it failed: {exc}")
        if not cs.canBeInstantiatedOnlyOncePerProcess:
            try:
                other = _instance(path, md, unzipdir, "audit2")
                other.terminate()
                other.freeInstance()
            except Exception as exc:
                problems.append(f"does not declare canBeInstantiatedOnlyOncePerProcess but a "
                                f"second instance failed: {exc}")
        if md.coSimulation.providesDirectionalDerivative and outs and ins:
            why = _failure(fmu.getDirectionalDerivative, [outs[0].valueReference],
                         [ins[0].valueReference], [1.0])
            if why:
                problems.append(f"declares providesDirectionalDerivative but it failed: {why}")
        if cs.canInterpolateInputs and ins:
            why = _failure(fmu.setRealInputDerivatives, [ins[0].valueReference], [1], [0.0])
            if why:
                problems.append(f"declares canInterpolateInputs but fmi2SetRealInputDerivatives "
                                f"failed: {why}")
        if (cs.maxOutputDerivativeOrder or 0) > 0 and outs:
            why = _failure(fmu.getRealOutputDerivatives, [outs[0].valueReference], [1])
            if why:
                problems.append(f"declares maxOutputDerivativeOrder = {cs.maxOutputDerivativeOrder}"
                                f" but fmi2GetRealOutputDerivatives failed: {why}")
    finally:
        try:
            fmu.terminate()
            fmu.freeInstance()
        except Exception:
            pass
    return problems


def audit(path):
    """All problems of one FMU (empty list: it passes every gate)."""
    from fmpy import extract, read_model_description
    path = Path(path)
    problems = fmpy_problems(path) + fmutool_problems(path)
    try:
        md = read_model_description(str(path))
    except Exception as exc:
        return problems + [f"cannot read the model description: {exc}"]
    problems += structure_problems(md)
    if md.coSimulation is not None and md.fmiVersion == "2.0":
        problems += capability_problems(path, md, extract(str(path)))
    elif md.fmiVersion.startswith("3."):
        problems += capability_problems3(path, md, extract(str(path)))
    return problems


# ---------------------------------------------------------------------- FMI 3.0
class _Log3:
    """Collects an FMI 3 instance's log messages (the callback must outlive the instance)."""

    def __init__(self):
        self.messages = []

    def __call__(self, env, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace")))

    def errors(self):
        return [m for s, m in self.messages if s >= 3]


def _instance3(md, unzipdir, name, me):
    from fmpy.fmi3 import FMU3Model, FMU3Slave
    log = _Log3()
    cls, iface = (FMU3Model, md.modelExchange) if me else (FMU3Slave, md.coSimulation)
    fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=iface.modelIdentifier,
              instanceName=name)
    fmu.instantiate(loggingOn=True, logMessage=log)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    if me:
        fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
    return fmu, log


def _interface_flags3(unzipdir):
    """{'ModelExchange'/'CoSimulation': {attribute: value}} read from the XML itself (fmpy
    keeps some FMI 3 capability flags under their FMI 2 names and drops others)."""
    from xml.etree import ElementTree as ET
    root = ET.parse(Path(unzipdir) / "modelDescription.xml").getroot()
    return {el.tag: dict(el.attrib) for el in root if el.tag in ("ModelExchange", "CoSimulation")}


def capability_problems3(path, md, unzipdir):
    """Probe every capability an FMI 3.0 model description declares, for Co-Simulation
    and Model Exchange: variable step size, FMU state get/set/serialize (restoring outputs,
    states and derivatives), several instances per process, directional derivatives,
    output derivatives, and for Model Exchange the continuous states and derivatives."""
    import numpy as np
    from fmpy.fmi3 import fmi3Float64
    problems = []
    outs = [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Float64"]
    ins = [v.valueReference for v in md.modelVariables
           if v.causality == "input" and v.type == "Float64"]


    all_flags = _interface_flags3(unzipdir)
    for me, iface in ((False, md.coSimulation), (True, md.modelExchange)):
        if iface is None:
            continue
        kind = "ModelExchange" if me else "CoSimulation"
        flags = all_flags.get(kind, {})

        def flag(name):
            return flags.get(name, "false") in ("true", "1")
        fmu, log = _instance3(md, unzipdir, f"audit3_{kind}", me)
        nx = md.numberOfContinuousStates
        x = (fmi3Float64 * max(nx, 1))()
        dx = (fmi3Float64 * max(nx, 1))()

        def snapshot():
            values = list(fmu.getFloat64(outs)) if outs else []
            if me and nx:
                fmu.getContinuousStates(x, nx)
                fmu.getContinuousStateDerivatives(dx, nx)
                values += list(x)[:nx] + list(dx)[:nx]
            return values

        def advance():
            if me:
                fmu.setTime(0.01)
                if nx:
                    fmu.getContinuousStates(x, nx)
                    fmu.getContinuousStateDerivatives(dx, nx)
                    fmu.setContinuousStates((fmi3Float64 * nx)(*[a + 0.01 * b for a, b in
                                                                 zip(list(x)[:nx], list(dx)[:nx])]), nx)
            else:
                fmu.doStep(0.035, 0.01)

        try:
            if me and nx:
                fmu.getContinuousStates(x, nx)
                fmu.getContinuousStateDerivatives(dx, nx)
                if not (np.all(np.isfinite(list(x)[:nx])) and np.all(np.isfinite(list(dx)[:nx]))):
                    problems.append(f"{kind}: the continuous states or their derivatives at the "
                                    f"start are not finite: {log.errors()[:3]}")
            if not me and flag("canHandleVariableCommunicationStepSize"):
                for t, h in ((0.0, 0.01), (0.01, 0.005), (0.015, 0.02)):
                    why = _failure(fmu.doStep, t, h)
                    if why:
                        problems.append(f"declares canHandleVariableCommunicationStepSize but a "
                                        f"step of {h} s failed: {why} {log.errors()[:3]}")
                        break
            if flag("canGetAndSetFMUState"):
                try:
                    state = fmu.getFMUState()
                    before = snapshot()
                    advance()
                    fmu.setFMUState(state)
                    if snapshot() != before:
                        problems.append(f"{kind}: declares canGetAndSetFMUState but setFMUState "
                                        "does not restore the outputs (and states)")
                    if flag("canSerializeFMUState"):
                        blob = fmu.serializeFMUState(state)
                        advance()
                        fmu.setFMUState(fmu.deserializeFMUState(blob))
                        if snapshot() != before:
                            problems.append(f"{kind}: declares canSerializeFMUState but a "
                                            "deserialized state does not restore the outputs")
                    fmu.freeFMUState(state)
                except Exception as exc:
                    problems.append(f"{kind}: declares canGetAndSetFMUState (serialize: "
                                    f"{flag('canSerializeFMUState')}) but it failed: {exc}")
            if not flag("canBeInstantiatedOnlyOncePerProcess"):
                try:
                    other, _ = _instance3(md, unzipdir, f"audit3_{kind}_2", me)
                    other.terminate()
                    other.freeInstance()
                except Exception as exc:
                    problems.append(f"{kind}: does not declare canBeInstantiatedOnlyOncePerProcess "
                                    f"but a second instance failed: {exc}")
            if flag("providesDirectionalDerivatives") and outs and ins:
                why = _failure(fmu.getDirectionalDerivative, [outs[0]], [ins[0]], [1.0], 1)
                if why:
                    problems.append(f"{kind}: declares providesDirectionalDerivatives but it "
                                    f"failed: {why}")
            if not me and int(flags.get("maxOutputDerivativeOrder", 0)) > 0 and outs:
                why = _failure(fmu.getOutputDerivatives, [outs[0]], [1])
                if why:
                    problems.append(f"declares maxOutputDerivativeOrder = "
                                    f"{flags['maxOutputDerivativeOrder']} but fmi3GetOutputDerivatives "
                                    f"failed: {why}")
            if log.errors():
                problems.append(f"{kind}: errors logged by the probe: {log.errors()[:3]}")
        finally:
            try:
                fmu.terminate()
                fmu.freeInstance()
            except Exception:
                pass
    return problems
