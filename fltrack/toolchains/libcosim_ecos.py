"""Run a packed SSP (``fltrack pack``) in two independent co-simulation masters and write
the results in fltrack's CSV format (``time``, then ``component.variable`` columns).

* :func:`run_libcosim`: the Open Simulation Platform's libcosim (C++) through ``libcosimpy``.
* :func:`run_ecos`: ecos (C++) through ``ecospy``'s Python API.

Install (Debian; the libcosimpy wheel links ``libtbb.so.12``, the ecospy wheel does too)::

    apt-get install -y libtbb12
    .venv/bin/pip install libcosimpy ecospy        # tested: libcosimpy 0.0.6, ecospy 0.7.2

Both tools load the FMUs into *this* Python process, so the pythonfmu binary finds the
embedded interpreter's symbols without ``LD_PRELOAD``.  The ``ecos`` command-line program
(``ecospy/binaries/ecos``) is a plain C++ executable: it segfaults on the first call into a
pythonfmu FMU unless libpython is preloaded, and the wheel installs it without the execute
bit; ``python -m fltrack.toolchains.ecos_cli simulate --path case_iii.ssp --stepSize 0.01
--stopTime 40.005 --parameterSet quadrotor`` runs it with both handled (ecos_cli.py), and
:func:`run_ecos_cli` runs it for fltrack's tests; both preload libpython only when an FMU
of the SSP needs it (the compiled set, fmus/compiled/, needs nothing: every block is
compiled).

It writes ``<ssp stem>.csv`` in the working directory with ", " separators, columns
``instance::variable[REAL]`` (names may contain commas: split on ", "), values printed
with ``std::to_string`` (6 decimals: a 5e-7 quantisation), and it stops when
``t + h > stopTime`` on an accumulated float time, so ``--stopTime 40`` ends at 39.99 s.
That is why the functions here use the Python APIs, which give full double precision.

What the tools do, read from their sources (libcosim 52cc825: ``ssp/ssp_parser.cpp``,
``ssp/ssp_loader.cpp``, ``slave_simulator.cpp``, ``algorithm/fixed_step_algorithm.cpp``;
ecos 0.7.2: ``ssp/ssp.cpp``, ``ssp/ssp_loader.cpp``, ``simulation.cpp``,
``algorithm/fixed_step_algorithm.cpp``) and confirmed by re-running their schemes through
our own FMI wrappers, which reproduces both tools' results bit for bit:

libcosim
    *Jacobi without feedthrough resolution.*  Every step each slave applies the inputs
    transferred after the previous step, does ``fmi2DoStep(t, h)`` and reads its outputs
    right away; the outputs are then copied to the connected inputs, to be applied before
    the next step.  An output with direct feedthrough (our controller's torque and y) is
    therefore read with the inputs of time t, and it reaches the plant one step late.
    Initialisation: parameters are set before ``fmi2SetupExperiment``; in initialisation
    mode N = (number of slaves) set/get/transfer rounds resolve feedthrough at t0.  Time is
    integer nanoseconds, the step must be a whole number of ns.  Component-level
    ParameterBindings are applied (the first set of every component by default);
    system-level bindings are ignored.  Its SSD parser (boost property_tree) iterates the
    children of ``osp:Algorithm`` and throws ``Unknown algorithm: <xmlattr>`` if that
    element has any attribute -- including a namespace declaration, which is where
    fltrack's ``ssd_bytes`` declares ``xmlns:osp``.  :func:`run_libcosim` then loads a copy
    of the SSD with the declaration moved to the root element (the same XML information).
ecos
    *The same Jacobi scheme, plus one extra set/get.*  Each step every instance applies its
    pending inputs, steps and is read; the connections are copied; then every instance
    applies the new inputs and is read again, and only that second read is recorded -- but
    not transferred again.  So the plant sees the same one-step-late torque as in libcosim
    (the states agree with libcosim to 1e-10), while the recorded feedthrough outputs are
    consistent with the inputs at t + h.  Time is an accumulated double (t += h).  ecos
    applies exactly one *named* parameter set (``init(start, name)``; none by default) and
    groups sets by name across components; fltrack names each component's inline set after
    the component, so the unchanged SSP runs with the FMUs' default parameters and no
    warning.  :func:`run_ecos` loads a copy in which all component-level sets share one name
    and applies it.  ecos ignores FMI status codes (``fmi2DoStep``'s result is discarded),
    so an FMU failure is only visible as frozen or non-finite values.

Neither tool reads the OSP annotation's step from here: both functions take ``step`` and
``stop`` explicitly (libcosim's ``from_ssp_file(step_size=...)`` overrides it; ecos never
reads it).  Each function reads back every parameter given in the SSD from the running
FMUs and raises if the tool did not apply it.
"""
import csv
import math
import re
import shutil
import tempfile
import time as _time
import xml.etree.ElementTree as ET
import zipfile
from contextlib import contextmanager
from pathlib import Path, PurePosixPath

# shared with the ecos command line (ecos_cli.py); ssp_needs_libpython re-exported (tests import it here)
from .ecos_binaries import EcosCliError, ecos_program, ssp_needs_libpython  # noqa: F401

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSD_FILE = "SystemStructure.ssd"
#: the name run_ecos gives to every component-level parameter set when they differ
ECOS_PARAMETER_SET = "component_bindings"


# ------------------------------------------------------------------ reading the SSP
def _read_ssd(ssp_path, tool):
    """(text of SystemStructure.ssd, {name: text} of the .ssv files it may refer to)."""
    p = Path(ssp_path)
    try:
        if p.is_dir():
            ssd = (p / SSD_FILE).read_text(encoding="utf-8")
            files = {f.relative_to(p).as_posix(): f.read_text(encoding="utf-8")
                     for f in p.rglob("*.ssv")}
        elif p.is_file() and zipfile.is_zipfile(p):
            with zipfile.ZipFile(p) as zf:
                ssd = zf.read(SSD_FILE).decode("utf-8")
                files = {n: zf.read(n).decode("utf-8") for n in zf.namelist() if n.endswith(".ssv")}
        else:
            raise RuntimeError(f"{tool}: {p} is neither an .ssp archive nor a folder with "
                               f"{SSD_FILE}")
    except (OSError, KeyError) as exc:
        raise RuntimeError(f"{tool}: cannot read {SSD_FILE} of {p}: {exc}") from None
    return ssd, files


def _typed(elem):
    """(type, value) of an ssv:Parameter's value element."""
    kind = elem.tag.split("}")[1]
    text = elem.get("value")
    if kind == "Real":
        return kind, float(text)
    if kind == "Integer":
        return kind, int(text)
    if kind == "Boolean":
        return kind, text.strip().lower() in ("true", "1")
    return kind, text


def _bindings(ssd_text, ssv_files, tool):
    """Analyse the SSD: {component: (set name, binding source or None, {var: (type, value)})},
    the start time, and refuse what both tools would silently drop or crash on."""
    try:
        root = ET.fromstring(ssd_text.encode("utf-8"))
    except ET.ParseError as exc:
        raise RuntimeError(f"{tool}: {SSD_FILE} is not well-formed XML: {exc}") from None
    q = lambda tag: f"{{{SSD_NS}}}{tag}"  # noqa: E731
    v = lambda tag: f"{{{SSV_NS}}}{tag}"  # noqa: E731
    system = root.find(q("System"))
    if system is None:
        raise RuntimeError(f"{tool}: {SSD_FILE} has no ssd:System")
    if system.find(q("ParameterBindings")) is not None:
        raise RuntimeError(f"{tool}: the SSD has system-level ParameterBindings, which {tool} "
                           "ignores; pack with all values at component level")
    if system.find(f"{q('Elements')}/{q('System')}") is not None:
        raise RuntimeError(f"{tool}: nested ssd:System elements are not supported by {tool}")
    if re.search(r"<ssc:(Enumeration|Binary)\b|<ssv:Enumeration\b", ssd_text):
        # libcosim's parser calls COSIM_PANIC (abort) on these: refuse before it kills us
        raise RuntimeError(f"{tool}: the SSD uses Enumeration or Binary connectors/parameters, "
                           "which libcosim and ecos do not support")
    out = {}
    for comp in system.iter(q("Component")):
        name = comp.get("name")
        pbs = comp.findall(f"{q('ParameterBindings')}/{q('ParameterBinding')}")
        if not pbs:
            continue
        if len(pbs) > 1:
            raise RuntimeError(f"{tool}: component '{name}' has {len(pbs)} ParameterBindings; "
                               "only one per component is supported here (ecos keeps one set "
                               "per name, libcosim applies only the first by default)")
        pb = pbs[0]
        if pb.find(q("ParameterMapping")) is not None:
            raise RuntimeError(f"{tool}: component '{name}': ParameterMapping is not supported")
        source = pb.get("source")
        if source is None:
            pset = pb.find(f"{q('ParameterValues')}/{v('ParameterSet')}")
        else:
            source = PurePosixPath(source).as_posix()   # "./a.ssv" -> "a.ssv"
            if source not in ssv_files:
                raise RuntimeError(f"{tool}: component '{name}': ParameterBinding source "
                                   f"'{source}' is not in the SSP")
            pset = ET.fromstring(ssv_files[source].encode("utf-8"))
        if pset is None:
            continue
        values = {}
        for par in pset.iter(v("Parameter")):
            children = list(par)
            if children:
                values[par.get("name")] = _typed(children[0])
        out[name] = (pset.get("name", ""), source, values)
    de = root.find(q("DefaultExperiment"))
    start = float(de.get("startTime", "0")) if de is not None else 0.0
    return out, start


@contextmanager
def _working_copy(ssp_path, ssd_text=None, ssv_files=None):
    """The SSP as given (ssd_text None) or a temporary folder copy of it with a new
    SystemStructure.ssd and .ssv files; yields the path to load."""
    if ssd_text is None and not ssv_files:
        yield Path(ssp_path)
        return
    with tempfile.TemporaryDirectory(prefix="fltrack-indep-") as tmp:
        folder = Path(tmp) / Path(ssp_path).stem
        src = Path(ssp_path)
        if src.is_dir():
            shutil.copytree(src, folder)
        else:
            with zipfile.ZipFile(src) as zf:
                zf.extractall(folder)
        if ssd_text is not None:
            (folder / SSD_FILE).write_text(ssd_text, encoding="utf-8")
        for name, text in (ssv_files or {}).items():
            (folder / name).write_text(text, encoding="utf-8")
        yield folder


def _loaded(ssp_path, change):
    return str(ssp_path) if change is None else f"a temporary copy of {ssp_path} (see changes)"


def _steps(start, step, stop, tool):
    if not (step > 0 and math.isfinite(step) and stop > start):
        raise RuntimeError(f"{tool}: need step > 0 and stop > start ({start}), got step={step!r}, "
                           f"stop={stop!r}")
    n = (stop - start) / step
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise RuntimeError(f"{tool}: stop - start = {stop - start!r} s is not a multiple of the "
                           f"step {step!r} s")
    return int(round(n))


def _split(variables, tool):
    out = []
    for full in variables:
        comp, dot, var = str(full).partition(".")
        if not dot or not comp or not var:
            raise RuntimeError(f"{tool}: variable '{full}' is not 'component.variable'")
        out.append((comp, var))
    if not out:
        raise RuntimeError(f"{tool}: no variables to record")
    return out


def _write_csv(out_csv, variables, times, columns, tool):
    bad = [(variables[j], times[k]) for j, col in enumerate(columns)
           for k, x in enumerate(col) if not math.isfinite(x)]
    out_csv = Path(out_csv)
    out_csv.parent.mkdir(parents=True, exist_ok=True)
    with open(out_csv, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time"] + list(variables))
        for k, t in enumerate(times):
            w.writerow([t] + [col[k] for col in columns])  # csv writes repr(float)
    if bad:
        raise RuntimeError(f"{tool}: {bad[0][0]} is not finite at t = {bad[0][1]:.6g} s "
                           f"(results written to {out_csv})")


def _check_applied(bindings, read_back, tool):
    """read_back(component, variable, type) -> value the FMU holds (None: not readable)."""
    wrong = []
    for comp, (_, _, values) in bindings.items():
        for var, (kind, want) in values.items():
            if kind not in ("Real", "Integer", "Boolean"):
                continue
            got = read_back(comp, var, kind)
            if got is None or got != want:
                wrong.append(f"{comp}.{var} = {got!r} (SSD: {want!r})")
    if wrong:
        raise RuntimeError(f"{tool} did not apply {len(wrong)} SSD parameter value(s): "
                           + "; ".join(wrong[:5]) + (" ..." if len(wrong) > 5 else ""))


# ------------------------------------------------------------------ libcosim
_OSP_ALGORITHM = re.compile(r"<osp:Algorithm(\s[^>]*?)?\s*(/?)>")
_XMLNS = re.compile(r'\s(xmlns:[\w.-]+)\s*=\s*("[^"]*"|\'[^\']*\')')


def _ssd_for_libcosim(ssd_text):
    """(text, change) with the namespace declarations of <osp:Algorithm> moved to the root
    element, or (None, None) if none are there.  libcosim's parser (ssp_parser.cpp) iterates
    the children of osp:Algorithm in a boost property tree, where attributes are a child
    named "<xmlattr>", and rejects every child but osp:FixedStepAlgorithm."""
    m = _OSP_ALGORITHM.search(ssd_text)
    if not m or not (m.group(1) or "").strip():
        return None, None
    attrs = m.group(1)
    decls = _XMLNS.findall(attrs)
    if _XMLNS.sub("", attrs).strip():
        raise RuntimeError("libcosim: <osp:Algorithm> carries attributes other than namespace "
                           "declarations, which libcosim rejects ('Unknown algorithm: <xmlattr>')")
    root = re.search(r"<ssd:SystemStructureDescription\b[^>]*>", ssd_text)
    if root is None:
        raise RuntimeError("libcosim: no <ssd:SystemStructureDescription> start tag in the SSD")
    root_tag = root.group(0)
    declared = dict(_XMLNS.findall(root_tag))
    add = ""
    for prefix, uri in decls:
        if prefix in declared:
            if declared[prefix].strip("'\"") != uri.strip("'\""):
                raise RuntimeError(f"libcosim: {prefix} is bound to two namespaces in the SSD")
            continue
        add += f" {prefix}={uri}"
    new_root = root_tag[:len("<ssd:SystemStructureDescription")] + add + \
        root_tag[len("<ssd:SystemStructureDescription"):]
    text = ssd_text[:m.start()] + f"<osp:Algorithm{m.group(2)}>" + ssd_text[m.end():]
    text = text.replace(root_tag, new_root, 1)
    return text, ("moved the namespace declaration(s) " + ", ".join(p for p, _ in decls)
                  + " from <osp:Algorithm> to the root element (libcosim rejects any "
                  "attribute on osp:Algorithm: 'Unknown algorithm: <xmlattr>')")


def _libcosim_series(obs, index, vr, n):
    """(times in ns, values) of one recorded variable for steps 0..n.  libcosimpy trims the
    samples it returns by the number of zero *step numbers* in its buffer, so a request
    from step 0 loses one sample: step 0 is fetched on its own, with a spare slot."""
    t0, s0, v0 = obs.time_series_real_samples(index, vr, from_step=0, sample_count=2)
    t1, s1, v1 = obs.time_series_real_samples(index, vr, from_step=1, sample_count=n)
    steps = list(s0[:1]) + list(s1)
    if steps != list(range(n + 1)):
        raise RuntimeError(f"libcosim: the time series observer returned steps {steps[:3]}... "
                           f"({len(steps)} samples) instead of 0..{n}")
    return list(t0[:1]) + list(t1), list(v0[:1]) + list(v1)


def run_libcosim(ssp_path, step, stop, variables, out_csv, log_level="WARNING"):
    """Run an .ssp archive (or SSP folder) in libcosim's fixed-step algorithm and write a CSV.

    step, stop: communication step and stop time [s] (start: the SSD's DefaultExperiment).
    variables: "component.variable" names of Real variables, recorded at every step
    (t0 included) by a time-series observer.  Returns a dict with the tool, the path
    loaded, the changes made to the SSD (see the module docstring), rows and times.
    Raises RuntimeError("libcosim: ...") on any failure.
    """
    tool = "libcosim"
    try:
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy._internal import get_last_error_message
    except Exception as exc:  # ImportError, or OSError for a missing libtbb.so.12
        raise RuntimeError(f"{tool}: cannot import libcosimpy ({exc}); install it with "
                           "'pip install libcosimpy' and 'apt-get install -y libtbb12'") from None
    names = _split(variables, tool)
    ssd_text, ssv_files = _read_ssd(ssp_path, tool)
    bindings, start = _bindings(ssd_text, ssv_files, tool)
    n = _steps(start, step, stop, tool)
    step_ns = round(step * 1e9)
    if abs(step * 1e9 - step_ns) > 1e-6 or step_ns <= 0:
        raise RuntimeError(f"{tool}: the step {step!r} s is not a whole number of nanoseconds")
    fixed, change = _ssd_for_libcosim(ssd_text)
    log_output_level(getattr(CosimLogLevel, log_level.upper()))
    t_load = _time.perf_counter()
    with _working_copy(ssp_path, fixed) as path:
        try:
            ex = CosimExecution.from_ssp_file(str(path), step_size=step_ns)
        except AssertionError:
            raise RuntimeError(f"{tool}: cannot load {ssp_path}: "
                               f"{get_last_error_message()}") from None
        slaves = {s.name.decode(): s.index for s in ex.slave_infos()}
        info = {}
        for comp in {c for c, _ in names} | set(bindings):
            if comp not in slaves:
                raise RuntimeError(f"{tool}: no component '{comp}' in {ssp_path} "
                                   f"(has {sorted(slaves)})")
            info[comp] = {v.name.decode(): v for v in ex.slave_variables(slaves[comp])}
        obs = CosimObserver.create_time_series(buffer_size=n + 1)  # default keeps 10000
        last = CosimObserver.create_last_value()
        ex.add_observer(obs)
        ex.add_observer(last)
        refs = []
        for comp, var in names:
            vd = info[comp].get(var)
            if vd is None:
                raise RuntimeError(f"{tool}: component '{comp}' has no variable '{var}'")
            if CosimVariableType(vd.type) != CosimVariableType.REAL:
                raise RuntimeError(f"{tool}: {comp}.{var} is not a Real variable")
            if not obs.start_time_series(slaves[comp], value_reference=vd.reference,
                                         variable_type=CosimVariableType.REAL):
                raise RuntimeError(f"{tool}: cannot observe {comp}.{var}: "
                                   f"{get_last_error_message()}")
            refs.append((slaves[comp], vd.reference))
        load_time = _time.perf_counter() - t_load
        t_run = _time.perf_counter()
        if not ex.step(n):
            st = ex.status()
            raise RuntimeError(f"{tool}: the simulation failed at t = "
                               f"{st.current_time / 1e9:.6g} s: {get_last_error_message()}")
        run_time = _time.perf_counter() - t_run
        st = ex.status()
        if st.current_time != round(start * 1e9) + n * step_ns:
            raise RuntimeError(f"{tool}: stopped at t = {st.current_time / 1e9:.9g} s, "
                               f"not {stop} s")

        def read_back(comp, var, kind):
            vd = info[comp].get(var)
            if vd is None:
                return None
            getter = {"Real": last.last_real_values, "Integer": last.last_integer_values,
                      "Boolean": last.last_boolean_values}[kind]
            return getter(slaves[comp], [vd.reference])[0]

        _check_applied(bindings, read_back, tool)
        columns, times = [], None
        for index, vr in refs:
            t_ns, values = _libcosim_series(obs, index, vr, n)
            times = times or [x / 1e9 for x in t_ns]
            columns.append(values)
        del ex  # frees the slaves before the working copy is removed
    _write_csv(out_csv, [f"{c}.{v}" for c, v in names], times, columns, tool)
    return {"tool": tool, "loaded": _loaded(ssp_path, change),
            "changes": [change] if change else [], "rows": len(times),
            "load_time": load_time, "run_time": run_time}


# ------------------------------------------------------------------ ecos
_PARAMETER_SET = re.compile(r'(<ssv:ParameterSet\b[^>]*?\bname\s*=\s*)("[^"]*"|\'[^\']*\')')


def _sets_for_ecos(ssd_text, ssv_files, bindings):
    """(ssd text or None, {ssv name: text}, set name, change) giving every component-level
    parameter set one name, so that ecos's single init(start, name) applies all of them."""
    names = {name for name, _, _ in bindings.values()}
    if not bindings:
        return None, {}, None, None
    if len(names) == 1:
        return None, {}, names.pop(), None
    new = f'"{ECOS_PARAMETER_SET}"'
    text = _PARAMETER_SET.sub(lambda m: m.group(1) + new, ssd_text)
    files = {src: _PARAMETER_SET.sub(lambda m: m.group(1) + new, ssv_files[src])
             for _, src, _ in bindings.values() if src is not None}
    change = (f"renamed the component-level parameter sets {sorted(names)} to "
              f"'{ECOS_PARAMETER_SET}' (ecos applies one named set per run, none by default)")
    return text, files, ECOS_PARAMETER_SET, change


def run_ecos(ssp_path, step, stop, variables, out_csv, log_level="warn"):
    """Run an .ssp archive (or SSP folder) in ecos's fixed-step algorithm (ecospy API) and
    write a CSV.

    Same arguments and result as :func:`run_libcosim`; the result also names the parameter
    set applied.  Values are read with ``get_real`` after ``init`` and after every step.
    Raises RuntimeError("ecos: ...") on any failure it can see -- but ecos cannot see an
    FMU's failure: it discards the status of fmi2DoStep (and of every other FMI call), it
    instantiates with loggingOn = false so the FMU's messages are dropped, and its C API has
    no switch for debug logging.  A component that fails (say a parameter it rejects) then
    simply stops moving while the run "succeeds"; libcosim and our master stop with the
    FMU's error.  Cross-check with :func:`run_libcosim` when in doubt.
    """
    tool = "ecos"
    try:
        from ecospy import EcosLib, EcosSimulation
    except Exception as exc:
        raise RuntimeError(f"{tool}: cannot import ecospy ({exc}); install it with "
                           "'pip install ecospy' (and 'apt-get install -y libtbb12')") from None
    names = _split(variables, tool)
    ssd_text, ssv_files = _read_ssd(ssp_path, tool)
    bindings, start = _bindings(ssd_text, ssv_files, tool)
    n = _steps(start, step, stop, tool)
    text, files, set_name, change = _sets_for_ecos(ssd_text, ssv_files, bindings)
    EcosLib.set_log_level(log_level)
    ids = [f"{c}::{v}" for c, v in names]
    t_load = _time.perf_counter()
    with _working_copy(ssp_path, text, files) as path:
        try:
            sim = EcosSimulation(step_size=float(step), ssp_path=str(path))
        except Exception as exc:
            raise RuntimeError(f"{tool}: cannot load {ssp_path}: {exc}") from None
        with sim:
            if not sim.init(float(start), set_name):
                raise RuntimeError(f"{tool}: initialisation failed: {EcosLib.get_last_error()}")
            getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool}

            def read_back(comp, var, kind):
                try:
                    return getters[kind](f"{comp}::{var}")
                except Exception:
                    return None

            _check_applied(bindings, read_back, tool)
            get = sim.get_real
            try:
                rows = [[get(i) for i in ids]]
            except Exception as exc:
                raise RuntimeError(f"{tool}: cannot read the recorded variables: {exc}") from None
            times = [sim.get_time()]
            load_time = _time.perf_counter() - t_load
            t_run = _time.perf_counter()
            for _ in range(n):
                times.append(sim.step(1))
                rows.append([get(i) for i in ids])
            run_time = _time.perf_counter() - t_run
            if abs(times[-1] - stop) > 1e-6 * step:
                raise RuntimeError(f"{tool}: stopped at t = {times[-1]!r} s, not {stop} s")
            sim.terminate()
    columns = [list(col) for col in zip(*rows)]
    _write_csv(out_csv, [f"{c}.{v}" for c, v in names], times, columns, tool)
    return {"tool": tool, "loaded": _loaded(ssp_path, change),
            "changes": [change] if change else [], "parameter_set": set_name,
            "rows": len(times), "load_time": load_time, "run_time": run_time}


# ------------------------------------------------------------------ the ecos command line
def _ecos_program():
    """ecospy's ``ecos`` program, made executable where the wheel installed it without the
    execute bit (fltrack.toolchains.ecos_cli, which the documented command line uses too)."""
    try:
        return ecos_program("ecos")
    except EcosCliError as exc:
        raise RuntimeError(f"ecos: {exc}") from None


def run_ecos_cli(ssp_path, step, stop, variables, out_csv, preload="auto", timeout=600):
    """Run an .ssp archive (or SSP folder) with the ``ecos simulate`` command line and write
    fltrack's CSV of the variables.  preload: "auto" (LD_PRELOAD of this interpreter's
    libpython only if an FMU needs it: :func:`ssp_needs_libpython`), True or False.

    Its CSV prints values with std::to_string (6 decimals: the values here differ from
    :func:`run_ecos`'s by up to 5e-7 in absolute terms) and it stops when t + h > stopTime
    on an accumulated time, so it is asked for stop + step / 2.  Returns the info dict of
    :func:`run_ecos` plus "preloaded" (the LD_PRELOAD given, or None)."""
    import os
    import subprocess
    from .c_host import libpython_path
    tool = "ecos"
    names = _split(variables, tool)
    ssd_text, ssv_files = _read_ssd(ssp_path, tool)
    bindings, start = _bindings(ssd_text, ssv_files, tool)
    n = _steps(start, step, stop, tool)
    text, files, set_name, change = _sets_for_ecos(ssd_text, ssv_files, bindings)
    if preload == "auto":
        preload = ssp_needs_libpython(ssp_path)
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    if preload:
        env["LD_PRELOAD"] = str(libpython_path())
    with tempfile.TemporaryDirectory(prefix="fltrack-ecos-cli-") as tmp, \
            _working_copy(ssp_path, text, files) as path:
        exe = _ecos_program()
        cmd = [str(exe), "simulate", "--path", str(path), "--stepSize", repr(float(step)),
               "--startTime", repr(float(start)), "--stopTime", repr(float(stop) + 0.5 * step),
               "-l", "warn"] + (["--parameterSet", set_name] if set_name else [])
        t_run = _time.perf_counter()
        proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True,
                              timeout=timeout)
        run_time = _time.perf_counter() - t_run
        how = "with LD_PRELOAD of libpython" if preload else "without libpython preloaded"
        if proc.returncode != 0:
            raise RuntimeError(f"{tool}: the command line exited with status {proc.returncode} "
                               f"({how}):\n{proc.stderr[-2000:]}")
        csvs = sorted(Path(tmp).glob("*.csv"))
        if len(csvs) != 1:
            raise RuntimeError(f"{tool}: expected one CSV from the command line, found "
                               f"{[c.name for c in csvs]}\n{proc.stderr[-2000:]}")
        lines = csvs[0].read_text().splitlines()
    header = lines[0].split(", ")
    index = {}
    for j, col in enumerate(header):
        if col.endswith("]") and "::" in col:
            index[col[:col.rindex("[")]] = j
    missing = [f"{c}.{v}" for c, v in names if f"{c}::{v}" not in index]
    if missing:
        raise RuntimeError(f"{tool}: the command line's CSV has no column for {missing}")
    rows = [line.split(", ") for line in lines[1:] if line.strip()]
    times = [float(r[header.index("time")]) for r in rows]
    if len(rows) != n + 1 or abs(times[-1] - stop) > 1e-6 * step:
        raise RuntimeError(f"{tool}: the command line wrote {len(rows)} rows to t = "
                           f"{times[-1] if times else None!r} s, not {n + 1} to {stop} s")
    columns = [[float(r[index[f"{c}::{v}"]]) for r in rows] for c, v in names]
    _write_csv(out_csv, [f"{c}.{v}" for c, v in names], times, columns, tool)
    return {"tool": "ecos (command line)", "loaded": _loaded(ssp_path, change),
            "changes": [change] if change else [], "parameter_set": set_name,
            "rows": len(times), "run_time": run_time,
            "preloaded": env.get("LD_PRELOAD")}
