"""The coupled Model Exchange master (fltrack.master.model_exchange) and `fltrack verify`.

Bounds:
* coupled ME against the monolithic reference of the cores, same solver (DOP853) and
  tolerances (1e-10): the same equations, once through the FMI layer and once by direct
  calls, so the solvers take the same steps and the difference is rounding.  Bound 1e-6 m
  (the issue's); measured 0.0 m over 40 s with the FMI 3.0 FMUs (the arithmetic is the same,
  bit for bit), 0.0 m with the compiled set (FMI 2.0 ME of the compiled plant and controller,
  the same arithmetic again) and 2.7e-13 m with the independent C plant (another
  implementation of the same equations).
* co-simulation against the coupled-ME reference: first order in h (zero-order hold of the
  exchanged signals, docs/convergence.md), so the fitted order over h <= 5 ms must lie in
  [0.8, 1.2] for Gauss-Seidel.
"""
import json
import shutil

import numpy as np
import pytest

from fltrack.cli import main
from fltrack.studies.convergence import POSITION
from fltrack.master import MasterError
from fltrack.master import MeExperiment, ModelExchange
from fltrack.master.model_exchange import MeInstance
from fltrack.master.monolithic import monolithic_solution
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.studies.verify import me_variant, verify

STOP = 10.0   # contains the flip (over by ~2 s) and the approach


def me_run(case, tmp_path, stop=STOP, overrides=None, record=(), system=None, **ex):
    sc = with_options(load_scenario(case), overrides=overrides)
    me = ModelExchange(system or me_variant(sc.system), sc.parameter_sets(), list(record))
    result = me.run(MeExperiment(0.0, stop, ex.pop("output_interval", 0.1), **ex),
                    tmp_path / f"{case}.csv")
    return me, result


@pytest.fixture(scope="module")
def ready(fmus, fmus3, c_plant_fmu, compiled_fmus):
    return True


@pytest.mark.parametrize("case", ["case_iii", "case_iii_cplant", "case_iii_compiled"])
def test_coupled_me_matches_the_monolithic_reference(ready, tmp_path, case):
    """Also with the compiled set: its FMI 2.0 Model Exchange interfaces (fmus/compiled/)
    and the FMI 3.0 ME twin of each block without a compiled FMU."""
    me, result = me_run(case, tmp_path)
    assert result.completed, result.error
    res = Results(result.csv_path)
    assert np.allclose(res.time, np.arange(0.0, STOP + 1e-9, 0.1), atol=1e-12, rtol=0)
    sc = load_scenario("case_iii")   # the cores: the C plant's twin is fltrack's plant
    ref = monolithic_solution(sc.system, sc.parameter_sets(), POSITION, 0.0, STOP, res.time,
                    rtol=1e-10, atol=1e-10)
    o_ref = np.stack([ref.column(c) for c in POSITION], axis=1)
    diff = np.linalg.norm(res.vector("plant.o_world") - o_ref, axis=1).max()
    print(f"\n{case}: max |coupled ME - monolithic| over {STOP} s = {diff!r} m")
    assert diff <= 1e-6, diff
    # the run really moved: the vehicle starts upside down at (-50, -50, -50)
    assert np.linalg.norm(res.vector("plant.o_world")[-1] - [-50, -50, -50]) > 10.0


def test_results_have_the_cosimulation_format(ready, tmp_path, run_case):
    _, result = me_run("case_iii", tmp_path, stop=1.0)
    cs, _ = run_case("case_iii", h=0.02, stop=1.0)
    me_cols = Results(result.csv_path).columns
    assert me_cols == Results(cs.csv_path).columns
    assert me_cols[0] == "time" and "plant.o_world[1]" in me_cols and "controller.thrust" in me_cols


def _recording(monkeypatch):
    """Wrap every raw FMI function an MeInstance calls, recording (instance, name)."""
    calls = []
    orig = MeInstance.__init__

    def init(self, name, *args, **kwargs):
        orig(self, name, *args, **kwargs)

        class Rec(dict):
            def __getitem__(d, fname):
                f = dict.__getitem__(d, fname)

                def wrapped(*a):
                    calls.append((name, fname))
                    return f(*a)
                return wrapped
        self.f = Rec(self.f)

    monkeypatch.setattr(MeInstance, "__init__", init)
    return calls


def test_fmi3_calling_sequence(ready, tmp_path, monkeypatch):
    calls = _recording(monkeypatch)
    me, result = me_run("case_iii", tmp_path, stop=0.5)
    assert result.completed, result.error
    names = [f for n, f in calls if n == "controller"]
    first = {f: names.index(f) for f in reversed(names)}
    seq = ["fmi3InstantiateModelExchange", "fmi3EnterInitializationMode",
           "fmi3ExitInitializationMode", "fmi3UpdateDiscreteStates",
           "fmi3EnterContinuousTimeMode", "fmi3GetContinuousStates",
           "fmi3GetContinuousStateDerivatives", "fmi3CompletedIntegratorStep",
           "fmi3Terminate", "fmi3FreeInstance"]
    assert [first[f] for f in seq] == sorted(first[f] for f in seq), names[:20]
    # parameters are set before initialization, inputs after entering it
    assert names.index("fmi3SetFloat64") < first["fmi3EnterInitializationMode"]
    # one completedIntegratorStep per accepted solver step and per instance
    assert names.count("fmi3CompletedIntegratorStep") == result.steps
    assert all(names.count(f) == 1 for f in ("fmi3InstantiateModelExchange",
                                             "fmi3ExitInitializationMode", "fmi3Terminate",
                                             "fmi3FreeInstance"))
    # the C plant is FMI 2: its sequence is FMI 2's
    calls.clear()
    me, result = me_run("case_iii_cplant", tmp_path, stop=0.5)
    plant = [f for n, f in calls if n == "plant"]
    seq2 = ["fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
            "fmi2ExitInitializationMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
            "fmi2GetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep",
            "fmi2Terminate", "fmi2FreeInstance"]
    idx = [plant.index(f) for f in seq2]
    assert idx == sorted(idx), plant[:20]


def test_radau_agrees(ready, tmp_path):
    """The implicit solver (Radau, rtol = atol = 1e-8) lands close to DOP853 at 1e-10."""
    (tmp_path / "dop").mkdir()
    (tmp_path / "radau").mkdir()
    _, a = me_run("case_iii", tmp_path / "dop", stop=5.0)
    _, b = me_run("case_iii", tmp_path / "radau", stop=5.0, method="Radau", rtol=1e-8, atol=1e-8)
    assert a.completed and b.completed, (a.error, b.error)
    d = np.abs(Results(a.csv_path).vector("plant.o_world")
               - Results(b.csv_path).vector("plant.o_world")).max()
    assert d < 1e-4, d


def test_cs_only_fmus_are_refused(fmus, tmp_path):
    sc = load_scenario("case_iii")
    with pytest.raises(MasterError, match="component 'plant'.*has no Model Exchange interface"):
        ModelExchange(sc.system, sc.parameter_sets())


def test_an_algebraic_loop_is_solved_at_every_right_hand_side(ready, root, tmp_path):
    """target_pos[1] of the controller driven by its own y[1] = o_A1 - target_pos[1]: a loop
    of the controller with itself (gain -1, solved by the exchange step's Newton iteration at
    every evaluation); every row satisfies y1 = o_A1 - y1 to the loop tolerance.  (Over
    50 ms only: the target then depends on the vehicle, and the closed loop is not meant to
    be stable.)"""
    d = tmp_path / "sys"
    (d / "fmus").mkdir(parents=True)
    for b in ("plant", "exosystem", "controller"):
        shutil.copy(root / "fmus" / "fmi3" / f"{b}.fmu", d / "fmus" / f"{b}.fmu")
    text = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    text = text.replace("../../fmus/", "fmus/").replace(
        '<ssd:Connection startElement="exosystem" startConnector="target_pos[1]" '
        'endElement="controller" endConnector="target_pos[1]"/>',
        '<ssd:Connection startElement="controller" startConnector="y[1]" '
        'endElement="controller" endConnector="target_pos[1]"/>')
    (d / "SystemStructure.ssd").write_text(text)
    sc = load_scenario("case_i")
    me = ModelExchange(d / "SystemStructure.ssd", sc.parameter_sets(),
                       ["controller.y[1]", "controller.target_pos[1]"])
    assert me.coupling.loops == [["controller"]]
    result = me.run(MeExperiment(0.0, 0.05, 0.01, rtol=1e-8, atol=1e-8), tmp_path / "r.csv")
    assert result.completed, result.error
    r = Results(tmp_path / "r.csv")
    y, o = r["controller.y[1]"], r["plant.o_world[1]"]
    assert abs(r["controller.target_pos[1]"] - y).max() <= 1e-10 * (1 + abs(y).max())
    assert abs(2 * y - o).max() <= 1e-9 * (1 + abs(o).max())


def test_an_fmu_error_stops_the_run_and_keeps_the_results(ready, tmp_path):
    me, result = me_run("case_iii", tmp_path, stop=1.0, overrides={"plant.M": -1.0})
    assert not result.completed
    msg = str(result.error)
    assert "component 'plant'" in msg and "'M'" in msg, msg
    assert (tmp_path / "error.txt").read_text().strip()


def test_an_error_while_integrating_names_its_cause(ready, tmp_path):
    """f_min = 2.9 N: the thrust (3 N at t = 0) falls below it within 20 ms; the controller
    logs the cause (its ME calls cannot return an error status) and the run stops there."""
    me, result = me_run("case_iii", tmp_path, stop=1.0, overrides={"controller.f_min": 2.9})
    assert not result.completed and 0.0 < result.time < 0.05
    msg = str(result.error)
    assert "component 'controller'" in msg and "fell below f_min = 2.9 N" in msg, msg
    assert result.rows >= 1 and len(Results(result.csv_path).time) == result.rows


def test_bad_experiment(ready, tmp_path):
    with pytest.raises(MasterError, match="unknown method 'RK4'"):
        me_run("case_iii", tmp_path, stop=1.0, method="RK4")


def test_a_stop_time_between_output_times_gets_its_row(ready, tmp_path):
    """(Refused before issue 12.)  The last interval is shorter: rows 0, 0.3, 0.6, 0.9, 1."""
    _, result = me_run("case_iii", tmp_path, stop=1.0, output_interval=0.3)
    assert result.completed, result.error
    assert list(Results(result.csv_path).time) == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.0],
                                                                rel=1e-12)


def test_verify_reports_first_order_against_me(ready, tmp_path):
    sc = with_options(load_scenario("case_iii"), stop=STOP)
    report = verify(sc, steps=(0.0025, 0.005, 0.01), out_dir=tmp_path, progress=lambda *_: None)
    chk = report["monolithic_check"]
    assert chk["status"] == "ok" and chk["max_diff_m"] <= 1e-6, chk
    gs = report["fits"]["gauss-seidel"]
    assert 0.8 <= gs["order"] <= 1.2, gs
    devs = [r["max_dev_o"] for r in report["table"]["gauss-seidel"]]
    assert devs == sorted(devs) and devs[0] > 0


def test_verify_command(ready, tmp_path, capsys):
    out = tmp_path / "v"
    rc = main(["verify", "case_iii_cplant", "--stop-time", "4", "--steps", "0.005", "0.01",
               "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "Coupled ME against the monolithic reference" in text
    assert "is not an fltrack model" in text   # the C plant is checked against its twin
    for f in ("verify.md", "verify.json", "verify.png", "model_exchange.csv"):
        assert (out / f).is_file(), f


def test_verify_a_formation(ready, tmp_path):
    """The seven-vehicle formation (21 FMUs): the coupled ME reference and the monolithic
    check cover every vehicle (measured: 0.0 m), and the deviation is the largest over them
    (first order: measured 0.0274 m at 5 ms, 0.0570 m at 10 ms, ratio 2.08; bound [1.6, 2.4])."""
    sc = with_options(load_scenario("formation_late_nominal"), stop=2.0)
    report = verify(sc, steps=(0.005, 0.01), algorithms=("gauss-seidel",), out_dir=tmp_path,
                    progress=lambda *_: None)
    assert report["vehicles"] == [f"a{k}_plant" for k in range(7)]
    chk = report["monolithic_check"]
    assert chk["status"] == "ok" and chk["max_diff_m"] <= 1e-6, chk
    rows = report["table"]["gauss-seidel"]
    assert all(r["stable"] for r in rows), rows
    ratio = rows[1]["max_dev_o"] / rows[0]["max_dev_o"]
    assert 1.6 <= ratio <= 2.4, ratio


FRAME_BUG = ("""    a[0] = u[U_DCHI];
    a[1] = u[U_DCHI + 1];
    a[2] = u[U_DCHI + 2] - p[P_G];
    cross(V, W, dx + X_V);
    for (j = 0; j < 3; j++) dx[X_V + j] += R[j] * a[0] + R[3 + j] * a[1] + R[6 + j] * a[2];
""", """    a[0] = 0.0;
    a[1] = 0.0;
    a[2] = -p[P_G];
    cross(V, W, dx + X_V);
    for (j = 0; j < 3; j++) dx[X_V + j] += R[j] * a[0] + R[3 + j] * a[1] + R[6 + j] * a[2];
    for (j = 0; j < 3; j++) dx[X_V + j] += u[U_DCHI + j];   /* BUG: Delta_chi taken in the body frame */
""")


def test_verify_fails_on_a_swapped_in_plant_with_a_frame_error(ready, root, tmp_path, capsys):
    """What `fltrack verify` is for with a plant from another tool: a copy of the C plant
    whose only change is a frame mix-up (the world-frame disturbance Delta_chi added in the
    body frame) passes every interface check, but its coupled-ME run leaves the monolithic
    reference of the contract's core (measured 0.479 m within 4 s; case (iii) has a
    disturbance), so the check fails and the command exits 1."""
    from fltrack.blocks import data_dir
    from fltrack.build.c_plant import zip_bytes, compile_shared_library
    c_plant = data_dir("c_plant")      # plant/quadrotor_c/ in a checkout
    src = tmp_path / "src"
    src.mkdir()
    text = (c_plant / "src" / "c_plant.c").read_text()
    assert FRAME_BUG[0] in text
    (src / "c_plant.c").write_text(text.replace(FRAME_BUG[0], FRAME_BUG[1]))
    so = compile_shared_library(tmp_path / "c_plant.so", src=src)
    fmu = tmp_path / "c_plant.fmu"
    fmu.write_bytes(zip_bytes({
        "modelDescription.xml": (c_plant / "modelDescription.xml").read_bytes(),
        "binaries/linux64/c_plant.so": so.read_bytes()}))
    ssd = (root / "scenarios" / "quadrotor_c" / "SystemStructure.ssd").read_text()
    assert ssd.count('source="../../fmus/c_plant.fmu"') == 1
    ssd = ssd.replace('source="../../fmus/c_plant.fmu"', f'source="{fmu}"').replace(
        'source="../../fmus/', f'source="{root}/fmus/')
    (tmp_path / "SystemStructure.ssd").write_text(ssd)
    toml = tmp_path / "buggy.toml"
    toml.write_text((root / "scenarios" / "case_iii_cplant.toml").read_text()
                    .replace('"quadrotor_c/SystemStructure.ssd"', f'"{tmp_path / "SystemStructure.ssd"}"')
                    .replace('"quadrotor/case_iii.ssv"', f'"{root / "scenarios" / "quadrotor" / "case_iii.ssv"}"'))
    out = tmp_path / "v"
    assert main(["verify", str(toml), "--stop-time", "4", "--steps", "0.01", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "is not an fltrack model" in text and "FAILED" in text, text
    chk = json.loads((out / "verify.json").read_text())["monolithic_check"]
    assert chk["status"] == "failed" and chk["max_diff_m"] > 0.1, chk
