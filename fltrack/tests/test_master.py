"""The master's algorithms and bookkeeping, on the in-process cores and on the FMUs."""
import csv

import numpy as np
import pytest

from fltrack.master import CoSimulation, Experiment, MasterError
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options


def test_fmus_and_in_process_cores_give_the_same_numbers(fmus, tmp_path):
    sc = with_options(load_scenario("case_iii"), stop=2.0)
    a = CoSimulation(sc.system, sc.parameter_sets()).run(sc.experiment, tmp_path / "fmu.csv")
    b = CoSimulation(sc.system, sc.parameter_sets(), instances="core").run(sc.experiment, tmp_path / "core.csv")
    assert a.completed and b.completed
    ra, rb = Results(tmp_path / "fmu.csv"), Results(tmp_path / "core.csv")
    assert ra.columns == rb.columns
    assert np.array_equal(ra.data, rb.data)


def test_gauss_seidel_order_follows_feedthrough(fmus):
    sc = load_scenario("case_i")
    sim = CoSimulation(sc.system, sc.parameter_sets())
    order = sim.coupling.order
    assert order.index("controller") > order.index("plant")
    assert order.index("controller") > order.index("exosystem")


def test_output_grid_and_columns(fmus, tmp_path):
    sc = load_scenario("case_i")
    sim = CoSimulation(sc.system, sc.parameter_sets(), ["plant.V_body[1]"])
    res = sim.run(Experiment(0.0, 1.0, 0.01, 0.1), tmp_path / "r.csv")
    r = Results(tmp_path / "r.csv")
    assert res.rows == 11 and np.allclose(r.time, np.arange(0, 1.0001, 0.1))
    assert r.columns[1:4] == ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]"]
    assert "plant.V_body[1]" in r.columns and "exosystem.ref_pos[3]" in r.columns


@pytest.mark.parametrize("ex, words", [
    (Experiment(0.0, 1.0, 0.03), "not a multiple of the step"),
    (Experiment(0.0, 1.0, 0.01, 0.015), "output interval"),
    (Experiment(1.0, 1.0, 0.01), "must be after start"),
    (Experiment(0.0, 1.0, 0.01, algorithm="rk4"), "unknown algorithm"),
])
def test_experiment_errors(fmus, tmp_path, ex, words):
    sc = load_scenario("case_i")
    with pytest.raises(MasterError, match=words):
        CoSimulation(sc.system, sc.parameter_sets()).run(ex, tmp_path / "r.csv")


def test_record_errors(fmus):
    sc = load_scenario("case_i")
    with pytest.raises(MasterError, match="has no variable 'thrst'.*did you mean 'thrust'"):
        CoSimulation(sc.system, sc.parameter_sets(), ["controller.thrst"])
    with pytest.raises(MasterError, match="has no variable 'referenc'.*did you mean 'reference'"):
        CoSimulation(sc.system, sc.parameter_sets(), ["exosystem.referenc"])


def test_an_integer_parameter_is_recorded_as_an_integer(fmus, tmp_path):
    """exosystem.reference is an FMI 2 Integer (1 = circle in case_i): read with
    fmi2GetInteger and written as the integer 1 (not 1.0); controller.use_coefficients an
    FMI 2 Boolean (false), read with fmi2GetBoolean and written as 0."""
    sc = load_scenario("case_i")
    sim = CoSimulation(sc.system, sc.parameter_sets(),
                       ["exosystem.reference", "controller.use_coefficients"])
    sim.run(Experiment(0.0, 0.1, 0.01, 0.05), tmp_path / "r.csv")
    # (a CSV reader: matrix columns such as plant.R[1,1] are quoted names with commas)
    head, *rows = list(csv.reader((tmp_path / "r.csv").read_text().splitlines()))
    col, flag = head.index("exosystem.reference"), head.index("controller.use_coefficients")
    assert [row[col] for row in rows] == ["1", "1", "1"]
    # an FMI 2 Boolean (false in case_i) is written as 0
    assert [row[flag] for row in rows] == ["0", "0", "0"]


def test_progress_is_reported(fmus, tmp_path):
    sc = with_options(load_scenario("case_i"), stop=1.0)
    seen = []
    CoSimulation(sc.system, sc.parameter_sets()).run(sc.experiment, tmp_path / "r.csv",
                                                    progress=lambda t, stop, wall: seen.append(t))
    assert seen and seen[-1] == pytest.approx(1.0)


def test_progress_is_throttled_and_reports_the_end():
    from fltrack.master.experiment import Progress
    seen = []
    report = Progress(lambda t, stop, wall: seen.append((t, stop)), 2.0)
    for k in range(1000):          # well under a second: nothing while running
        report(k * 0.001)
    assert seen == []
    report.next = 0.0              # as if a second had passed
    report(1.5)
    report.done(2.0)
    assert seen == [(1.5, 2.0), (2.0, 2.0)]
    Progress(None, 1.0).done(1.0)  # no callback: nothing to do


def test_a_missing_fmu_gets_the_build_hint_only_if_fltrack_builds_it(tmp_path, monkeypatch):
    """Running before building: fmus/plant.fmu missing says "run 'fltrack build' first"; a
    user's missing FMU does not get that advice."""
    from fltrack import blocks
    from fltrack.master.model_info import model_info_from_fmu
    monkeypatch.setattr(blocks, "FMU_DIR", tmp_path / "fmus")
    with pytest.raises(MasterError, match=r"fmus/plant.fmu not found: run 'fltrack build' first$"):
        model_info_from_fmu(tmp_path / "fmus" / "plant.fmu")
    with pytest.raises(MasterError, match=r"^FMU \S+/vendor/acme.fmu not found$"):
        model_info_from_fmu(tmp_path / "vendor" / "acme.fmu")


def test_the_fused_gauss_seidel_step_is_the_plain_one(fmus, tmp_path, monkeypatch):
    """The fused Gauss-Seidel step (stepping.fused_calls: FMI 2 instances fed buffer to buffer)
    is taken for case (iii) and writes the plain step's CSV byte for byte (the same C calls
    on the same values in the same order)."""
    import fltrack.master.cosim as cosim
    sc = with_options(load_scenario("case_iii"), stop=2.0)
    used = []
    fused = cosim.fused_calls
    monkeypatch.setattr(cosim, "fused_calls", lambda *a: used.append(fused(*a)) or used[-1])
    a = CoSimulation(sc.system, sc.parameter_sets()).run(sc.experiment, tmp_path / "fused.csv")
    assert used and used[0] is not None and len(used[0]) == 3
    monkeypatch.setattr(cosim, "fused_calls", lambda *a: None)
    b = CoSimulation(sc.system, sc.parameter_sets()).run(sc.experiment, tmp_path / "plain.csv")
    assert a.completed and b.completed and a.rows == b.rows == 41
    assert (tmp_path / "fused.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()


def test_a_run_unpacks_only_this_platforms_binary(tmp_path):
    """system._needed: of a portable FMU with a binary for this platform, the C sources and
    the other platforms' binaries stay in the archive; an FMU without one (a source FMU, a
    foreign platform's) is unpacked whole."""
    import zipfile

    import fmpy

    from fltrack.master.system import _needed
    names = ["modelDescription.xml", "resources/r.txt", f"binaries/{fmpy.platform}/m.so",
             "binaries/other-os/m.dll", "sources/m.c", "sources/buildDescription.xml"]
    fmu = tmp_path / "m.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        for n in names:
            zf.writestr(n, "x")
    keep = _needed(fmu)
    assert [n for n in names if keep(n)] == names[:3]
    with zipfile.ZipFile(fmu, "w") as zf:
        for n in names[:2] + names[3:]:
            zf.writestr(n, "x")
    assert _needed(fmu) is None
    (tmp_path / "bad.fmu").write_bytes(b"not a zip")
    assert _needed(tmp_path / "bad.fmu") is None


def test_the_rows_of_a_run_count_the_stop_time_row():
    """Experiment.rows (the size bound's count): the start, each output interval and the
    stop time's own row where it falls between two (system_tests/test_faults_run.py::
    test_the_stop_time_always_gets_its_row counts the same rows in the files)."""
    assert Experiment(0.0, 1.03, 0.01, 0.05).rows() == 22
    assert Experiment(0.0, 1.0, 0.01, 0.05).rows() == 21
    assert Experiment(0.0, 0.07, 0.01, 0.05).rows() == 3
    assert Experiment(0.0, 1.0, 0.01, 0.01).rows() == 101
