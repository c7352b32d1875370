"""Case (iii) with fmus/compiled/plant.fmu (generated from PlantCore, docs/compiled.md)
swapped in for the Python plant FMU: only the plant's source in the system file changes;
and with the compiled plant and fmus/compiled/controller.fmu (from ControllerCore) both
swapped in (the plant's and the controller's sources change).

The bound.  The compiled plant performs the Python core's IEEE-754 double operations in the
Python core's order (the CasADi trace records them; gcc -std=c99 -O2 neither contracts nor
reassociates floating-point arithmetic; sin, cos and sqrt come from the same libm as
Python's math module), and the C layer computes the substep count and size with the same
two operations as PlantCore.step.  plant/quadrotor/tests/test_compiled.py measures single steps and
ME evaluations bit-identical.  The only derived bound for the closed loop is therefore 0:
every recorded signal must be equal, at every communication step, over 40 s.  (On a host
whose libm differed between sin/cos and sincos, the per-step difference would be rounding
and this test would say so.)  The same holds for the compiled controller: its law is +, -,
*, / in the core's order and pow for the repeated pole's powers (OPS.pow: C's pow, which
Python's float power calls; CasADi's own x**5 would be x*sq(sq(x)), not bit-identical),
its substep count the same two operations; controller/quadrotor/tests/test_compiled.py measures
steps, feedthrough outputs and ME evaluations bit-identical.  Bound for both: 0.  And for
all three blocks compiled (fmus/compiled/exosystem.fmu from ExosystemCore too): the
exosystem's exact step (case (iii)'s leader: static attitude and offset) is the core's
exact_step with exp(A h) from the traced expm4 (the float loop's halvings, as selects),
its numerical step the core's RKMK4 substeps; exosystem/tests/test_compiled.py measures
steps and ME evaluations bit-identical for every reference kind and the follower.  Bound: 0,
for case (iii) over 40 s and for a formation of followers with their observers; and the C
host, running the three compiled FMUs with no libpython in the process, writes the Python
master's numbers."""
import numpy as np

from fltrack.master import CoSimulation
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import csv_gap, swap_second, swapped_scenario

STOP = 40.0
H = 0.01


def assert_same_signals(py, cc, what, stop):
    """Every recorded signal of the two runs equal at every row (the derived bound 0)."""
    assert py.columns == cc.columns and len(py.time) == len(cc.time) == round(stop / H) + 1
    worst = {n: float(np.max(np.abs(py[n] - cc[n]))) for n in py.columns}
    print(f"{what}: max |compiled - python| over {stop} s: {max(worst.values())!r} "
          f"({len(py.columns)} signals, {len(py.time)} rows)")
    assert max(worst.values()) == 0.0, {n: d for n, d in worst.items() if d}


def _simulate(scenario, csv, identifiers, stop=STOP, record=()):
    """Results of fltrack's master on scenario (h = output = H); identifiers: {component:
    model identifier}, checked (the blocks really are the FMUs meant, not the Python ones
    by accident)."""
    sc = with_options(load_scenario(scenario), step=H, output_interval=H, stop=stop)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record + list(record))
    assert {c: sim.infos[c].model_identifier for c in identifiers} == identifiers
    result = sim.run(sc.experiment, csv)
    assert result.completed, result.error
    return Results(csv)


def _run(scenario, csv, model_identifier, controller="fltrack_controller",
         exosystem="fltrack_exosystem"):
    return _simulate(scenario, csv, {"plant": model_identifier, "controller": controller,
                                     "exosystem": exosystem})


def _all_three(folder, plant, controller, exosystem):
    """case (iii) with the three compiled FMUs (their sources in the system file)."""
    return swap_second(swap_second(swapped_scenario(folder, "plant", plant), "controller",
                                   controller), "exosystem", exosystem)


def test_case_iii_with_the_compiled_plant_is_the_python_loop(fmus, compiled_plant_fmu, tmp_path):
    toml = swapped_scenario(tmp_path / "swap", "plant", compiled_plant_fmu)
    assert str(compiled_plant_fmu) in (tmp_path / "swap" / "SystemStructure.ssd").read_text()
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled")
    assert "plant.o_world[1]" in py.columns
    assert_same_signals(py, cc, "compiled plant", STOP)


def test_case_iii_with_the_compiled_plant_and_controller_is_the_python_loop(
        fmus, compiled_plant_fmu, compiled_controller_fmu, tmp_path):
    toml = swap_second(swapped_scenario(tmp_path / "swap2", "plant", compiled_plant_fmu),
                       "controller", compiled_controller_fmu)
    ssd = (tmp_path / "swap2" / "SystemStructure.ssd").read_text()
    assert str(compiled_plant_fmu) in ssd and str(compiled_controller_fmu) in ssd
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled",
              "fltrack_controller_compiled")
    assert "controller.torque_body[1]" in py.columns and "controller.thrust" in py.columns
    assert_same_signals(py, cc, "compiled plant + controller", STOP)


def test_the_compiled_plant_runs_in_the_c_host_without_python(compiled_plant_fmu, tmp_path):
    """fltrack/toolchains/c/fmi2_host.c runs the compiled plant alone with no libpython in the process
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


def test_case_iii_with_the_compiled_fmi3_blocks_is_the_python_fmi3_loop(
        fmus3, compiled3, tmp_path):
    """FMI 3.0 throughout (fltrack's master, cs3 components): the Python FMI 3 FMUs of all
    three blocks (fmus/fmi3/) against the same loop with the compiled FMI 3 plant,
    exosystem and controller (fmus/compiled/fmi3/) swapped in.  Derived bound: 0, for the reasons given
    above (the FMI 3 layer calls the same generated functions through the same
    block_core.c as the FMI 2 one; the Python FMI 3 FMUs run the same cores as the FMI 2
    ones, bit-identical: docs/fmi3.md)."""
    from fltrack.testing import scenario_with_fmus
    from fltrack.testing import loop_blocks
    loop = {b.name for b in loop_blocks()}      # case (iii)'s blocks, not every block's
    py = scenario_with_fmus(tmp_path / "py3", {b: p for b, p in fmus3.items() if b in loop})
    cc = scenario_with_fmus(tmp_path / "cc3", {b: p for b, p in compiled3.items() if b in loop})
    runs = {}
    for kind, toml, mids in (("python", py, ("fltrack_plant_fmi3", "fltrack_controller_fmi3")),
                             ("compiled", cc, ("fltrack_plant_compiled_fmi3",
                                               "fltrack_controller_compiled_fmi3"))):
        sc = with_options(load_scenario(toml), step=H, output_interval=H, stop=STOP)
        sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
        assert {sim.kinds[n] for n in ("plant", "exosystem", "controller")} == {"cs3"}
        assert (sim.infos["plant"].model_identifier,
                sim.infos["controller"].model_identifier) == mids
        assert sim.infos["exosystem"].model_identifier == (
            "fltrack_exosystem_fmi3" if kind == "python" else "fltrack_exosystem_compiled_fmi3")
        result = sim.run(sc.experiment, tmp_path / f"{kind}.csv")
        assert result.completed, result.error
        runs[kind] = Results(tmp_path / f"{kind}.csv")
    assert "controller.thrust" in runs["python"].columns
    assert_same_signals(runs["python"], runs["compiled"], "FMI 3: all three compiled", STOP)
def test_case_iii_with_all_three_compiled_blocks_is_the_python_loop(
        fmus, compiled_plant_fmu, compiled_controller_fmu, compiled_exosystem_fmu, tmp_path):
    toml = _all_three(tmp_path / "swap3", compiled_plant_fmu, compiled_controller_fmu,
                      compiled_exosystem_fmu)
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    cc = _run(toml, tmp_path / "compiled.csv", "fltrack_plant_compiled",
              "fltrack_controller_compiled", "fltrack_exosystem_compiled")
    assert "exosystem.target_pos[1]" in py.columns
    assert_same_signals(py, cc, "compiled plant + exosystem + controller", STOP)


FORMATION = "formation_late_nominal"
FORMATION_STOP = 5.0


def _formation_with(folder, exosystem_fmu):
    """A copy of the formation scenario whose seven exosystems are exosystem_fmu (only
    their sources in the system file change)."""
    import re

    from fltrack.blocks import FMU_DIR, SCENARIO_DIR
    text = (SCENARIO_DIR / f"{FORMATION}.toml").read_text()
    system = re.search(r'^system = "([^"]+)"', text, re.M).group(1)
    sub = system.split("/")[0]
    ssd = (SCENARIO_DIR / system).read_text()
    old = 'source="../../fmus/exosystem.fmu"'
    assert ssd.count(old) == 7
    ssd = ssd.replace(old, f'source="{exosystem_fmu}"').replace('source="../../fmus/',
                                                               f'source="{FMU_DIR}/')
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(ssd)
    text = text.replace(f'"{system}"', f'"{folder / "SystemStructure.ssd"}"')
    text = text.replace(f'"{sub}/', f'"{SCENARIO_DIR / sub}/')
    toml = folder / f"{FORMATION}_compiled_exosystems.toml"
    toml.write_text(text)
    return toml


def test_a_formation_with_compiled_exosystems_is_the_python_one(fmus, compiled_exosystem_fmu,
                                                                tmp_path):
    """The 7-agent formation (the leader a0 and six followers estimating its reference with
    their distributed observers over the wheel graph) with the compiled exosystem in place
    of the Python one, 5 s: every recorded signal (each agent's virtual structure attitude,
    offset, target, reference estimate and vehicle position) equal at every step."""
    extra = [f"a{k}_{c}.{v}[{i}]" for k in range(7) for i in (1, 2, 3)
             for c, v in (("exosystem", "target_pos"), ("exosystem", "ref_pos"),
                          ("exosystem", "coord_x1"), ("plant", "o_world"))]

    def ids(identifier):
        return {f"a{k}_exosystem": identifier for k in range(7)}

    py = _simulate(FORMATION, tmp_path / "python.csv", ids("fltrack_exosystem"),
                   FORMATION_STOP, extra)
    cc = _simulate(_formation_with(tmp_path / "formation", compiled_exosystem_fmu),
                   tmp_path / "compiled.csv", ids("fltrack_exosystem_compiled"),
                   FORMATION_STOP, extra)
    assert_same_signals(py, cc, "formation with compiled exosystems", FORMATION_STOP)


def test_the_three_compiled_blocks_run_in_the_c_host_without_python(
        fmus, compiled_plant_fmu, compiled_controller_fmu, compiled_exosystem_fmu, tmp_path):
    """fltrack/toolchains/c/fmi2_host.c runs case (iii) with the three compiled FMUs and no libpython in
    the process (setup "none": no LD_PRELOAD, an empty environment; the host binary does not
    need libpython, and no FMU does), 40 s: every recorded signal equals the Python-FMU loop
    in fltrack's master (bit for bit); the first 0.5 s under valgrind's memcheck when it is
    there (clean: no invalid access, no leak)."""
    import shutil
    import subprocess

    from fltrack.toolchains.c_host import compile_host, run_host, write_plan
    toml = _all_three(tmp_path / "host3", compiled_plant_fmu, compiled_controller_fmu,
                      compiled_exosystem_fmu)
    plan, _ = write_plan(toml, tmp_path / "three.plan", tmp_path / "unzipped", step=H, stop=STOP)
    plan_text = plan.read_text()
    for block in ("plant", "exosystem", "controller"):
        assert f"fltrack_{block}_compiled" in plan_text
    host = compile_host(tmp_path / "host")
    dyn = subprocess.run(["readelf", "-d", str(host)], capture_output=True, text=True).stdout
    assert "python" not in dyn.lower(), dyn
    run = run_host(host, plan, tmp_path / "c_host.csv", setup="none", env={})
    assert run.returncode == 0, run.stderr
    assert run.env == {} and "python" not in run.stderr.lower()
    if shutil.which("valgrind"):
        short, _ = write_plan(toml, tmp_path / "short.plan", tmp_path / "unzipped", step=H,
                              stop=0.5)
        vg = run_host(host, short, tmp_path / "vg.csv", setup="none", env={},
                      wrapper=["valgrind", "--error-exitcode=99", "--leak-check=full", "-q"])
        assert vg.returncode == 0, vg.stderr
    py = _run("case_iii", tmp_path / "python.csv", "fltrack_plant")
    rows, cols, worst = csv_gap(run.csv_path, py)
    assert len(rows) == round(STOP / H) + 1
    print(f"C host, three compiled FMUs, no libpython: max |C host - python master| over "
          f"{STOP} s: {worst!r} ({len(cols)} signals)")
    assert worst == 0.0


def test_the_compiled_set_is_its_system_file(root):
    """scenarios/quadrotor_compiled/SystemStructure.ssd is quadrotor's with exactly the
    sources of the registry's compiled blocks moved to fmus/compiled/; case_iii_compiled
    is case_iii on it (same parameter sets, same experiment)."""
    from fltrack.testing import loop_blocks
    py = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    cc = (root / "scenarios" / "quadrotor_compiled" / "SystemStructure.ssd").read_text()
    for b in loop_blocks():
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
