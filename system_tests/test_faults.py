"""Fault injection: an FMU that misbehaves on purpose (system_tests/fixtures/faulty/, FMI 2.0
CS, hand-written C: y = u + t, and from fault_time the fault chosen by its parameter
`fault`) drives the gain fixture (g.u <- f.y), through ``fltrack run`` in a subprocess.

Each fault must end as the README promises: a message naming the component, the FMI call
and the time, error.txt beside the results, every whole row before the fault kept, exit
status 1.  Statuses, NaN and errors logged from an FMU's own thread get that in the master's
process; a segfault, an abort, a call of exit() and a hang only with isolation (``--isolate``:
the FMU in a worker process), which these tests run too.

The system steps h = 0.1 s to 1 s with a row every step and the fault at t = 0.5 s: the fault
is in the step from 0.5 s, so the rows at 0.0, 0.1, ..., 0.5 (six) are complete and kept.
"""
import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fltrack.ssp import ComponentDef, Connection, SystemDef, ssd_bytes
from fltrack.testing import build_fixture

FIXTURES = Path(__file__).parent / "fixtures"
FAULTS = {"none": 0, "warning": 1, "discard": 2, "error": 3, "fatal": 4, "nan": 5, "segfault": 6,
          "abort": 7, "exit": 8, "hang": 9, "thread_log": 10}
ROWS_BEFORE = 6     # t = 0.0 .. 0.5


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    """A scenario (faulty f -> gain g) with the FMUs beside its system file."""
    folder = tmp_path_factory.mktemp("faults")
    build_fixture(FIXTURES / "faulty", folder)
    build_fixture(FIXTURES / "gain", folder)
    system = SystemDef("faults", [ComponentDef("f", "faulty.fmu", folder / "faulty.fmu"),
                                  ComponentDef("g", "gain.fmu", folder / "gain.fmu")],
                       [Connection("f", "y", "g", "u")])
    (folder / "SystemStructure.ssd").write_bytes(ssd_bytes(system))
    toml = folder / "faults.toml"
    toml.write_text('description = "fault injection"\nsystem = "SystemStructure.ssd"\n\n'
                    "[experiment]\nstop = 1.0\nstep = 0.1\noutput_interval = 0.1\n\n"
                    '[record]\nvariables = ["f.y", "g.y"]\n')
    return toml


def run(scenario, out, fault, *options, timeout=60):
    """(returncode, stderr, rows of results.csv, error.txt or None) of fltrack run."""
    cmd = [sys.executable, "-m", "fltrack.cli", "run", str(scenario), "--out", str(out),
           "--no-plots", "--quiet", "--set", f"f.fault={FAULTS[fault]}", *options]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    err = out / "error.txt"
    return proc.returncode, proc.stderr, rows, err.read_text() if err.is_file() else None


def assert_stopped(rc, stderr, rows, error_txt, *expected):
    """Exit status 1, the message in stderr and error.txt, the whole rows before the fault."""
    assert rc == 1, stderr
    assert "Traceback" not in stderr, stderr
    for text in expected:
        assert text in stderr, stderr
        assert text in error_txt, error_txt
    assert len(rows) == ROWS_BEFORE, rows
    assert [float(r[0]) for r in rows] == pytest.approx([0.1 * k for k in range(ROWS_BEFORE)])
    assert all(len(r) == 3 for r in rows)


ISOLATION = [pytest.param((), id="in-process"), pytest.param(("--isolate",), id="isolated")]


@pytest.mark.parametrize("options", ISOLATION)
@pytest.mark.parametrize("fault, expected", [
    ("discard", ["component 'f' (faulty.fmu): fmi2DoStep returned discard at t = 0.5 s"]),
    ("error", ["component 'f' (faulty.fmu): fmi2DoStep returned error at t = 0.5 s",
               "[error] injected error at t = 0.5 s"]),
    ("fatal", ["component 'f' (faulty.fmu): fmi2DoStep returned fatal at t = 0.5 s",
               "[fatal] injected fatal error at t = 0.5 s"]),
    ("thread_log", ["component 'f' reported an error during stepping (t = 0.6 s)",
                    "[warning] warning from the FMU's own thread at t = 0.5 s",
                    "[error] error from the FMU's own thread at t = 0.5 s"]),
    # the NaN reaches g, which refuses it: named by the FMU that saw it, with the value
    ("nan", ["component 'g' (gain.fmu): fmi2SetReal returned error at t = 0.5 s",
             "value nan of value reference 4 is not finite"]),
])
def test_an_fmu_status_stops_the_run_naming_it(scenario, tmp_path, fault, expected, options):
    assert_stopped(*run(scenario, tmp_path, fault, *options), *expected)


@pytest.mark.parametrize("options", ISOLATION)
def test_a_warning_is_not_an_error(scenario, tmp_path, options):
    rc, stderr, rows, error_txt = run(scenario, tmp_path, "warning", *options)
    assert rc == 0, stderr
    assert error_txt is None
    assert len(rows) == 11
    # y = u + t, and g.y = k y with k = 0.5 (the gain's start value, a = c0 = c1 = 0)
    assert [float(r[1]) for r in rows] == pytest.approx([0.1 * k for k in range(11)])
    assert [float(r[2]) for r in rows] == pytest.approx([0.05 * k for k in range(11)])


@pytest.mark.parametrize("fault, expected", [
    ("segfault", "the FMU crashed in fmi2DoStep at t = 0.5 s: worker process killed by "
                 "signal 11 (SIGSEGV"),
    ("abort", "the FMU crashed in fmi2DoStep at t = 0.5 s: worker process killed by signal 6 "
              "(SIGABRT"),
    ("exit", "the FMU ended its process (an FMU must return a status, not exit) in fmi2DoStep "
             "at t = 0.5 s: worker process exit code 3"),
])
def test_isolated_a_crash_is_a_named_error(scenario, tmp_path, fault, expected):
    rc, stderr, rows, error_txt = run(scenario, tmp_path, fault, "--isolate")
    assert_stopped(rc, stderr, rows, error_txt, "component 'f' (faulty.fmu): " + expected)


def test_isolated_an_exit_with_status_0_is_still_an_error(scenario, tmp_path):
    """exit(0) inside an FMU would end the master with status 0: a silent success."""
    rc, stderr, rows, error_txt = run(scenario, tmp_path, "exit", "--isolate",
                                      "--set", "f.exit_code=0")
    assert_stopped(rc, stderr, rows, error_txt, "in fmi2DoStep at t = 0.5 s: worker process "
                                                "exit code 0")


def test_isolated_a_hang_past_the_call_timeout_is_a_named_error(scenario, tmp_path):
    t0 = time.monotonic()
    rc, stderr, rows, error_txt = run(scenario, tmp_path, "hang", "--isolate",
                                      "--call-timeout", "2")
    wall = time.monotonic() - t0
    assert_stopped(rc, stderr, rows, error_txt,
                   "component 'f' (faulty.fmu): no answer in fmi2DoStep at t = 0.5 s within the "
                   "call timeout of 2 s: the FMU hangs; its worker process (pid ")
    assert 2.0 <= wall < 30.0
    pid = int(stderr.split("worker process (pid ")[1].split(")")[0])
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_isolated_runs_are_identical_to_in_process_ones(scenario, tmp_path):
    a = run(scenario, tmp_path / "a", "none")
    b = run(scenario, tmp_path / "b", "none", "--isolate")
    assert a[0] == b[0] == 0, (a[1], b[1])
    assert a[2] == b[2] and len(a[2]) == 11


def test_one_component_isolated_by_the_scenario(scenario, tmp_path):
    """[components.f] isolate = true, call_timeout = 2: only f in a worker, its hang named."""
    import json
    toml = scenario.parent / "faults_f.toml"
    toml.write_text(scenario.read_text() + "\n[components.f]\nisolate = true\ncall_timeout = 2\n")
    rc, stderr, rows, error_txt = run(toml, tmp_path, "hang")
    assert_stopped(rc, stderr, rows, error_txt, "component 'f' (faulty.fmu): no answer in "
                                                "fmi2DoStep at t = 0.5 s within the call timeout "
                                                "of 2 s")
    assert json.loads((tmp_path / "summary.json").read_text())["isolated"] == ["f"]


def test_isolation_runs_every_kind_of_component_bit_for_bit(fmus3, tmp_path):
    """Case (iii) for 1 s with the FMI 3 plant stepped as Model Exchange by the master, the
    FMI 2 exosystem and the FMI 3 controller (Co-Simulation), in-process and isolated: the
    same CSV, byte for byte."""
    from fltrack.master import CoSimulation
    from fltrack.studies.scenario import load_scenario, with_options
    sc = with_options(load_scenario("case_iii"), stop=1.0)
    csv_text = []
    for isolate in (False, True):
        system = sc.system_def()
        system.component("plant").path = fmus3["plant"]
        system.component("controller").path = fmus3["controller"]
        sim = CoSimulation(system, sc.parameter_sets(), sc.record, isolate=isolate,
                           component_options={"plant": {"interface": "me"}})
        result = sim.run(sc.experiment, tmp_path / f"{isolate}.csv")
        assert result.completed, result.error
        assert sim.kinds == {"plant": "me", "exosystem": "cs2", "controller": "cs3"}
        assert set(sim.isolated) == ({"plant", "exosystem", "controller"} if isolate else set())
        csv_text.append((tmp_path / f"{isolate}.csv").read_text())
    # the header, then t = 0 .. 1 s every 0.05 s
    assert csv_text[0] == csv_text[1] and csv_text[0].count("\n") == 22
