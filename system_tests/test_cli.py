"""The command line as a user runs it: results.csv, plots and summary in the output folder."""
import json

import numpy as np
import pytest

from fltrack.cli import main
from fltrack.studies.results import Results


def test_run_writes_results_plots_and_summary(fmus, tmp_path, capsys):
    assert main(["run", "case_iii", "--stop-time", "4", "--out", str(tmp_path), "--quiet"]) == 0
    r = Results(tmp_path / "results.csv")
    assert r.columns[0] == "time"
    for col in ("plant.o_world[1]", "exosystem.target_pos[1]", "exosystem.ref_pos[1]",
                "controller.thrust", "controller.torque_body[3]", "controller.y[2]"):
        assert col in r.columns
    assert r.time[-1] == 4.0
    for png in ("path3d.png", "errors.png", "inputs.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["completed"] and info["steps"] == 400
    assert info["peak_thrust"] > 0


def test_run_options_step_algorithm_and_set(fmus, tmp_path):
    assert main(["run", "case_i", "--stop-time", "1", "--step", "0.02", "--algorithm", "jacobi",
                 "--set", "controller.pole=4", "--out", str(tmp_path), "--quiet", "--no-plots"]) == 0
    info = json.loads((tmp_path / "summary.json").read_text())
    assert info["algorithm"] == "jacobi" and info["step"] == 0.02 and info["steps"] == 50


def test_run_model_exchange(fmus3, tmp_path, capsys):
    """--model-exchange: the coupled ME master on the scenario's system (FMI 3.0 variants
    substituted and printed), the co-simulation's CSV, plots and summary; against the
    co-simulation at h = 10 ms the vehicle lies within the first-order band of
    docs/verification.md (its 40 s maximum at 10 ms, Gauss-Seidel: 0.0246 m; bound 0.025 m;
    measured 0.0072 m over these 4 s)."""
    me, cs = tmp_path / "me", tmp_path / "cs"
    assert main(["run", "case_iii", "--stop-time", "4", "--model-exchange", "--method", "Radau",
                 "--rtol", "1e-8", "--atol", "1e-8", "--out", str(me), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "model exchange (Radau, rtol 1e-08, atol 1e-08)" in text
    assert "(FMI 2.0, CS only) ->" in text and "fmi3/plant.fmu (FMI 3.0, ME)" in text
    info = json.loads((me / "summary.json").read_text())
    assert info["completed"] and info["algorithm"] == "model exchange" and info["step"] is None
    assert info["solver"]["method"] == "Radau" and info["solver"]["nfev"] > info["steps"] > 0
    for png in ("path3d.png", "errors.png", "inputs.png"):
        assert (me / png).read_bytes()[:4] == b"\x89PNG"
    assert main(["run", "case_iii", "--stop-time", "4", "--out", str(cs), "--quiet",
                 "--no-plots"]) == 0
    a, b = Results(me / "results.csv"), Results(cs / "results.csv")
    assert a.columns == b.columns
    common = np.isin(np.round(b.time, 9), np.round(a.time, 9))
    assert common.sum() == len(a.time)
    dev = np.linalg.norm(a.vector("plant.o_world") - b.vector("plant.o_world")[common], axis=1)
    assert 0 < dev.max() <= 0.025, dev.max()


@pytest.mark.parametrize("me", [False, True])
def test_an_integer_set_works_in_every_master(fmus3, tmp_path, capsys, me):
    """--set plant.M=2 (an integer literal, as the README writes it) for a Float64 / Real
    variable: the value is set by the variable's type in both masters (it used to end in
    "fmi3SetInt32: 'M' ... is of type Float64" in model exchange), and both runs see the
    same mass: the same trajectory as with --set plant.M=2.0."""
    runs = {}
    for value in ("2", "2.0"):
        out = tmp_path / f"{me}-{value}"
        args = ["run", "case_iii", "--stop-time", "0.2", "--set", f"plant.M={value}", "--out",
                str(out), "--quiet", "--no-plots"] + (["--model-exchange"] if me else [])
        assert main(args) == 0, capsys.readouterr().err
        runs[value] = Results(out / "results.csv")
    assert np.array_equal(runs["2"]["plant.o_world[3]"], runs["2.0"]["plant.o_world[3]"])


def test_run_model_exchange_refuses_cosimulation_options(fmus3, tmp_path, capsys):
    assert main(["run", "case_iii", "--model-exchange", "--algorithm", "jacobi", "--out",
                 str(tmp_path)]) == 2
    assert "--algorithm: not used by --model-exchange" in capsys.readouterr().err
    assert main(["run", "case_iii", "--rtol", "1e-6", "--out", str(tmp_path)]) == 2
    assert "apply to --model-exchange only" in capsys.readouterr().err
    assert main(["run", "case_iii", "--model-exchange", "--max-step", "0", "--stop-time", "1",
                 "--out", str(tmp_path)]) == 2
    assert "max_step must be > 0" in capsys.readouterr().err
    assert main(["run", "case_iii", "--model-exchange", "--rtol", "0", "--stop-time", "1",
                 "--out", str(tmp_path)]) == 2
    assert "tolerances must be > 0 (rtol 0.0" in capsys.readouterr().err


def test_failed_run_exits_1_and_keeps_results(fmus, tmp_path, capsys):
    code = main(["run", "case_i", "--stop-time", "10", "--quiet", "--no-plots", "--out", str(tmp_path),
                 "--set", "plant.g=0", "--set", "controller.g=0", "--set", "exosystem.reference=2",
                 "--set", "exosystem.ref_center[1]=-50", "--set", "exosystem.ref_center[2]=-50",
                 "--set", "exosystem.ref_center[3]=-50", "--set", "plant.R0[2,2]=1",
                 "--set", "plant.R0[3,3]=1", "--set", "controller.f0=1"])
    assert code == 1
    assert "singular at f = 0" in (tmp_path / "error.txt").read_text()
    assert len((tmp_path / "results.csv").read_text().splitlines()) > 2


def test_formation_command_and_formation_plots(fmus, tmp_path):
    sysdir, scen = tmp_path / "sys", tmp_path / "scen"
    assert main(["formation", "--n", "3", "--radius", "6", "--graph", "star", "--out", str(sysdir),
                 "--scenarios", str(scen), "--prefix", "tri", "--cases", "nominal"]) == 0
    toml = scen / "tri_nominal.toml"
    text = toml.read_text().replace("../../fmus", str(fmus["plant"].parent))
    (sysdir / "SystemStructure.ssd").write_text(
        (sysdir / "SystemStructure.ssd").read_text().replace("../../fmus", str(fmus["plant"].parent)))
    toml.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(toml), "--stop-time", "2", "--out", str(out), "--quiet"]) == 0
    for f in ("formation_paths.png", "formation_errors.png", "formation_min_distance.png",
              "formation.gif"):
        assert (out / f).stat().st_size > 1000, f
    info = json.loads((out / "summary.json").read_text())
    assert info["agents"] == ["a0", "a1", "a2"] and info["min_distance"] > 5.0


def test_header_and_summary_say_how_the_run_ran(fmus, tmp_path, capsys):
    """An adaptive run says so (tolerance, first step, bounds) in its header, its plots'
    titles and summary.json, with the FMU files and parameter sets it used; a fixed-step
    run says adaptive: false."""
    out = tmp_path / "adaptive"
    assert main(["run", "case_iii", "--adaptive", "--tolerance", "0.01", "--stop-time", "1",
                 "--out", str(out), "--quiet", "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "gauss-seidel, adaptive step (tolerance 0.01, first 0.01 s, 1e-05 .. 0.05 s)" in text
    assert f"FMUs: {fmus['plant']} (plant)" in text
    info = json.loads((out / "summary.json").read_text())
    a = info["adaptive"]
    assert (a["tolerance"], a["first_step"], a["step_min"], a["step_max"]) == (0.01, 0.01, 1e-5, 0.05)
    assert a["accepted"] == info["steps"] > 0
    assert info["fmus"] == {b: str(p) for b, p in fmus.items() if b in ("plant", "exosystem", "controller")}
    assert info["parameter_sets"][0].endswith("case_iii.ssv") and info["stop"] == 1.0
    fixed = tmp_path / "fixed"
    assert main(["run", "case_iii", "--stop-time", "0.1", "--out", str(fixed), "--quiet",
                 "--no-plots", "--set", "plant.M=2.5"]) == 0
    info = json.loads((fixed / "summary.json").read_text())
    assert info["adaptive"] is False and info["step"] == 0.01
    assert info["overrides"] == {"plant.M": 2.5}
