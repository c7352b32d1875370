"""The compiled system of every vehicle in libcosim and ecos (issue 22: "libcosim and ecos
run the compiled systems of every vehicle"): one scenario of each vehicle's compiled twin is
packed (`fltrack pack`) and run by both tools, and each tool's CSV is reproduced by our own
FMU wrappers stepped with the tool's algorithm (fltrack.testing.osp_emulation: Jacobi
without resolving feedthrough, the tool's time arithmetic) to 1e-9 of each column's peak —
the bound and its reason as in system_tests/test_independent_masters.py (test 1), where case
(iii) is compared with our master too.  10 s of each scenario (1001 rows at h = 10 ms):
long enough for the tracking transient, short enough to keep the suite lean."""
import numpy as np
import pytest

from fltrack.studies.results import Results
from fltrack.testing.osp_emulation import TOOLS, emulate

#: {compiled twin: the plant's position and the controller's commands it records}
CASES = {
    "pvtol_nominal_compiled": ["plant.o_world[1]", "plant.o_world[2]", "controller.thrust",
                               "controller.torque"],
    "hovercraft_figure8_compiled": ["plant.o_world[1]", "plant.o_world[2]",
                                    "controller.thrust", "controller.torque"],
    "unicycle_nominal_compiled": ["plant.o_world[1]", "plant.o_world[2]", "controller.force",
                                  "controller.torque"],
    "rigidbody_nominal_compiled": ["plant.o_world[1]", "plant.o_world[2]", "plant.o_world[3]",
                                   "controller.force_body[1]", "controller.torque_body[1]"],
}
STOP, H = 10.0, 0.01


@pytest.fixture(scope="module")
def packed_twins(compiled_fmus, tmp_path_factory):
    from fltrack.cli import main
    folder = tmp_path_factory.mktemp("ssp-vehicles")
    out = {}
    for case in CASES:
        out[case] = folder / f"{case}.ssp"
        assert main(["pack", case, "--out", str(out[case])]) == 0
    return out


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("tool", TOOLS)
def test_tool_runs_each_vehicles_compiled_system(tool, case, packed_twins, tmp_path):
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_libcosim
    variables = CASES[case]
    runner = run_libcosim if tool == "libcosim" else run_ecos
    info = runner(packed_twins[case], H, STOP, variables, tmp_path / f"{tool}.csv")
    assert info["changes"] == [], info
    r = Results(tmp_path / f"{tool}.csv")
    assert len(r.time) == round(STOP / H) + 1 and np.isfinite(r.data).all()
    e = emulate(tool, case, variables, STOP, H)
    assert np.abs(r.time - e["time"]).max() <= 1e-12
    for v in variables:
        scale = max(1.0, float(np.abs(e[v]).max()))
        assert np.abs(r[v] - e[v]).max() <= 1e-9 * scale, (case, tool, v)
    # the vehicle moved: not a component that silently stood still (ecos drops statuses)
    assert np.ptp(r["plant.o_world[1]"]) > 0.01
