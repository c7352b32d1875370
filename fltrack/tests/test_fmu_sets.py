"""FMU sets (fltrack/ssp/sets.py): a set is a property of the generated system file."""
import pytest

from fltrack.blocks import BLOCKS
from fltrack.ssp import read_system, ssd_bytes
from fltrack.ssp.formation import formation_system, make_formation
from fltrack.ssp.quadrotor import quadrotor_system
from fltrack.ssp.sets import (COMPILED, PYTHON, fmu_source, scenario_in_set, scenario_variant,
                              set_folder, write_set_scenarios)

TOML = '''description = "Section IV case (iii)"
system = "quadrotor/SystemStructure.ssd"
parameter_sets = ["quadrotor/case_iii.ssv"]

[experiment]
stop = 40.0
'''


def test_sources_follow_the_registry():
    for b in BLOCKS:
        assert fmu_source("../../fmus", b.name) == f"../../fmus/{b.name}.fmu"
        want = f"../../fmus/compiled/{b.name}.fmu" if b.compiled else f"../../fmus/{b.name}.fmu"
        assert fmu_source("../../fmus", b.name, COMPILED) == want
    with pytest.raises(ValueError, match="unknown FMU set 'fast'; the sets are python, compiled"):
        fmu_source("fmus", "plant", "fast")


def test_the_generators_differ_only_in_the_sources(tmp_path):
    """Quadrotor and formation: the compiled set's SSD is the Python one's with the sources
    of the compiled blocks in fmus/compiled/, nothing else (read back through the reader)."""
    for make in (quadrotor_system, lambda d, s=PYTHON: formation_system(make_formation(4), d, s)):
        py, cc = make("fmus"), make("fmus", COMPILED)
        assert len(py.components) == len(cc.components) >= 3
        for a, b in zip(py.components, cc.components):
            block = a.name.rsplit("_", 1)[-1]
            assert b.source == fmu_source("fmus", block, COMPILED) and a.source == f"fmus/{block}.fmu"
            assert (a.name, a.connectors, a.parameters) == (b.name, b.connectors, b.parameters)
        assert py.connections == cc.connections
        (tmp_path / "SystemStructure.ssd").write_bytes(ssd_bytes(cc))
        back = read_system(tmp_path / "SystemStructure.ssd")
        assert [c.source for c in back.components] == [c.source for c in cc.components]


def test_names_of_a_set():
    assert scenario_in_set("case_iii", PYTHON) == "case_iii"
    assert scenario_in_set("case_iii", COMPILED) == "case_iii_compiled"
    assert scenario_in_set("/x/line_nominal.toml", COMPILED) == "/x/line_nominal_compiled.toml"
    assert set_folder("scenarios/quadrotor", COMPILED).as_posix() == "scenarios/quadrotor_compiled"


def test_a_scenario_variant_changes_the_system_line_and_the_description_only():
    out = scenario_variant(TOML, "quadrotor", COMPILED)
    lines_in, lines_out = TOML.splitlines(), out.splitlines()
    assert lines_out[1] == 'system = "quadrotor_compiled/SystemStructure.ssd"'
    assert lines_out[0].startswith('description = "Section IV case (iii) [compiled FMU set: ')
    assert lines_in[2:] == lines_out[2:]
    nested = TOML.replace('"quadrotor/SystemStructure.ssd"', '"../a/b/SystemStructure.ssd"')
    assert 'system = "../a/b_compiled/SystemStructure.ssd"' in scenario_variant(nested, "../a/b",
                                                                               COMPILED)


def test_a_scenario_on_another_system_is_refused(tmp_path):
    with pytest.raises(ValueError, match="case.toml: its system is 'quadrotor/SystemStructure.ssd'"
                                         r".*expected 'formation/SystemStructure.ssd'"):
        scenario_variant(TOML, "formation", COMPILED, "case.toml")
    with pytest.raises(ValueError, match="system folder '.' has no name"):
        scenario_variant(TOML.replace("quadrotor/", "./"), ".", COMPILED)
    src = tmp_path / "case_iii.toml"
    src.write_text(TOML)
    [dst] = write_set_scenarios([src], "quadrotor")
    assert dst == tmp_path / "case_iii_compiled.toml" and "quadrotor_compiled/" in dst.read_text()
