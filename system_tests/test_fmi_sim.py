"""Every compiled FMU standalone in fmi-sim 0.7.0, a Rust FMI 2/3 simulator written by
someone else (crates.io; `cargo install fmi-sim --version 0.7.0`, scripts/install-fmi-sim):
FMI 2.0 (fmus/compiled/<block>.fmu) and FMI 3.0 (fmus/compiled/fmi3/<block>.fmu), Model
Exchange and Co-Simulation, every block the registry compiles.

Each run is the block's reference experiment (fltrack.build.ref_results: its parameters as
--init-values, its input signals as the input CSV, start, stop and step as the output
interval).  fmi-sim must exit 0 and write a sane CSV: the header "time" and the FMU's
outputs in model-description order, one row per output interval, the time column
start + k * step, every value finite.  Then the numbers: fltrack runs the same FMU with the
same algorithm fmi-sim uses (read from its sources, src/sim/fmi{2,3}/cs.rs, me.rs,
solver/euler.rs), through fmpy's bindings:

* Co-Simulation: inputs of row k set at t_k = start + k * step, then doStep(t_k, h_k),
  outputs read after the step; h_k is the step itself for FMI 2 (src/sim/fmi2/cs.rs) and
  t_{k+1} - t_k for FMI 3 (src/sim/fmi3/cs.rs), which differ in the last bits;
* Model Exchange: explicit Euler, one step per output interval:
  x += der(x) * (t_{k+1} - t_k) at the inputs of row k, then setTime(t_{k+1}), the inputs
  of row k+1, completedIntegratorStep.

The input table's times are start + k * step as numpy computes them, the times fmi-sim
interpolates at.  Its linear interpolation (src/sim/interpolation.rs) at a table time t_k
takes the segment that ends there, fraction (t_k - t_{k-1}) / (t_k - t_{k-1}) = 1, so the
input it sets is v_{k-1} + 1.0 * (v_k - v_{k-1}), which can differ from v_k in the last bit
(at t_0: v_0 + 0.0 * (v_1 - v_0) = v_0), except in FMI 3 Co-Simulation, where it looks up
"after the event" and takes the segment that starts there: v_k + 0.0 * (v_{k+1} - v_k) = v_k;
fltrack's run sets the same doubles (_fmi_sim_row).
Both runs then make the same FMI calls with the same arguments on the same binary, so the
derived bound is 0: every output at every row equal (Model Exchange included: Euler's truncation
error is the same in both, it is not compared with anything else).  A difference would be
fmi-sim calling the FMU otherwise, or the FMU not giving the same result for the same calls.
"""
import ctypes
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fltrack.build.compiled import COMPILED_BLOCKS
from fltrack.build.ref_results import csv_text, experiment, input_table, read_csv

FMI_SIM_VERSION = "0.7.0"
REQUIRED = bool(os.environ.get("FLTRACK_REQUIRE_ALL"))


def fmi_sim_path():
    """fmi-sim on PATH or in ~/.cargo/bin (cargo install's default), else None."""
    found = shutil.which("fmi-sim")
    cargo = Path.home() / ".cargo" / "bin" / "fmi-sim"
    return Path(found) if found else (cargo if cargo.is_file() else None)


@pytest.fixture(scope="module")
def fmi_sim():
    path = fmi_sim_path()
    if path is None:
        why = (f"fmi-sim {FMI_SIM_VERSION} not found (PATH, ~/.cargo/bin): "
               "scripts/install-fmi-sim installs it")
        if REQUIRED:
            pytest.fail(why + " (FLTRACK_REQUIRE_ALL=1)")
        pytest.skip(why)
    out = subprocess.run([str(path), "--version"], capture_output=True, text=True)
    version = (out.stdout + out.stderr).split("fmi-sim", 1)[-1].split()[:1]
    assert version == [FMI_SIM_VERSION], out.stdout + out.stderr
    return path


def _value_text(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v) if isinstance(v, int) else repr(float(v))


def run_fmi_sim(fmi_sim, fmu, block, interface, folder):
    """fmi-sim on the block's reference experiment; returns the output CSV's path."""
    ex = experiment(block)
    names, inputs = input_table(block)
    out = folder / f"fmi_sim_{interface}.csv"
    cmd = [str(fmi_sim), "-q", "--model", str(fmu), "-o", str(out)]
    if names:
        inp = folder / "inputs.csv"
        inp.write_text(csv_text(inputs, names))
        cmd += ["-i", str(inp)]
    cmd += ["model-exchange" if interface == "me" else "co-simulation",
            "-s", repr(float(ex["start"])), "-f", repr(float(ex["stop"])),
            "--output-interval", repr(float(ex["step"]))]
    for name, value in ex["parameters"].items():
        cmd += ["--init-values", f"{name}={_value_text(value)}"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"{' '.join(cmd)}\nexit {run.returncode}\n{run.stderr[-3000:]}"
    return out


# ------------------------------------------------------------------ fltrack's own run
def _instance(fmu, md, interface, folder):
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave
    fmi3 = md.fmiVersion.startswith("3")
    kind = md.modelExchange if interface == "me" else md.coSimulation
    cls = {(False, "me"): FMU2Model, (False, "cs"): FMU2Slave,
           (True, "me"): FMU3Model, (True, "cs"): FMU3Slave}[fmi3, interface]
    unzipped = extract(str(fmu), unzipdir=str(folder / f"unzipped_{interface}"))
    inst = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=kind.modelIdentifier,
               instanceName=md.modelName)
    inst.instantiate()
    return inst, fmi3


def _setter(inst, fmi3, variables):
    """set(names, values) by the variables' types."""
    def set_(names, values):
        for name, value in zip(names, values):
            v = variables[name]
            if v.type in ("Real", "Float64"):
                (inst.setFloat64 if fmi3 else inst.setReal)([v.valueReference], [float(value)])
            elif v.type == "Boolean":
                inst.setBoolean([v.valueReference], [bool(value)])
            else:
                (inst.setInt32 if fmi3 else inst.setInteger)([v.valueReference], [int(value)])
    return set_


def _fmi_sim_row(table, names, k, after_event=False):
    """The inputs fmi-sim sets at table time t_k (module docstring)."""
    if k == 0 or after_event:
        return [table[name][k] + 0.0 * (table[name][k + 1] - table[name][k]) for name in names]
    return [table[name][k - 1] + 1.0 * (table[name][k] - table[name][k - 1]) for name in names]


def run_fltrack(fmu, block, interface, folder):
    """The same experiment with fmi-sim's algorithm (module docstring); returns (output
    names, rows [time, outputs...])."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    ex = experiment(block)
    names, table = input_table(block)
    variables = {v.name: v for v in md.modelVariables}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    inst, fmi3 = _instance(fmu, md, interface, folder)
    set_ = _setter(inst, fmi3, variables)
    get = inst.getFloat64 if fmi3 else inst.getReal
    start, stop, h = float(ex["start"]), float(ex["stop"]), float(ex["step"])
    n = round((stop - start) / h)
    assert len(table) == n + 1
    # fmi-sim 0.7.0 looks inputs up "after the event" in FMI 3 Co-Simulation only
    after = fmi3 and interface == "cs"
    row = lambda k: _fmi_sim_row(table, names, k, after)  # noqa: E731
    set_(list(ex["parameters"]), list(ex["parameters"].values()))
    set_(names, row(0))
    if fmi3:
        inst.enterInitializationMode(startTime=start)
    else:
        inst.setupExperiment(startTime=start)
        inst.enterInitializationMode()
    inst.exitInitializationMode()
    if interface == "me":
        if fmi3:
            inst.updateDiscreteStates()
        else:
            inst.newDiscreteStates()
        inst.enterContinuousTimeMode()
        nx = md.numberOfContinuousStates
        x, dx = (ctypes.c_double * nx)(), (ctypes.c_double * nx)()
    rows, t = [], start
    for k in range(n + 1):
        t = start + k * h
        rows.append([t] + list(get([v.valueReference for v in outputs])))
        if k == n:
            break
        t_next = start + (k + 1) * h
        if interface == "cs":
            set_(names, row(k))
            inst.doStep(t, t_next - t if fmi3 else h)
            continue
        if nx:
            inst.getContinuousStates(x, nx)
            (inst.getContinuousStateDerivatives if fmi3 else inst.getDerivatives)(dx, nx)
            for i in range(nx):
                x[i] += dx[i] * (t_next - t)
            inst.setContinuousStates(x, nx)
        inst.setTime(t_next)
        set_(names, row(k + 1))
        inst.completedIntegratorStep()
    inst.terminate()
    inst.freeInstance()
    return [v.name for v in outputs], rows


# ------------------------------------------------------------------ the test
@pytest.mark.parametrize("interface", ["cs", "me"])
@pytest.mark.parametrize("standard", ["fmi2", "fmi3"])
@pytest.mark.parametrize("block", COMPILED_BLOCKS)
def test_fmi_sim_runs_the_compiled_fmu_as_fltrack_does(block, standard, interface, fmi_sim,
                                                      compiled_fmus, compiled3, tmp_path):
    fmu = (compiled3 if standard == "fmi3" else compiled_fmus)[block]
    csv_path = run_fmi_sim(fmi_sim, fmu, block, interface, tmp_path)
    names, rows = run_fltrack(fmu, block, interface, tmp_path)
    got = read_csv(csv_path)
    ex = experiment(block)
    n = round((ex["stop"] - ex["start"]) / ex["step"])
    assert list(got.dtype.names) == ["time"] + names
    assert len(got) == n + 1
    assert list(got["time"]) == [float(ex["start"]) + k * float(ex["step"]) for k in range(n + 1)]
    assert all(math.isfinite(x) for name in names for x in got[name])
    want = np.array(rows)
    worst = {name: float(np.max(np.abs(got[name] - want[:, j + 1])))
             for j, name in enumerate(names)}
    moved = [name for j, name in enumerate(names) if np.ptp(want[:, j + 1]) > 0]
    print(f"{block} {standard} {interface}: {len(names)} outputs, {len(moved)} moving, "
          f"{n + 1} rows; max |fmi-sim - fltrack| = {max(worst.values())!r}")
    assert moved, "the experiment moves no output: it would check nothing"
    assert max(worst.values()) == 0.0, {k: d for k, d in worst.items() if d}
