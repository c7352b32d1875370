"""The masters' FMI call sequence and an FMU's request to end the simulation (issue 26), with
the `stopper` fixture (system_tests/fixtures/stopper, FMI 2.0 and 3.0, ME and CS, built
here): x(0) = 0, dx/dt = 1, a discrete input d and y_d = d; at t_end it asks to end the
simulation; it refuses (an error naming the rule) fmiXSetTime outside Event and
Continuous-Time Mode, d set outside Initialization / Event Mode (ME) or Step Mode (CS),
SetContinuousStates outside Continuous-Time Mode and mode changes from the wrong state.
Every run goes through ``fltrack run`` (fltrack.cli.main, in this process) in each of the
three modes: co-simulation of the CS interface, ME inside co-simulation, --model-exchange.

Bounds: x = t exactly in CS (the fixture adds h) and to rounding in the ME paths (every
Runge-Kutta method integrates dx/dt = 1 exactly; 1e-12).  The termination time is the
fixture's t_end, an output time or inside a step; the last row is at t_end (to 1e-12) when
t_end is a communication point.  With a discrete input fed by a continuous signal, the ME
master holds it between its input events (one per accepted step), so the held value lags
the source by at most the largest step (max_step); in co-simulation by at most h.
"""
import csv
import json
import shutil
from pathlib import Path

import pytest

from fltrack.cli import main
from fltrack.ssp import ComponentDef, Connection, SystemDef
from fltrack.ssp.files import ssd_bytes
from fltrack.testing import build_fixture

FIXTURES = Path(__file__).parent / "fixtures"

MODES = ("cs", "me-in-cs", "me")
MAX_STEP = 0.01


@pytest.fixture(scope="module")
def stoppers(tmp_path_factory):
    """{"2": stopper.fmu, "3": stopper3.fmu}, built once for the module."""
    folder = tmp_path_factory.mktemp("stopper")
    return {"2": build_fixture(FIXTURES / "stopper", folder),
            "3": build_fixture(FIXTURES / "stopper", folder, fmi3=True)}


def scenario(folder, fmu, mode, t_end, series=False, extra=""):
    """A scenario of one stopper m (or a -> b with a.x driving b's discrete input d)."""
    folder.mkdir(parents=True)
    shutil.copy(fmu, folder / fmu.name)
    names = ["a", "b"] if series else ["m"]
    conns = [Connection("a", "x", "b", "d")] if series else []
    comps = [ComponentDef(n, fmu.name, folder / fmu.name) for n in names]
    (folder / "system.ssd").write_bytes(ssd_bytes(SystemDef("stop", comps, conns)))
    rec = [f"{n}.{v}" for n in names for v in ("x", "y_d")]
    text = (f'system = "system.ssd"\n[experiment]\nstop = 1.0\nstep = 0.1\n{extra}\n'
            f"[record]\nvariables = {json.dumps(rec)}\n[parameters]\n"
            + "".join(f'"{n}.t_end" = {t_end!r}\n' for n in names))
    if mode == "me-in-cs":
        text += "".join(f'[components.{n}]\ninterface = "me"\n' for n in names)
    (folder / "scenario.toml").write_text(text)
    return folder / "scenario.toml"


def run(toml, mode, *options):
    out = toml.parent / "out"
    argv = ["run", str(toml), "--out", str(out), "--no-plots", "--quiet", *options]
    if mode == "me":
        argv += ["--model-exchange", "--max-step", str(MAX_STEP)]
    code = main(argv)
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    return code, summary, [{k: float(v) for k, v in r.items()} for r in rows], out


@pytest.mark.parametrize("version", ["2", "3"])
@pytest.mark.parametrize("mode", MODES)
def test_terminate_request_ends_the_run_normally(stoppers, tmp_path, version, mode):
    """t_end = 0.5 s, a communication point: exit 0, status "terminated" with the time, the
    component and the FMU's own message, every row up to and including 0.5 s (six), x = t.
    FMI 3 in the ME paths also proves fmi3SetTime is not called in Initialization Mode
    (the fixture refuses it: the run would end in an error at t = 0)."""
    code, summary, rows, out = run(scenario(tmp_path / "s", stoppers[version], mode, 0.5), mode)
    assert code == 0, (out / "error.txt").read_text() if (out / "error.txt").exists() else summary
    assert summary["status"] == "terminated" and not summary["completed"]
    term = summary["terminated"]
    assert term["component"] == "m" and abs(term["time"] - 0.5) <= 1e-12, term
    assert term["message"] == "t_end = 0.5 s reached: the simulation ends", term
    assert not (out / "error.txt").exists()
    assert len(rows) == 6 and abs(rows[-1]["time"] - 0.5) <= 1e-12, [r["time"] for r in rows]
    assert max(abs(r["m.x"] - r["time"]) for r in rows) <= 1e-12


@pytest.mark.parametrize("version", ["2", "3"])
def test_terminate_inside_a_co_simulation_step(stoppers, tmp_path, version):
    """t_end = 0.55 s inside the step 0.5 -> 0.6 s: the run ends at the FMU's time (its
    fmi2LastSuccessfulTime / lastSuccessfulTime), the rows at the completed steps (to 0.5 s)."""
    code, summary, rows, _ = run(scenario(tmp_path / "s", stoppers[version], "cs", 0.55), "cs")
    assert code == 0 and summary["status"] == "terminated"
    assert abs(summary["terminated"]["time"] - 0.55) <= 1e-12
    assert len(rows) == 6 and abs(rows[-1]["time"] - 0.5) <= 1e-12


@pytest.mark.parametrize("how", ["option", "scenario"])
def test_terminate_as_error(stoppers, tmp_path, how):
    """--terminate-is-error, or [experiment] terminate = "error": status "error", exit 1,
    error.txt names the component and the request; the rows are kept all the same."""
    extra = 'terminate = "error"' if how == "scenario" else ""
    toml = scenario(tmp_path / "s", stoppers["2"], "me", 0.5, extra=extra)
    code, summary, rows, out = run(toml, "me", *(["--terminate-is-error"] if how == "option" else []))
    assert code == 1 and summary["status"] == "error"
    assert "component 'm' (stopper.fmu) asked to end the simulation at t = 0.5 s" in summary["error"]
    assert "asked to end the simulation" in (out / "error.txt").read_text()
    assert len(rows) == 6


def test_bad_terminate_value_is_refused(stoppers, tmp_path):
    toml = scenario(tmp_path / "s", stoppers["2"], "cs", 0.5, extra='terminate = "stop"')
    assert main(["run", str(toml), "--out", str(tmp_path / "out"), "--no-plots", "--quiet"]) != 0


@pytest.mark.parametrize("version", ["2", "3"])
@pytest.mark.parametrize("mode", ["me-in-cs", "me"])
def test_discrete_input_set_in_event_mode_only(stoppers, tmp_path, version, mode):
    """a.x (continuous) drives b's discrete input d.  The fixture refuses d outside
    Initialization and Event Mode, so the run completes only if the master sets it at
    events alone; b.y_d (= the d b holds) lags a.x by at most max_step (ME: one input event
    per accepted step) or h (ME inside co-simulation: at each communication point)."""
    code, summary, rows, out = run(scenario(tmp_path / "s", stoppers[version], mode, 10.0,
                                            series=True), mode)
    assert code == 0, (out / "error.txt").read_text() if (out / "error.txt").exists() else summary
    assert summary["status"] == "completed"
    lag = max(abs(r["b.y_d"] - r["a.x"]) for r in rows)
    bound = MAX_STEP if mode == "me" else 0.1
    assert lag <= bound + 1e-12, lag
    assert abs(rows[-1]["b.y_d"] - 1.0) <= bound + 1e-12   # it did follow a.x
    if mode == "me":
        assert summary["solver"]["events"]["input"] >= 1.0 / MAX_STEP - 1


def test_studies_treat_a_terminated_run_as_not_run_through(stoppers, tmp_path):
    """verify and convergence compare whole runs: convergence's run is not completed and
    carries the request as its error; verify's coupled-ME reference refuses, naming it."""
    from fltrack.master import MasterError, Terminated
    from fltrack.studies.convergence import run_cosim
    from fltrack.studies.scenario import load_scenario
    from fltrack.studies.verify import run_me
    sc = load_scenario(scenario(tmp_path / "s", stoppers["2"], "cs", 0.5))
    result, res = run_cosim(sc, 0.1, "gauss-seidel")
    assert not result.completed and isinstance(result.error, Terminated)
    assert abs(res.time[-1] - 0.5) <= 1e-12
    with pytest.raises(MasterError, match="cannot verify the run: component 'm' "
                                          r"\(stopper.fmu\) asked to end the simulation at t = 0.5 s"):
        run_me(sc, 0.1, tmp_path / "me.csv")
