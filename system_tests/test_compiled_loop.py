"""Case (iii) with fmus/compiled/plant.fmu (generated from PlantCore, docs/compiled.md)
swapped in for the Python plant FMU: only the plant's source in the system file changes;
and with the compiled plant and fmus/compiled/controller.fmu (from ControllerCore) both
swapped in (the plant's and the controller's sources change).

The bound.  The compiled plant performs the Python core's IEEE-754 double operations in the
Python core's order (the CasADi trace records them; gcc -std=c99 -O2 neither contracts nor
reassociates floating-point arithmetic; sin, cos and sqrt come from the same libm as
Python's math module), and the C layer computes the substep count and size with the same
two operations as PlantCore.step.  plant/tests/test_compiled.py measures single steps and
ME evaluations bit-identical.  The only derived bound for the closed loop is therefore 0:
every recorded signal must be equal, at every communication step, over 40 s.  (On a host
whose libm differed between sin/cos and sincos, the per-step difference would be rounding
and this test would say so.)  The same holds for the compiled controller: its law is +, -,
*, / in the core's order and pow for the repeated pole's powers (OPS.pow: C's pow, which
Python's float power calls; CasADi's own x**5 would be x*sq(sq(x)), not bit-identical),
its substep count the same two operations; controller/tests/test_compiled.py measures
steps, feedthrough outputs and ME evaluations bit-identical.  Bound for both: 0."""
import numpy as np

from fltrack.master import CoSimulation
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import swapped_scenario

STOP = 40.0
H = 0.01


def _run(scenario, csv, model_identifier, controller="fltrack_controller"):
    sc = with_options(load_scenario(scenario), step=H, output_interval=H, stop=STOP)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    # the plant (and controller) really are the FMUs meant (not the Python ones by accident)
    assert sim.infos["plant"].model_identifier == model_identifier
    assert sim.infos["controller"].model_identifier == controller
    result = sim.run(sc.experiment, csv)
    assert result.completed, result.error
    return Results(csv)


def test_case_iii_with_the_compiled_plant_is_the_python_loop(fmus, compiled_plant_fmu, tmp_path):
    toml = swapped_scenario(tmp_path / "swap", "plant", compiled_plant_fmu)
    assert str(compiled_plant_fmu) in (tmp_path / "swap" / "SystemStructure.ssd").read_text()
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled")
    assert py.columns == cc.columns and len(py.time) == len(cc.time) == round(STOP / H) + 1
    assert "plant.o_world[1]" in py.columns
    worst = {n: float(np.max(np.abs(py[n] - cc[n]))) for n in py.columns}
    print(f"max |compiled - python| over {STOP} s: {max(worst.values())!r} "
          f"({len(py.columns)} signals, {len(py.time)} rows)")
    assert max(worst.values()) == 0.0, {n: d for n, d in worst.items() if d}


def swap_second(toml, block, fmu):
    """Swap a second block into a scenario of swapped_scenario: its source in that
    scenario's system file becomes fmu (the way swapped_scenario swaps the first)."""
    from fltrack.blocks import FMU_DIR
    ssd = toml.parent / "SystemStructure.ssd"
    text = ssd.read_text()
    old = f'source="{FMU_DIR}/{block}.fmu"'
    assert text.count(old) == 1, old
    ssd.write_text(text.replace(old, f'source="{fmu}"'))
    return toml


def test_case_iii_with_the_compiled_plant_and_controller_is_the_python_loop(
        fmus, compiled_plant_fmu, compiled_controller_fmu, tmp_path):
    toml = swap_second(swapped_scenario(tmp_path / "swap2", "plant", compiled_plant_fmu),
                       "controller", compiled_controller_fmu)
    ssd = (tmp_path / "swap2" / "SystemStructure.ssd").read_text()
    assert str(compiled_plant_fmu) in ssd and str(compiled_controller_fmu) in ssd
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled",
              "fltrack_controller_compiled")
    assert py.columns == cc.columns and len(py.time) == len(cc.time) == round(STOP / H) + 1
    assert "controller.torque_body[1]" in py.columns and "controller.thrust" in py.columns
    worst = {n: float(np.max(np.abs(py[n] - cc[n]))) for n in py.columns}
    print(f"max |compiled plant + controller - python| over {STOP} s: "
          f"{max(worst.values())!r} ({len(py.columns)} signals, {len(py.time)} rows)")
    assert max(worst.values()) == 0.0, {n: d for n, d in worst.items() if d}


def test_the_compiled_plant_runs_in_the_c_host_without_python(compiled_plant_fmu, tmp_path):
    """c_host/fmi2_host.c runs the compiled plant alone with no libpython in the process
    (setup "none", an empty environment), under valgrind's memcheck when it is there; every
    output at every step equals PlantCore.step from the same parameters (bit-identical)."""
    import csv
    import shutil
    from types import SimpleNamespace

    from fltrack.plant.core import PlantCore
    from fltrack.plant.interface import INTERFACE
    from fltrack.toolchains.c_host import compile_host, run_host, write_single_plan
    params = {"Omega0_body[1]": 0.5, "Omega0_body[3]": -1.5, "V0_body[2]": 1.0, "M": 1.5,
              "max_substep": 0.004}
    plan = write_single_plan(compiled_plant_fmu, tmp_path / "p.plan", tmp_path / "unzipped",
                             stop=1.0, step=H, parameters=[(k, SimpleNamespace(value=v))
                                                           for k, v in params.items()])
    host = compile_host(tmp_path / "host")
    wrapper = (["valgrind", "--error-exitcode=99", "--leak-check=full", "-q"]
               if shutil.which("valgrind") else [])
    run = run_host(host, plan, tmp_path / "p.csv", setup="none", env={}, wrapper=wrapper)
    assert run.returncode == 0, run.stderr
    assert "python" not in run.stderr.lower()
    with open(run.csv_path, newline="") as fh:
        rows = list(csv.reader(fh))
    cols = rows[0]
    name = cols[1].split(".", 1)[0]
    core = PlantCore(dict(INTERFACE.start_values(), **params))
    u = [INTERFACE.var(n).start for n in INTERFACE.inputs]
    x, t = core.initial_state(), 0.0
    assert len(rows) == 1 + 101
    for row in rows[1:]:
        got = dict(zip(cols, map(float, row)))
        assert got["time"] == round(t / H) * H or abs(got["time"] - t) < 1e-12
        want = dict(zip(INTERFACE.outputs, core.outputs(t, x, u)))
        assert {k: got[f"{name}.{k}"] for k in want} == want
        x = core.step(t, H, x, u)
        t += H


def test_the_compiled_set_is_its_system_file(root):
    """scenarios/quadrotor_compiled/SystemStructure.ssd is quadrotor's with exactly the
    sources of the registry's compiled blocks moved to fmus/compiled/; case_iii_compiled
    is case_iii on it (same parameter sets, same experiment)."""
    from fltrack.blocks import BLOCKS
    py = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    cc = (root / "scenarios" / "quadrotor_compiled" / "SystemStructure.ssd").read_text()
    for b in BLOCKS:
        old, new = f'source="../../fmus/{b.fmu_file}"', f'source="../../fmus/compiled/{b.fmu_file}"'
        assert py.count(old) == 1 and cc.count(new if b.compiled else old) == 1, b.name
        py = py.replace(old, new) if b.compiled else py
    assert cc == py
    sc, ref = load_scenario("case_iii_compiled"), load_scenario("case_iii")
    assert sc.system == root / "scenarios" / "quadrotor_compiled" / "SystemStructure.ssd"
    assert (sc.parameter_files, sc.experiment, sc.record) == (ref.parameter_files,
                                                              ref.experiment, ref.record)


def test_fltrack_run_case_iii_compiled_gives_case_iii(fmus, compiled_fmus, tmp_path):
    """`fltrack run case_iii_compiled` (the README's command with the compiled set): the
    same results.csv as `fltrack run case_iii`, byte for byte, over the paper's 40 s
    (801 rows at 50 ms; measured: identical, max ||y|| over the last 10 s 5.55162 m, peak
    thrust 164.065 N, peak torque 1210.74 N m in both).  Bound 0, as above."""
    import json
    from fltrack.testing import cli
    out = {}
    for name in ("case_iii", "case_iii_compiled"):
        code, text = cli("run", name, "--out", tmp_path / name, "--no-plots", "--quiet")
        assert code == 0, text
        system = "quadrotor_compiled" if name.endswith("compiled") else "quadrotor"
        assert f"scenarios/{system}/SystemStructure.ssd" in text, text
        out[name] = tmp_path / name
    a, b = (out[n] / "results.csv" for n in ("case_iii", "case_iii_compiled"))
    rows = a.read_text().splitlines()
    assert len(rows) == 1 + 801 and rows[-1].startswith("40.0,")
    assert a.read_bytes() == b.read_bytes()
    summary = {n: json.loads((out[n] / "summary.json").read_text()) for n in out}
    metrics = {k: v for k, v in summary["case_iii"].items()
               if k.startswith(("max_", "min_", "peak_", "final_"))}
    assert len(metrics) == 9 and all(summary["case_iii_compiled"][k] == v
                                     for k, v in metrics.items())
    assert abs(metrics["max_norm_y_last_10s"] - 5.55162) < 1e-5, metrics
