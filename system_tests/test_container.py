"""One-file closed loop: the container FMU of the whole system, run by fmpy.simulate_fmu,
for each FMU set (fixture fmu_set: the compiled set nests fmus/compiled/'s FMUs); the
compiled set's container also gives the Python set's numbers exactly."""
import zipfile

import fmpy
import numpy as np
import pytest

from fltrack.toolchains.compliance import audit
from fltrack.toolchains.container import build_container
from fltrack.master import MasterError
from fltrack.testing import loop_blocks
from fltrack.ssp.sets import COMPILED, scenario_in_set
from fltrack.studies.scenario import load_scenario, with_options

RECORD = ["controller.thrust", "controller.torque_body[1]", "controller.torque_body[3]",
          "exosystem.target_jerk[1]"]


@pytest.fixture(scope="module")
def container(fmus, fmu_set, tmp_path_factory):
    sc = with_options(load_scenario(scenario_in_set("case_iii", fmu_set)), step=0.01,
                      output_interval=0.01, stop=3.0, algorithm="jacobi")
    path = build_container(sc.system, sc.parameter_sets(), 0.01,
                           tmp_path_factory.mktemp("container") / "loop.fmu",
                           record=RECORD, stop=3.0)
    return sc, path


def test_container_is_a_valid_fmu(container, fmu_set):
    _, path = container
    assert audit(path) == []  # fmpy validate, fmutool -check, the capability audit
    with zipfile.ZipFile(path) as zf:  # the nested FMUs are the set's
        nested = sorted(n.split("/")[1] + "/" + n.rsplit("/", 1)[-1] for n in zf.namelist()
                        if n.startswith("resources/") and "/binaries/linux64/" in n)
    compiled = fmu_set == COMPILED
    assert nested == sorted(f"{b.name}/{b.model_name}{'_compiled' if compiled and b.compiled else ''}.so"
                            for b in loop_blocks()), nested
    md = fmpy.read_model_description(str(path))
    names = {v.name for v in md.modelVariables}
    assert {"time", "plant.o_world[1]", "plant.M", "controller.thrust"} <= names
    # parameters carry the scenario's values (case iii: M = 2 M_nominal)
    m = {v.name: v for v in md.modelVariables}["plant.M"]
    assert m.causality == "parameter" and float(m.start) == 2.0


def test_container_matches_master_jacobi(container, run_scenario):
    """The container steps all FMUs, then applies the connections in the order we list
    them (feedthrough destinations first): that is the master's Jacobi step, so the
    results must agree to the last bit -- the master's on the Python FMUs, for either
    set's container."""
    sc, path = container
    r = fmpy.simulate_fmu(str(path), stop_time=3.0, output_interval=0.01)
    _, res = run_scenario("case_iii", h=0.01, algorithm="jacobi", stop=3.0, record=RECORD)
    assert len(r) == len(res.time) == 301
    np.testing.assert_array_equal(r["time"], res.time)
    names = [n for n in r.dtype.names if n != "time"]
    assert len(names) >= 20
    for n in names:
        np.testing.assert_array_equal(r[n], res[n], err_msg=n)


def test_container_differs_from_gauss_seidel(container, run_case):
    """Guard against the comparison above being vacuous: the Gauss-Seidel run differs."""
    _, path = container
    r = fmpy.simulate_fmu(str(path), stop_time=3.0, output_interval=0.01)
    _, gs = run_case("case_iii", h=0.01, algorithm="gauss-seidel", stop=3.0, record=RECORD)
    assert np.max(np.abs(r["controller.thrust"] - gs["controller.thrust"])) > 1e-6


def test_container_rejects_unknown_record(fmus, tmp_path):
    sc = load_scenario("case_iii")
    with pytest.raises(MasterError, match="no variable 'thrusst'"):
        build_container(sc.system, sc.parameter_sets(), 0.01, tmp_path / "x.fmu",
                        record=["controller.thrusst"])
    assert not (tmp_path / "x.fmu").exists()
