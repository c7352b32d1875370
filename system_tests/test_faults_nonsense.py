"""Silent nonsense (issue 23, item 6): runs that reported "completed" or plausible figures
for something that did not happen.  An undriven input of a block's core contract (a plant
without its thrust: peak_thrust = 330 N that never reached it) is refused naming the
component and the input (fltrack.master.undriven), another undriven input that the block
reads is a warning on the console and in summary.json; a parameter listed twice in one
SSV is refused naming the file, line and name; an unfinished run's real_time_factor is of
the time it reached; a run whose results.csv cannot fit the free disk (stop = 1e300) or
whose step cannot advance the time (step = 1e-300) is refused before stepping."""
import re
import shutil

import pytest

from fltrack.blocks import ROOT
from fltrack.master import CoSimulation, MasterError
from fltrack.master.system import model_infos, read_with_parameters
from fltrack.master.wiring import check_coupling
from fltrack.ssp import SspError
from fltrack.ssp.files import read_ssv
from fltrack.studies.scenario import load_scenario

from .test_faults_run import fltrack, summary

SSD = ROOT / "scenarios" / "quadrotor" / "SystemStructure.ssd"


def _system(tmp_path, drop):
    """The paper's system file, its FMU sources absolute, without the lines drop(line)."""
    text = SSD.read_text().replace('source="../../fmus/', f'source="{ROOT / "fmus"}/')
    (tmp_path / "SystemStructure.ssd").write_text(
        "\n".join(line for line in text.splitlines() if not drop(line)))
    (tmp_path / "s.toml").write_text('system = "SystemStructure.ssd"\n'
                                     f'parameter_sets = ["{SSD.parent / "case_iii.ssv"}"]\n'
                                     "[experiment]\nstop = 4.0\nstep = 0.01\n")
    return tmp_path / "s.toml"


def test_an_unconnected_thrust_is_refused(fmus, tmp_path):
    """The thrust connection removed (on main: "completed", peak_thrust = 330 N for a thrust
    that never reached the plant): exit 2, one line naming the plant and its input, no row
    written."""
    toml = _system(tmp_path, lambda line: 'endConnector="thrust"' in line)
    r = fltrack("run", toml, "--out", tmp_path / "out", "--no-plots", "--quiet")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "component 'plant': input 'thrust' of the plant contract's " \
        "core is neither connected nor given a value" in lines[0], r.stderr
    assert not (tmp_path / "out" / "results.csv").exists()


def test_a_system_without_connections_is_refused(fmus, tmp_path):
    """No connection at all: the first component's core inputs are named (the plant's
    thrust and its three torques)."""
    _system(tmp_path, lambda line: "<ssd:Connection " in line)
    with pytest.raises(MasterError, match=r"component 'plant': input 'thrust' \(and 3 more "
                                          r"core input\(s\)\)"):
        CoSimulation(tmp_path / "SystemStructure.ssd")


def test_an_optional_input_left_undriven_is_a_warning(fmus, tmp_path):
    """The external reference kind (exosystem.reference = 5) with its nine ref_*_in inputs
    unconnected: the run goes on (they hold 0), with a warning on the console and the nine
    inputs in summary.json."""
    out = tmp_path / "out"
    r = fltrack("run", "case_i", "--set", "exosystem.reference=5", "--stop-time", "0.1",
                "--out", out, "--no-plots", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "warning: exosystem: 9 input(s) neither connected nor given a value" in r.stdout
    info = summary(out)
    assert info["undriven_inputs"] == {"exosystem": [f"ref_{q}_in[{i}]" for q in
                                                     ("pos", "vel", "acc") for i in (1, 2, 3)]}
    assert any("exosystem: 9 input(s)" in w for w in info["warnings"])


@pytest.mark.parametrize("case", ["case_iii", "formation_nominal", "pvtol_nominal",
                                  "case_iii_limited_aw"])
def test_the_shipped_systems_leave_no_input_undriven(fmus, case):
    """The other side: the shipped systems warn of nothing -- the inputs they leave
    unconnected are not read (an inert extension, a formation port of weight 0:
    Var.read_when)."""
    sc = load_scenario(case)
    system, params = read_with_parameters(sc.system, sc.parameter_sets())
    cp = check_coupling(system, model_infos(system), params, sc.record)
    assert cp.undriven == {} and not [w for w in cp.warnings if "neither connected" in w]


def test_a_parameter_listed_twice_in_one_ssv_is_refused(tmp_path):
    """On main the last of the two silently won."""
    text = (SSD.parent / "case_iii.ssv").read_text()
    first = text.index("<ssv:Parameter ")
    end = text.index("</ssv:Parameter>", first) + len("</ssv:Parameter>")
    name = text[first:end].split('name="')[1].split('"')[0]
    bad = tmp_path / "twice.ssv"
    bad.write_text(text[:end] + "\n" + text[first:end] + text[end:])
    line = text[:end].count("\n") + 2   # the copy starts on the line after the first's end
    with pytest.raises(SspError, match=rf"twice.ssv:{line}: parameter '{name}' is listed twice "
                                       r"in one parameter set \(first at twice.ssv:\d+\)"):
        read_ssv(bad)


def test_an_unfinished_runs_real_time_factor_is_of_the_time_reached(fmus, tmp_path):
    """case (i) at h = 1 s diverges at t = 1 s of a 1000 s run: the factor is 1 s / wall
    (on main 1000 s / wall, 1000 times too high); wall_time_s is rounded to 0.1 ms, so
    within 5 %."""
    r = fltrack("run", "case_i", "--step", "1", "--stop-time", "1000", "--out", tmp_path,
                "--no-plots", "--quiet")
    assert r.returncode == 1, r.stderr
    info = summary(tmp_path)
    assert info["status"] == "diverged"
    assert info["real_time_factor"] * info["wall_time_s"] == pytest.approx(1.0, rel=0.05)


def test_a_run_whose_results_cannot_fit_the_disk_is_refused(fmus, tmp_path):
    """stop = 1e300 (on main: rows until the disk is full): refused before stepping, the
    numbers in the message (rows x columns, the estimate, the free room) and how to raise
    the bound; no results.csv."""
    out = tmp_path / "out"
    r = fltrack("run", "case_i", "--stop-time", "1e300", "--out", out, "--no-plots", "--quiet",
                timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    free = shutil.disk_usage(tmp_path).free
    assert "the run would write 2e+301 rows x 33 columns = 6.6e+302 values" in r.stderr
    assert re.search(r"about [\d.e+]+ TB at ~19 B a value, but .* has [\d.]+ [kMGT]?B free: the "
                     "run cannot finish", r.stderr), r.stderr
    assert "--max-values N" in r.stderr and free > 0
    assert not (out / "results.csv").exists()
    # an explicit bound replaces the disk's, and is kept to
    r = fltrack("run", "case_i", "--stop-time", "10", "--max-values", "1000", "--out", out,
                "--no-plots", "--quiet", "--force")
    assert r.returncode == 2 and "201 rows x 33 columns = 6633 values" in r.stderr, r.stderr
    assert "more than max_values = 1000" in r.stderr


def test_a_step_below_the_time_resolution_is_refused(fmus, tmp_path):
    """step = 1e-300 (1 - 1e-300 == 1: the time cannot advance; on main the run stepped
    forever): refused before stepping."""
    r = fltrack("run", "case_i", "--step", "1e-300", "--stop-time", "1", "--out",
                tmp_path / "out", "--no-plots", "--quiet", timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "the step 1e-300 s is below the resolution of a double at t = 1 s" in r.stderr
