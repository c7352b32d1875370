"""libcosim's and ecos's co-simulation algorithm, re-run through fltrack's own FMU wrappers
(system_tests/test_independent_masters.py: each tool's CSV is reproduced by this to 1e-9
of each column's peak, which is what explains their difference from fltrack's master)."""
import importlib
import os

import numpy as np
import pytest

from ..master import CoSimulation
from ..studies.scenario import load_scenario, with_options


def why_not(tool):
    """None if the tool's Python package can be imported and its library loaded."""
    try:
        if tool == "libcosim":
            importlib.import_module("libcosimpy.CosimExecution")
            importlib.import_module("libcosimpy._internal").libcosimc()
        else:
            importlib.import_module("ecospy")
    except Exception as exc:
        return (f"{tool} cannot be imported ({type(exc).__name__}: {exc}); "
                "pip install libcosimpy ecospy; apt-get install -y libtbb12")
    return None


def needs(tool):
    """Skip when the tool is not installed -- except under FLTRACK_REQUIRE_ALL=1 (.ci/run),
    where the test runs and fails on the import."""
    why = why_not(tool)
    return pytest.mark.skipif(why is not None and not os.environ.get("FLTRACK_REQUIRE_ALL"),
                              reason=str(why))


TOOLS = [pytest.param(t, marks=needs(t)) for t in ("libcosim", "ecos")]


def emulate(tool, scenario, variables, stop, h=0.01):
    """The scenario through our own FMU wrappers, stepped with the tool's algorithm
    (libcosim or ecos: Jacobi without feedthrough, their time arithmetic; see
    fltrack/toolchains/libcosim_ecos.py): {variable: array} with "time".  Uses the master's
    loaded instances and checked wiring (private API: this is a test of the explanation of
    the tools' results, not a feature)."""
    sc = with_options(load_scenario(scenario), step=h, output_interval=h)
    sim = CoSimulation(sc.system, sc.parameter_sets(), list(variables), record_defaults=False)
    sim._load()
    try:
        cp, inst = sim.coupling, sim.instances
        names = list(cp.order)
        src = {n: [(l.src, cp.fetch[l.src].index(l.src_var)) for l in cp.links[n]] for n in names}
        rec = [(c, cp.fetch[c].index(v)) for c, v in (x.split(".", 1) for x in variables)]
        for n in names:
            inst[n].instantiate()
        for n in names:
            inst[n].setup(0.0, stop)
            inst[n].set_parameters(cp.parameters.get(n, {}))
            inst[n].configure([l.dst_var for l in cp.links[n]], cp.fetch[n])
        for n in names:
            inst[n].enter_init()
        outs = {n: list(inst[n].get_outputs(0.0)) for n in names}

        def transfer():
            return {n: [outs[a][b] for a, b in src[n]] for n in names}

        # initialisation: N set/get rounds with transfers, then exit and one more transfer
        pending = transfer()
        for _ in names:
            for n in names:
                inst[n].set_inputs(pending[n], 0.0)
                outs[n] = list(inst[n].get_outputs(0.0))
            pending = transfer()
        for n in names:
            inst[n].set_inputs(pending[n], 0.0)
            inst[n].exit_init()
            outs[n] = list(inst[n].get_outputs(0.0))
        pending = transfer()
        times, rows = [0.0], [[outs[c][k] for c, k in rec]]
        n_steps, h_ns, t = round(stop / h), round(h * 1e9), 0.0
        for k in range(n_steps):
            if tool == "libcosim":      # integer nanoseconds, converted per call
                t, dt = k * h_ns / 1e9, (k + 1) * h_ns / 1e9 - k * h_ns / 1e9
            else:                       # ecos: t accumulates, h fixed
                dt = h
            for n in names:             # Jacobi: inputs from the last transfer
                inst[n].set_inputs(pending[n], t)
                inst[n].do_step(t, dt)
                outs[n] = list(inst[n].get_outputs(t + dt))   # read right after the step
            pending = transfer()
            t_new = (k + 1) * h_ns / 1e9 if tool == "libcosim" else t + dt
            if tool == "ecos":          # ecos: apply the new inputs and read again (recorded,
                for n in names:         # not transferred)
                    inst[n].set_inputs(pending[n], t_new)
                    outs[n] = list(inst[n].get_outputs(t_new))
            t = t_new
            times.append(t)
            rows.append([outs[c][k] for c, k in rec])
    finally:
        sim._close()
    data = np.array(rows)
    out = {v: data[:, j] for j, v in enumerate(variables)}
    out["time"] = np.array(times)
    return out
