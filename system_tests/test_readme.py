"""Every command of the README, run.

The README's shell blocks are read line by line (``shlex``, comments dropped) and every
command is run here; a command this file does not know fails the test, so a new README line
needs a way to be exercised below.  What is changed, and why (all else is as written):

* outputs go to this test's temporary folder (``--out``; the C host's folder) instead of
  results/, so that the clone is not written to and no earlier result is in the way;
* long runs are shortened: ``run`` without a stop time gets ``--stop-time 2``, except the
  README's third example, which runs its full 40 s (it is the one whose claim is "runs at
  5 ms, loses the flip at 20 ms": both are checked); ``convergence`` runs a copy of its
  scenario stopped at 2 s with two steps and no bisection; ``verify`` gets ``--stop-time 1``
  and two steps; the C host runs 2 s;
* ``fltrack check`` runs on one FMU (the whole folder takes ~45 s and is
  system_tests/test_check.py::test_fltracks_fmus_have_no_finding_and_run);
* ``python3 -m pip install`` is system_tests/test_wheel.py's (a wheel into a fresh venv);
  ``fltrack init DIR`` writes into the temporary folder, where ``run DIR/...`` reads it;
* ``fltrack build`` is not run again: ``make test`` runs exactly that command (the Makefile's
  build target) before pytest, and the session's fixtures rebuild fmus/ with the same code.
  ``make demo`` is run as the commands ``make -n demo`` prints, transformed as above;
  ``make test`` is the command running this test.
* ``fltrack formation`` runs exactly as written, writing into scenarios/: it must find the
  committed files identical (else it refuses without ``--force``), which is checked.

The README's Python blocks run as written, in the temporary folder (``out.csv`` lands there).
"""
import json
import re
import shlex
import subprocess
import sys

import pytest

from fltrack.cli import main
from fltrack.testing import cli

FLTRACK = ".venv/bin/fltrack"


def readme_blocks(root, lang):
    return re.findall(rf"```{lang}\n(.*?)```", (root / "README.md").read_text(), re.S)


def readme_commands(root):
    return [shlex.split(line, comments=True) for block in readme_blocks(root, "sh")
            for line in block.splitlines() if shlex.split(line, comments=True)]


def _with(argv, option, value):
    """argv with option set to value (replaced if present)."""
    if option in argv:
        i = argv.index(option)
        return argv[:i + 1] + [value] + argv[i + 2:]
    return argv + [option, value]


#: the README's --out of a run -> this test's folder for it (a later `fltrack report` reads it)
RUN_OUTS = {}

THIRD_EXAMPLE = ["run", "case_i", "--step", "0.005", "--algorithm", "jacobi", "--set",
                 "controller.pole=6"]


def exercised(argv, tmp, k, short_scenario):
    """The fltrack argv this test runs for the README's fltrack argv (see the docstring), or
    None for build."""
    cmd = argv[0]
    out = str(tmp / f"out{k}")
    if cmd == "build":
        return None
    if cmd == "init":   # into the temporary folder; a later `run DIR/x.toml` reads it there
        return [cmd, str(tmp / argv[1])] + argv[2:]
    if cmd == "run":
        if (tmp / argv[1]).is_file():
            argv = [cmd, str(tmp / argv[1])] + argv[2:]
        if "--out" in argv:
            RUN_OUTS[argv[argv.index("--out") + 1]] = out
        argv = _with(argv, "--out", out) + ["--quiet"]
        if argv[:len(THIRD_EXAMPLE)] != THIRD_EXAMPLE and "--stop-time" not in argv:
            argv += ["--stop-time", "2"]
        return argv
    if cmd == "convergence":
        return [cmd, short_scenario(argv[1]), "--steps", "0.01", "0.02", "--no-bisect",
                "--out", out] + argv[2:]
    if cmd == "verify":
        return argv + ["--stop-time", "1", "--steps", "0.01", "0.02", "--out", out]
    if cmd == "sweep":   # the shipped sweep file as it is, on one worker
        return _with(argv, "--out", out) + ["--workers", "1"]
    if cmd == "swap":    # into the temporary folder
        return _with(argv, "--out", out)
    if cmd in ("pack", "container"):
        return argv + ["--out", str(tmp / f"out{k}.{'ssp' if cmd == 'pack' else 'fmu'}")]
    if cmd == "refs":
        return argv + ["--out", out]
    if cmd == "check":
        return argv + ["fmus/plant.fmu"]
    if cmd in ("validate", "formation", "linearize", "list"):
        return argv
    if cmd == "report":  # the folder an earlier README line ran into (its --out here)
        return [cmd, RUN_OUTS[argv[1]]]
    raise AssertionError(f"README command 'fltrack {' '.join(argv)}': this test does not know "
                         "how to exercise it (add it to system_tests/test_readme.py)")


def test_readme_commands_run(fmus, fmus3, c_plant_fmu, root, tmp_path, monkeypatch, capsys):
    commands = readme_commands(root)
    assert ["make", "demo"] in commands and ["make", "test"] in commands
    demo = subprocess.run(["make", "-n", "demo"], cwd=root, capture_output=True, text=True,
                          check=True).stdout.splitlines()
    demo = [shlex.split(line) for line in demo if line.startswith(FLTRACK)]
    assert [c[1] for c in demo] == ["build", "run"], demo
    scenarios = {p: p.read_bytes() for p in (root / "scenarios").rglob("*") if p.is_file()}

    def short_scenario(name):
        text = (root / "scenarios" / f"{name}.toml").read_text()
        text = re.sub(r"^stop = .*$", "stop = 2.0", text, flags=re.M)
        # its system and parameter sets (quadrotor/, quadrotor_limited/, ...) made absolute
        text = re.sub(r'"([A-Za-z0-9_]+)/', lambda m: f'"{root / "scenarios" / m.group(1)}/', text)
        path = tmp_path / f"{name}_2s.toml"
        path.write_text(text)
        return str(path)

    monkeypatch.chdir(root)             # the README's relative paths (fmus/...) as from the clone
    ran = []
    for k, argv in enumerate([c for c in commands if c[:1] != ["make"]] + demo):
        if argv[:4] == ["python3", "-m", "pip", "install"]:
            continue    # installing: system_tests/test_wheel.py builds, installs and runs it
        if argv[0] in (FLTRACK, "fltrack"):   # the clone's, or the installed one (the same code)
            run = exercised(argv[1:], tmp_path, k, short_scenario)
            if run is None:
                continue
            code = main(run)
            text = capsys.readouterr()
            assert code == 0, (run, text.out[-2000:], text.err[-2000:])
            ran.append(run)
        elif argv[:3] == [".venv/bin/python", "-m", "fltrack.toolchains.c_host"]:
            cmd = [sys.executable, "-m", "fltrack.toolchains.c_host", argv[3],
                   str(tmp_path / f"out{k}"), "0.01", "2"]
            proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            ran.append(cmd)
        else:
            raise AssertionError(f"README command {' '.join(argv)!r}: unknown to this test")
    assert len(ran) >= 18, ran
    after = {p: p.read_bytes() for p in (root / "scenarios").rglob("*") if p.is_file()}
    assert after == scenarios, "a README command changed scenarios/"


def test_readme_third_example_and_its_claim(fmus, tmp_path, capsys):
    """The third example runs its 40 s at h = 5 ms (run above); at h = 20 ms the same run
    diverges in the flip (the README's comment), stopping with the plant's error."""
    code = main(THIRD_EXAMPLE[:2] + ["--step", "0.02"] + THIRD_EXAMPLE[4:]
                + ["--out", str(tmp_path), "--quiet", "--no-plots"])
    assert code == 1
    assert "diverged" in (tmp_path / "error.txt").read_text()


def test_readme_python_blocks_run(fmus, root, tmp_path, monkeypatch):
    blocks = readme_blocks(root, "python")
    assert len(blocks) == 2
    monkeypatch.chdir(root)
    for block in blocks:
        code = block.replace('"out.csv"', repr(str(tmp_path / "out.csv")))
        ns = {}
        exec(compile(code, "README.md", "exec"), ns)
        if "res" in ns:   # the plant alone: z = 0.5 (f/M - g) t^2 with the FMU's defaults
            assert abs(ns["res"]["o_world[3]"][-1] - 1.0) < 1e-9
        else:
            assert ns["result"].completed and ns["result"].time == 40.0


@pytest.mark.parametrize("text", ["/tmp/"])
def test_readme_commands_write_nowhere_outside_the_clone(root, text):
    """Every output path in the README is inside the clone (results/...): a reader's /tmp is
    not the README's business, and this test redirects only --out."""
    for argv in readme_commands(root):
        assert not any(a.startswith(text) for a in argv), argv


def readme_match(pattern, what):
    """The match of pattern in the README (whitespace joined), which must be there."""
    from fltrack.blocks import ROOT
    m = re.search(pattern, " ".join((ROOT / "README.md").read_text().split()))
    assert m, f"the README's {what}"
    return m


def summary_of(out, *args):
    """summary.json of ``fltrack run *args --no-plots --quiet --out out``, which must pass."""
    rc, log = cli("run", *args, "--no-plots", "--quiet", "--out", out)
    assert rc == 0, log
    return json.loads((out / "summary.json").read_text())


def digits(shown: str, value: float) -> bool:
    """value, rounded to the significant digits shown (the mantissa as printed), is shown."""
    mant = shown.split("e")[0].replace(".", "").lstrip("0")
    return float(f"{value:.{max(len(mant), 1)}g}") == float(shown)


def test_readme_results_table_is_what_the_runs_give(compiled_fmus, tmp_path):
    """The README's table of the three cases (max ||y|| over the last 10 s, peak thrust,
    peak torque) against the runs of the scenarios as shipped (the compiled set: its
    results.csv equals the Python set's byte for byte, system_tests/test_compiled_loop.py),
    each number to the digits the README prints, and the every-step peaks it quotes."""
    from fltrack.blocks import ROOT
    text = (ROOT / "README.md").read_text()
    rows = re.findall(r"^\| \((i+)\) [^|]*\| ([0-9.e-]+) m[^|]*\| ([0-9.]+) N \| ([0-9.]+) N m \|$",
                      text, re.M)
    assert [r[0] for r in rows] == ["i", "ii", "iii"], rows

    for case, y, thrust, torque in rows:
        s = summary_of(tmp_path / case, f"case_{case}_compiled")
        if case == "iii":   # the sentence above the table quotes it too
            assert f"gives a bounded {y} m error" in " ".join(text.split())
        for shown, key in ((y, "max_norm_y_last_10s"), (thrust, "peak_thrust"),
                           (torque, "peak_torque")):
            assert digits(shown, s[key]), (case, key, shown, s[key])
    m = re.search(r"case\s+\(i\)'s torque peak is ([0-9.]+) N m, case \(iii\)'s thrust peak "
                  r"([0-9.]+) N", text)
    assert m, "the every-step peaks sentence"
    peaks = {case: summary_of(tmp_path / f"{case}_every", f"case_{case}_compiled",
                              "--output-interval", "0.01") for case in ("i", "iii")}
    assert digits(m.group(1), peaks["i"]["peak_torque"])
    assert digits(m.group(2), peaks["iii"]["peak_thrust"])


def test_readme_anti_windup_sentence_is_what_the_runs_give(compiled_fmus, tmp_path):
    """The README's actuator-limits sentence: with anti-windup 9.4e-3 m over the last 10 s,
    9.0e-3 m for the same reference without limits (case_iii_limited with the plant's
    limits switched off), without anti-windup a thrust command of 1.8e5 N and 1145 m."""
    m = readme_match(r"recovers: max ‖y‖ over the last 10 s ([0-9.e-]+) m, against ([0-9.e-]+) m "
                     r"for the same reference without limits; without it \(`case_iii_limited`\) "
                     r"the thrust command winds up to ([0-9.e]+) N and the vehicle is lost "
                     r"\(([0-9.]+) m\)", "anti-windup sentence")
    got = {name: summary_of(tmp_path / name, *args) for name, args in (
        ("aw", ("case_iii_limited_aw_compiled",)),
        ("free", ("case_iii_limited_compiled", "--set", "plant.limits=false")),
        ("wound", ("case_iii_limited_compiled",)))}

    assert digits(m.group(1), got["aw"]["max_norm_y_last_10s"])
    assert digits(m.group(2), got["free"]["max_norm_y_last_10s"])
    assert digits(m.group(3), got["wound"]["peak_thrust"])
    assert digits(m.group(4), got["wound"]["max_norm_y_last_10s"])


def test_readme_formation_sentence_is_what_the_runs_give(compiled_fmus, tmp_path):
    """The README's formation sentence: with the followers' clocks 0.5 rad late the shape
    error falls from 4.9 m to below 4 mm over the last 10 s, the closest pair stays above
    7.8 m; under case (iii)'s mismatch every vehicle is 5.55 m off, the shape holds to
    micrometres (below 1e-5 m).  (0.5 rad late: the committed formation_late files are
    generated with that phase error, fltrack/tests/test_generated_files.py.)"""
    m = readme_match(r"late the shape error falls from ([0-9.]+) m to below ([0-9.]+) mm over "
                     r"the last 10 s, the closest pair stays above ([0-9.]+) m; under the mismatch "
                     r"of case \(iii\) every vehicle is ([0-9.]+) m off but the shape holds to "
                     r"micrometres", "formation sentence")
    late, mis = (summary_of(tmp_path / name, f"formation_{name}_compiled")
                 for name in ("late_nominal", "mismatch"))
    assert digits(m.group(1), late["max_shape_error"]), late
    assert late["max_shape_error_last_10s"] < float(m.group(2)) * 1e-3, late
    assert late["min_distance"] > float(m.group(3)), late
    assert digits(m.group(4), mis["max_agent_norm_y_last_10s"]), mis
    assert mis["max_shape_error"] < 1e-5, mis


def test_readme_settings_are_the_shipped_ones(fmus, root):
    """The settings the README states, read from what ships: the scenarios' step and output
    interval, case (iii)'s mismatch (M = 2 M0, I = 2 I0), the limits' thrust bound,
    the hovercraft's g = 0 and drag, the example sweep's 6 runs, the formation command's 21
    FMU instances, the plant FMU's own start values (M = 1 kg, g = 1 m/s^2: 1.5 N gives
    0.5 m/s^2), the default call timeout, the Python and pythonfmu versions."""
    import tomllib

    from fmpy import read_model_description

    from fltrack.master.isolation import DEFAULT_CALL_TIMEOUT
    from fltrack.ssp import read_system
    from fltrack.ssp.system_def import component_parameters
    from fltrack.studies.scenario import load_scenario
    from fltrack.studies.sweep.spec import load_sweep
    text = " ".join((root / "README.md").read_text().split())

    def values(scenario):
        sc = load_scenario(scenario)
        p = component_parameters(sc.system_def(), sc.parameter_sets())
        return sc, {(c, v): q.value for c, vs in p.items() for v, q in vs.items()}

    m = re.search(r"h = (\d+) ms, Gauss-Seidel, through the FMUs", text)
    sc, iii = values("case_iii")
    assert m and sc.experiment.step == int(m.group(1)) * 1e-3
    assert sc.experiment.algorithm == "gauss-seidel"
    m = re.search(r"those of the recorded rows, every (\d+) ms \(the scenarios' output interval\)",
                  text)
    assert m and {load_scenario(c).experiment.output_interval for c in ("case_i", "case_ii",
                                                                        "case_iii")} == {
        int(m.group(1)) * 1e-3}
    assert "(iii) M = 2 M0, I = 2 I0, Delta_chi, Delta_T |" in text
    m0 = iii["controller", "M0"]
    assert iii["plant", "M"] == 2 * m0
    assert all(iii["plant", f"I[{k},{k}]"] == 2 * iii["controller", f"I0[{k},{k}]"]
               for k in (1, 2, 3))
    m = re.search(r"thrust <= ([0-9.]+) N = M × 2 g_earth, the acceleration a real quadrotor's "
                  r"2x hover thrust gives, where the paper's g is (\d+) m/s\^2", text)
    _, lim = values("case_iii_limited")
    assert m and lim["plant", "thrust_max"] == float(m.group(1)) == pytest.approx(
        lim["plant", "M"] * 2 * 9.81) and lim["plant", "g"] == float(m.group(2))
    assert "g = 0 and linear drag make it a hovercraft" in text
    _, hov = values("hovercraft_nominal")
    assert hov["plant", "g"] == 0 and hov["plant", "drag_body[1]"] > 0

    m = re.search(r"# (\d+) runs on Dask \(poles x mass ratios\)", text)
    sweep = load_sweep(root / "scenarios" / "sweeps" / "example.toml")
    assert m and len(sweep.runs) == int(m.group(1))
    assert [a.name for a in sweep.axes] == ["controller.pole", "mass_ratio"]
    m = re.search(r"fltrack formation --n 7 --radius 10 --graph wheel # SSP system of a "
                  r"7-agent formation \((\d+) FMU instances\)", text)
    formation = read_system(root / "scenarios" / "formation" / "SystemStructure.ssd")
    assert m and len(formation.components) == int(m.group(1)) == 3 * 7

    m = re.search(r"unit-mass vehicle \(M = (\d+) kg, g = (\d+) m/s\^2\) upright at the origin, "
                  r"so a thrust of ([0-9.]+) N lifts it with ([0-9.]+) m/s\^2", text)
    start = {v.name: v.start for v in read_model_description(str(fmus["plant"])).modelVariables}
    M, g = float(start["M"]), float(start["g"])
    assert m and (M, g) == (float(m.group(1)), float(m.group(2)))
    assert float(m.group(3)) / M - g == float(m.group(4))

    m = re.search(r"`--call-timeout` \(default (\d+) s\)", text)
    assert m and DEFAULT_CALL_TIMEOUT == float(m.group(1))
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    m = re.search(r"`python3` \((\d+\.\d+)\+\)", text)
    assert m and project["requires-python"] == f">={m.group(1)}"
    m = re.search(r"which pythonfmu (\d+\.\d+\.\d+)'s binary alone", text)
    assert m and f"pythonfmu=={m.group(1)}" in project["dependencies"]


#: The numbers the README shows and what checks each: a test ("file::function", which must
#: exist) or, for a number that names something rather than claims a value (a standard's
#: version, the paper's equation numbers, the exponent of a unit), why it is none.  A number
#: in the README's prose, table or comments that no pattern covers fails
#: test_every_readme_number_is_checked: a new figure needs its test first.
_HERE = "system_tests/test_readme.py::"
README_NUMBERS = [
    (r"FMI [23](?:\.0)?(?: or 3\.0)?\b|SSP 1\.0|CPython 3 library", "name: a standard's version"),
    (r"\((?:\d+)\)(?:-\((?:\d+)\))?|Figs\. 5-6|Theorem 1|derivatives 1-4",
     "name: the paper's equation, figure and theorem numbers"),
    (r"S[OE]\([23]\)|R\^3|m/s\^2|rad/s\^2|\(s \+ p\)\^\d|\(2 s\)\^2",
     "name: a group, a space, a unit's exponent, a design polynomial's order"),
    (r"eigenvalues vs \(s \+ 5\)\^5",
     "system_tests/test_jacobians.py::test_linearize_finds_the_pole_placement"),
    (r"g = 0 and linear drag", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"`python3` \(3\.11\+\)", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"pythonfmu 0\.7\.0's", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"Jacobi at 5 ms, faster poles \(at h = 20 ms this loses the flip\)",
     _HERE + "test_readme_third_example_and_its_claim"),
    (r"# 6 runs on Dask", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"a 7-agent formation \(21 FMU instances\)", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"exit code 1\)\. The same holds", "system_tests/test_cli.py::test_failed_run_exits_1_and_keeps_results"),
    (r"max\(1, \|start value\|\) / eps: status `diverged`, exit code 1",
     "system_tests/test_faults_run.py::test_a_diverged_run_is_not_a_success"),
    (r"exit code 130 / 143",
     "system_tests/test_faults_run.py::test_a_signal_stops_a_run_at_a_communication_point"),
    (r"/ 129", "system_tests/test_faults_signals.py::test_a_closed_terminal_is_a_clean_stop"),
    (r"\(exit code 2\)", "system_tests/test_faults_run.py::test_scenario_type_errors_are_named"),
    (r"`--call-timeout` \(default 60 s\)", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"\(M = 1 kg, g = 1 m/s\^2\) upright at the origin, so a thrust of 1\.5 N lifts it with "
     r"0\.5 m/s\^2", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"# 1\.0 m = 0\.5 \(1\.5 N / 1 kg - 1 m/s\^2\)", _HERE + "test_readme_python_blocks_run"),
    (r"h = 10 ms, Gauss-Seidel", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"every 50 ms", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"M = 2 M0, I = 2 I0", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"bounded 5\.55 m error|last 10 s \| peak thrust|\| [0-9.e-]+ m (?:\(the O\(h\) "
     r"co-simulation floor\) )?\| [0-9.]+ N \| [0-9.]+ N m \||`--output-interval 0\.01`\), case "
     r"\(i\)'s torque peak is 431 N m, case \(iii\)'s thrust peak 164\.09 N",
     _HERE + "test_readme_results_table_is_what_the_runs_give"),
    (r"thrust <= 39\.24 N = M × 2 g_earth, the acceleration a real quadrotor's 2x hover thrust "
     r"gives, where the paper's g is 1 m/s\^2", _HERE + "test_readme_settings_are_the_shipped_ones"),
    (r"`controller\.anti_windup = 1`\) recovers: max ‖y‖ over the last 10 s 9\.4e-3 m, against "
     r"9\.0e-3 m for the same reference without limits; without it \(`case_iii_limited`\) the "
     r"thrust command winds up to 1\.8e5 N and the vehicle is lost \(1145 m\)",
     _HERE + "test_readme_anti_windup_sentence_is_what_the_runs_give"),
    (r"clocks 0\.5 rad late",
     "fltrack/tests/test_generated_files.py::test_formation_files_are_generated"),
    (r"falls from 4\.9 m to below 4 mm over the last 10 s, the closest pair stays above 7\.8 m; "
     r"under the mismatch of case \(iii\) every vehicle is 5\.55 m off",
     _HERE + "test_readme_formation_sentence_is_what_the_runs_give"),
    (r"3\.9 to 3\.13 tested",
     "system_tests/test_c_host.py::test_the_python_fmus_run_with_each_readme_libpython"),
]

#: a number: digits, a decimal part or version parts, an exponent, an "x" of a factor; not
#: part of a name (fmi2.py, e3, C99, int32, libpython3.X.so.1.0, I[1,1])
_NUMBER = re.compile(r"(?<![\w.\-/\[^])(\d+(?:\.\d+)*(?:e-?\d+)?x?)(?![\w\]])")


def readme_claims(text):
    """The README as its claims read: prose and tables, and of its code blocks the comments
    (the commands and Python code themselves run in the tests above), whitespace joined."""
    out, pos = [], 0
    for m in re.finditer(r"```(\w*)\n(.*?)```", text, re.S):
        out.append(text[pos:m.start()])
        for line in m.group(2).splitlines():
            if m.group(1) in ("sh", "python"):
                i = 0 if line.startswith("#") else line.find(" #" if m.group(1) == "sh" else "#")
                line = line[i:] if i >= 0 else ""
            out.append(line)
        pos = m.end()
    out.append(text[pos:])
    return " ".join(" ".join(out).split())


def test_every_readme_number_is_checked(root):
    """Every number of the README lies inside a README_NUMBERS pattern, every pattern still
    matches, and every test a pattern names exists."""
    import ast
    text = readme_claims((root / "README.md").read_text())
    covered = []
    for pattern, checker in README_NUMBERS:
        spans = [m.span() for m in re.finditer(pattern, text)]
        assert spans, f"README_NUMBERS: {pattern!r} no longer matches the README: remove it"
        covered += spans
        if not checker.startswith("name: "):
            path, _, func = checker.partition("::")
            tree = ast.parse((root / path).read_text())
            assert func in {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}, (
                f"README_NUMBERS names {checker}, which does not exist")
    unchecked = [f"{m.group(1)!r} in ...{text[max(0, m.start() - 60):m.end() + 20]}..."
                 for m in _NUMBER.finditer(text)
                 if not any(a <= m.start() and m.end() <= b for a, b in covered)]
    assert not unchecked, ("README numbers no test checks (add a test and a README_NUMBERS "
                           "entry):\n" + "\n".join(unchecked))
