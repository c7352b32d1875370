"""Reference results (FMI-LS-REF): one standalone experiment per FMU, run through the FMU
itself.  (Not the monolithic reference of a system, nor an exosystem reference trajectory.)

Each block has a fixed experiment (parameters, input signals, start/stop/step).  Its
result is shipped in two forms:

* inside the FMU, in the layout of the FMI Layered Standard References (FMI-LS-REF,
  1.0.0-alpha.1): ``extra/org.fmi-standard.fmi-ls-ref/`` with ``fmi-ls-manifest.xml`` and the
  related files (parameters as SSV, inputs and result as CSV), plus
  ``documentation/fmi-ls-ref.txt`` describing the experiment (added by the build);
* as a cross-check folder in the FMI cross-check dialect, ``crosscheck/<model>/`` with
  ``<model>_ref.csv``, ``<model>_ref.opt``, ``<model>_in.csv`` and ``README.md``
  (``fltrack refs`` regenerates it; a test re-simulates every FMU and compares).
"""
import contextlib
import io
from pathlib import Path

import numpy as np

from .. import blocks

CROSSCHECK = blocks.ROOT / "crosscheck"
LS_REF = "extra/org.fmi-standard.fmi-ls-ref"
REL_TOL = 1e-6


def recorded_inputs(scenario="case_iii", controller="controller", stop=5.0):
    """(times, {input: values}) of a controller's reference experiment: the plant and
    exosystem outputs its inputs are wired to in `scenario`, first `stop` s (for the paper's
    case (iii): the flip and the climb), recorded from the in-process cores at every 10 ms
    step; keyed by the controller's input names."""
    import tempfile
    from ..master import CoSimulation
    from ..studies.results import Results
    from ..studies.scenario import load_scenario, with_options
    sc = with_options(load_scenario(scenario), stop=stop, output_interval=0.01)
    system = sc.system_def()
    # in the system's connection order: for the paper's loop the measured plant outputs, then
    # the exosystem's target and its derivatives
    wired = {c.end_connector: f"{c.start_element}.{c.start_connector}"
             for c in system.connections if c.end_element == controller
             and c.start_element != controller}
    with tempfile.TemporaryDirectory() as d:
        CoSimulation(sc.system, sc.parameter_sets(), list(wired.values()), instances="core",
                     record_defaults=False).run(sc.experiment, Path(d) / "r.csv")
        r = Results(Path(d) / "r.csv")
    return r.time, {n: r[src] for n, src in wired.items()}


#: the reference experiment of each block, from the block's own folder (<kind>/<vehicle>/experiment.py,
#: EXPERIMENT): start, stop, step, parameters (different from the start values), the input
#: signals (``signals(t) -> {input: value}``, or a recorded ``table() -> (times, {input:
#: values})``) and a description.  A block without one gets :func:`experiment`'s default: its
#: start values over its default experiment.
EXPERIMENTS = {b.name: b.experiment["EXPERIMENT"] for b in blocks.BLOCKS
               if b.experiment and "EXPERIMENT" in b.experiment}


def experiment(block):
    """The block's reference experiment: its EXPERIMENTS entry or, for a block without one,
    every parameter and input at its start value over the interface's default experiment."""
    if block in EXPERIMENTS:
        return EXPERIMENTS[block]
    de = blocks.block(block).interface.default_experiment
    return {"start": float(de.get("startTime", 0.0)), "stop": float(de.get("stopTime", 1.0)),
            "step": float(de.get("stepSize", 0.01)), "parameters": {},
            "signals": lambda t: {},
            "description": "the block alone, every parameter and input at its start value"}


def input_table(block):
    """(names, structured array) of the experiment's input signals at every step."""
    ex = experiment(block)
    if "table" in ex:
        t, cols = ex["table"]()
        names = list(cols)
        data = [t] + [cols[n] for n in names]
    else:
        t = np.arange(ex["start"], ex["stop"] + 0.5 * ex["step"], ex["step"])
        f = ex["signals"]
        names = list(f(0.0))
        rows = [f(float(ti)) for ti in t]
        data = [t] + [np.array([r[n] for r in rows]) for n in names]
    arr = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    for n, col in zip(["time"] + names, data):
        arr[n] = col
    return names, arr


def simulate(block, fmu_path, inputs=None):
    """Run the block's experiment through its FMU (fmpy); returns (outputs, result)."""
    from fmpy import read_model_description, simulate_fmu
    ex = experiment(block)
    md = read_model_description(str(fmu_path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    if inputs is None:
        inputs = input_table(block)[1]
    # fmpy prints a warning for every input the table leaves at its start value
    with contextlib.redirect_stdout(io.StringIO()):
        result = simulate_fmu(str(fmu_path), start_time=ex["start"], stop_time=ex["stop"],
                              step_size=ex["step"], output_interval=ex["step"],
                              start_values=dict(ex["parameters"]),
                              input=inputs if len(inputs.dtype.names) > 1 else None, output=outputs,
                              validate=False)
    return outputs, result


def read_csv(path):
    """A cross-check CSV as a structured array.  Our names contain commas inside quotes
    (`R[1,1]`, FMI structured naming), which the cross-check rules allow (RFC 4180 quoting)
    but fmpy.util.read_csv splits on, so this reads with the csv module."""
    import csv
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    names, data = rows[0], np.array([[float(x) for x in r] for r in rows[1:]])
    arr = np.zeros(len(data), dtype=[(n, float) for n in names])
    for k, n in enumerate(names):
        arr[n] = data[:, k]
    return arr


def csv_text(arr, names):
    lines = [",".join(f'"{n}"' for n in ["time"] + list(names))]
    cols = [arr["time"]] + [arr[n] for n in names]
    for i in range(len(arr)):
        lines.append(",".join(repr(float(c[i])) for c in cols))
    return "\n".join(lines) + "\n"


def ref_opt_text(block):
    ex = experiment(block)
    return (f"StartTime, {ex['start']!r}\nStopTime, {ex['stop']!r}\nStepSize, {ex['step']!r}\n"
            f"RelTol, {REL_TOL!r}\n")


def ls_ref_files(block, fmu_path):
    """{archive path: bytes} of the FMI-LS-REF files for one FMU."""
    from ..ssp import Parameter, ssv_bytes
    ex = experiment(block)
    names, inputs = input_table(block)
    outputs, result = simulate(block, fmu_path, inputs)
    iface = blocks.block(block).interface
    params = {n: Parameter(iface.var(n).type, v, iface.var(n).unit if iface.var(n).type == "Real" else "")
              for n, v in ex["parameters"].items()}
    manifest = f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiReferences xmlns:fmi-ls="http://fmi-standard.org/fmi-ls-manifest"
    fmi-ls:fmi-ls-name="org.fmi-standard.fmi-ls-ref" fmi-ls:fmi-ls-version="1.0.0-alpha.1"
    fmi-ls:fmi-ls-description="Layered Standard providing information on related files included in an FMU.">
  <Related type="application/x-ssp-parameter-set" source="reference_parameters.ssv" role="parameter" description="Parameters of the reference experiment"/>
  <Related type="text/csv" source="reference_inputs.csv" role="testcase" description="Input signals of the reference experiment, at every communication step"/>
  <Related type="text/csv" source="reference_result.csv" role="result" description="Outputs of the reference experiment: {ex["description"]}; start {ex["start"]!r} s, stop {ex["stop"]!r} s, fixed step {ex["step"]!r} s"/>
  <Related type="text/plain" source="../../documentation/fmi-ls-ref.txt" role="document" description="How the reference results were made"/>
</fmiReferences>
'''
    doc = (f"Reference results of {iface.model_name} (FMI-LS-REF files in {LS_REF}/).\n\n"
           f"Experiment: {ex['description']}.\n"
           f"Start {ex['start']!r} s, stop {ex['stop']!r} s, fixed communication step "
           f"{ex['step']!r} s, co-simulation; the inputs of reference_inputs.csv are set at "
           "every communication point before the step, the parameters of "
           "reference_parameters.ssv before initialization, everything else at its start "
           "value.  reference_result.csv holds every output at every step.  Made with fmpy's "
           "simulate_fmu from this very FMU; the same experiment re-run must reproduce it to "
           f"rounding (relative tolerance {REL_TOL:g} in the cross-check folder's _ref.opt).\n")
    return {f"{LS_REF}/fmi-ls-manifest.xml": manifest.encode(),
            f"{LS_REF}/reference_parameters.ssv": ssv_bytes("reference", params),
            f"{LS_REF}/reference_inputs.csv": csv_text(inputs, names).encode(),
            f"{LS_REF}/reference_result.csv": csv_text(result, outputs).encode(),
            "documentation/fmi-ls-ref.txt": doc.encode()}


def write_crosscheck(block, fmu_path, folder=CROSSCHECK):
    """crosscheck/<model>/ in the FMI cross-check dialect; returns the folder."""
    model = blocks.block(block).model_name
    ex = experiment(block)
    out = Path(folder) / model
    out.mkdir(parents=True, exist_ok=True)
    names, inputs = input_table(block)
    outputs, result = simulate(block, fmu_path, inputs)
    (out / f"{model}_in.csv").write_text(csv_text(inputs, names))
    (out / f"{model}_ref.csv").write_text(csv_text(result, outputs))
    (out / f"{model}_ref.opt").write_text(ref_opt_text(block))
    params = "\n".join(f"| `{n}` | {v!r} |" for n, v in ex["parameters"].items())
    (out / "README.md").write_text(
        f"# {model}: cross-check reference\n\n"
        f"Experiment: {ex['description']}.\n\n"
        f"Co-simulation, start {ex['start']!r} s, stop {ex['stop']!r} s, fixed step "
        f"{ex['step']!r} s (`{model}_ref.opt`); inputs `{model}_in.csv` (set at every "
        f"communication point); outputs `{model}_ref.csv` (every output, every step).\n\n"
        "Parameters different from the FMU's start values:\n\n| parameter | value |\n|---|---|\n"
        f"{params}\n\n"
        f"Made by `fltrack refs` from `fmus/{block}.fmu` with fmpy's `simulate_fmu`; "
        "`fltrack/tests/test_crosscheck.py` re-simulates and compares (tube of fmpy's "
        "cross-check validation, and the largest difference).  The FMU itself is a build "
        "product, not committed: `fltrack build` makes it.\n")
    return out
