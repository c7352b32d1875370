"""The compiled FMUs' Windows and ARM binaries where they really run: case (iii) of the
compiled set (FMI 2 and FMI 3) and one scenario of each other vehicle in the plain C host built for each platform (fltrack/toolchains/c/fmi2_host.c,
fltrack.toolchains.c_host.TARGETS) -- fmi2_host.exe (mingw-w64) on the win64 DLLs under
wine, the aarch64 host on the aarch64-linux binaries under qemu-aarch64 -- compared with the
Linux C host on the linux64 binaries (the same plan, the same unzipped FMUs: one run per
platform, shared by the tests of the module).

The bound.  The three binaries are compiled from the same C (CasADi-generated from the
Python cores) with -std=c99, so no platform fuses a*b+c into an FMA (gcc contracts only in
its GNU modes) and every +, -, *, / and sqrt is the same IEEE double operation everywhere.
What may differ is the math library: sin, cos, atan2, exp, ... come from glibc on Linux
(x86_64 and aarch64: the same code) and from msvcrt.dll on Windows (under wine, wine's own
implementation), where a result may differ in its last bit.  Hence:

* aarch64-linux: the same libm and arithmetic, so the same doubles: the CSV must be the
  Linux CSV byte for byte (measured: identical).
* x86_64-windows: a last-bit difference (relative eps = 2^-52) may enter at every one of
  the N = 4000 steps; the closed loop is asymptotically stable, so these differences are
  carried and summed, not amplified: |gap| <= N eps max(1, max|column|) per column (the
  floor 1: the tracking error y and the orthonormality error of R are differences of
  order-1 quantities, whose rounding they inherit).  Measured under wine 8.0: the largest
  gap is 93 eps max(1, max|column|) (controller.y[2], 8.5e-14 m; the first gap at t = 0:
  exosystem.ref_pos, 1 ulp of 50 m), 43x inside the bound.
Without wine, qemu or a cross compiler the tests skip with the reason (FLTRACK_REQUIRE_ALL=1:
they fail).
"""
import csv
import os
import shutil
import zipfile

import pytest

from fltrack.build.platforms import PLATFORMS
from fltrack.toolchains.c_host import (compile_host, run_host, run_target, target_missing,
                                       write_plan, write_single_plan)

H = 0.01
STOP = 40.0
REQUIRE_ALL = bool(os.environ.get("FLTRACK_REQUIRE_ALL"))
EPS = 2.0 ** -52
#: |cross - Linux| <= BOUND_STEPS * EPS * max(1, max|column|) (module docstring: why);
#: 0: the same bytes
BOUND_STEPS = {"x86_64-windows": round(STOP / H), "aarch64-linux": 0}


def _needs(target):
    why = target_missing(target)
    return pytest.mark.skipif(why is not None and not REQUIRE_ALL, reason=str(why))


TARGETS = [pytest.param(t, marks=_needs(t)) for t in ("x86_64-windows", "aarch64-linux")]


#: the runs: {case: (scenario or None for the FMI 3 set, stop [s], FMI version)}: case (iii)
#: on the FMI 2 and on the FMI 3 compiled set (the host's "fmu3" lines), and one scenario of
#: each other vehicle's compiled twin (20 s: past every initial transient)
CASES = {"case_iii": ("case_iii_compiled", STOP, "2.0"),
         "case_iii_fmi3": (None, STOP, "3.0"),
         "pvtol_nominal": ("pvtol_nominal_compiled", 20.0, "2.0"),
         "unicycle_nominal": ("unicycle_nominal_compiled", 20.0, "2.0"),
         "rigidbody_nominal": ("rigidbody_nominal_compiled", 20.0, "2.0")}


@pytest.fixture(scope="module")
def plans(compiled_fmus, compiled3, tmp_path_factory):
    """plans(case) -> the case's plan, output at every step (FMUs unzipped once per case)."""
    made = {}

    def get(case):
        if case not in made:
            from fltrack.testing import loop_blocks, scenario_with_fmus
            scenario, stop, _ = CASES[case]
            folder = tmp_path_factory.mktemp(f"plan-{case}")
            if scenario is None:
                loop = {b.name for b in loop_blocks()}
                scenario = scenario_with_fmus(folder / "fmi3", {b: f for b, f in compiled3.items()
                                                                if b in loop})
            made[case], _ = write_plan(scenario, folder / f"{case}.plan", folder / "unzipped",
                                       step=H, stop=stop)
        return made[case]

    return get


@pytest.fixture(scope="module")
def linux_csvs(plans, tmp_path_factory):
    """linux_csvs(case) -> the Linux C host's CSV of the case (one host, once per case)."""
    made, host = {}, []

    def get(case):
        if case not in made:
            folder = tmp_path_factory.mktemp(f"linux-{case}")
            if not host:
                host.append(compile_host(folder))
            run = run_host(host[0], plans(case), folder / "linux.csv", env={})
            assert run.returncode == 0, run.stderr
            made[case] = run.csv_path
        return made[case]

    return get


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """hosts(target) -> the C host built for the target (once per module)."""
    made = {}

    def get(target):
        if target not in made:
            why = target_missing(target)
            assert why is None, why    # only under FLTRACK_REQUIRE_ALL (else skipped)
            made[target] = compile_host(tmp_path_factory.mktemp(f"host-{target}"), target=target)
        return made[target]

    return get


@pytest.fixture(scope="module")
def cross(plans, compiled_fmus, compiled3, hosts, tmp_path_factory):
    """cross(target, case="case_iii") -> its CSV: the host built for the target, run by its
    runner on the case's plan (once per target, case and module)."""
    made = {}

    def get(target, case="case_iii"):
        if (target, case) not in made:
            folder = tmp_path_factory.mktemp(f"{target}-{case}")
            std = CASES[case][2]
            binary = PLATFORMS[target].binary(std, "x")[:-len("x" + PLATFORMS[target].ext)]
            for fmu in (compiled_fmus if std == "2.0" else compiled3).values():
                with zipfile.ZipFile(fmu) as zf:
                    assert any(n.startswith(binary) for n in zf.namelist()), \
                        f"{fmu} has no {binary} binary: build it where the cross compiler is"
            run = run_target(target, hosts(target), plans(case), folder / f"{target}.csv")
            assert run.returncode == 0, f"{' '.join(run.command)}:\n{run.stderr}"
            assert "error" not in run.stderr.lower(), run.stderr
            made[target, case] = run.csv_path
        return made[target, case]

    return get


def read(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("target", TARGETS)
def test_each_case_on_the_platform_matches_linux(target, case, cross, linux_csvs):
    """Same columns, same rows (0 to the stop at every step), each column within the
    target's bound of the Linux host's (module docstring: why; the Windows bound scales with
    the case's steps); the gap is printed in units of eps max(1, max|column|).  Case (iii)
    on the FMI 2 and the FMI 3 set, and pvtol_nominal, unicycle_nominal, rigidbody_nominal."""
    stop = CASES[case][1]
    steps = round(stop / H)
    bound = steps if BOUND_STEPS[target] else 0
    if bound == 0:
        assert cross(target, case).read_bytes() == linux_csvs(case).read_bytes()
    cols, rows = read(cross(target, case))
    lcols, lrows = read(linux_csvs(case))
    assert cols == lcols and len(rows) == len(lrows) == steps + 1
    worst, where = 0.0, "every column identical"
    for j, col in enumerate(cols):
        a = [float(r[j]) for r in rows]
        b = [float(r[j]) for r in lrows]
        gap = max(abs(x - y) for x, y in zip(a, b)) / (EPS * max(1.0, max(map(abs, b))))
        if gap > worst:
            worst, where = gap, col
        assert gap <= bound, (col, gap)
    print(f"\n{target} {case}: max |gap| = {worst:.3g} eps max(1, max|column|) ({where})")


@pytest.mark.parametrize("target", TARGETS)
def test_the_platforms_host_writes_floats_as_repr(target, cross):
    """Every number the cross-built host writes is Python's repr() of itself: the host's
    shortest-digits printing works with the platform's C library (mingw's C99 printf and
    strtod on Windows, glibc on ARM), so a CSV of the same doubles is the same bytes."""
    _, rows = read(cross(target))
    bad = [x for row in rows for x in row if repr(float(x)) != x]
    assert not bad, bad[:5]


@pytest.mark.parametrize("target", TARGETS)
def test_a_missing_platform_binary_names_the_component(target, hosts, compiled_fmus, tmp_path):
    """An FMU without this platform's binary: exit 2, the component and the loader's own
    reason on one line (Windows: FormatMessage's text of the error)."""
    plan = write_single_plan(compiled_fmus["plant"], tmp_path / "plant.plan",
                             tmp_path / "unzipped", stop=0.1, step=H)
    folder = next((tmp_path / "unzipped").iterdir())
    shutil.rmtree(folder / "binaries" / PLATFORMS[target].fmi2_folder)
    run = run_target(target, hosts(target), plan, tmp_path / "plant.csv")
    assert run.returncode == 2, run.stderr
    line = next(x for x in run.stderr.splitlines() if x.startswith("fmi2_host:"))
    assert line.startswith("fmi2_host: component 'plant': dlopen failed: ")
    assert PLATFORMS[target].fmi2_folder in line and "fltrack_plant_compiled" in line
    if target == "x86_64-windows":
        assert "): Windows error 126: " in line and "64-bit Windows" in line
    else:
        assert "No such file or directory" in line
