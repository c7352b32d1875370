"""The checks of a sweep's runs that need the scenario's system, made in the client before the
cluster starts and before any progress line (``fltrack sweep``: :func:`check_runs`).

load_sweep (spec.py) checks the file against the scenario's variables; what a run would
find only when its worker assigns its values is checked here, for every distinct run:

* the master's checks of the run's parameter values (fltrack.master.cosim.CoSimulation's
  ``set_parameters``: names, types, structural parameters, units, finiteness), on the
  model descriptions, no FMU loaded;
* the parameter checks of fltrack's own blocks (their cores' constructors raise
  :class:`fltrack.contract.ParameterError`: a mass <= 0, an unknown reference), which the
  FMUs built from those cores (Python and compiled alike: docs/compiled.md) make at
  initialization.  A component fltrack did not build is checked by the master only.

A problem is a SweepError naming the file, the run, its axis values and the component."""
from ...master import CoSimulation, MasterError


def check_runs(sweep):
    """Check the runs of sweep (see the module docstring): SweepError on the first problem.  The master checks each parameter value on its own, so it sees one run for
    every grid value of every axis and one for the random axes' draws (finite numbers of
    the axis' type: spec.py); the cores check values together (an inertia tensor), so each
    block whose parameters the axes set sees every distinct set of its values."""
    from ...ssp.system_def import Parameter
    from .spec import SweepError, run_scenario_of

    def err(msg):
        return SweepError(f"sweep file {sweep.path.name}: {msg}")
    base = sweep.scenario
    try:
        sim = CoSimulation(base.system, base.parameter_sets(), base.record,
                           **base.master_options())
    except MasterError as exc:
        raise err(f"scenario {base.name}: {exc}") from None
    given = {c: dict(ps) for c, ps in sim.coupling.parameters.items()}   # the scenario's own
    cores = _cores(sim)
    touched = {t.split(".", 1)[0] for run in sweep.runs[:1] for t in run.params} & set(cores)
    covered, seen = set(), {c: set() for c in touched}
    for run in sweep.runs:
        pairs = {(a.name, "random" if a.random else repr(run.values[a.name]))
                 for a in sweep.axes}
        try:
            if not pairs <= covered:
                covered |= pairs
                sim.set_parameters(run_scenario_of(base, run).parameter_sets())
            for comp in touched:
                mine = {t.split(".", 1)[1]: v for t, v in run.params.items()
                        if t.split(".", 1)[0] == comp}
                key = tuple(sorted((k, repr(v)) for k, v in mine.items()))
                if key in seen[comp]:
                    continue
                seen[comp].add(key)
                params = dict(given.get(comp, {}))
                params.update({k: Parameter(sweep.types[f"{comp}.{k}"], v)
                               for k, v in mine.items()})
                cores[comp](params)
        except MasterError as exc:
            values = ", ".join(f"{k} = {v!r}" for k, v in run.values.items())
            raise err(f"run {run.index} ({values}): {exc}") from None


def _cores(sim):
    """{component: check(params)} for the components that are fltrack's blocks with the
    block's current interface (every parameter and input of the FMU is the core's)."""
    from ... import blocks
    from ...master.instances import CoreInstance
    out = {}
    for name, info in sim.infos.items():
        block = blocks.by_model_name(info.model_name)
        if block is None:
            continue
        core_class = block.core_class
        iface = core_class.interface
        settable = {n for n, v in info.variables.items() if v.causality in ("parameter", "input")}
        if not settable <= set(iface.parameters) | set(iface.inputs):
            continue     # an FMU of another interface version: the master's checks only

        def check(params, name=name, core_class=core_class, info=info):
            inst = CoreInstance(name, core_class, info)
            inst.set_parameters(params)
            inst.enter_init()     # the core's constructor: ParameterError -> MasterError
        out[name] = check
    return out
