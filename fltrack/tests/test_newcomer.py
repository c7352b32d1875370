"""What a newcomer types first: ``fltrack --version``, ``python -m fltrack``, ``fltrack list``."""
import subprocess
import sys

import pytest

from fltrack import __version__
from fltrack.blocks import BLOCKS, FMU_DIR, SCENARIO_DIR
from fltrack.commands.listing import fmu_files

pytestmark = pytest.mark.unit


def _run(*args):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=120)
    return r.returncode, r.stdout + r.stderr


def test_version_and_python_dash_m():
    rc, text = _run("-m", "fltrack", "--version")
    assert rc == 0 and text.startswith(f"fltrack {__version__} (Python "), text
    rc, text = _run("-m", "fltrack", "--help")
    assert rc == 0 and "usage: fltrack" in text and "list" in text, text


def test_list_names_every_scenario_sweep_and_fmu(capsys):
    from fltrack.cli import main
    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    listed = {line.split()[0] for line in out if line.startswith("  ")}
    assert {p.stem for p in SCENARIO_DIR.glob("*.toml")} <= listed
    assert {p.stem for p in (SCENARIO_DIR / "sweeps").glob("*.toml")} <= listed
    fmus = [line.split() for line in out if line.startswith(("  built", "  missing"))]
    assert len(fmus) == len(fmu_files())
    for state, rel, *_ in fmus:
        assert (state == "built") == (FMU_DIR / rel).is_file(), rel


def test_fmu_files_mark_what_is_missing(tmp_path):
    """Every block's FMI 2 and FMI 3 FMU, the compiled ones, the C plant; in an empty folder
    all are missing, and one written there is built."""
    files = fmu_files(tmp_path)
    n_compiled = sum(b.compiled for b in BLOCKS)
    assert len(files) == 2 * len(BLOCKS) + 2 * n_compiled + 1
    assert not any(p.is_file() for p, _ in files)
    (tmp_path / "plant.fmu").write_bytes(b"x")
    assert [p.name for p, _ in fmu_files(tmp_path) if p.is_file()] == ["plant.fmu"]


def _folder(argv):
    """The default folder fltrack would write for a command line, parsed by its parser."""
    from fltrack.cli import build_parser
    from fltrack.commands.common import default_folder
    from fltrack.commands.simulate import RUN_NAMING, VERIFY_NAMING
    a = build_parser().parse_args(argv)
    if a.command == "run":
        kind = "me" if a.model_exchange else "adaptive" if a.adaptive else ""
        return default_folder(a.scenario, kind, a, RUN_NAMING)
    return default_folder(a.scenario, "verify", a, VERIFY_NAMING)


def test_default_output_folders_never_collide():
    """Different runs by default never share a folder (the issue: --model-exchange variants,
    verify --reference richardson and plain runs wrote over each other); the plain forms
    keep the names the README shows (results/case_iii, -me, -adaptive, -verify)."""
    from fltrack.blocks import RESULTS_DIR
    lines = [["run", "case_iii"], ["run", "case_iii", "--model-exchange"],
             ["run", "case_iii", "--model-exchange", "--method", "Radau"],
             ["run", "case_iii", "--model-exchange", "--rtol", "1e-8"],
             ["run", "case_iii", "--adaptive"], ["run", "case_iii", "--adaptive", "--tolerance", "0.01"],
             ["run", "case_iii", "--step", "0.005"], ["run", "case_iii", "--stop-time", "4"],
             ["run", "case_iii", "--set", "controller.pole=6"],
             ["run", "case_iii", "--set", "controller.pole=7"],
             ["run", "case_iii", "--algorithm", "jacobi"],
             ["run", "case_iii", "--feedthrough", "measured"],
             ["run", "case_iii", "--no-feedthrough", "plant.o_world"],
             ["run", "case_ii"],
             ["verify", "case_iii"], ["verify", "case_iii", "--reference", "richardson"],
             ["verify", "case_iii", "--method", "Radau"], ["verify", "case_iii", "--stop-time", "5"]]
    folders = [_folder(a) for a in lines]
    assert len(set(folders)) == len(lines), folders
    assert folders[:2] == [RESULTS_DIR / "case_iii", RESULTS_DIR / "case_iii-me"]
    assert folders[4] == RESULTS_DIR / "case_iii-adaptive"
    assert folders[14] == RESULTS_DIR / "case_iii-verify"
    assert folders[15] == RESULTS_DIR / "case_iii-verify-richardson"
    assert _folder(["run", "case_iii", "--set", "a.b=1", "--set", "c.d=2"]) == _folder(
        ["run", "case_iii", "--set", "c.d=2", "--set", "a.b=1"])      # the same overrides


def _actions(parser):
    import argparse
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                for a in _actions(sub):
                    yield (name, *a[1:]) if a[0] is None else a
        else:
            yield None, action


def test_help_defaults_are_the_code_defaults():
    """Where an option's help names a literal default ("(default 4)", "DOP853 (default)")
    and the option has a default in the parser, the two agree; the defaults the code applies
    later (the ME master's, the scenario's) are checked against their constants."""
    import re
    from fltrack.cli import build_parser
    from fltrack.master.isolation import DEFAULT_CALL_TIMEOUT
    from fltrack.studies.run import ME_DEFAULTS
    later = {("run", "--rtol"): ME_DEFAULTS["rtol"], ("run", "--atol"): ME_DEFAULTS["atol"],
             ("run", "--method"): ME_DEFAULTS["method"],
             ("run", "--call-timeout"): DEFAULT_CALL_TIMEOUT}
    checked = 0
    for cmd, a in _actions(build_parser()):
        text = a.help or ""
        m = (re.search(r"\(default ([-+0-9.e]+|[A-Za-z0-9_-]+)(?: s)?[,:)]", text)
             or re.search(r"(?:^|; )([A-Za-z0-9_-]+): [^;(,]*\(default\)", text)
             or re.search(r"([A-Za-z0-9_.-]+) \(default\)", text))
        if not m or not a.option_strings:
            continue
        shown = m.group(1)
        want = a.default if a.default is not None else later.get((cmd, a.option_strings[0]))
        if want is None:
            continue
        checked += 1
        same = (float(shown) == float(want)) if isinstance(want, (int, float)) and not \
            isinstance(want, bool) else str(want) == shown
        assert same, (cmd, a.option_strings, shown, want)
    assert checked >= 8
