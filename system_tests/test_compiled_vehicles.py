"""Every vehicle's compiled twin gives the Python set's numbers: `fltrack run <scenario>` and
`fltrack run <scenario>_compiled` (the generated twin on <system>_compiled/, fltrack/ssp/sets.py)
write the same results.csv, byte for byte, for one scenario of every generated system of
every vehicle besides the quadrotor's (system_tests/test_compiled_loop.py has case (iii)).

The bound is 0 (byte-identical files).  Derived: each compiled block performs its Python
core's IEEE-754 operations in the core's order, with the same libm's sin, cos, tanh and pow
(the CasADi trace records the operations; gcc -O2 -std=c99 neither contracts nor
reassociates), and its C layer makes the core's substeps; the block tests measure one step,
the direct-feedthrough outputs and the ME evaluations bit-identical (plant/pvtol,
controller/pvtol, plant/unicycle, controller/unicycle tests/test_compiled.py;
exosystem/tests/test_compiled.py).  fltrack's master does the same arithmetic on the same
values in both runs, so every communication step is the same, and so is every row written.
A block the registry did not mark compiled would be its Python FMU in the twin too, which the
test checks from the run's FMU list (all nine blocks are compiled now).

Measured (AMD EPYC, 2 shared cores, load average ~12; one run each): every pair
byte-identical, 9 pairs in 103 s."""
import json

import pytest

from fltrack import blocks
from fltrack.testing import cli, csv_gap

#: one scenario per generated system: {scenario: its system folder}
SCENARIOS = {
    "pvtol_nominal": "pvtol",
    "pvtol_limited_aw": "pvtol_limited",          # the actuator limits and anti-windup
    "hovercraft_figure8": "hovercraft",
    "unicycle_nominal": "unicycle",
    "unicycle_saturated_aw": "unicycle_saturated",
    "rigidbody_nominal": "rigidbody",
    "rigidbody_general": "rigidbody_general",
    "rigidbody_saturated_aw": "rigidbody_saturated",
    "formation_pvtol_nominal": "formation_pvtol",  # 5 PVTOLs, the followers' observers
}


def _fmus_line(text):
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("FMUs: "))
    return [part.strip().split(" (")[0] for part in line.strip()[len("FMUs: "):].split(";")]


@pytest.mark.parametrize("scenario", SCENARIOS, ids=list(SCENARIOS))
def test_the_compiled_twin_writes_the_python_sets_results(fmus, compiled_fmus, tmp_path,
                                                          scenario):
    system = SCENARIOS[scenario]
    out = {}
    for name, folder in ((scenario, system), (f"{scenario}_compiled", f"{system}_compiled")):
        code, text = cli("run", name, "--out", tmp_path / name, "--no-plots", "--quiet")
        assert code == 0, text
        assert f"scenarios/{folder}/SystemStructure.ssd" in text, text
        out[name] = (tmp_path / name, _fmus_line(text))
    # the twin loads fmus/compiled/<block>.fmu for exactly the compiled blocks
    py_fmus, cc_fmus = out[scenario][1], out[f"{scenario}_compiled"][1]
    assert len(py_fmus) == len(cc_fmus) and py_fmus
    for p, c in zip(py_fmus, cc_fmus):
        b = blocks.by_model_name(f"fltrack_{p.rsplit('/', 1)[1][:-4]}")
        assert p.endswith(f"/fmus/{b.fmu_file}"), p
        want = f"/fmus/compiled/{b.fmu_file}" if b.compiled else f"/fmus/{b.fmu_file}"
        assert c.endswith(want), (c, want)
    a, b_ = (out[n][0] / "results.csv" for n in (scenario, f"{scenario}_compiled"))
    rows = a.read_text().splitlines()
    assert len(rows) > 100
    assert a.read_bytes() == b_.read_bytes(), f"{scenario}: the compiled twin's results differ"
    summary = [json.loads((out[n][0] / "summary.json").read_text()) for n in out]
    metrics = {k: v for k, v in summary[0].items() if k.startswith(("max_", "peak_", "final_"))}
    assert metrics and all(summary[1][k] == v for k, v in metrics.items())
    print(f"{scenario}: results.csv byte-identical ({len(rows) - 1} rows), {metrics}")


#: the twins whose every block is compiled and that have no algebraic loop (the C host
#: refuses one: pvtol_limited_aw, unicycle_saturated_aw, whose applied commands are direct
#: feedthrough both ways), with the stop time of the run
C_HOST = {"pvtol_nominal": 40.0, "hovercraft_figure8": 60.0, "unicycle_nominal": 40.0,
          "formation_pvtol_nominal": 20.0, "rigidbody_nominal": 60.0}


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    from fltrack.toolchains.c_host import compile_host
    return compile_host(tmp_path_factory.mktemp("host"))


@pytest.mark.parametrize("scenario", C_HOST, ids=list(C_HOST))
def test_the_compiled_twin_runs_in_the_c_host_without_python(fmus, compiled_fmus, c_host,
                                                             tmp_path, scenario):
    """fltrack/toolchains/c/fmi2_host.c runs the twin with no libpython in the process
    (setup "none", an empty environment; every FMU binary needs libc and libm only): every
    recorded signal at every 10 ms step equals fltrack's master on the Python set (bound 0,
    derived as above: the host calls the same binaries in the master's Gauss-Seidel order);
    the first 0.2 s clean under valgrind's memcheck when it is there."""
    import shutil

    from fltrack.master import CoSimulation
    from fltrack.studies.results import Results
    from fltrack.studies.scenario import load_scenario, with_options
    from fltrack.toolchains.c_host import run_host, write_plan
    stop, h = C_HOST[scenario], 0.01
    plan, _ = write_plan(f"{scenario}_compiled", tmp_path / "twin.plan", tmp_path / "unzipped",
                         step=h, stop=stop)
    fmu_lines = [ln.split() for ln in plan.read_text().splitlines() if ln.startswith("fmu ")]
    assert fmu_lines and all(f[2].endswith("_compiled") for f in fmu_lines), fmu_lines
    run = run_host(c_host, plan, tmp_path / "c_host.csv", setup="none", env={})
    assert run.returncode == 0, run.stderr
    assert run.env == {} and "python" not in run.stderr.lower()
    if shutil.which("valgrind"):  # the first 0.2 s under memcheck: no invalid access, no leak
        short, _ = write_plan(f"{scenario}_compiled", tmp_path / "short.plan",
                              tmp_path / "unzipped", step=h, stop=0.2)
        vg = run_host(c_host, short, tmp_path / "vg.csv", setup="none", env={},
                      wrapper=["valgrind", "--error-exitcode=99", "--leak-check=full", "-q"])
        assert vg.returncode == 0, vg.stderr
    sc = with_options(load_scenario(scenario), step=h, output_interval=h, stop=stop)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    result = sim.run(sc.experiment, tmp_path / "python.csv")
    assert result.completed, result.error
    rows, cols, worst = csv_gap(run.csv_path, Results(tmp_path / "python.csv"))
    assert len(rows) == round(stop / h) + 1 and len(cols) >= 10
    print(f"{scenario}: C host, compiled twin, no libpython: max |C host - python master| "
          f"over {stop} s: {worst!r} ({len(cols)} signals)")
    assert worst == 0.0
