"""Bad inputs: each gives a named error before (or, for thrust -> 0, during) stepping, and
never a crash; partial results are kept."""
import math
import shutil

import pytest

from fltrack.cli import main
from fltrack.master import CoSimulation, Experiment, MasterError
from fltrack.studies.scenario import load_scenario, with_options


def run(case="case_i", overrides=None, stop=1.0, h=0.01, system=None, out=None):
    sc = with_options(load_scenario(case), step=h, stop=stop, output_interval=h, overrides=overrides)
    sim = CoSimulation(system or sc.system, sc.parameter_sets(), [])
    return sim.run(sc.experiment, out)


@pytest.mark.parametrize("overrides, words", [
    ({"plant.M": 0.0}, ["component 'plant'", "parameter 'M'", "mass must be > 0"]),
    ({"plant.M": -2.0}, ["component 'plant'", "parameter 'M'"]),
    ({"plant.I[1,2]": 3.0}, ["parameter 'I'", "not positive definite"]),
    ({"plant.R0[1,1]": 0.7}, ["parameter 'R0'", "not orthonormal"]),
    ({"controller.pole": -5.0}, ["component 'controller'", "parameter 'pole'"]),
])
def test_bad_parameter_values_stop_before_stepping(fmus, tmp_path, overrides, words):
    result = run(overrides=overrides, out=tmp_path / "r.csv")
    assert not result.completed and result.steps == 0
    msg = str(result.error)
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_refused(fmus, tmp_path, value):
    with pytest.raises(MasterError, match=r"plant.dist_accel_world\[1\].*not finite"):
        run(overrides={"plant.dist_accel_world[1]": value}, out=tmp_path / "r.csv")


def test_thrust_to_zero_is_a_named_error_and_results_are_kept(fmus, tmp_path):
    """No gravity, hover reference at the (upright) vehicle: the required thrust is zero,
    where the law is singular.  The run stops at that time naming the controller."""
    over = {"plant.g": 0.0, "controller.g": 0.0, "exosystem.reference": 2,
            "exosystem.ref_center[1]": -50.0, "exosystem.ref_center[2]": -50.0,
            "exosystem.ref_center[3]": -50.0, "plant.R0[2,2]": 1.0, "plant.R0[3,3]": 1.0,
            "controller.f0": 1.0, "controller.f_min": 0.01}
    result = run(overrides=over, stop=10.0, out=tmp_path / "r.csv")
    assert not result.completed
    err = result.error
    assert err.component == "controller"
    # either |f| fell below f_min at a step or f changed sign within one: both the singularity
    assert "thrust" in str(err) and "singular at f = 0" in str(err) and err.time > 0.0
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert len(lines) > 10
    assert float(lines[-1].split(",")[0]) <= err.time
    # the process is fine: another run works
    assert run(stop=0.1, out=tmp_path / "again.csv").completed


@pytest.mark.parametrize("step", [0.0, -0.01, math.nan])
def test_non_positive_step(fmus, tmp_path, step):
    sc = load_scenario("case_i")
    sim = CoSimulation(sc.system, sc.parameter_sets(), [])
    with pytest.raises(MasterError, match="step"):
        sim.run(Experiment(0.0, 1.0, step), tmp_path / "r.csv")


def test_cli_reports_a_bad_step_with_exit_code(fmus, tmp_path, capsys):
    assert main(["run", "case_i", "--step", "0", "--out", str(tmp_path), "--quiet"]) == 2
    assert "communication step must be > 0" in capsys.readouterr().err


def _system_copy(root, tmp_path, edit):
    """A copy of the paper's system file with its FMUs, edited by edit(text) -> text."""
    d = tmp_path / "sys"
    (d / "fmus").mkdir(parents=True)
    for b in ("plant", "exosystem", "controller"):
        shutil.copy(root / "fmus" / f"{b}.fmu", d / "fmus" / f"{b}.fmu")
    text = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    text = text.replace("../../fmus/", "fmus/")
    (d / "SystemStructure.ssd").write_text(edit(text))
    return d / "SystemStructure.ssd"


def test_unknown_variable_in_the_system_file(fmus, root, tmp_path):
    ssd = _system_copy(root, tmp_path, lambda s: s.replace(
        'startElement="plant" startConnector="o_world[1]"', 'startElement="plant" startConnector="o_wrld[1]"'))
    with pytest.raises(MasterError) as e:
        CoSimulation(ssd)
    msg = str(e.value)
    assert "SystemStructure.ssd:" in msg and "'plant' has no variable 'o_wrld[1]'" in msg
    assert "did you mean 'o_world[1]'" in msg


@pytest.mark.parametrize("old, new, error", [
    # an output driven as if it were an input
    ('endElement="plant" endConnector="thrust"', 'endElement="plant" endConnector="o_world[3]"',
     r"must join an output to an input.*'plant.o_world\[3\]' is 'output'"),
    # two outputs into one input
    ('endElement="plant" endConnector="torque_body[2]"', 'endElement="plant" endConnector="torque_body[1]"',
     r"input 'plant.torque_body\[1\]' is already driven"),
    # N m into N
    ('endElement="plant" endConnector="torque_body[1]"', 'endElement="plant" endConnector="thrust"',
     r"unit mismatch.*N.m.*'plant.thrust' in N"),
])
def test_wiring_errors_in_the_system_file(fmus, root, tmp_path, old, new, error):
    ssd = _system_copy(root, tmp_path, lambda s: s.replace(old, new))
    with pytest.raises(MasterError, match=error):
        CoSimulation(ssd)


def test_unknown_parameter_name(fmus, tmp_path):
    with pytest.raises(MasterError, match="has no variable 'MM'.*did you mean 'M'"):
        run(overrides={"plant.MM": 2.0}, out=tmp_path / "r.csv")


def test_parameter_for_an_unknown_component(fmus, tmp_path):
    with pytest.raises(MasterError, match="names no component"):
        run(overrides={"vehicle.M": 2.0}, out=tmp_path / "r.csv")


def test_missing_fmu(fmus, root, tmp_path):
    ssd = _system_copy(root, tmp_path, lambda s: s.replace('source="fmus/plant.fmu"', 'source="fmus/nothere.fmu"'))
    with pytest.raises(MasterError, match="component 'plant'.*nothere.fmu not found"):
        CoSimulation(ssd)


def test_corrupt_fmu(fmus, root, tmp_path):
    ssd = _system_copy(root, tmp_path, lambda s: s)
    (ssd.parent / "fmus" / "controller.fmu").write_bytes(b"this is not a zip archive")
    with pytest.raises(MasterError, match="component 'controller'.*corrupt or not an FMU"):
        CoSimulation(ssd)


def test_not_well_formed_system_file(tmp_path):
    bad = tmp_path / "SystemStructure.ssd"
    bad.write_text("<ssd:SystemStructureDescription")
    with pytest.raises(MasterError, match="not well-formed XML"):
        CoSimulation(bad)
