"""Compliance gates for FMUs -- fltrack's own and other tools' -- with every finding graded.

The gates:

* ``fmpy validate`` (schema, names, ModelStructure, start values, units),
* ``fmutool -check`` (fmu-manipulation-toolbox: generic conformity and semantic checks),
* the audit: every output listed in ModelStructure/Outputs and /InitialUnknowns, every
  variable described, every Real with a unit,
* the masters' rules (:func:`master_findings`): would fltrack's masters run it,
* the probe: every capability flag that is true is exercised on a live instance (FMU state
  get/set/serialize, variable step size, several instances per process, directional
  derivatives, input/output derivatives), for every interface the FMU has (FMI 2.0 and 3.0,
  Co-Simulation and Model Exchange).  The probe runs in a child process
  (:func:`probe_findings`), so an FMU that crashes cannot take the caller down: the crash
  is reported as an error naming the call that crashed.

Grading (:class:`Finding`): an **error** stops a run in fltrack's masters (``stops_run``)
or breaks the FMI standard in a way hosts refuse; a **warning** is cosmetic, or a
deviation the masters handle.  The reasons, gate by gate, are at :func:`fmpy_findings`,
:func:`fmutool_findings`, :func:`structure_findings`, :func:`master_findings` and
:func:`probe_findings`.  fltrack's own FMUs have no finding at all (tested).

:func:`findings` is the list of one FMU; :func:`report` the text ``fltrack check`` prints;
:func:`audit` the findings as text (empty: nothing to remark).
"""
import json
import re
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

ERROR, WARNING = "error", "warning"

#: how many subjects a grouped line names
FIRST = 5


@dataclass(frozen=True)
class Finding:
    """One finding of one gate.

    severity: ERROR or WARNING; source: the gate ("fmpy validate", "fmutool", "audit",
    "masters", "probe"); message: what is wrong and what follows from it; kind and subject:
    findings of one kind (a key of :data:`KINDS`) are grouped in a report, naming their
    subjects; stops_run: fltrack's masters cannot run the FMU (only errors)."""
    severity: str
    source: str
    message: str
    kind: str = ""
    subject: str = ""
    stops_run: bool = False

    def __str__(self):
        return f"{self.source}: {self.message}"

    def to_json(self):
        return dict(severity=self.severity, source=self.source, message=self.message,
                    kind=self.kind, subject=self.subject, stops_run=self.stops_run)


def _error(source, message, kind="", subject="", stops_run=False):
    return Finding(ERROR, source, message, kind, subject, stops_run)


def _warning(source, message, kind="", subject=""):
    return Finding(WARNING, source, message, kind, subject)


#: kind -> how a group of them reads: "<n> <plural>: <subjects>[ -- <note>]"
KINDS = {
    "no description": ("variables have no description", ""),
    "no unit": ("Real variables have no unit", ""),
    "undefined unit": ("variables declare a unit without a UnitDefinitions entry",
                       "fltrack's masters compare units by definition and read an SI name "
                       "where they can parse it; fmpy's simulate_fmu refuses such an FMU"),
    "undefined display unit": ("variables declare a display unit that is not defined", ""),
    "illegal name": ("variable names are not legal under the declared naming convention",
                     "fltrack's masters use names as they are; hosts that parse structured "
                     "names may misread them"),
    "no dependencies": ("outputs declare no dependencies",
                        "by the FMI rule each depends on every input; fltrack's masters treat "
                        "it so and iterate algebraic loops"),
    "not real": ("inputs and outputs are not Real",
                 "fltrack's masters record them but connect Real (Float32/Float64) variables "
                 "only; an unconnected input keeps its start value or the value given"),
    "array": ("variables are arrays",
              "fltrack's masters connect, set and record them element by element (name[i], "
              "row-major); structural parameters stay at their start values"),
}


# ---------------------------------------------------------------------- fmpy validate
#: fmpy validate messages that are warnings: (pattern, kind, subject from the match)
_FMPY_WARNINGS = (
    (re.compile(r'The unit "(?P<unit>.*)" of variable "(?P<var>.*)" \(line \d+\) is not defined'),
     "undefined unit", "{var} ({unit})"),
    (re.compile(r'The display unit "(?P<unit>.*)" of (?:the )?variable (?:alias )?"(?P<var>[^"]*)"'),
     "undefined display unit", "{var} ({unit})"),
    (re.compile(r'"(?P<var>.*)" \(line \d+\) is not a legal variable name for naming convention'),
     "illegal name", "{var}"),
    (re.compile(r"ModelStructure/InitialUnknowns does not contain"), "initial unknowns", ""),
)


def grade_fmpy(message):
    """Grade one fmpy validate message.

    Warnings: a unit or display unit named without a UnitDefinitions entry (FMI 2.0.4
    section 2.2.2 asks for the definition; the masters compare units by definition and
    parse SI names, so a connection is still checked where it can be -- but fmpy's own
    ``simulate_fmu`` refuses the FMU, which the message says); a name that breaks the
    declared ``structured`` naming convention (section 2.2.9: the masters treat names as
    opaque strings, fmpy's simulation does not check them, hosts that build variable trees
    may misread them); InitialUnknowns not the expected set (section 2.2.8: only hosts
    that solve the initialization as an algebraic system read it; fltrack's masters and
    most co-simulation hosts do not).  Everything else -- schema violations, illegal
    causality/variability/initial combinations, missing start values, duplicate names or
    value references, ModelStructure/Outputs incomplete, no independent variable in FMI 3
    -- is an error: fmpy's ``read_model_description(validate=True)``, which its simulation
    uses, refuses such an FMU, and so do other validating hosts."""
    for pattern, kind, subject in _FMPY_WARNINGS:
        m = pattern.search(message)
        if m:
            text = _initial_unknowns(message) if kind == "initial unknowns" else message
            return _warning("fmpy validate", text, kind, subject.format(**m.groupdict()))
    return _error("fmpy validate", message)


def _initial_unknowns(message):
    """fmpy's InitialUnknowns message, its two sets (every name) cut to what differs."""
    m = re.search(r"Expected \{(.*)\} but was \{(.*)\}", message)
    if not m:
        return message
    expected, actual = ({n for n in g.split(", ") if n} for g in m.groups())
    parts = []
    for what, names in (("misses", expected - actual), ("lists as well", actual - expected)):
        if names:
            first = sorted(names)[:FIRST]
            parts.append(f"{what} {len(names)}: {', '.join(first)}"
                         f"{', ...' if len(names) > FIRST else ''}")
    return ("ModelStructure/InitialUnknowns is not the expected set: " + "; ".join(parts)
            + " (FMI 2.0.4 section 2.2.8 / 3.0 section 2.4.8; fltrack's masters do not read it)")


def fmpy_findings(path):
    """fmpy validate's problems, graded by :func:`grade_fmpy`."""
    from fmpy.validation import validate_fmu
    return [grade_fmpy(p) for p in validate_fmu(str(path))]


# ---------------------------------------------------------------------- fmutool
#: fmutool's own count lines, dropped when the errors they count are listed
_FMUTOOL_SUMMARY = re.compile(r"\d+ semantic error\(s\) against|-check: \d+ error\(s\) found|"
                              r"does not validate with FMI standard")


def fmutool_findings(path):
    """`fmutool -input FMU -check` (fmu-manipulation-toolbox): every ERROR or CRITICAL line
    is an error -- its generic check validates against the FMI XSD schemas and its semantic
    check implements rules of FMI 2.0.5 sections 2.2.7-2.2.8 and FMI 3.0.2 section 2.4
    (causality/variability/initial tables, start values, ModelStructure references), which
    hosts rely on.  fmutool does not check units or descriptions.  Not installed: a warning
    (the gate did not run)."""
    exe = Path(sys.executable).with_name("fmutool")
    if not exe.exists():
        return [_warning("fmutool", "not installed, its checks were skipped: pip install "
                                    "fmu-manipulation-toolbox")]
    proc = subprocess.run([str(exe), "-input", str(path), "-check"], capture_output=True,
                          text=True, timeout=300)
    text = proc.stdout + proc.stderr
    lines = [re.sub(r"^(ERROR|CRITICAL)\s*\|\s*", "", line.strip()) for line in text.splitlines()
             if re.search(r"\b(ERROR|CRITICAL)\b", line)]
    specific = [line for line in lines if not _FMUTOOL_SUMMARY.search(line)]
    out = [_error("fmutool", line) for line in (specific or lines)]
    if not out and ("seems to be compliant" not in text or "No semantic error" not in text):
        out.append(_error("fmutool", "no conformity/semantic verdict in its output:\n" + text[-2000:]))
    if proc.returncode != 0 and not out:
        out.append(_error("fmutool", f"exited with status {proc.returncode}:\n{text[-2000:]}"))
    return out


def fmutool_problems(path):
    """fmutool's findings as text."""
    return [str(f) for f in fmutool_findings(path)]


# ---------------------------------------------------------------------- the audit
REAL_TYPES = ("Real", "Float64", "Float32")


def structure_findings(md, initial_unknowns=True):
    """What the model description promises, checked against itself.

    * An output missing from ModelStructure/Outputs is an **error**: FMI 2.0.4 section 2.2.8
      and 3.0 section 2.4.8 require every output there, and validating hosts refuse the FMU
      (fltrack's masters would assume it depends on every input).
    * Calculated outputs missing from InitialUnknowns (with ``initial_unknowns``; skipped when
      fmpy already reported the set): a **warning**, see :func:`grade_fmpy`.
    * A variable without description, a Real without unit: **warnings**.  Both attributes
      are optional in the standard; fltrack's interface contract demands them for its own
      FMUs (their findings must stay empty), and the masters compare units only where both
      sides declare one."""
    out = []
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    listed = {u.variable.name for u in md.outputs}
    missing = sorted(outputs - listed)
    if missing:
        out.append(_error("audit", f"ModelStructure/Outputs misses {missing[:FIRST]} "
                                   f"({len(missing)} in all): the standard requires every output "
                                   "there (fltrack's masters assume it depends on every input)"))
    if initial_unknowns:
        initial = {u.variable.name for u in md.initialUnknowns}
        calculated = {v.name for v in md.modelVariables
                      if v.causality == "output" and v.initial in (None, "calculated", "approx")}
        if calculated - initial:
            out.append(_warning("audit", "ModelStructure/InitialUnknowns misses "
                                         f"{sorted(calculated - initial)[:FIRST]} "
                                         f"({len(calculated - initial)} in all)"))
    for v in md.modelVariables:
        if not (v.description or "").strip():
            out.append(_warning("audit", f"variable '{v.name}' has no description",
                                "no description", v.name))
        if v.type in REAL_TYPES and not (v.unit or (v.declaredType and v.declaredType.unit)):
            out.append(_warning("audit", f"variable '{v.name}' (Real) has no unit", "no unit", v.name))
    return out


# ---------------------------------------------------------------------- the masters' rules
def _flag(iface, name):
    value = getattr(iface, name, False)
    return value in (True, "true", "1") if isinstance(value, (str, bool)) else bool(value)


#: FMI 2 capability flag -> its FMI 3 name
_FMI3_FLAGS = {"canGetAndSetFMUstate": "canGetAndSetFMUState",
               "canSerializeFMUstate": "canSerializeFMUState",
               "providesDirectionalDerivative": "providesDirectionalDerivatives"}


def binary_name(md, model_identifier):
    """The archive name of the shared library fltrack's masters load on this platform."""
    import fmpy
    if md.fmiVersion.startswith("3."):
        return f"binaries/{fmpy.platform_tuple}/{model_identifier}{fmpy.sharedLibraryExtension}"
    return f"binaries/{fmpy.platform}/{model_identifier}{fmpy.sharedLibraryExtension}"


def master_findings(md, names=None):
    """Would fltrack's masters run this FMU?  ``md``: fmpy's ``read_model_description(path,
    validate=False)``, as the masters read it; ``names``: the files in the FMU (to look for
    the binary), or None.

    What the masters accept: FMI 2.0 and 3.0, Co-Simulation (stepped as it is) or, without
    it, Model Exchange (wrapped in fltrack's integrator); Real (FMI 3: Float64) scalar
    connections; units compared by definition; an output without declared dependencies
    depends on every input (the FMI rule), and algebraic loops are iterated.

    Errors that stop a run: FMI 1.0 (or any version but 2.0 / 3.x); neither Co-Simulation
    nor Model Exchange (an FMI 3 Scheduled Execution FMU); no binary for this platform (the
    masters compile no sources).

    Warnings (the masters handle them, or a use of the FMU is limited):

    * an output without ``dependencies``: FMI 2.0.4 section 2.2.8 / 3.0 section 2.4.8 -- it
      depends on every input (and state); the masters treat it so, so a loop through it is
      an algebraic loop that they iterate, and a scenario may declare the feedthrough that
      is not there;
    * an input or output that is not Real (FMI 3: Float64; Int, Boolean, String, Binary):
      only Real connections are supported (Integer, Enumeration and Boolean are recorded);
    * an FMI 3 array variable: connected, set and recorded element by element
      (``name[i]``, row-major), its structural parameters at their start values;
    * (an error) an FMI 3 Clock variable: the masters activate no clocks;
    * ``canBeInstantiatedOnlyOncePerProcess="true"``: a formation needs several instances,
      and ``fltrack convergence`` / ``verify`` instantiate every FMU again for each run;
    * no ``canGetAndSetFMUstate``: the adaptive communication step rolls back rejected steps
      through the FMU state (fixed steps do not need it);
    * Co-Simulation without ``canHandleVariableCommunicationStepSize``: the adaptive step
      changes the step size (a fixed step does not).
    """
    out = []
    version = md.fmiVersion or "?"
    if version != "2.0" and not version.startswith("3."):
        out.append(_error("masters", f"FMI {version}: fltrack's masters run FMI 2.0 and 3.0 FMUs "
                                     "only", stops_run=True))
        return out
    cs, me = md.coSimulation, md.modelExchange
    if cs is None and me is None:
        se = (" (only Scheduled Execution, which they do not run)"
              if getattr(md, "scheduledExecution", None) is not None else "")
        out.append(_error("masters", "no Co-Simulation and no Model Exchange interface"
                                     f"{se}: fltrack's masters need one of them", stops_run=True))
        return out
    iface, kind = (cs, "Co-Simulation") if cs is not None else (me, "Model Exchange")
    if names is not None:
        binary = binary_name(md, iface.modelIdentifier)
        if binary not in names:
            platforms = sorted({n.split("/")[1] for n in names
                                if n.startswith("binaries/") and n.count("/") >= 2})
            has_sources = any(n.startswith("sources/") and n.endswith((".c", ".cc", ".cpp"))
                              for n in names)
            out.append(_error("masters", f"no binary for this platform: {binary} is not in the "
                                         f"FMU (binaries for: {', '.join(platforms) or 'none'}"
                                         f"{'; it has sources, which fltrack does not compile' if has_sources else ''})",
                              stops_run=True))
    for u in md.outputs:
        if u.dependencies is None:
            name = u.variable.name
            out.append(_warning("masters", f"output '{name}' declares no dependencies: by the FMI "
                                           "rule it depends on every input; fltrack's masters treat "
                                           "it so (algebraic loops are iterated)",
                                "no dependencies", name))
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        out.append(_error("masters", f"Clock variable(s) {', '.join(clocks[:5])}"
                                     f"{' ...' if len(clocks) > 5 else ''}: fltrack's masters "
                                     "cannot tick clocks", stops_run=True))
    for v in md.modelVariables:
        if v.type == "Clock":
            continue
        if v.causality not in ("input", "output"):
            if getattr(v, "dimensions", None):
                out.append(_warning("masters", f"variable '{v.name}' is an array: fltrack's masters "
                                               "set and record it element by element",
                                    "array", v.name))
            continue
        if getattr(v, "dimensions", None):
            out.append(_warning("masters", f"{v.causality} '{v.name}' is an array: fltrack's masters "
                                           "connect and record it element by element",
                                "array", v.name))
        elif v.type not in ("Real", "Float64"):
            out.append(_warning("masters", f"{v.causality} '{v.name}' is {v.type}: fltrack's "
                                           "masters record it but connect Real (Float64) "
                                           "variables only",
                                "not real", f"{v.name} ({v.type})"))
    if _flag(iface, "canBeInstantiatedOnlyOncePerProcess"):
        out.append(_warning("masters", f"{kind}: declares canBeInstantiatedOnlyOncePerProcess: "
                                       f"{SEVERAL}"))
    if not _flag(iface, "canGetAndSetFMUstate"):
        name = _FMI3_FLAGS["canGetAndSetFMUstate"] if version.startswith("3.") else "canGetAndSetFMUstate"
        out.append(_warning("masters", f"{kind}: no {name}: the adaptive "
                                       "communication step (fltrack run --adaptive) needs it to "
                                       "roll back; fixed steps run"))
    if cs is not None and not _flag(cs, "canHandleVariableCommunicationStepSize"):
        out.append(_warning("masters", "Co-Simulation: no canHandleVariableCommunicationStepSize: "
                                       "the adaptive communication step needs it; fixed steps run"))
    return out


# ---------------------------------------------------------------------- one FMU
def findings(path, probe=True, timeout=120):
    """Every finding of one FMU: fmpy validate, fmutool, the audit, the masters' rules and
    (with probe) the live probe in a child process."""
    from fmpy import read_model_description
    path = Path(path)
    if not path.exists():
        return [_error("masters", f"{path} not found", stops_run=True)]
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, IsADirectoryError, OSError) as exc:
        return [_error("masters", f"{path} is not an FMU (not a zip archive: {exc})",
                       stops_run=True)]
    out = fmpy_findings(path) + fmutool_findings(path)
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        return out + [_error("masters", f"the model description cannot be read: {exc}",
                             stops_run=True)]
    fmpy_initial = any(f.kind == "initial unknowns" for f in out)
    out += structure_findings(md, initial_unknowns=not fmpy_initial)
    masters = master_findings(md, names)
    out += masters
    if probe and not any(f.stops_run for f in masters):
        out += probe_findings(path, timeout=timeout)
    return out


def audit(path):
    """The compliance gates' findings of one FMU as text, ``"<source>: <message>"``: every
    error and every warning except the masters' warnings (those say what limits the FMU's
    use in fltrack's masters -- no FMU state, no variable step, undeclared dependencies --
    not what is wrong with it).  Empty: it passes every gate with nothing to remark
    (fltrack's own FMUs, whose :func:`findings` are empty too)."""
    return [str(f) for f in findings(path) if f.severity == ERROR or f.source != "masters"]


def errors(found):
    return [f for f in found if f.severity == ERROR]


def verdict(found):
    """``runs in fltrack's masters: yes`` or ``... no, because <the errors that stop a run>``."""
    stops = [f.message for f in found if f.stops_run]
    if stops:
        return "runs in fltrack's masters: no, because " + "; ".join(stops)
    return "runs in fltrack's masters: yes"


def _grouped(found):
    """Findings in report order (errors first), one kind of a source and severity as one
    line once it has more than one member."""
    lines, seen = [], {}
    for f in sorted(found, key=lambda f: f.severity != ERROR):
        key = (f.severity, f.source, f.kind)
        if f.kind in KINDS and sum(1 for g in found if (g.severity, g.source, g.kind) == key) > 1:
            if key in seen:
                seen[key].append(f.subject)
                continue
            seen[key] = [f.subject]
            lines.append((f, seen[key]))
        else:
            lines.append((f, None))
    out = []
    for f, subjects in lines:
        if subjects is None:
            out.append(f"  {f.severity}: {f}")
            continue
        plural, note = KINDS[f.kind]
        names = ", ".join(subjects[:FIRST]) + (f", ... (first {FIRST})" if len(subjects) > FIRST else "")
        out.append(f"  {f.severity}: {f.source}: {len(subjects)} {plural}: {names}"
                   f"{' -- ' + note if note else ''}")
    return out


def report(path, found):
    """The lines ``fltrack check`` prints for one FMU: a summary, the errors and warnings
    (findings of one kind grouped), and the verdict."""
    n_err = len(errors(found))
    n_warn = len(found) - n_err
    head = (f"{path}: {n_err} error{'s' * (n_err != 1)}, {n_warn} warning{'s' * (n_warn != 1)}")
    return [head] + _grouped(found) + ["  " + verdict(found)]


# ---------------------------------------------------------------------- the probe (parent)
def probe_findings(path, timeout=120, retries=4):
    """The live probe of one FMU (:func:`_probe`) in a child process.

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
            return crashes + found + [_warning("probe", f"the probe process {how} at exit, after "
                                                        "every probe step had finished (a host "
                                                        "using this FMU may end with a crash)")]
        if not open_steps:
            return crashes + found + [_error("probe", f"the probe process {how} outside a probe "
                                                      f"step: {stderr.strip()[-1500:] or 'no output'}")]
        step = open_steps[-1]
        crashes.append(_error("probe", f"{step['label']} {how}", stops_run=step["stops"]))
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
        self.rec.finding(_error("probe", message, stops_run=self.stops))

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
        return _FMI3_FLAGS.get(flag, flag) if self.v3 else flag

    def flag(self, name):
        """A capability flag by its FMI 2 name (FMI 3: ...FMUState, ...Derivatives)."""
        if self.v3:
            return self.flags.get(self.name(name), "false") in ("true", "1")
        return _flag(self.iface, name)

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


#: why several instances in one process matter
SEVERAL = ("a formation has several instances, and 'fltrack convergence' and 'verify' "
           "instantiate every FMU again for each run")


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
        if not api.me and not api.v3 and _flag(api.iface, "canInterpolateInputs") and api.ins \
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


def _probe(path, out, skip=()):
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


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "probe":
        _probe(sys.argv[2], sys.argv[3], [s for s in (sys.argv[4:5] or [""])[0].split(",") if s])
    else:
        sys.exit("usage: python -m fltrack.toolchains.compliance probe FMU OUT [SKIP,...]")
