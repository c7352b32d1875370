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
        out = tmp_path / case
        rc, log = cli("run", f"case_{case}_compiled", "--no-plots", "--quiet", "--out", out)
        assert rc == 0, log
        s = json.loads((out / "summary.json").read_text())
        for shown, key in ((y, "max_norm_y_last_10s"), (thrust, "peak_thrust"),
                           (torque, "peak_torque")):
            assert digits(shown, s[key]), (case, key, shown, s[key])
    m = re.search(r"case\s+\(i\)'s torque peak is ([0-9.]+) N m, case \(iii\)'s thrust peak "
                  r"([0-9.]+) N", text)
    assert m, "the every-step peaks sentence"
    peaks = {}
    for case in ("i", "iii"):
        out = tmp_path / f"{case}_every"
        rc, log = cli("run", f"case_{case}_compiled", "--no-plots", "--quiet", "--out", out,
                      "--output-interval", "0.01")
        assert rc == 0, log
        peaks[case] = json.loads((out / "summary.json").read_text())
    assert digits(m.group(1), peaks["i"]["peak_torque"])
    assert digits(m.group(2), peaks["iii"]["peak_thrust"])


def test_readme_anti_windup_sentence_is_what_the_runs_give(compiled_fmus, tmp_path):
    """The README's actuator-limits sentence: with anti-windup 9.4e-3 m over the last 10 s,
    9.0e-3 m for the same reference without limits (case_iii_limited with the plant's
    limits switched off), without anti-windup a thrust command of 1.8e5 N and 1145 m."""
    from fltrack.blocks import ROOT
    text = " ".join((ROOT / "README.md").read_text().split())
    m = re.search(r"recovers: max ‖y‖ over the last 10 s ([0-9.e-]+) m, against ([0-9.e-]+) m "
                  r"for the same reference without limits; without it \(`case_iii_limited`\) "
                  r"the thrust command winds up to ([0-9.e]+) N and the vehicle is lost "
                  r"\(([0-9.]+) m\)", text)
    assert m, "the README's anti-windup sentence"
    got = {}
    for name, args in (("aw", ("case_iii_limited_aw_compiled",)),
                       ("free", ("case_iii_limited_compiled", "--set", "plant.limits=false")),
                       ("wound", ("case_iii_limited_compiled",))):
        rc, log = cli("run", *args, "--no-plots", "--quiet", "--out", tmp_path / name)
        assert rc == 0, log
        got[name] = json.loads((tmp_path / name / "summary.json").read_text())

    assert digits(m.group(1), got["aw"]["max_norm_y_last_10s"])
    assert digits(m.group(2), got["free"]["max_norm_y_last_10s"])
    assert digits(m.group(3), got["wound"]["peak_thrust"])
    assert digits(m.group(4), got["wound"]["max_norm_y_last_10s"])
