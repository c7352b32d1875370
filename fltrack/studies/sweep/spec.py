"""The sweep file: a scenario, axes over its parameters and experiment, the metrics' window
and thresholds (docs/robustness.md, "Sweep files").

    description = "bound against the pole, case (iii)"
    scenario = "case_iii"            # a .toml path (relative to this file) or a name: looked
                                     # up beside this file, in its parent folder, then under
                                     # scenarios/ (as fltrack run takes it)
    set = "compiled"                 # optional: "python" or "compiled" (the scenario's
                                     # _compiled twin); default: the scenario as named

    [experiment]                     # optional: the scenario's experiment, changed for every run
    stop = 20.0                      # start, stop, step, output_interval, algorithm

    [sweep]
    samples = 100                    # Monte-Carlo samples per grid point (random axes only)
    seed = 1                         # numpy Generator seed (default 0): same file, same samples

    [[axis]]                         # a grid axis: values = [...] or a range
    name = "controller.pole"         # its column in runs.csv; sets that variable ...
    range = { start = 1.0, stop = 8.0, num = 4, spacing = "log" }

    [[axis]]
    name = "mass_ratio"              # ... or, with scale, multiplies the scenario's values
    scale = ["plant.M", "plant.I[1,1]", "plant.I[2,2]", "plant.I[3,3]"]
    values = [0.5, 1.0, 2.0]

    [[axis]]
    name = "dist_x"                  # a random axis, drawn per Monte-Carlo sample
    set = ["plant.dist_accel_world[1]"]
    distribution = "uniform"         # low, high | "normal": mean, std | "loguniform": low, high
    low = -2.0
    high = 2.0

    [[axis]]
    name = "attitude_angle"          # plant.R0 = R0_base exp(angle axis^)  [rad]
    attitude = { variable = "plant.R0", axis = [1.0, 0.0, 0.0] }
    values = [0.0, 1.0, 2.0]

    [[axis]]
    name = "offset"                  # plant.o0_world = base + d direction  [m]
    offset = { variable = "plant.o0_world", direction = [1.0, 0.0, 0.0] }
    values = [0.0, 5.0]

    [metrics]
    window = 10.0                    # the last window [s] of max_y_last, max_track_last
    converged = 0.05                 # max_y_last <= converged [m]: converged
    bounded = 100.0                  # <= bounded [m]: bounded; beyond: diverged

An axis without scale/attitude/offset sets the variables of ``set`` (default: its name):
any parameter of the scenario's components (``plant.I[1,2]``: matrix elements by name), an
input the system leaves unconnected (the disturbances), or ``experiment.step``,
``experiment.algorithm``, ``experiment.stop``, ``experiment.output_interval``.

The runs: the Cartesian product of the grid axes (the first axis varies slowest), and for
each grid point ``samples`` Monte-Carlo samples; sample s draws the same random values at
every grid point (common random numbers: a map's points differ only by the grid).  Run
index = grid point * samples + s.  Everything is checked before any run starts: each
problem is a :class:`SweepError` naming the file, the axis and the key (exit status 2);
what only the scenario's system can say of a run's values (a mass <= 0) is checked by
:mod:`.preflight` before the cluster starts (fltrack sweep)."""
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ...master import ALGORITHMS, MasterError
from ...master.errors import suggest
from ...master.variants import set_twin
from ...ssp.sets import FMU_SETS, PYTHON

# the runs, re-exported (spec.load_sweep makes them; their names were imported from here)
from .runs import EXPERIMENT_KEYS, Run, assign, draw, make_runs, run_key  # noqa: F401

#: metrics defaults: the last 10 s (the paper's figures); converged within 5 cm of the
#: target; bounded within 100 m (beyond: diverged; case (iii) ends at 5.55 m, at pole 4
#: at 11.4 m: the bound grows fast as the pole falls, it is not a divergence)
WINDOW, CONVERGED, BOUNDED = 10.0, 0.05, 100.0
#: what an axis may set of the experiment (a sweep never makes runs adaptive)
EXPERIMENT_AXES = ("step", "algorithm", "stop", "output_interval")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"),
                 "loguniform": ("low", "high")}
SETS = FMU_SETS
#: the variable types an axis can set (runs._typed)
SWEPT_TYPES = ("Real", "Integer", "Enumeration", "Boolean")


class SweepError(MasterError):
    """A bad sweep file (found before any run starts): exit status 2."""
    exit_code = 2


@dataclass(frozen=True)
class Axis:
    name: str
    kind: str                  # "set" | "scale" | "attitude" | "offset"
    targets: tuple             # variables ("plant.M", "experiment.step"), or (vector variable,)
    vector: tuple = ()         # attitude: the rotation axis (unit); offset: the direction
    values: tuple | None = None          # a grid axis
    distribution: tuple | None = None    # a random axis: (name, p1, p2)

    @property
    def random(self):
        return self.distribution is not None


@dataclass
class Sweep:
    path: Path
    text: str
    description: str
    scenario: object           # fltrack.studies.scenario.Scenario (sweep [experiment] applied)
    fmu_set: str
    axes: list
    samples: int
    seed: int
    window: float = WINDOW
    converged: float = CONVERGED
    bounded: float = BOUNDED
    base: dict = field(default_factory=dict)     # "component.variable" -> the scenario's value
    types: dict = field(default_factory=dict)    # "component.variable" -> "Real" | ...
    runs: list = field(default_factory=list)

    @property
    def columns(self):
        """The swept quantities' columns, in axis order."""
        return [a.name for a in self.axes]


def _err(path, msg):
    return SweepError(f"sweep file {Path(path).name}: {msg}")


def _number(v):
    """A finite number (an integer too large for a float is none: its float() overflows)."""
    if isinstance(v, int) and not isinstance(v, bool):
        return abs(v) <= 1.7976931348623157e308
    return isinstance(v, float) and math.isfinite(v)


def _table(path, data, key, allowed, where=None):
    t = data.get(key, {})
    where = where or f"[{key}]"
    if not isinstance(t, dict):
        raise _err(path, f"{where} must be a table, not {t!r}")
    unknown = set(t) - set(allowed)
    if unknown:
        raise _err(path, f"{where}: unknown key(s) {sorted(unknown)} (allowed: {sorted(allowed)})")
    return t


def load_sweep(path) -> "Sweep":
    """Read and check a sweep file (see the module docstring); SweepError on any problem."""
    from ..scenario import find_scenario, load_scenario, with_options
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepError(f"sweep file {path}: cannot read it: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(path, f"not valid TOML: {exc}") from None
    allowed = {"description", "scenario", "set", "experiment", "sweep", "axis", "metrics"}
    unknown = set(data) - allowed
    if unknown:
        raise _err(path, f"unknown key(s) {sorted(unknown)} (allowed: {sorted(allowed)})")
    ref = data.get("scenario")
    if not isinstance(ref, str) or not ref:
        raise _err(path, "'scenario' must name the scenario (a name under scenarios/ or a "
                         ".toml path), e.g. scenario = \"case_iii\"")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _err(path, "'description' must be a string")
    fmu_set = data.get("set")
    if fmu_set is not None and fmu_set not in SETS:
        raise _err(path, f"set must be one of {', '.join(SETS)}, not {fmu_set!r}")
    # a path, or a name beside the sweep file, in its parent folder (scenarios/ for a file
    # in scenarios/sweeps/, also in a copy made by fltrack init), then under scenarios/
    here = path.resolve().parent
    local = next((c for c in (here / ref, here / f"{ref}.toml", here.parent / f"{ref}.toml")
                  if c.is_file()), None)
    try:
        spath = local or find_scenario(ref)
        spath = _twin(spath, fmu_set, path)
        scenario = load_scenario(spath)
    except SweepError:
        raise
    except MasterError as exc:
        raise _err(path, str(exc)) from None
    fmu_set = fmu_set or next((s for s in FMU_SETS if s != PYTHON and
                               scenario.name.endswith(f"_{s}")), PYTHON)
    ex = _table(path, data, "experiment", EXPERIMENT_KEYS)
    for k, v in ex.items():
        if k == "algorithm":
            if v not in ALGORITHMS and v not in ALGORITHMS.values():
                raise _err(path, f"[experiment] algorithm must be one of "
                                 f"{sorted(set(ALGORITHMS) | set(ALGORITHMS.values()))}, not {v!r}")
        elif not _number(v):
            raise _err(path, f"[experiment] {k} must be a number (no quotes), not {v!r}")
    if "start" in ex:
        from dataclasses import replace
        scenario = replace(scenario, experiment=replace(scenario.experiment,
                                                        start=float(ex["start"])))
    scenario = with_options(scenario, step=ex.get("step"), stop=ex.get("stop"),
                            output_interval=ex.get("output_interval"),
                            algorithm=ALGORITHMS.get(ex.get("algorithm"), ex.get("algorithm")))
    if scenario.experiment.adaptive:
        raise _err(path, f"scenario {scenario.name} has an adaptive step: a sweep runs fixed "
                         "steps (every run the same communication points)")
    try:
        scenario.experiment.check()
    except MasterError as exc:
        raise _err(path, f"[experiment]: {exc}") from None
    sw = _table(path, data, "sweep", ("samples", "seed"))
    samples, seed = sw.get("samples"), sw.get("seed", 0)
    for k, v in (("samples", samples), ("seed", seed)):
        if v is not None and (not isinstance(v, int) or isinstance(v, bool)):
            raise _err(path, f"[sweep] {k} must be a whole number, not {v!r}")
    if samples is not None and samples < 1:
        raise _err(path, f"[sweep] samples must be >= 1, not {samples}")
    if seed < 0:
        raise _err(path, f"[sweep] seed must be >= 0, not {seed}")
    m = _table(path, data, "metrics", ("window", "converged", "bounded"))
    for k, v in m.items():
        if not _number(v) or v <= 0:
            raise _err(path, f"[metrics] {k} must be a number > 0, not {v!r}")
    window = float(m.get("window", WINDOW))
    converged = float(m.get("converged", CONVERGED))
    bounded = float(m.get("bounded", BOUNDED))
    if bounded < converged:
        raise _err(path, f"[metrics] bounded ({bounded:g} m) must be >= converged "
                         f"({converged:g} m)")
    raw_axes = data.get("axis", [])
    if not isinstance(raw_axes, list) or not all(isinstance(a, dict) for a in raw_axes):
        raise _err(path, "axes are [[axis]] tables")
    if not raw_axes:
        raise _err(path, "no [[axis]]: a sweep needs at least one axis")
    known, types, base = _scenario_variables(path, scenario)
    axes = [_axis(path, i, a, scenario.name, known, types) for i, a in enumerate(raw_axes)]
    names = [a.name for a in axes]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise _err(path, f"two axes named {dup[0]!r} (each axis is a column of runs.csv)")
    reserved = set(names) & set(RESERVED)
    if reserved:
        raise _err(path, f"axis name {sorted(reserved)[0]!r} is a column of the result table; "
                         "choose another name")
    targets = [t for a in axes for t in _set_by(a)]
    twice = sorted({t for t in targets if targets.count(t) > 1})
    if twice:
        raise _err(path, f"{twice[0]} is set by two axes")
    randoms = [a for a in axes if a.random]
    if randoms and samples is None:
        raise _err(path, f"random axis {randoms[0].name!r} needs [sweep] samples = N (the "
                         "number of Monte-Carlo samples)")
    if samples is not None and not randoms and samples != 1:
        raise _err(path, "[sweep] samples without a random axis would repeat identical runs")
    sweep = Sweep(path, text, description, scenario, fmu_set, axes, samples or 1, seed,
                  window, converged, bounded, base, types)
    sweep.runs = make_runs(sweep)
    checked = set()
    for run in sweep.runs:   # every experiment the runs use, before any run starts
        key = tuple(sorted(run.experiment.items()))
        if key not in checked:
            checked.add(key)
            try:
                run_scenario_of(sweep.scenario, run).experiment.check()
            except MasterError as exc:
                raise _err(path, f"run {run.index} ({_describe(run.experiment)}): {exc}") from None
    return sweep


def _describe(ex):
    return ", ".join(f"experiment.{k} = {v!r}" for k, v in sorted(ex.items())) or "the scenario's"


def run_scenario_of(scenario, run):
    """The scenario of one run: the sweep's scenario with the run's parameters and experiment."""
    from ..scenario import with_options
    ex = run.experiment
    return with_options(scenario, step=ex.get("step"), stop=ex.get("stop"),
                        output_interval=ex.get("output_interval"),
                        algorithm=ex.get("algorithm"), overrides=run.params)


RESERVED = ("run", "key", "status", "reason", "max_y_last", "max_track_last", "peak_thrust",
            "peak_torque", "t_end", "wall_s", "worker")


def _twin(spath, fmu_set, path):
    """The scenario file of the chosen FMU set (fltrack.master.variants.set_twin), which
    must exist."""
    twin = set_twin(spath, fmu_set)
    if fmu_set is not None and not twin.is_file():
        raise _err(path, f"set = {fmu_set!r}: scenario {spath.stem} has no {fmu_set} twin {twin}")
    return twin


def _scenario_variables(path, scenario):
    """(settable "component.variable" -> why not, or None if settable; {name: type};
    {name: the scenario's value}).  Settable: parameters, and inputs no connection drives."""
    from ...master.system import model_infos, read_with_parameters
    try:
        sysdef, params = read_with_parameters(scenario.system_def(), scenario.parameter_sets())
        infos = model_infos(sysdef)
    except MasterError as exc:
        raise _err(path, f"scenario {scenario.name}: {exc}") from None
    connected = {}
    for con in sysdef.connections:
        a = f"{con.start_element}.{con.start_connector}"
        b = f"{con.end_element}.{con.end_connector}"
        connected[a], connected[b] = b, a   # SSP allows either way round
    known, types, base = {}, {}, {}
    from ...master.optional import contract_interface
    for comp in sysdef.components:
        iface = contract_interface(comp)
        for v in (iface.variables if iface is not None else ()):
            if v.extension is not None and v.name not in infos[comp.name].variables:
                # an optional extension the FMU lacks (fltrack.master.optional): not settable
                known[f"{comp.name}.{v.name}"] = (
                    f"component '{comp.name}' has no optional extension '{v.extension}' (its FMU "
                    f"lacks '{v.name}'), so {comp.name}.{v.name} cannot be swept")
        for name, v in infos[comp.name].variables.items():
            full = f"{comp.name}.{name}"
            if v.causality == "parameter":
                known[full] = None
            elif v.causality == "input":
                known[full] = (f"{full} is an input the system connects (driven by "
                               f"{connected[full]})" if full in connected else None)
            else:
                continue
            types[full] = v.type
            p = params.get(comp.name, {}).get(name)
            value = p.value if p is not None else v.start
            try:
                base[full] = float(value) if v.type == "Real" else value
            except (TypeError, ValueError):
                base[full] = value
    return known, types, base


def _set_by(axis):
    """The scenario variables an axis writes."""
    if axis.kind in ("set", "scale"):
        return [t for t in axis.targets if not t.startswith("experiment.")] + \
            [t for t in axis.targets if t.startswith("experiment.")]
    v = axis.targets[0]
    return ([f"{v}[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)] if axis.kind == "attitude"
            else [f"{v}[{i}]" for i in (1, 2, 3)])


def _check_target(path, where, t, scenario_name, known, types):
    if t.startswith("experiment."):
        k = t.split(".", 1)[1]
        if k not in EXPERIMENT_AXES:
            raise _err(path, f"{where}: {t} is not an experiment setting an axis can set (one "
                             f"of {', '.join('experiment.' + e for e in EXPERIMENT_AXES)})"
                             f"{suggest(t, ['experiment.' + e for e in EXPERIMENT_AXES])}")
        return
    if t not in known:
        raise _err(path, f"{where}: scenario {scenario_name} has no parameter {t}"
                         f"{suggest(t, known)}")
    if known[t] is not None:
        raise _err(path, f"{where}: {known[t]}; a sweep sets parameters and unconnected "
                         "inputs only")


def _vector(path, where, v, what):
    if not (isinstance(v, list) and len(v) == 3 and all(_number(x) for x in v)):
        raise _err(path, f"{where}: {what} must be three numbers, not {v!r}")
    n = math.sqrt(sum(x * x for x in v))
    if n == 0.0:
        raise _err(path, f"{where}: {what} must not be zero")
    return tuple(float(x) / n for x in v)


def _axis(path, i, a, scenario_name, known, types):
    name = a.get("name")
    where = f"axis {i + 1}" + (f" ({name!r})" if isinstance(name, str) else "")
    if not isinstance(name, str) or not name:
        raise _err(path, f"{where}: 'name' must be a non-empty string (its column in runs.csv)")
    kinds = [k for k in ("set", "scale", "attitude", "offset") if k in a]
    value_keys = [k for k in ("values", "range", "distribution") if k in a]
    dist_params = {"low", "high", "mean", "std"}
    allowed = {"name", "set", "scale", "attitude", "offset", "values", "range",
               "distribution"} | dist_params
    unknown = set(a) - allowed
    if unknown:
        raise _err(path, f"{where}: unknown key(s) {sorted(unknown)} (allowed: {sorted(allowed)})")
    if len(kinds) > 1:
        raise _err(path, f"{where}: give one of set, scale, attitude, offset, not {kinds}")
    kind = kinds[0] if kinds else "set"
    vec = ()
    if kind in ("set", "scale"):
        targets = a.get(kind, [name] if kind == "set" else None)
        if isinstance(targets, str):
            targets = [targets]
        if not (isinstance(targets, list) and targets and all(isinstance(t, str) for t in targets)):
            raise _err(path, f"{where}: {kind} must be a list of 'component.variable' names")
        for t in targets:
            _check_target(path, where, t, scenario_name, known, types)
            if kind == "scale" and (t.startswith("experiment.") or types.get(t) != "Real"):
                raise _err(path, f"{where}: scale multiplies Real parameters; {t} is not one")
        if kind == "set" and not all(t.startswith("experiment.") for t in targets) and \
                any(t.startswith("experiment.") for t in targets):
            raise _err(path, f"{where}: one axis sets either experiment settings or parameters")
    else:
        spec = a[kind]
        key = "axis" if kind == "attitude" else "direction"
        default = "plant.R0" if kind == "attitude" else "plant.o0_world"
        if not isinstance(spec, dict) or set(spec) - {"variable", key} or key not in spec:
            raise _err(path, f"{where}: {kind} must be a table {{ variable = \"{default}\", "
                             f"{key} = [x, y, z] }}")
        var = spec.get("variable", default)
        if not isinstance(var, str):
            raise _err(path, f"{where}: {kind}.variable must be a string")
        vec = _vector(path, where, spec[key], f"{kind}.{key}")
        targets = [var]
        probe = Axis(name, kind, (var,))
        for t in _set_by(probe):
            _check_target(path, where, t, scenario_name, known, types)
    targets = tuple(targets)
    is_algorithm = "experiment.algorithm" in targets
    if len(value_keys) != 1:
        raise _err(path, f"{where}: give exactly one of values = [...], range = {{...}} or "
                         f"distribution = \"...\" (found {value_keys or 'none'})")
    vk = value_keys[0]
    if vk != "distribution" and set(a) & dist_params:
        raise _err(path, f"{where}: {sorted(set(a) & dist_params)} belong to a distribution")
    values = distribution = None
    if vk == "values":
        values = a["values"]
        if not isinstance(values, list) or not values:
            raise _err(path, f"{where}: values must be a non-empty list (an empty axis makes "
                             "no run)")
        if is_algorithm:
            for v in values:
                if v not in ALGORITHMS and v not in ALGORITHMS.values():
                    raise _err(path, f"{where}: {v!r} is not an algorithm (one of "
                                     f"{sorted(set(ALGORITHMS.values()))})")
            values = [ALGORITHMS.get(v, v) for v in values]
        else:
            # a Boolean axis may say true/false: as its column holds them, the ints 1 and 0
            flags = all(types.get(t) == "Boolean" for t in targets)
            values = [int(v) if flags and isinstance(v, bool) else v for v in values]
        if not is_algorithm and not all(_number(v) for v in values):
            bad = next(v for v in values if not _number(v))
            raise _err(path, f"{where}: values must be finite numbers, not {bad!r}")
        values = tuple(values)
    elif vk == "range":
        values = tuple(_range(path, where, a["range"]))
    else:
        distribution = _distribution(path, where, a)
    if is_algorithm and vk != "values":
        raise _err(path, f"{where}: experiment.algorithm takes values = [...]")
    for t in (targets if kind in ("set", "scale") else _set_by(Axis(name, kind, targets))):
        ty = types.get(t)
        if t.startswith("experiment.") or ty is None:
            continue
        if ty not in SWEPT_TYPES:   # what the worker's assignment (runs._typed) would fail on
            raise _err(path, f"{where}: {t} is {ty}; an axis sets {', '.join(SWEPT_TYPES)} "
                             "variables")
        if kind != "set" and ty != "Real":
            raise _err(path, f"{where}: {kind} sets Real variables; {t} is {ty}")
        if distribution is not None and ty != "Real":
            raise _err(path, f"{where}: a random axis draws real numbers; {t} is {ty} "
                             "(give its values = [...])")
        if values is None or is_algorithm:
            continue
        if ty in ("Integer", "Enumeration", "Boolean") and not all(
                float(v).is_integer() for v in values):
            raise _err(path, f"{where}: {t} is {ty}: whole numbers only")
        if ty == "Boolean" and not all(v in (0, 1) for v in values):
            bad = next(v for v in values if v not in (0, 1))
            raise _err(path, f"{where}: {t} is Boolean: 0 or 1 (false or true) only, not "
                             f"{bad!r}")
    if values is not None and not is_algorithm:
        if "experiment.step" in targets and min(values) <= 0:
            raise _err(path, f"{where}: experiment.step must be > 0")
    return Axis(name, kind, targets, vec, values, distribution)


def _range(path, where, r):
    if not isinstance(r, dict):
        raise _err(path, f"{where}: range must be a table {{ start, stop, num, spacing }}")
    unknown = set(r) - {"start", "stop", "num", "spacing"}
    if unknown:
        raise _err(path, f"{where}: range: unknown key(s) {sorted(unknown)}")
    for k in ("start", "stop", "num"):
        if k not in r:
            raise _err(path, f"{where}: range needs {k}")
    start, stop, num = r["start"], r["stop"], r["num"]
    spacing = r.get("spacing", "linear")
    if not _number(start) or not _number(stop):
        raise _err(path, f"{where}: range start and stop must be finite numbers")
    if not isinstance(num, int) or isinstance(num, bool):
        raise _err(path, f"{where}: range num must be a whole number, not {num!r}")
    if num < 1:
        raise _err(path, f"{where}: empty range (num = {num}; num must be >= 1)")
    if spacing not in ("linear", "log"):
        raise _err(path, f"{where}: range spacing must be 'linear' or 'log', not {spacing!r}")
    import numpy as np
    if spacing == "log":
        if start <= 0 or stop <= 0:
            raise _err(path, f"{where}: log spacing needs start and stop > 0 (got {start!r}, "
                             f"{stop!r})")
        v = np.geomspace(float(start), float(stop), num)
    else:
        v = np.linspace(float(start), float(stop), num)
    out = [float(x) for x in v]
    out[0] = float(start)
    if num > 1:
        out[-1] = float(stop)
    return out


def _distribution(path, where, a):
    d = a["distribution"]
    if d not in DISTRIBUTIONS:
        raise _err(path, f"{where}: distribution must be one of {', '.join(DISTRIBUTIONS)}, "
                         f"not {d!r}{suggest(str(d), DISTRIBUTIONS)}")
    p1, p2 = DISTRIBUTIONS[d]
    extra = ({"low", "high", "mean", "std"} - {p1, p2}) & set(a)
    if extra:
        raise _err(path, f"{where}: a {d} distribution takes {p1} and {p2}, not {sorted(extra)}")
    for k in (p1, p2):
        if k not in a:
            raise _err(path, f"{where}: a {d} distribution needs {k}")
        if not _number(a[k]):
            raise _err(path, f"{where}: {k} must be a finite number, not {a[k]!r}")
    x, y = float(a[p1]), float(a[p2])
    if d == "normal" and y < 0:
        raise _err(path, f"{where}: normal std must be >= 0, not {y:g}")
    if d != "normal" and x >= y:
        raise _err(path, f"{where}: {d} needs low < high (got low = {x:g}, high = {y:g})")
    if d == "loguniform" and x <= 0:
        raise _err(path, f"{where}: loguniform needs low > 0 (got {x:g})")
    return (d, x, y)


