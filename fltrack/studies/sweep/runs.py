"""The runs of a sweep (spec.py reads the file): the random axes drawn (:func:`draw`), each
grid point and sample assigned to scenario parameters and experiment settings
(:func:`assign`), and the :class:`Run` list with each run's key (:func:`make_runs`)."""
import hashlib
import itertools
import json
import math
from dataclasses import dataclass


#: the experiment settings a sweep file's [experiment] may change (and a run's key hashes)
EXPERIMENT_KEYS = ("start", "stop", "step", "output_interval", "algorithm")


@dataclass
class Run:
    """One run of a sweep: its index, the axes' values (column -> value), the scenario
    parameters it sets ("component.variable" -> value), its experiment settings and key."""
    index: int
    values: dict
    params: dict
    experiment: dict
    key: str


def draw(sweep):
    """{axis name: array of `samples` values} of the random axes, from numpy's Generator
    seeded with the file's seed, drawn in axis order (same file: same numbers)."""
    import numpy as np
    rng = np.random.default_rng(sweep.seed)
    out = {}
    for a in sweep.axes:
        if not a.random:
            continue
        d, x, y = a.distribution
        n = sweep.samples
        if d == "uniform":
            out[a.name] = rng.uniform(x, y, n)
        elif d == "normal":
            out[a.name] = rng.normal(x, y, n)
        else:
            out[a.name] = np.exp(rng.uniform(math.log(x), math.log(y), n))
    return out


def assign(sweep, values: dict):
    """(parameters "component.variable" -> value, experiment settings) of one run's axis
    values (axis name -> value)."""
    from ...geometry import exp_so3, mat_mul
    params, ex = {}, {}
    for a in sweep.axes:
        v = values[a.name]
        if a.kind == "set":
            for t in a.targets:
                if t.startswith("experiment."):
                    ex[t.split(".", 1)[1]] = v if isinstance(v, str) else float(v)
                else:
                    params[t] = _typed(sweep.types[t], v)
        elif a.kind == "scale":
            for t in a.targets:
                params[t] = sweep.base[t] * float(v)
        elif a.kind == "attitude":
            var = a.targets[0]
            names = [f"{var}[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
            r0 = tuple(float(sweep.base[n]) for n in names)
            r = mat_mul(r0, exp_so3(tuple(float(v) * c for c in a.vector)))
            params.update(zip(names, (float(x) for x in r)))
        else:
            var = a.targets[0]
            for i, c in zip((1, 2, 3), a.vector):
                n = f"{var}[{i}]"
                params[n] = float(sweep.base[n]) + float(v) * c
    return params, ex


def _typed(ty, v):
    if ty == "Real":
        return float(v)
    if ty == "Boolean":
        return bool(v)
    return int(v)


def run_key(sweep, params, experiment) -> str:
    """The hash of a run's full assignment, scenario and FMU set (what resume matches on)."""
    ex = sweep.scenario.experiment
    full_ex = {k: getattr(ex, k) for k in EXPERIMENT_KEYS}
    full_ex.update(experiment)
    doc = {"scenario": sweep.scenario.name, "set": sweep.fmu_set,
           "params": sorted((k, repr(v)) for k, v in params.items()),
           "experiment": sorted((k, repr(v)) for k, v in full_ex.items())}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def make_runs(sweep) -> list:
    """Every run of the sweep, in its deterministic order (see the module docstring)."""
    grid = [a for a in sweep.axes if not a.random]
    random = draw(sweep)
    runs = []
    for g, point in enumerate(itertools.product(*[a.values for a in grid])):
        for s in range(sweep.samples):
            values = dict(zip((a.name for a in grid), point))
            for name, arr in random.items():
                values[name] = float(arr[s])
            values = {a.name: values[a.name] for a in sweep.axes}
            params, ex = assign(sweep, values)
            runs.append(Run(g * sweep.samples + s, values, params, ex,
                            run_key(sweep, params, ex)))
    return runs
