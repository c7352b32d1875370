"""fltrack as a user gets it from pip: the sdist and the wheel built from it (python -m
build), the wheel installed into a fresh virtual environment, and the commands of the README
run from a folder outside the repository -- the FMUs built into the user folder
($FLTRACK_HOME/fmus), the shipped scenarios, the C plant's, the compiled FMUs' and the C
host's sources read from the installed package.

Offline: the wheel is built without build isolation (the [test] extras carry build,
setuptools and wheel) and installed with --no-deps --no-index; the new environment finds the
run-time dependencies (numpy, fmpy, ...) in the running environment's site-packages through
a .pth line (a plain path: that environment's own .pth files, among them the editable
install of this clone, are not processed, so `import fltrack` is the installed wheel's).
"""
import csv
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _run(cmd, cwd, env, timeout=300):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, (f"{' '.join(map(str, cmd))} exited {r.returncode}\n"
                               f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the venv's python, the venv's fltrack script, a work folder outside the repository,
    the environment of the commands)."""
    assert importlib.util.find_spec("build") is not None, (
        "the 'build' package is missing: pip install -e '.[test]' (pyproject.toml's test extras)")
    assert shutil.which("gcc"), "gcc is required (the C plant, the compiled FMUs, the C host)"
    import setuptools
    assert int(setuptools.__version__.split(".")[0]) >= 77, (
        f"setuptools {setuptools.__version__}: the build needs >= 77 (pyproject.toml's "
        "[build-system]): pip install -e '.[test]'")
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    # the sdist, then the wheel from the unpacked sdist: both must carry the data; its output
    # kept for test_the_build_says_no_warning (PYTHONDONTWRITEBYTECODE, set in some shells,
    # makes setuptools warn that byte-compiling is disabled: not the project's doing)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    built = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist),
                            str(ROOT)], cwd=base, env=env, capture_output=True, text=True,
                           timeout=600)
    (base / "build.log").write_text(built.stdout + built.stderr)
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    wheels = list(dist.glob("fltrack-*.whl"))
    assert len(wheels) == 1 and list(dist.glob("fltrack-*.tar.gz")), sorted(dist.iterdir())
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=base, env=os.environ.copy())
    python = venv / "bin" / "python"
    purelib = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        cwd=base, env=os.environ.copy()).strip())
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "fltrack-test-deps.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps",
          "--no-index", "--disable-pip-version-check", wheels[0]], cwd=base, env=os.environ.copy())
    work = base / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["FLTRACK_HOME"] = str(base / "home")
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    where = _run([python, "-c", "import fltrack, fltrack.blocks as b; "
                  "print(fltrack.__file__); print(b.IN_CHECKOUT); print(b.FMU_DIR)"],
                 cwd=work, env=env).split()
    assert Path(where[0]).is_relative_to(purelib), f"fltrack imported from {where[0]}, not the wheel"
    assert where[1:] == ["False", str(base / "home" / "fmus")], where
    return python, venv / "bin" / "fltrack", work, env, purelib


def test_installed_commands(installed):
    """build (FMI 2, FMI 3, the C plant), run, check, verify, init and a run of the copy,
    each from a folder outside the repository, exit 0 and write their files there or in
    $FLTRACK_HOME; nothing is written into site-packages."""
    python, fltrack, work, env, purelib = installed
    home = Path(env["FLTRACK_HOME"]) / "fmus"
    before = subprocess.run([str(fltrack), "run", "case_iii", "--out", "unbuilt"], cwd=work,
                            env=env, capture_output=True, text=True)
    assert before.returncode != 0 and f"{home}/plant.fmu not found: run 'fltrack build' first" \
        in before.stderr, before
    _run([fltrack, "build", "--fmi2-only"], cwd=work, env=env)
    from fltrack.blocks import BLOCKS
    assert sorted(p.name for p in home.glob("*.fmu")) == sorted(b.fmu_file for b in BLOCKS)
    _run([fltrack, "run", "case_iii", "--stop-time", "1"], cwd=work, env=env)
    # the default folder names the option given (fltrack.commands.common.default_folder)
    with open(work / "results" / "case_iii-t1" / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert abs(float(rows[-1]["time"]) - 1.0) < 1e-9 and len(rows) == 21, (len(rows), rows[-1])
    assert json.loads((work / "results" / "case_iii-t1" / "summary.json").read_text())
    out = _run([fltrack, "check", home / "plant.fmu"], cwd=work, env=env)
    assert "plant.fmu" in out, out
    # FMI 3 (Model Exchange, for verify) and the C plant: its sources are package data.
    # The whole default build, as from a wheel installed without the [compiled] extra
    # (CasADi hidden from this process): it builds what it can and its last line says how
    # much it skipped and what that needs; a compiled scenario's missing FMU says the same.
    no_casadi = ("import sys; sys.modules['casadi'] = None; from fltrack.cli import main; "
                 "sys.exit(main(sys.argv[1:]))")
    log = _run([python, "-c", no_casadi, "build"], cwd=work, env=env).strip().splitlines()
    n = len(BLOCKS)
    assert log[-1] == (f"built {2 * n + 1} of {4 * n + 1} FMUs into {home}; skipped {2 * n}: "
                       "the compiled FMUs are generated with CasADi, which is not installed: "
                       "pip install 'fltrack[compiled]' ('fltrack list fmus' shows which)"), log[-3:]
    assert (home / "fmi3" / "plant.fmu").is_file() and (home / "c_plant.fmu").is_file()
    missing = subprocess.run([str(python), "-c", no_casadi, "run", "case_iii_compiled"],
                             cwd=work, env=env, capture_output=True, text=True)
    assert missing.returncode == 2 and (
        f"{home}/compiled/plant.fmu not found: run 'fltrack build' first (the compiled FMUs "
        "need CasADi (pip install 'fltrack[compiled]'), missing here)") in missing.stderr, missing
    _run([fltrack, "verify", "case_iii", "--stop-time", "1", "--steps", "0.01", "0.02"],
         cwd=work, env=env)
    (verified,) = (work / "results").glob("case_iii-verify*")
    report = json.loads((verified / "verify.json").read_text())
    assert report, report
    # the scenarios to edit: refused over an earlier copy without --force, then run
    _run([fltrack, "init", "mine"], cwd=work, env=env)
    again = subprocess.run([str(fltrack), "init", "mine"], cwd=work, env=env,
                           capture_output=True, text=True)
    assert again.returncode != 0 and "--force" in again.stderr, again
    _run([fltrack, "init", "mine", "--force"], cwd=work, env=env)
    assert (work / "mine" / "quadrotor" / "SystemStructure.ssd").is_file()
    _run([fltrack, "run", "mine/case_iii.toml", "--stop-time", "0.5", "--out", "mine_run"],
         cwd=work, env=env)
    assert (work / "mine_run" / "results.csv").is_file()
    # a generated formation goes into the current folder, naming the user folder's FMUs
    _run([fltrack, "formation", "--n", "3", "--graph", "line"], cwd=work, env=env)
    ssd = (work / "formation" / "SystemStructure.ssd").read_text()
    assert f'source="{home.as_posix()}/plant.fmu"' in ssd and (work / "formation_nominal.toml").is_file()
    assert not (purelib / "fltrack" / "fmus").exists() and not (purelib / "fltrack" / "results").exists()


def test_installed_c_sources(installed):
    """The compiled FMUs' C layer (fltrack/build/c) and the C host's source (fltrack/toolchains/c/) are
    read from the installed package: a compiled plant and the host are built from them."""
    python, _, work, env, purelib = installed
    out = _run([python, "-c", "import sys\n"
                "from fltrack.build.compiled import build_compiled\n"
                "from fltrack.toolchains.c_host import compile_host, HOST_SOURCE\n"
                "print(build_compiled('plant', sys.argv[1]))\n"
                "print(compile_host(sys.argv[1]))\nprint(HOST_SOURCE)", work / "c"],
               cwd=work, env=env).split()
    assert Path(out[0]).is_file() and os.access(out[1], os.X_OK), out
    assert Path(out[2]) == purelib / "fltrack" / "toolchains" / "c" / "fmi2_host.c", out


def test_the_installed_generator_builds_the_same_compiled_set(installed, compiled_fmus, compiled3,
                                                              tmp_path):
    """The wheel ships the compiled FMUs' generator (fltrack.build.compiled*) and everything it
    reads (fltrack/build/c/*.c, *.h as package data; the cores, blocks and interfaces as
    modules): the installed package writes the checkout's compiled set, FMI 2 and FMI 3, byte
    for byte (sources, modelDescription.xml and its GUID, buildDescription.xml, binary).
    The plant and the controller are compiled from the installed C sources; the exosystem
    (gcc takes minutes on its generated C) starts from a copy of the checkout's FMU, whose
    binary build_compiled keeps only if every other member it generates is byte-equal
    (_previous_binary), so equal bytes still mean equal generated sources."""
    python, _, work, env, purelib = installed
    out = {"fmi2": tmp_path / "c2", "fmi3": tmp_path / "c3"}
    for std, fmus in (("fmi2", compiled_fmus), ("fmi3", compiled3)):
        out[std].mkdir()
        if "exosystem" in fmus:
            shutil.copy(fmus["exosystem"], out[std] / "exosystem.fmu")
    printed = _run([python, "-c", "import sys\n"
                    "import fltrack.build.compiled as c\n"
                    "print(c.__file__)\n"
                    "for b in c.COMPILED_BLOCKS:\n"
                    "    print(c.build_compiled(b, sys.argv[1]))\n"
                    "    print(c.build_compiled3(b, sys.argv[2]))", out["fmi2"], out["fmi3"]],
                   cwd=work, env=env, timeout=900).split()
    assert Path(printed[0]).is_relative_to(purelib), printed[0]
    for std, fmus in (("fmi2", compiled_fmus), ("fmi3", compiled3)):
        for block, fmu in fmus.items():
            got = out[std] / f"{block}.fmu"
            assert str(got) in printed, printed
            assert got.read_bytes() == Path(fmu).read_bytes(), (std, block)


def test_the_build_says_no_warning(installed):
    """python -m build (sdist, then the wheel from it) prints no setuptools warning: before,
    every step warned that [tool.setuptools] in pyproject.toml is beta (setuptools < 69) or
    that project.license as a TOML table is deprecated (setuptools >= 77)."""
    log = (installed[2].parent / "build.log").read_text()
    found = [ln for ln in log.splitlines() if re.search(r"warning|deprecat", ln, re.I)
             and not ln.startswith(("copying ", "adding ", "creating "))]
    assert not found, found


def test_installed_leftovers(installed):
    """An installed fltrack: the docs are in the wheel (fltrack/docs, as the clone's);
    fltrack docs and fltrack refs write into the current folder, not site-packages; the
    README's fmpy snippet runs as it is (FMU_DIR, not the clone's fmus/); a folder of
    fltrack init runs after it and fltrack's FMU folder both moved (no absolute path in it)."""
    python, fltrack, work, env, purelib = installed
    home = Path(env["FLTRACK_HOME"])
    docs = purelib / "fltrack" / "docs"
    for md in (ROOT / "docs").glob("*.md"):
        assert (docs / md.name).read_bytes() == md.read_bytes(), md.name
    out = _run([python, "-c", "import fltrack.blocks as b; print(b.data_dir('docs'))"], cwd=work,
               env=env).strip()
    assert Path(out) == docs, out
    if not (home / "fmus" / "plant.fmu").is_file():       # this test run alone
        _run([fltrack, "build", "--fmi2-only"], cwd=work, env=env)

    def tree():
        return {p: p.stat().st_mtime_ns for p in (purelib / "fltrack").rglob("*")
                if "__pycache__" not in p.parts}
    before = tree()
    _run([fltrack, "docs"], cwd=work, env=env)
    _run([fltrack, "refs"], cwd=work, env=env)
    assert (work / "docs" / "interfaces.md").read_bytes() == (docs / "interfaces.md").read_bytes()
    assert (work / "docs" / "wiring.md").is_file()
    assert (work / "crosscheck" / "fltrack_plant" / "fltrack_plant_ref.csv").is_file()
    assert tree() == before, "site-packages changed"
    # the README's plain-fmpy block, as a user pastes it, from a folder outside the clone
    (snippet,) = [b for b in re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(),
                                        re.S) if "simulate_fmu" in b]
    z = _run([python, "-c", snippet], cwd=work, env=env).strip()
    assert abs(float(z) - 1.0) < 1e-9, z        # 0.5 (1.5 N / 1 kg - 1 m/s^2) (2 s)^2
    # fltrack init; then the folder moves, and so does fltrack's FMU folder (another user,
    # another machine: $FLTRACK_HOME elsewhere)
    _run([fltrack, "init", "moving"], cwd=work, env=env)
    shutil.move(work / "moving", work / "moved")
    moved_home = home.with_name("home-moved")
    home.rename(moved_home)
    try:
        env2 = dict(env, FLTRACK_HOME=str(moved_home))
        _run([fltrack, "run", "moved/case_iii.toml", "--stop-time", "0.5", "--no-plots",
              "--out", "moved_run"], cwd=work, env=env2)
    finally:
        moved_home.rename(home)
    assert (work / "moved_run" / "results.csv").is_file()
