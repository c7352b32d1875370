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
:func:`audit` the findings as text (empty: nothing to remark).  The findings and their
grading are findings.py, the probe (parent and child) is probe.py; both re-exported here.
"""
import re
import subprocess
import sys
import zipfile
from pathlib import Path

# the findings and the probe gate, re-exported (the names fltrack's tests and users import here)
from .findings import (ERROR, FIRST, FMI3_FLAGS, KINDS, SEVERAL, WARNING, Finding,  # noqa: F401
                       capability_flag, error_finding, warning_finding)
from .probe import probe_child, probe_findings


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
            return warning_finding("fmpy validate", text, kind, subject.format(**m.groupdict()))
    return error_finding("fmpy validate", message)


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
        return [warning_finding("fmutool", "not installed, its checks were skipped: pip install "
                                    "fmu-manipulation-toolbox")]
    proc = subprocess.run([str(exe), "-input", str(path), "-check"], capture_output=True,
                          text=True, timeout=300)
    text = proc.stdout + proc.stderr
    lines = [re.sub(r"^(ERROR|CRITICAL)\s*\|\s*", "", line.strip()) for line in text.splitlines()
             if re.search(r"\b(ERROR|CRITICAL)\b", line)]
    specific = [line for line in lines if not _FMUTOOL_SUMMARY.search(line)]
    out = [error_finding("fmutool", line) for line in (specific or lines)]
    if not out and ("seems to be compliant" not in text or "No semantic error" not in text):
        out.append(error_finding("fmutool", "no conformity/semantic verdict in its output:\n" + text[-2000:]))
    if proc.returncode != 0 and not out:
        out.append(error_finding("fmutool", f"exited with status {proc.returncode}:\n{text[-2000:]}"))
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
        out.append(error_finding("audit", f"ModelStructure/Outputs misses {missing[:FIRST]} "
                                   f"({len(missing)} in all): the standard requires every output "
                                   "there (fltrack's masters assume it depends on every input)"))
    if initial_unknowns:
        initial = {u.variable.name for u in md.initialUnknowns}
        calculated = {v.name for v in md.modelVariables
                      if v.causality == "output" and v.initial in (None, "calculated", "approx")}
        if calculated - initial:
            out.append(warning_finding("audit", "ModelStructure/InitialUnknowns misses "
                                         f"{sorted(calculated - initial)[:FIRST]} "
                                         f"({len(calculated - initial)} in all)"))
    for v in md.modelVariables:
        if not (v.description or "").strip():
            out.append(warning_finding("audit", f"variable '{v.name}' has no description",
                                "no description", v.name))
        if v.type in REAL_TYPES and not (v.unit or (v.declaredType and v.declaredType.unit)):
            out.append(warning_finding("audit", f"variable '{v.name}' (Real) has no unit", "no unit", v.name))
    return out


# ---------------------------------------------------------------------- the masters' rules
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
        out.append(error_finding("masters", f"FMI {version}: fltrack's masters run FMI 2.0 and 3.0 FMUs "
                                     "only", stops_run=True))
        return out
    cs, me = md.coSimulation, md.modelExchange
    if cs is None and me is None:
        se = (" (only Scheduled Execution, which they do not run)"
              if getattr(md, "scheduledExecution", None) is not None else "")
        out.append(error_finding("masters", "no Co-Simulation and no Model Exchange interface"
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
            out.append(error_finding("masters", f"no binary for this platform: {binary} is not in the "
                                         f"FMU (binaries for: {', '.join(platforms) or 'none'}"
                                         f"{'; it has sources, which fltrack does not compile' if has_sources else ''})",
                              stops_run=True))
    for u in md.outputs:
        if u.dependencies is None:
            name = u.variable.name
            out.append(warning_finding("masters", f"output '{name}' declares no dependencies: by the FMI "
                                           "rule it depends on every input; fltrack's masters treat "
                                           "it so (algebraic loops are iterated)",
                                "no dependencies", name))
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        out.append(error_finding("masters", f"Clock variable(s) {', '.join(clocks[:5])}"
                                     f"{' ...' if len(clocks) > 5 else ''}: fltrack's masters "
                                     "cannot tick clocks", stops_run=True))
    for v in md.modelVariables:
        if v.type == "Clock":
            continue
        if v.causality not in ("input", "output"):
            if getattr(v, "dimensions", None):
                out.append(warning_finding("masters", f"variable '{v.name}' is an array: fltrack's masters "
                                               "set and record it element by element",
                                    "array", v.name))
            continue
        if getattr(v, "dimensions", None):
            out.append(warning_finding("masters", f"{v.causality} '{v.name}' is an array: fltrack's masters "
                                           "connect and record it element by element",
                                "array", v.name))
        elif v.type not in ("Real", "Float64"):
            out.append(warning_finding("masters", f"{v.causality} '{v.name}' is {v.type}: fltrack's "
                                           "masters record it but connect Real (Float64) "
                                           "variables only",
                                "not real", f"{v.name} ({v.type})"))
    if capability_flag(iface, "canBeInstantiatedOnlyOncePerProcess"):
        out.append(warning_finding("masters", f"{kind}: declares canBeInstantiatedOnlyOncePerProcess: "
                                       f"{SEVERAL}"))
    if not capability_flag(iface, "canGetAndSetFMUstate"):
        name = FMI3_FLAGS["canGetAndSetFMUstate"] if version.startswith("3.") else "canGetAndSetFMUstate"
        out.append(warning_finding("masters", f"{kind}: no {name}: the adaptive "
                                       "communication step (fltrack run --adaptive) needs it to "
                                       "roll back; fixed steps run"))
    if cs is not None and not capability_flag(cs, "canHandleVariableCommunicationStepSize"):
        out.append(warning_finding("masters", "Co-Simulation: no canHandleVariableCommunicationStepSize: "
                                       "the adaptive communication step needs it; fixed steps run"))
    return out


# ---------------------------------------------------------------------- one FMU
def findings(path, probe=True, timeout=120):
    """Every finding of one FMU: fmpy validate, fmutool, the audit, the masters' rules and
    (with probe) the live probe in a child process."""
    from fmpy import read_model_description
    path = Path(path)
    if not path.exists():
        return [error_finding("masters", f"{path} not found", stops_run=True)]
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, IsADirectoryError, OSError) as exc:
        return [error_finding("masters", f"{path} is not an FMU (not a zip archive: {exc})",
                       stops_run=True)]
    from ..master.model_info import description_problem
    problem = description_problem(path, zip_errors=False)   # no or another FMI version
    if problem:   # (fmpy's validator has only a Python error for these)
        return fmutool_findings(path) + [error_finding("masters", problem, stops_run=True)]
    out = fmpy_findings(path) + fmutool_findings(path)
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:
        return out + [error_finding("masters", f"the model description cannot be read: {exc}",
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


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "probe":
        probe_child(sys.argv[2], sys.argv[3], [s for s in (sys.argv[4:5] or [""])[0].split(",") if s])
    else:
        sys.exit("usage: python -m fltrack.toolchains.compliance probe FMU OUT [SKIP,...]")
