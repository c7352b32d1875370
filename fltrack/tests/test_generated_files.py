"""Committed files generated from the interface tables are up to date."""
import pytest

from fltrack.build.docs import interface_markdown
from fltrack.ssp import read_system
from fltrack.ssp.quadrotor import write_quadrotor


def test_quadrotor_system_files_are_generated(root, tmp_path):
    for path in write_quadrotor(tmp_path):
        committed = root / "scenarios" / "quadrotor" / path.name
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} is stale: run 'fltrack systems'")


@pytest.mark.parametrize("folder, prefix, phase, cases", [
    ("formation", "formation", 0.0, ("nominal", "disturbed", "mismatch")),
    ("formation_late", "formation_late", 0.5, ("nominal",)),
])
def test_formation_files_are_generated(root, tmp_path, folder, prefix, phase, cases):
    from fltrack.ssp.formation import make_formation, write_formation
    out = tmp_path / "scenarios"
    paths = write_formation(out / folder, make_formation(phase_error=phase), scenario_dir=out,
                            prefix=prefix, cases=cases)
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
