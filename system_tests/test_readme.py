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
import re
import shlex
import subprocess
import sys

import pytest

from fltrack.cli import main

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
    if cmd in ("validate", "formation", "linearize"):
        return argv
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
