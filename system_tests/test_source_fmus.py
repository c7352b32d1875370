"""The compiled FMUs are source FMUs (issue 22, item 2; docs/compiled.md "Source FMUs, exported
symbols, GUID"): each one's binaries/ removed and rebuilt out of its sources/ by fmpy's
own builder (fmpy.build.build_platform_binary: CMake, the FMI 2 SourceFiles of the model
description or the FMI 3 sources/buildDescription.xml, fmpy's FMI headers, its default
Release configuration), with no fltrack file or flag involved; then case (iii) on the
rebuilt FMUs of the loop (plant, exosystem, controller), FMI 2 and FMI 3, against the same
loop on the shipped ones.

The bound.  The rebuild compiles the same C with other flags: CMake's Release (gcc -O3
-DNDEBUG, for FMI 2 in gcc's default gnu17 dialect, for FMI 3 the build description's C99),
against the shipped -std=c99 -O2.  Neither level lets gcc change a floating-point result:
without -ffast-math it does not reassociate, vectorization at -O3 keeps the operations'
order per element, and the x86-64 baseline has no FMA instruction, so the gnu dialect's
-ffp-contract=fast has nothing to contract; sin, cos, pow and sqrt come from the same libm.
Derived bound: 0, every recorded signal at every step over 40 s (measured: 0).  On a
target with FMA (aarch64, or -march=native) the gnu dialect would contract and this bound
would not hold; the shipped binaries are built with -std=c99 for that reason.

The rebuilt binaries export the FMI functions only although CMake passes no visibility flag:
the sources themselves hide the rest (block_core.h, the preamble of blk_gen.c)."""
import concurrent.futures
import os
import shutil
import zipfile
from pathlib import Path

import pytest

from fltrack.build.compiled import COMPILED_BLOCKS
from fltrack.master import CoSimulation
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import loop_blocks, scenario_with_fmus

H, STOP = 0.01, 40.0

needs_cmake = pytest.mark.skipif(shutil.which("cmake") is None and not os.environ.get(
    "FLTRACK_REQUIRE_ALL"), reason="cmake is not installed (fmpy's build_platform_binary needs it)")
pytestmark = needs_cmake


def rebuild(fmu, folder):
    """fmu without binaries/, its binary rebuilt by fmpy from sources/, zipped again as
    folder/<name>.fmu (members in the original order)."""
    from fmpy.build import build_platform_binary
    assert shutil.which("cmake"), "cmake is needed to rebuild a source FMU (fmpy)"
    unzipped = Path(folder) / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
        order = [n for n in zf.namelist() if not n.startswith("binaries/")]
    shutil.rmtree(unzipped / "binaries")
    build_platform_binary(unzipped.resolve(), build_dir=_mkdir(Path(folder) / "build"))
    binaries = sorted(p.relative_to(unzipped).as_posix() for p in (unzipped / "binaries").rglob("*")
                      if p.is_file())
    out = Path(folder) / Path(fmu).name
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for n in binaries + order:
            zf.write(unzipped / n, n)
    return out, binaries


def _mkdir(p):
    p.mkdir(parents=True, exist_ok=True)
    return p


#: one scenario of each other vehicle, run on its FMI 2 blocks rebuilt from their sources
VEHICLE_CASES = {"pvtol": "pvtol_nominal", "unicycle": "unicycle_nominal",
                 "rigidbody": "rigidbody_nominal"}


@pytest.fixture(scope="module")
def rebuilt(compiled_fmus, compiled3, tmp_path_factory):
    """{std: {block: (rebuilt FMU, its binaries/ members)}}: the quadrotor loop's compiled
    blocks in FMI 2 and FMI 3, and every other compiled block in FMI 2 (for VEHICLE_CASES),
    two builds at a time (the exosystem's generated C takes gcc minutes)."""
    loop = [b.name for b in loop_blocks() if b.name in COMPILED_BLOCKS]
    base = tmp_path_factory.mktemp("rebuilt")
    jobs = {(std, b): (fmus[b], base / std / b) for std, fmus in (("fmi2", compiled_fmus),
                                                                   ("fmi3", compiled3)) for b in loop}
    jobs.update({("fmi2", b): (compiled_fmus[b], base / "fmi2" / b) for b in COMPILED_BLOCKS
                 if b not in loop})
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        futures = {k: pool.submit(rebuild, fmu, _mkdir(d)) for k, (fmu, d) in jobs.items()}
        out = {}
        for (std, b), f in futures.items():
            out.setdefault(std, {})[b] = f.result()
    return out


def test_the_rebuilt_binaries_are_where_the_standard_puts_them_and_export_only_fmi(rebuilt):
    from fltrack.testing.binaries import exported_symbols as exported
    for std, by_block in rebuilt.items():
        for block, (fmu, binaries) in by_block.items():
            with zipfile.ZipFile(fmu) as zf:
                md = zf.read("modelDescription.xml").decode()
            mid = "_compiled" if std == "fmi2" else "_compiled_fmi3"
            platform = "linux64" if std == "fmi2" else "x86_64-linux"
            assert binaries == [f"binaries/{platform}/fltrack_{block}{mid}.so"], binaries
            assert f'modelIdentifier="fltrack_{block}{mid}"' in md
            folder = Path(fmu).parent / "unzipped"
            names = exported(folder / binaries[0])
            assert names and [n for n in names if not n.startswith(std)] == [], (block, std, names)


def _run(toml, csv):
    sc = with_options(load_scenario(toml), step=H, output_interval=H, stop=STOP)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record)
    result = sim.run(sc.experiment, csv)
    assert result.completed, result.error
    return sim, Results(csv)


@pytest.mark.parametrize("std", ["fmi2", "fmi3"])
def test_case_iii_on_the_rebuilt_fmus_is_the_shipped_ones(rebuilt, compiled_fmus, compiled3, std,
                                                          tmp_path):
    """Case (iii), 40 s at h = 10 ms, on the loop's compiled FMUs rebuilt from their sources
    against the shipped ones: every recorded signal equal at every step (the bound 0 of the
    module's docstring)."""
    import numpy as np
    shipped = {"fmi2": compiled_fmus, "fmi3": compiled3}[std]
    loop = [b.name for b in loop_blocks()]
    runs = {}
    for kind, fmus in (("shipped", {b: shipped[b] for b in loop}),
                       ("rebuilt", {b: p for b, (p, _) in rebuilt[std].items() if b in loop})):
        toml = scenario_with_fmus(tmp_path / kind, fmus)
        sim, runs[kind] = _run(toml, tmp_path / f"{kind}.csv")
        for b in fmus:
            assert sim.kinds[b] == ("cs2" if std == "fmi2" else "cs3"), sim.kinds
            assert sim.infos[b].model_identifier.startswith(f"fltrack_{b}_compiled")
    a, b = runs["shipped"], runs["rebuilt"]
    assert a.columns == b.columns and len(a.time) == len(b.time) == round(STOP / H) + 1
    worst = {n: float(np.max(np.abs(a[n] - b[n]))) for n in a.columns}
    print(f"{std}: max |rebuilt - shipped| over {STOP} s: {max(worst.values())!r} "
          f"({len(a.columns)} signals)")
    assert max(worst.values()) == 0.0, {n: d for n, d in worst.items() if d}


@pytest.mark.parametrize("vehicle", list(VEHICLE_CASES))
def test_each_vehicle_on_its_rebuilt_fmus_is_the_shipped_ones(rebuilt, compiled_fmus, vehicle,
                                                              tmp_path):
    """One scenario of each other vehicle (pvtol_nominal, unicycle_nominal,
    rigidbody_nominal: their own plant and controller and the exosystem, every one rebuilt
    by fmpy from its FMI 2 sources) against the same loop on the shipped FMUs: every recorded
    signal equal at every step (bound 0, as above: the same C, no flag that changes a
    floating-point result)."""
    import numpy as np
    loop = [b.name for b in loop_blocks(vehicle)]
    case = VEHICLE_CASES[vehicle]
    runs = {}
    for kind, fmus in (("shipped", {b: compiled_fmus[b] for b in loop}),
                       ("rebuilt", {b: rebuilt["fmi2"][b][0] for b in loop})):
        toml = scenario_with_fmus(tmp_path / kind, fmus, case=case)
        sim, runs[kind] = _run(toml, tmp_path / f"{kind}.csv")
        assert {i.model_identifier for i in sim.infos.values()} == {
            f"fltrack_{b}_compiled" for b in loop}     # the compiled FMUs, by component
    a, b = runs["shipped"], runs["rebuilt"]
    assert a.columns == b.columns and len(a.time) == len(b.time) > 100
    worst = max(float(np.max(np.abs(a[n] - b[n]))) for n in a.columns)
    print(f"{case}: max |rebuilt - shipped| over {a.time[-1]:g} s: {worst!r}")
    assert worst == 0.0
