"""The closed loop with the independent C plant (fmus/c_plant.fmu, plant/quadrotor_c/) swapped in for
the Python plant.

The system file scenarios/quadrotor_c/SystemStructure.ssd is scenarios/quadrotor's with one
change, the plant component's source (fltrack.ssp.quadrotor.write_quadrotor_c); the scenarios
case_i_cplant and case_iii_cplant use the same parameter sets (quadrotor/case_*.ssv).  The
C plant has its own value references: the master connects by name.

1. The bounds: the system tests of the Python plant (test_nominal.py, test_robustness.py)
   are run as they are, with their own bounds and helpers, on the loop with the C plant:
   their run_case fixture is handed a wrapper that runs "case_x_cplant" for "case_x".

2. Agreement with the Python-plant loop.  The communication step (10 ms), the exosystem,
   the controller and the coupling are the same; only the plant's integrator differs
   (C: RK4 + projection onto SO(3); Python: RKMK4), both 4th order with max_substep =
   10 ms.  As max_substep -> 0 both loops tend to the same one (the exact plant flow over
   each communication step), so |C - Py| <= e_C + e_Py with e ~ 16/15 |x(10 ms) - x(5 ms)|
   (Richardson; the error ratio per halving of max_substep was measured at 16.4 in o_world
   and 13-20 in Omega_body and thrust, pre-asymptotic during the flip at up to 31 rad/s:
   hence a factor 2 on the estimate).  Measured for case (iii), 40 s: |C - Py| = 4.9e-6 m
   in o_world (= y) against a bound of 2.0e-5 m, 4.3e-4 rad/s in Omega_body (8.6e-4),
   1.4e-4 N in thrust (2.9e-4), 0.034 N m in the torque (0.068; it peaks during the
   flip); case (i): 8.8e-7 m (3.9e-6 m).

3. The master's checks against a plant FMU that breaks the contract: copies of c_plant.fmu
   with an edited modelDescription.xml (docs/byo_block.md quotes these messages).
"""
import math
import importlib.util
import re
import shutil
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fltrack.master import CoSimulation, MasterError
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.ssp.quadrotor import C_PLANT_CASES, write_quadrotor_c

HERE = Path(__file__).resolve().parent


def _load(name):
    """A sibling test module, loaded under a private name (its tests are not collected
    again; only its functions and constants are used)."""
    spec = importlib.util.spec_from_file_location(f"_c_plant_loop_{name}", HERE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


nominal = _load("test_nominal")
robustness = _load("test_robustness")
SWAPPED = {case: name for name, (case, _) in C_PLANT_CASES.items()}


@pytest.fixture(scope="module")
def run_c(run_scenario, c_plant_fmu):
    """run_case with the C plant: the same signature, "case_x" runs "case_x_cplant" (once:
    the C plant's loop has no FMU sets)."""
    def run(case, *args, **kwargs):
        if case not in SWAPPED:
            pytest.fail(f"no C-plant scenario for {case!r}: add it to "
                        "fltrack.ssp.quadrotor.C_PLANT_CASES")
        return run_scenario(SWAPPED[case], *args, **kwargs)
    return run


# ------------------------------------------------------------------ the generated files
def test_c_plant_system_files_are_generated(root, tmp_path):
    out = tmp_path / "scenarios"
    paths = write_quadrotor_c(out / "quadrotor_c", scenario_dir=out)
    assert [p.relative_to(out).as_posix() for p in paths] == [
        "quadrotor_c/SystemStructure.ssd", "quadrotor_c_limited/SystemStructure.ssd",
        "case_i_cplant.toml", "case_iii_cplant.toml", "case_iii_limited_aw_cplant.toml"]
    for path in paths:
        committed = root / "scenarios" / path.relative_to(out)
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} is stale: run python -c \"from fltrack.ssp.quadrotor import "
            "write_quadrotor_c; write_quadrotor_c('scenarios/quadrotor_c', 'scenarios')\"")


def test_only_the_plant_source_differs(root):
    """quadrotor_c/ is quadrotor/ with the C plant, quadrotor_c_limited/ quadrotor_limited/
    (the limits' connectors, which the C plant has); each C-plant scenario is its Python
    case on the C-plant twin of that case's system."""
    for suffix in ("", "_limited"):
        c = (root / "scenarios" / f"quadrotor_c{suffix}" / "SystemStructure.ssd").read_text()
        py = (root / "scenarios" / f"quadrotor{suffix}" / "SystemStructure.ssd").read_text()
        assert c.count('source="../../fmus/c_plant.fmu"') == 1
        assert c.replace('source="../../fmus/c_plant.fmu"', 'source="../../fmus/plant.fmu"') == py
    for name, (case, _) in C_PLANT_CASES.items():
        sc, ref = load_scenario(name), load_scenario(case)
        suffix = "_limited" if "limited" in case else ""
        assert sc.system == root / "scenarios" / f"quadrotor_c{suffix}" / "SystemStructure.ssd"
        assert sc.parameter_files == ref.parameter_files and sc.experiment == ref.experiment


# ------------------------------------------------------------------ 1. the same bounds
@pytest.mark.parametrize("pole", [4.0, 5.0])
@pytest.mark.parametrize("h", [0.01, 0.005])
def test_output_error_follows_the_pole_dynamics(run_c, pole, h):
    nominal.test_output_error_follows_the_pole_dynamics(run_c, pole, h)


def test_total_tracking_error_decays_with_the_virtual_structure(run_c):
    nominal.test_total_tracking_error_decays_with_the_virtual_structure(run_c)


@pytest.mark.parametrize("h", [0.01, 0.005])
def test_constant_wind_is_rejected_by_the_integral_action(run_c, h):
    robustness.test_constant_wind_is_rejected_by_the_integral_action(run_c, h)


@pytest.mark.parametrize("wind", [0.0, 2.0])
def test_pure_mass_mismatch_matches_the_linear_prediction(run_c, wind):
    robustness.test_pure_mass_mismatch_matches_the_linear_prediction(run_c, wind)


def test_case_iii_is_bounded(run_c):
    robustness.test_case_iii_is_bounded(run_c)


def test_higher_gains_shrink_the_ultimate_bound(run_c):
    robustness.test_higher_gains_shrink_the_ultimate_bound(run_c)


def test_the_c_plant_is_really_in_the_loop(run_c):
    """Not the Python plant by accident: the loop loads c_plant.fmu (its GUID), and its
    orthonormality error is the projection's (<= 1e-15), not RKMK4's (~1e-14)."""
    sc = load_scenario("case_iii_cplant")
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    assert sim.infos["plant"].guid == "{5c0d3e1a-8f2b-4c6e-9a17-2b4d6f8e0c31}"
    assert sim.infos["plant"].variables["thrust"].vr == 1100
    _, r = run_c("case_iii")
    assert r["plant.orthonormality_error"].max() <= 1e-15


# ------------------------------------------------------------------ 2. agreement
SIGNALS = ("plant.o_world", "controller.y", "plant.v_world", "plant.Omega_body",
           "controller.thrust", "controller.torque_body")


def _signal(r, name):
    cols = [c for c in r.columns if c == name or c.startswith(name + "[")]
    return np.column_stack([r[c] for c in cols])


@pytest.mark.parametrize("case, o_bound", [("case_iii", 1e-4), ("case_i", 1e-4)])
def test_agrees_with_the_python_plant_loop(run_scenario, c_plant_fmu, case, o_bound):
    runs, walls = {}, {}
    for plant, name in (("C", SWAPPED[case]), ("Py", case)):
        for ms in (0.01, 0.005):
            t0 = time.perf_counter()
            _, runs[plant, ms] = run_scenario(name, h=0.01, overrides={"plant.max_substep": ms})
            walls[plant, ms] = time.perf_counter() - t0
    report = {}
    for s in SIGNALS:
        c1, c2 = _signal(runs["C", 0.01], s), _signal(runs["C", 0.005], s)
        p1, p2 = _signal(runs["Py", 0.01], s), _signal(runs["Py", 0.005], s)
        diff = np.abs(c1 - p1).max()
        bound = 2.0 * 16.0 / 15.0 * (np.abs(c1 - c2).max() + np.abs(p1 - p2).max())
        report[s] = f"{diff:.2g} <= {bound:.2g}"
        assert diff <= bound, (s, diff, bound)
    assert np.abs(_signal(runs["C", 0.01], "plant.o_world")
                  - _signal(runs["Py", 0.01], "plant.o_world")).max() <= o_bound
    print(f"\n{case}: |C - Py| <= derived bound: {report}; wall time (s) incl. loading: "
          + ", ".join(f"{p} {ms * 1e3:g} ms {w:.2f}" for (p, ms), w in walls.items()))


# ------------------------------------------------------------------ 3. broken copies
def _broken_system(c_plant_fmu, fmus, folder, edit):
    """folder/quadrotor_c/SystemStructure.ssd whose plant is a copy of c_plant.fmu with
    edit(modelDescription text) applied; the other FMUs are the usual ones, copied beside
    the system file (component sources are confined to its folder)."""
    fmu_dir = folder / "quadrotor_c" / "fmus"
    fmu_dir.mkdir(parents=True)
    with zipfile.ZipFile(c_plant_fmu) as src, \
            zipfile.ZipFile(fmu_dir / "c_plant.fmu", "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                new = edit(data.decode())
                assert new != data.decode(), "the edit changed nothing"
                data = new.encode()
            dst.writestr(info, data)
    for block in ("exosystem", "controller"):
        shutil.copy(fmus[block], fmu_dir / f"{block}.fmu")
    return write_quadrotor_c(folder / "quadrotor_c", fmu_dir="fmus")[0]


def _variable(name, attr, old, new):
    """An edit of one attribute of one ScalarVariable (or of its <Real> element)."""
    def edit(text):
        pat = re.compile(r'(<ScalarVariable name="' + re.escape(name) + r'".*?</ScalarVariable>)',
                         re.S)
        m = pat.search(text)
        block = m.group(1).replace(f'{attr}="{old}"', f'{attr}="{new}"', 1)
        return text[:m.start()] + block + text[m.end():]
    return edit


def _rename(old, new):
    return lambda text: text.replace(f'name="{old}"', f'name="{new}"', 1)


def _thrust_as_parameter(text):
    text = _variable("thrust", "causality", "input", "parameter")(text)
    return _variable("thrust", "variability", "continuous", 'fixed" initial="exact')(text)


def _no_output_dependencies(text):
    head, outputs, tail = re.split(r"(<Outputs>.*?</Outputs>)", text, flags=re.S)
    return head + re.sub(r' dependencies="[^"]*"', "", outputs) + tail


def _model_exchange_only(text):
    return re.sub(r"\s*<CoSimulation.*?</CoSimulation>", "", text, flags=re.S)


BROKEN = {
    "wrong unit of an output": (
        _variable("Omega_body[1]", "unit", "rad/s", "m/s"),
        "SystemStructure.ssd:{line}: connection plant.Omega_body[1] -> "
        "controller.Omega_body[1]: unit mismatch, 'plant.Omega_body[1]' is in m/s [m s-1] but "
        "'controller.Omega_body[1]' in rad/s [s-1 rad]: different dimensions"),
    "wrong unit of a parameter": (
        _variable("M", "unit", "kg", "m"),
        "case_iii.ssv:{line}: parameter 'plant.M': value given in kg [kg] but the variable is "
        "in m [m]: different dimensions"),
    "missing variable": (
        _rename("torque_body[3]", "tau[3]"),
        "SystemStructure.ssd:{line}: component 'plant': the FMU has no variable 'torque_body[3]' "
        "(did you mean 'torque_body[2]'?), a core variable of the plant contract (version 1): "
        "every FMU that implements the block must have it"),
    "wrong causality": (
        _thrust_as_parameter,
        "SystemStructure.ssd:{line}: component 'plant' connector 'thrust': declared "
        "kind='input' but the FMU variable has causality 'parameter'"),
}


def broken_copy_messages(c_plant_fmu, fmus, folder):
    """{case: the MasterError message} of the master on each broken copy."""
    out = {}
    for k, (label, (edit, _)) in enumerate(BROKEN.items()):
        ssd = _broken_system(c_plant_fmu, fmus, Path(folder) / f"b{k}", edit)
        sc = load_scenario("case_iii_cplant")
        with pytest.raises(MasterError) as exc:
            CoSimulation(ssd, sc.parameter_sets(), sc.record)
        out[label] = str(exc.value)
    return out


def test_master_refuses_broken_copies_with_these_messages(c_plant_fmu, fmus, tmp_path):
    messages = broken_copy_messages(c_plant_fmu, fmus, tmp_path)
    for label, (_, want) in BROKEN.items():
        got = messages[label]
        pattern = (re.escape(want).replace(re.escape("{line}"), r"\d+")
                   .replace(re.escape("{path}"), r"/\S+"))
        assert re.fullmatch(pattern, got), (label, got)
    # and the unbroken copy passes the same checks
    ok = _broken_system(c_plant_fmu, fmus, tmp_path / "ok",
                        lambda t: t.replace("<fmiModelDescription", "<fmiModelDescription ", 1))
    sc = load_scenario("case_iii_cplant")
    CoSimulation(ok, sc.parameter_sets(), sc.record)


def test_units_of_another_factor_are_converted(c_plant_fmu, fmus, tmp_path):
    """A plant declaring Omega_body[1] in deg/s (by its unit definition: rad, factor pi/180)
    and M in g: the connection to the controller's rad/s converts by pi/180, the scenario's
    M = 2 kg becomes 2000 g."""
    edit = lambda t: _variable("M", "unit", "kg", "g")(
        _variable("Omega_body[1]", "unit", "rad/s", "deg/s")(t))
    ssd = _broken_system(c_plant_fmu, fmus, tmp_path / "u", edit)
    sc = load_scenario("case_iii_cplant")
    sim = CoSimulation(ssd, sc.parameter_sets(), sc.record)
    link = next(l for l in sim.coupling.links["controller"] if l.dst_var == "Omega_body[1]")
    assert link.conversion.factor == pytest.approx(math.pi / 180, rel=1e-15)
    assert link.conversion.offset == 0.0
    assert sim.coupling.parameters["plant"]["M"].value == pytest.approx(2000.0, rel=1e-15)
    assert [l for links in sim.coupling.links.values() for l in links
            if l.conversion is not None] == [link]


def test_outputs_without_dependencies_make_an_algebraic_loop_the_master_takes(
        c_plant_fmu, fmus, tmp_path):
    """By the FMI rule an output without dependencies depends on every input: the plant and
    the controller form a loop, solved by iteration; the scenario can declare the plant's
    outputs free of feedthrough instead, which gives the usual order."""
    ssd = _broken_system(c_plant_fmu, fmus, tmp_path / "d", _no_output_dependencies)
    sc = load_scenario("case_iii_cplant")
    sim = CoSimulation(ssd, sc.parameter_sets(), sc.record)
    assert sim.coupling.loops == [["plant", "controller"]]
    assert sim.coupling.feedthrough_notes == [
        "plant: 26 output(s) without declared dependencies depend on every input (FMI rule)"]
    declared = CoSimulation(ssd, sc.parameter_sets(), sc.record, no_feedthrough=["plant.*"])
    assert declared.coupling.loops == [] and declared.coupling.order == ["plant", "exosystem",
                                                                         "controller"]
    assert declared.coupling.feedthrough_notes == [
        "plant: the scenario declares no feedthrough for 26 output(s) (plant.*)"]


def test_a_model_exchange_only_plant_runs_in_the_co_simulation(c_plant_fmu, fmus, tmp_path):
    """The C plant with its CoSimulation element removed: the co-simulation master wraps its
    Model Exchange interface in an integrator of its own (DOP853, rtol = atol = 1e-10) with
    the inputs held over each step.  The coupling is the same, so the run differs from the
    C plant's own Co-Simulation (fixed 10 ms RK4 substeps, error O(h^4)) only by the plant's
    integration error: bound 2e-5 m over 4 s of case (iii) (measured: see the assertion)."""
    from fltrack.studies.results import Results
    ssd = _broken_system(c_plant_fmu, fmus, tmp_path / "me", _model_exchange_only)
    sc = with_options(load_scenario("case_iii_cplant"), stop=4.0)
    sim = CoSimulation(ssd, sc.parameter_sets(), sc.record)
    assert sim.kinds == {"plant": "me", "exosystem": "cs2", "controller": "cs2"}
    sim.solver_options["plant"].rtol = sim.solver_options["plant"].atol = 1e-10
    result = sim.run(sc.experiment, tmp_path / "me.csv")
    assert result.completed, result.error
    ref = CoSimulation(sc.system, sc.parameter_sets(), sc.record).run(sc.experiment,
                                                                       tmp_path / "cs.csv")
    assert ref.completed, ref.error
    a, b = Results(tmp_path / "me.csv"), Results(tmp_path / "cs.csv")
    dev = float(np.linalg.norm(a.vector("plant.o_world") - b.vector("plant.o_world"), axis=1).max())
    assert dev <= 2e-5, dev
    print(f"ME-wrapped C plant vs its CS: {dev:.3g} m")


def test_bad_mass_in_the_loop_names_the_parameter(run_c):
    result, _ = run_c("case_iii", overrides={"plant.M": -1.0}, stop=1.0, check=False)
    assert not result.completed
    msg = str(result.error)
    assert "component 'plant' (c_plant.fmu): fmi2ExitInitializationMode returned error" in msg
    assert "parameter 'M' = -1 kg is invalid: the mass must be > 0" in msg
