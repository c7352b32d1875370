"""Committed files generated from the interface tables are up to date."""
import tomllib
from pathlib import Path

import pytest

from fltrack.build.docs import interface_markdown
from fltrack.ssp import read_system
from fltrack.ssp.quadrotor import write_quadrotor, write_quadrotor_scenarios
from fltrack.ssp.sets import FMU_SETS, scenario_variant


def test_quadrotor_system_files_are_generated(root, tmp_path):
    """quadrotor/ (SSD and parameter sets), quadrotor_compiled/ (the compiled set's SSD) and
    the compiled set's scenarios (case_iii_compiled.toml, ...)."""
    out = tmp_path / "scenarios"
    paths = write_quadrotor(out / "quadrotor") + write_quadrotor_scenarios(out)
    names = {p.relative_to(out).as_posix() for p in paths}
    assert {"quadrotor/SystemStructure.ssd", "quadrotor_compiled/SystemStructure.ssd",
            "case_iii_compiled.toml", "case_i_compiled.toml", "general_compiled.toml"} <= names
    for path in paths:
        committed = root / "scenarios" / path.relative_to(out)
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} is stale: run 'fltrack systems'")


def _blocks_of(ssd):
    """The block names of a system file's components (by their FMU files)."""
    from fltrack.blocks import BLOCKS
    by_file = {b.fmu_file: b.name for b in BLOCKS}
    return tuple(by_file[Path(c.source).name] for c in read_system(ssd).components)


def test_every_scenario_on_a_generated_system_has_its_set_twin(root):
    """No scenario on a generated system lacks its compiled twin, and no twin is orphaned
    or differs from its scenario in more than the system line and the description."""
    scenarios = root / "scenarios"
    twins = {p.stem for p in scenarios.glob("*_compiled.toml")}
    made = set()
    for p in sorted(scenarios.glob("*.toml")):
        system = tomllib.loads(p.read_text())["system"]
        folder = system.rsplit("/", 1)[0]
        if p.stem in twins or not (scenarios / f"{folder}_compiled").is_dir():
            continue
        twin = scenarios / f"{p.stem}_compiled.toml"
        used = _blocks_of(scenarios / folder / "SystemStructure.ssd")  # its description's
        assert twin.read_text() == scenario_variant(p.read_text(), folder, FMU_SETS[1],
                                                    used=used), twin
        made.add(twin.stem)
    assert made == twins and len(made) == 32, (sorted(made), sorted(twins))


def test_every_generated_system_has_its_compiled_twin(root):
    """Every system the generators write (each vehicle's systems, the formations) has its
    compiled twin folder, whose components load fmus/compiled/<block>.fmu for exactly the
    blocks the registry marks compiled (the others stay their Python FMUs)."""
    from fltrack.blocks import BLOCKS
    from fltrack.ssp.vehicles import VEHICLES, vehicle_cases, vehicle_systems
    by_file = {b.fmu_file: b for b in BLOCKS}
    names = [name for v in VEHICLES.values() for name in vehicle_systems(v, vehicle_cases(v))]
    names += ["formation", "formation_late", "formation_pvtol"]
    assert {"pvtol", "pvtol_limited", "hovercraft", "unicycle", "unicycle_saturated",
            "rigidbody", "rigidbody_general", "rigidbody_saturated"} <= set(names)
    for name in names:
        python = read_system(root / "scenarios" / name / "SystemStructure.ssd")
        twin = read_system(root / "scenarios" / f"{name}_compiled" / "SystemStructure.ssd")
        assert [c.name for c in twin.components] == [c.name for c in python.components], name
        for pc, cc in zip(python.components, twin.components):
            b = by_file[Path(pc.source).name]
            want = f"../../fmus/compiled/{b.fmu_file}" if b.compiled else pc.source
            assert Path(cc.source).as_posix() == want, (name, cc.name, cc.source)


@pytest.mark.parametrize("folder, prefix, phase, cases, vehicle, n", [
    ("formation", "formation", 0.0, ("nominal", "disturbed", "mismatch"), "quadrotor", 7),
    ("formation_late", "formation_late", 0.5, ("nominal",), "quadrotor", 7),
    ("formation_pvtol", "formation_pvtol", 0.5, ("nominal", "disturbed"), "pvtol", 5),
])
def test_formation_files_are_generated(root, tmp_path, folder, prefix, phase, cases, vehicle, n):
    from fltrack.ssp.formation import make_formation, write_formation
    out = tmp_path / "scenarios"
    f = make_formation(n, phase_error=phase, vehicle=vehicle)
    paths = write_formation(out / folder, f, scenario_dir=out, prefix=prefix, cases=cases)
    for path in paths:
        committed = root / "scenarios" / path.relative_to(out)
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} is stale: run 'fltrack formation' (see docs/formation.md)")


def test_interface_docs_are_generated(root):
    assert (root / "docs" / "interfaces.md").read_text() == interface_markdown(), (
        "docs/interfaces.md is stale: run 'fltrack docs'")


def test_system_file_reads_back(root):
    sysdef = read_system(root / "scenarios" / "quadrotor" / "SystemStructure.ssd")
    assert [c.name for c in sysdef.components] == ["plant", "exosystem", "controller"]
    assert len(sysdef.connections) == 18 + 15 + 4
    assert sysdef.component("plant").parameters["R0[3,3]"].value == -1.0
