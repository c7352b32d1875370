"""The FMUs in a plain C host (fltrack/toolchains/c/fmi2_host.c, driven by fltrack.toolchains.c_host).

The minimal setup is LD_PRELOAD of this interpreter's shared libpython and nothing else: the
runs below use an otherwise empty environment (no PATH, PYTHONHOME or PYTHONPATH).  The same
model code runs in the C host and in the Python master, with the same FMI calls in the same
order, so the CSVs agree bit for bit - and byte for byte, since the host writes floats as
Python's repr() does.

The closed loop and each FMU alone also run in the compiled set (fixture fmu_set): the host
decides from the FMU binaries whether libpython is needed (run_host's setup "auto"), so a
plan whose FMUs are all compiled runs with nothing added to an empty environment, and one
with a Python FMU among them gets LD_PRELOAD.  The compiled set's CSV is the Python set's,
byte for byte (the compiled FMUs are bit-identical to the Python ones:
system_tests/test_compiled_loop.py).
"""
import csv
import math
import os
from pathlib import Path

import pytest

from fltrack.blocks import BLOCKS
from fltrack.testing import loop_blocks
from fltrack.ssp.sets import COMPILED, scenario_in_set
from fltrack.toolchains.c_host import (compile_host, libpython_path, needs_libpython, run_host,
                                       write_plan, write_single_plan)
from fltrack.studies.scenario import load_scenario, with_options

H = 0.01
STOP = 40.0          # the paper's full run (about 1.5 s in each master)
SHORT_STOP = 5.0


@pytest.fixture(scope="session")
def host(tmp_path_factory):
    return compile_host(tmp_path_factory.mktemp("c_host"))


@pytest.fixture(scope="session")
def plans(fmus, tmp_path_factory):
    """plans(stop, case="case_iii") -> plan file for the scenario, output at every step (FMUs
    unzipped once)."""
    folder = tmp_path_factory.mktemp("plans")
    made = {}

    def plan(stop, case="case_iii"):
        if (stop, case) not in made:
            made[stop, case], _ = write_plan(case, folder / f"{case}-{stop}.plan",
                                             folder / "unzipped", step=H, stop=stop)
        return made[stop, case]

    return plan


@pytest.fixture(scope="session")
def master_csv(run_scenario):
    """master_csv(stop) -> CSV of the Python master for case_iii on the Python FMUs
    (Gauss-Seidel, output = step)."""
    made = {}

    def get(stop):
        if stop not in made:
            result, _ = run_scenario("case_iii", h=H, stop=stop)
            made[stop] = result.csv_path
        return made[stop]

    return get


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], [[float(x) for x in row] for row in rows[1:]]


def compare(c_csv, py_csv):
    """{column: max |C - Python|} after checking columns and rows match."""
    c_cols, c_rows = read_csv(c_csv)
    p_cols, p_rows = read_csv(py_csv)
    assert c_cols == p_cols
    assert len(c_rows) == len(p_rows)
    return {col: max(abs(a[j] - b[j]) for a, b in zip(c_rows, p_rows))
            for j, col in enumerate(c_cols)}


def assert_clean(run):
    assert run.returncode == 0, f"exit status {run.returncode}\n{run.stderr}"
    assert "Fatal Python error" not in run.stderr and "error" not in run.stderr.lower(), run.stderr


def assert_identical(c_csv, py_csv):
    diffs = compare(c_csv, py_csv)
    print("\nmax |C host - Python master| per column:")
    for col, d in diffs.items():
        print(f"  {col:32s} {d:.3g}")
    assert all(d == 0.0 for d in diffs.values()), {c: d for c, d in diffs.items() if d}
    # the host writes floats as repr() does: the files are the same bytes
    assert c_csv.read_bytes() == py_csv.read_bytes()


def test_closed_loop_matches_python_master(fmu_set, host, plans, master_csv, tmp_path):
    """In either set, the default setup: LD_PRELOAD only while a Python FMU is in the loop."""
    run = run_host(host, plans(STOP, scenario_in_set("case_iii", fmu_set)),
                   tmp_path / "c_host.csv", env={})
    assert_clean(run)
    python_left = fmu_set != COMPILED or not all(b.compiled for b in loop_blocks())
    assert run.env == ({"LD_PRELOAD": str(libpython_path())} if python_left else {})
    assert run.setup == ("ld_preload" if python_left else "none")
    assert_identical(run.csv_path, master_csv(STOP))
    _, rows = read_csv(run.csv_path)
    assert len(rows) == round(STOP / H) + 1 and rows[-1][0] == STOP


@pytest.mark.parametrize("setup", ["dlopen", "linked"])
def test_other_ways_to_provide_libpython(setup, host, plans, master_csv, tmp_path):
    """The host dlopens libpython with RTLD_GLOBAL (-p), or is linked with it (rpath)."""
    if setup == "linked":
        exe = compile_host(tmp_path / "linked", link_python=libpython_path())
        run = run_host(exe, plans(SHORT_STOP), tmp_path / "c_host.csv", setup="none", env={})
    else:
        run = run_host(host, plans(SHORT_STOP), tmp_path / "c_host.csv", setup="dlopen", env={})
    assert_clean(run)
    assert_identical(run.csv_path, master_csv(SHORT_STOP))


#: the CPython versions the README says the Python FMUs were tested with in a C host
README_PYTHONS = ("3.9", "3.10", "3.11", "3.12", "3.13")


def _pyenv_libpython(version):
    """The shared libpython of a pyenv-installed CPython version (the newest patch), or None."""
    root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    found = sorted(root.glob(f"{version}.*/lib/libpython{version}.so.1.0"),
                   key=lambda p: [int(x) for x in p.parts[-3].split(".") if x.isdigit()])
    return found[-1] if found else None


@pytest.mark.parametrize("version", README_PYTHONS)
def test_the_python_fmus_run_with_each_readme_libpython(version, host, plans, master_csv,
                                                         tmp_path):
    """The README's "3.9 to 3.13 tested": the Python FMUs in the C host with each of those
    CPython versions' shared libpython preloaded (and nothing else: an empty environment)
    give the Python master's CSV byte for byte (the FMUs need only the standard library)."""
    lib = _pyenv_libpython(version)
    if lib is None:
        pytest.skip(f"no shared libpython {version} under $PYENV_ROOT/versions "
                    f"(pyenv install {version} with --enable-shared)")
    run = run_host(host, plans(SHORT_STOP), tmp_path / "c_host.csv", setup="ld_preload",
                   libpython=lib, env={})
    assert_clean(run)
    assert run.env == {"LD_PRELOAD": str(lib)}
    assert_identical(run.csv_path, master_csv(SHORT_STOP))


def test_the_readme_names_those_pythons(root):
    text = " ".join((root / "README.md").read_text().split())
    assert f"{README_PYTHONS[0]} to {README_PYTHONS[-1]} tested" in text


def test_without_libpython_the_host_says_why(host, plans, tmp_path):
    run = run_host(host, plans(SHORT_STOP), tmp_path / "c_host.csv", setup="none", env={})
    assert run.returncode == 2
    assert "component 'plant': dlopen failed" in run.stderr
    assert "undefined symbol" in run.stderr and "LD_PRELOAD" in run.stderr


@pytest.mark.parametrize("block", [b.name for b in BLOCKS]
                         + [f"{COMPILED}/{b.name}" for b in BLOCKS if b.compiled])
def test_each_fmu_alone(block, host, fmus, compiled_fmus, tmp_path):
    """Instantiate, initialize, step 10 times, terminate and free one FMU alone (default
    parameters, inputs at their start values); a compiled one ('compiled/plant') in an empty
    environment with nothing preloaded, since its binary needs no Python symbol."""
    kind, _, name = block.rpartition("/")
    path = compiled_fmus[name] if kind == COMPILED else fmus[name]
    block = name
    plan = write_single_plan(path, tmp_path / f"{block}.plan", tmp_path / "unzipped",
                             stop=0.1, step=H)
    run = run_host(host, plan, tmp_path / f"{block}.csv", env={})
    assert_clean(run)
    assert run.env == ({} if kind == COMPILED else {"LD_PRELOAD": str(libpython_path())})
    folder = next((tmp_path / "unzipped").iterdir())
    binary = next((folder / "binaries" / "linux64").glob("*.so"))
    assert needs_libpython(binary) == (kind != COMPILED)
    cols, rows = read_csv(run.csv_path)
    assert cols[0] == "time" and len(cols) > 1
    assert all(c.startswith(f"{block}.") for c in cols[1:])
    assert [r[0] for r in rows] == [0.0] + [k * H for k in range(1, 11)]
    assert all(math.isfinite(x) for r in rows for x in r)


def test_fmu_error_names_component_and_function(host, fmus, tmp_path):
    sc = with_options(load_scenario("case_iii"), overrides={"plant.M": -1.0})
    plan, _ = write_plan(sc, tmp_path / "bad.plan", tmp_path / "unzipped", step=H, stop=1.0)
    run = run_host(host, plan, tmp_path / "bad.csv", env={})
    assert run.returncode == 1, run.stderr
    assert "mass must be > 0 kg" in run.stderr            # the FMU's own log message
    assert "fmi2_host: component 'plant': fmi2" in run.stderr



def test_the_compiled_fmi3_set_gives_the_compiled_fmi2_sets_csv(compiled_fmus, compiled3, host,
                                                                tmp_path):
    """Case (iii) over 40 s in the C host on the compiled FMI 3.0 FMUs (fmus/compiled/fmi3/:
    "fmu3" plan lines, fmi3_shim.c behind the host's FMI 2 calls) and on the compiled FMI 2.0
    set: the two CSVs are the same bytes.  Derived bound: 0 - both layers
    (fltrack/build/c/fmi2_block.c, fmi3_block.c) call the same generated code through the same
    block_core.c with the same arguments (the host passes the same doubles: start, stop,
    t = start + k * step, step), and the host writes both with repr()'s digits.  No
    libpython in the process (setup "none", an empty environment); the first 0.5 s under
    valgrind's memcheck when it is there (the shim's allocations freed, no invalid access)."""
    import shutil

    from fltrack.testing import loop_blocks, scenario_with_fmus
    loop = {b.name for b in loop_blocks()}
    toml3 = scenario_with_fmus(tmp_path / "cc3", {b: p for b, p in compiled3.items() if b in loop})
    plan3, _ = write_plan(toml3, tmp_path / "fmi3.plan", tmp_path / "unzipped3", step=H, stop=STOP)
    plan2, _ = write_plan(scenario_in_set("case_iii", COMPILED), tmp_path / "fmi2.plan",
                          tmp_path / "unzipped2", step=H, stop=STOP)
    fmu_lines = [l for l in plan3.read_text().splitlines() if l.startswith("fmu")]
    assert len(fmu_lines) == len(loop) and all(l.startswith("fmu3 ") for l in fmu_lines)
    assert all("_compiled_fmi3 " in l for l in fmu_lines)
    runs = {}
    for std, plan in (("fmi3", plan3), ("fmi2", plan2)):
        runs[std] = run_host(host, plan, tmp_path / f"{std}.csv", setup="auto", env={})
        assert_clean(runs[std])
        assert runs[std].setup == "none" and runs[std].env == {}
    _, rows = read_csv(runs["fmi3"].csv_path)
    assert len(rows) == round(STOP / H) + 1 and rows[-1][0] == STOP
    assert all(d == 0.0 for d in compare(runs["fmi3"].csv_path, runs["fmi2"].csv_path).values())
    assert runs["fmi3"].csv_path.read_bytes() == runs["fmi2"].csv_path.read_bytes()
    if shutil.which("valgrind"):
        short, _ = write_plan(toml3, tmp_path / "short.plan", tmp_path / "unzipped3", step=H,
                              stop=0.5)
        vg = run_host(host, short, tmp_path / "vg.csv", setup="none", env={},
                      wrapper=["valgrind", "--error-exitcode=99", "--leak-check=full", "-q"])
        assert vg.returncode == 0, vg.stderr


def test_an_fmi3_fmu_error_names_the_fmi3_function(compiled3, host, tmp_path):
    """A bad parameter in an FMI 3 FMU: the host stops with exit 1 and names the component
    and the FMI 3 function (not the FMI 2 name it called the shim by), after the FMU's own
    message reached the host's logger."""
    from fltrack.testing import loop_blocks, scenario_with_fmus
    loop = {b.name for b in loop_blocks()}
    toml3 = scenario_with_fmus(tmp_path / "cc3", {b: p for b, p in compiled3.items() if b in loop})
    sc = with_options(load_scenario(toml3), overrides={"plant.M": -1.0})
    plan, _ = write_plan(sc, tmp_path / "bad.plan", tmp_path / "unzipped", step=H, stop=1.0)
    run = run_host(host, plan, tmp_path / "bad.csv", env={})
    assert run.returncode == 1, run.stderr
    assert "mass must be > 0 kg" in run.stderr
    assert "fmi2_host: component 'plant': fmi3" in run.stderr and "fmi2" not in run.stderr.replace(
        "fmi2_host", "")


def test_the_stop_time_always_gets_its_row(compiled_fmus, host, tmp_path):
    """A plan whose stop time is no multiple of its output interval (EVERY 5 steps, 7 steps):
    the host writes the rows at 0, 0.05 s and the stop time 0.07 s, as fltrack's master does
    (cosim: ``k % every == 0 or k == n_steps``), the last the same as the every-step run's."""
    import csv
    every1, _ = write_plan("case_iii_compiled", tmp_path / "every1.plan", tmp_path / "unzipped",
                           step=0.01, stop=0.07)
    text = every1.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("experiment "))
    assert len(line.split()) in (4, 5), line
    every5 = tmp_path / "every5.plan"
    every5.write_text(text.replace(line, " ".join(line.split()[:4] + ["5"])))
    rows = {}
    for name, plan in (("1", every1), ("5", every5)):
        run = run_host(host, plan, tmp_path / f"every{name}.csv", setup="none", env={})
        assert_clean(run)
        rows[name] = list(csv.reader(open(run.csv_path, newline="")))
    assert [float(r[0]) for r in rows["5"][1:]] == [0.0, 0.05, 0.07]
    assert rows["5"][-1] == rows["1"][-1] and rows["5"][2] == rows["1"][6]
