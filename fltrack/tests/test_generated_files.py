"""Committed files generated from the interface tables are up to date."""
import tomllib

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
        assert twin.read_text() == scenario_variant(p.read_text(), folder, FMU_SETS[1]), twin
        made.add(twin.stem)
    assert made == twins and len(made) == 9, (sorted(made), sorted(twins))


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
