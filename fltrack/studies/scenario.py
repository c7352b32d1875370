"""Scenarios: a TOML file naming the system file, the parameter sets applied to it and the
experiment.  Parameter values live in SSP files (the SSD's bindings and .ssv sets); a
scenario only says which ones, plus optional command-line overrides.

    description = "Section IV case (iii)"
    system = "quadrotor/SystemStructure.ssd"       # .ssd, .ssp or folder, relative to this file
    parameter_sets = ["quadrotor/case_iii.ssv"]    # applied in order, after the SSD's bindings
    allow_external = ["../vendor"]                 # optional: folders (relative to this file)
                                                   # component sources may come from besides
                                                   # the system's folder and fmus/; true: any

    [experiment]
    start = 0.0
    stop = 40.0
    step = 0.01
    output_interval = 0.01
    algorithm = "gauss-seidel"                     # or "jacobi"
    terminate = "end"                              # an FMU's request to end the run: "end"
                                                   # (status "terminated", exit 0) or "error"

    [record]
    variables = ["controller.thrust"]              # added to the always-recorded positions

    [coupling]                                     # all optional
    no_feedthrough = ["plant.*"]                   # outputs declared free of feedthrough
    feedthrough = "declared"                       # or "measured" (at initialization)
    measure_feedthrough = false                    # measure and report, use the declared
    loop_method = "auto"                           # algebraic loops: "fixed-point", "newton"
    loop_tolerance = 1e-10
    loop_max_iterations = 100
    isolate = true                                 # every FMU in a worker process of its own
    call_timeout = 60.0                            # isolated: seconds before an FMU is hung

    [components.plant]                             # per component, all optional
    isolate = true                                 # this FMU in a worker process
    call_timeout = 5.0
    interface = "me"                               # step a CS+ME FMU as Model Exchange
    method = "DOP853"                              # Model Exchange: the master's integrator
    rtol = 1e-8
    atol = 1e-8
    max_step = 0.01
"""
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..blocks import SCENARIO_DIR
from ..master import Experiment, MasterError
from ..ssp import Parameter, SspError, read_ssv

@dataclass
class Scenario:
    name: str
    path: Path
    system: Path
    parameter_files: list
    experiment: Experiment
    record: list = field(default_factory=list)
    overrides: dict = field(default_factory=dict)  # "component.variable" -> value
    description: str = ""
    coupling: dict = field(default_factory=dict)   # the [coupling] table
    components: dict = field(default_factory=dict)  # the [components.<name>] tables
    #: component sources from outside the system's folder: False, True (anywhere) or folders
    allow_external: object = False

    def system_def(self):
        """The scenario's system, read with its allow_external (SystemDef)."""
        from ..ssp import read_system
        try:
            return read_system(self.system, allow_external=self.allow_external)
        except SspError as exc:
            raise MasterError(str(exc)) from None

    def master_options(self, model_exchange=False):
        """Keyword arguments of CoSimulation (or, with model_exchange, ModelExchange) from the
        scenario's [coupling] and [components] tables."""
        from ..master.exchange import LoopOptions
        c = self.coupling
        loops = LoopOptions(**{k: c[f"loop_{k}"] for k in ("method", "tolerance", "max_iterations")
                               if f"loop_{k}" in c})
        out = {"no_feedthrough": list(c.get("no_feedthrough", [])), "loop_options": loops,
               "allow_external": self.allow_external}
        if not model_exchange:
            out.update(feedthrough=c.get("feedthrough", "declared"),
                       measure_feedthrough=bool(c.get("measure_feedthrough", False)),
                       component_options={k: dict(v) for k, v in self.components.items()},
                       isolate=c.get("isolate", False), call_timeout=c.get("call_timeout"))
        return out

    def parameter_sets(self):
        sets = []
        for f in self.parameter_files:
            try:
                sets.append(read_ssv(f))
            except SspError as exc:
                raise MasterError(f"scenario {self.path.name}: {exc}") from None
        if self.overrides:
            lines = _parameter_lines(self.path)
            sets.append({k: _as_parameter(k, v, lines.get((k, repr(v)), "override (--set or a "
                                                                "sweep axis)"))
                         for k, v in self.overrides.items()})
        return sets


def _parameter_lines(path):
    """{(name, repr(value)): "file:line"} of the scenario file's [parameters] entries (the
    origin an error names; a value changed since, by --set or a sweep, is not found)."""
    try:
        text = Path(path).read_text()
        table = tomllib.loads(text).get("parameters", {})
    except (OSError, tomllib.TOMLDecodeError):
        return {}
    out, inside = {}, False
    for n, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if stripped.startswith("["):
            inside = stripped == "[parameters]"
            continue
        key = stripped.partition("=")[0].strip().strip('"').strip("'")
        if inside and key in table:
            out[(key, repr(table[key]))] = f"{Path(path).name}:{n}"
    return out


def _as_parameter(name, value, origin="override"):
    if isinstance(value, bool):
        return Parameter("Boolean", value, origin=origin)
    if isinstance(value, int):
        return Parameter("Integer", value, origin=origin)
    if isinstance(value, float):
        return Parameter("Real", value, origin=origin)
    raise MasterError(f"override '{name}': value {value!r} is not a number or boolean")


def parse_override(text):
    """'plant.M=2' -> ("plant.M", 2.0); true/false for Booleans, integers stay integers."""
    name, eq, raw = text.partition("=")
    if not eq or not name.strip():
        raise MasterError(f"--set {text!r}: expected component.variable=value")
    raw = raw.strip()
    if raw.lower() in ("true", "false"):
        return name.strip(), raw.lower() == "true"
    try:
        return name.strip(), int(raw)
    except ValueError:
        pass
    try:
        return name.strip(), float(raw)
    except ValueError:
        raise MasterError(f"--set {text!r}: {raw!r} is not a number or true/false") from None


def find_scenario(ref):
    """A scenario path from a path or a name under scenarios/ ('case_iii')."""
    p = Path(ref)
    candidates = [p, p.with_suffix(".toml"), SCENARIO_DIR / p, SCENARIO_DIR / f"{ref}.toml"]
    for c in candidates:
        if c.is_file():
            return c
    from ..master.errors import suggest
    names = sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
    raise MasterError(f"scenario {ref!r} not found{suggest(str(ref), names)} (known scenarios: "
                      f"{', '.join(names)})")


#: the type of every scalar or list entry of a scenario file (key path: (check, what))
def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _strings(v):
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


TYPES = {"description": (lambda v: isinstance(v, str), "a string"),
         "system": (lambda v: isinstance(v, str), "a string (the system file's path)"),
         "parameter_sets": (_strings, "a list of strings (.ssv paths)"),
         "experiment": (lambda v: isinstance(v, dict), "a table"),
         "record": (lambda v: isinstance(v, dict), "a table"),
         "parameters": (lambda v: isinstance(v, dict), "a table"),
         "coupling": (lambda v: isinstance(v, dict), "a table"),
         "experiment.algorithm": (lambda v: isinstance(v, str), "a string"),
         "experiment.adaptive": (lambda v: isinstance(v, bool), "true or false"),
         "record.variables": (_strings, "a list of strings"),
         "coupling.no_feedthrough": (_strings, "a list of strings"),
         "coupling.feedthrough": (lambda v: isinstance(v, str), "a string"),
         "coupling.measure_feedthrough": (lambda v: isinstance(v, bool), "true or false"),
         "coupling.loop_method": (lambda v: isinstance(v, str), "a string"),
         "coupling.loop_tolerance": (_number, "a number"),
         "coupling.loop_max_iterations": (lambda v: isinstance(v, int)
                                          and not isinstance(v, bool), "a whole number")}
for _k in ("start", "stop", "step", "output_interval", "tolerance", "step_min", "step_max",
           "max_values"):
    TYPES[f"experiment.{_k}"] = (_number, "a number (no quotes)")


def _check_types(path, data):
    """MasterError naming the first entry of the scenario whose type is wrong."""
    for key, (ok, what) in TYPES.items():
        table, _, name = key.rpartition(".")
        where = data.get(table, {}) if table else data
        if isinstance(where, dict) and name in where and not ok(where[name]):
            raise MasterError(f"scenario {path.name}: '{key}' must be {what}, not "
                              f"{where[name]!r}")


def _scenario_text(path):
    """The scenario file's text, or a one-line MasterError: unreadable, or not UTF-8 text
    (a binary file; an .ssp archive, which is a system, not a scenario)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MasterError(f"scenario {path}: cannot be read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = (f"; an .ssp archive is a system, not a scenario: name it in a scenario's "
                f"system = \"{path.name}\"" if data[:4] == b"PK\x03\x04" else "")
        raise MasterError(f"scenario {path}: not a text file (a scenario is a TOML file in "
                          f"UTF-8; byte {exc.start} is {data[exc.start]:#04x}){hint}") from None


def load_scenario(ref):
    path = find_scenario(ref)
    try:
        data = tomllib.loads(_scenario_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise MasterError(f"scenario {path}: not valid TOML: {exc}") from None
    base = path.parent
    allowed = {"description", "system", "parameter_sets", "experiment", "record", "parameters",
               "coupling", "components", "allow_external"}
    unknown = set(data) - allowed
    if unknown:
        raise MasterError(f"scenario {path.name}: unknown keys {sorted(unknown)} (allowed: "
                          f"{sorted(allowed)})")
    if "system" not in data:
        raise MasterError(f"scenario {path.name}: no 'system' (the SSP system file)")
    _check_types(path, data)
    system = (base / data["system"]).resolve()
    files = [(base / f).resolve() for f in data.get("parameter_sets", [])]
    for f in files:
        if not f.is_file():
            raise MasterError(f"scenario {path.name}: parameter set {f} not found")
    ex = data.get("experiment", {})
    unknown = set(ex) - {"start", "stop", "step", "output_interval", "algorithm", "adaptive",
                         "tolerance", "step_min", "step_max", "terminate", "max_values"}
    if unknown:
        raise MasterError(f"scenario {path.name}: unknown experiment keys {sorted(unknown)}")
    experiment = Experiment(start=ex.get("start", 0.0), stop=ex.get("stop", 1.0),
                            step=ex.get("step", 0.01), output_interval=ex.get("output_interval"),
                            algorithm=ex.get("algorithm", "gauss-seidel"),
                            adaptive=ex.get("adaptive", False), tolerance=ex.get("tolerance", 1e-3),
                            step_min=ex.get("step_min", 1e-5), step_max=ex.get("step_max"),
                            terminate=ex.get("terminate", "end"), max_values=ex.get("max_values"))
    unknown = set(data.get("record", {})) - {"variables"}
    if unknown:
        from ..master.errors import suggest
        raise MasterError(f"scenario {path.name}: unknown [record] keys {sorted(unknown)}"
                          f"{suggest(min(unknown), ['variables'])} ([record] takes variables)")
    record = list(data.get("record", {}).get("variables", []))
    coupling = dict(data.get("coupling", {}))
    unknown = set(coupling) - {"no_feedthrough", "feedthrough", "measure_feedthrough",
                               "loop_method", "loop_tolerance", "loop_max_iterations",
                               "isolate", "call_timeout"}
    if unknown:
        raise MasterError(f"scenario {path.name}: unknown [coupling] keys {sorted(unknown)}")
    if not isinstance(coupling.get("isolate", False), bool):
        raise MasterError(f"scenario {path.name}: [coupling] isolate must be true or false, not "
                          f"{coupling['isolate']!r}")
    external = data.get("allow_external", False)
    if isinstance(external, list) and all(isinstance(f, str) for f in external):
        external = [(base / f).resolve() for f in external]
    elif not isinstance(external, bool):
        raise MasterError(f"scenario {path.name}: allow_external must be true, false or a list "
                          f"of folders, not {external!r}")
    components = data.get("components", {})
    if not isinstance(components, dict) or not all(isinstance(v, dict) for v in components.values()):
        raise MasterError(f"scenario {path.name}: [components] must hold one table per "
                          "component ([components.plant])")
    return Scenario(path.stem, path, system, files, experiment, record,
                    dict(data.get("parameters", {})), data.get("description", ""), coupling,
                    {k: dict(v) for k, v in components.items()}, external)


def with_options(scenario, step=None, stop=None, algorithm=None, output_interval=None,
                 overrides=None, adaptive=None, tolerance=None, coupling=None,
                 allow_external=None, terminate=None, max_values=None):
    """A copy with command-line options applied.  A new step keeps the output interval a
    multiple of it (the interval becomes max(interval, step) rounded to a multiple)."""
    ex = scenario.experiment
    changes = {}
    if step is not None:
        changes["step"] = step
        oi = ex.output_interval if output_interval is None else output_interval
        if oi is not None and step > 0:
            k = max(1, round(oi / step))
            changes["output_interval"] = k * step
    if output_interval is not None and step is None:
        changes["output_interval"] = output_interval
    if stop is not None:
        changes["stop"] = stop
    if algorithm is not None:
        changes["algorithm"] = algorithm
    if adaptive is not None:
        changes["adaptive"] = adaptive
    if tolerance is not None:
        changes["tolerance"] = tolerance
    if terminate is not None:
        changes["terminate"] = terminate
    if max_values is not None:
        changes["max_values"] = max_values
    new = replace(scenario, experiment=replace(ex, **changes))
    if coupling:
        new = replace(new, coupling={**scenario.coupling, **coupling})
    if overrides:
        new = replace(new, overrides={**scenario.overrides, **dict(overrides)})
    if allow_external:
        new = replace(new, allow_external=True)
    return new
