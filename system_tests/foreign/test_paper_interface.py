"""The guard (issue 20, item 6): the frozen paper-interface FMUs must keep loading.

paper_interface.py describes, literally and for good, what a plant and a controller built
from the paper alone expose; exporters.py builds "another tool's" FMUs from it.  These tests
hold each of them against the block contract fltrack has *now* (fltrack.blocks registry,
``Interface.core``): every core variable must be in the frozen description and in the FMU,
with the same causality and type, and the same unit (the description's unit string; the FMUs
declare none, which the masters take as "the contract's unit by definition", or the FMU's own
where it declares one).  So a contract change that grows the core -- the way the actuator
limits once went into every system file, and a real foreign plant was refused -- fails here,
naming the variable, instead of passing because the test FMUs followed the contract.

The rule this enforces (docs/byo_block.md): the core never grows without a new contract
version; an extension never breaks a core-only FMU.  Extension variables are never required.
"""
import ast
import sys
from pathlib import Path

import pytest

from foreign_common import exporters, fmu_variables
import paper_interface

from fltrack.blocks import block as fltrack_block
from fltrack.contract import Var

FOREIGN = list(exporters.BUILDERS)
#: the contract version the frozen FMUs were written against
FROZEN_VERSION = 1


def core_mismatches(frozen, core):
    """What makes a frozen block fail a contract core: one line per core variable that is
    absent from `frozen` ({name: (causality, type, unit)}) or differs in causality, type or
    unit ('' unit in `frozen`: declared none, the contract's by definition)."""
    problems = []
    for v in core:
        if v.name not in frozen:
            problems.append(f"core variable {v.name!r} ({v.causality}) is absent")
            continue
        causality, typ, unit = frozen[v.name]
        if causality != v.causality:
            problems.append(f"{v.name!r}: causality {causality!r}, the contract says "
                            f"{v.causality!r}")
        if typ != v.type:
            problems.append(f"{v.name!r}: type {typ!r}, the contract says {v.type!r}")
        if unit and unit != (v.unit or ""):
            problems.append(f"{v.name!r}: unit {unit!r}, the contract says {v.unit!r}")
    return problems


def _rows(rows):
    return {r[0]: (r[1], r[3], r[4]) for r in rows}


@pytest.mark.parametrize("block", list(paper_interface.blocks()))
def test_the_frozen_description_meets_the_contract_core(block):
    """The frozen rows (names, causalities, types, unit strings) against the current core."""
    iface = fltrack_block(block).interface
    problems = core_mismatches(_rows(paper_interface.blocks()[block]), iface.core)
    assert not problems, (f"the core of {iface.model_name} (version {iface.version}) no longer "
                          f"accepts the frozen paper-interface {block}: " + "; ".join(problems))
    assert iface.version == FROZEN_VERSION, (
        f"{iface.model_name} is at core contract version {iface.version}; the frozen FMUs "
        f"implement version {FROZEN_VERSION}: a new version must still accept them")


@pytest.mark.parametrize("fmu_id", FOREIGN)
def test_the_frozen_fmu_meets_the_contract_core(foreign_fmu, fmu_id):
    """The built FMU against the current core: present, same causality and type; its unit
    (it declares none) is the frozen description's, checked above."""
    block = exporters.BLOCK[fmu_id]
    iface = fltrack_block(block).interface
    got = {n: (c, t, u) for n, (c, _, t, u, _) in fmu_variables(foreign_fmu(fmu_id)).items()}
    problems = core_mismatches(got, iface.core)
    assert not problems, (f"{fmu_id}.fmu would no longer load as {iface.model_name}: "
                          + "; ".join(problems))


@pytest.mark.parametrize("fmu_id", FOREIGN)
def test_the_frozen_fmu_is_its_description(foreign_fmu, fmu_id):
    """Each FMU exposes exactly the frozen rows of its block: names, causalities, types and
    start values; variabilities too, except CasADi's parameters, which are 'tunable' (with
    'fixed' CasADi compiles the start value in); no units (neither tool writes any by
    default).  Anything else it has is local or the independent variable."""
    rows = paper_interface.blocks()[exporters.BLOCK[fmu_id]]
    got = fmu_variables(foreign_fmu(fmu_id))
    assert list(got) == [r[0] for r in rows]
    for name, causality, variability, typ, _, start in rows:
        c, var, t, unit, s = got[name]
        assert (c, t, unit) == (causality, typ, ""), name
        if causality == "parameter":
            assert var == ("tunable" if fmu_id == exporters.CASADI_PLANT_ID else variability)
        if start is None:
            assert s is None, name
        else:
            assert float(s) == start, name


def test_the_guard_fails_when_the_core_grows():
    """The check itself can fail: the actuator-limit variables tagged core (what the
    contract did before the tiers) and a new core output are each reported, by name."""
    iface = fltrack_block("plant").interface
    frozen = _rows(paper_interface.PLANT)
    grown = [v for v in iface.variables if v.name in frozen or v.extension == "actuator_limits"]
    as_core = [Var(v.name, v.causality, v.unit, v.description, v.start, v.type)
               for v in grown]
    problems = core_mismatches(frozen, as_core)
    assert problems == [f"core variable {v.name!r} ({v.causality}) is absent"
                        for v in as_core if v.name not in frozen]
    assert "core variable 'limits' (parameter) is absent" in problems
    extra = Var("rotor_speed[1]", "output", "rad/s", "a new core output")
    assert core_mismatches(frozen, [extra]) == ["core variable 'rotor_speed[1]' (output) is absent"]
    bad = Var("thrust", "input", "kN", "thrust in another unit")
    assert core_mismatches(frozen, [bad]) == ["'thrust': unit 'N', the contract says 'kN'"]


FILES = ["paper_interface.py", "paper_plant.py", "paper_controller.py", "exporters.py",
         "slaves/pythonfmu_plant_cs.py", "slaves/pythonfmu_controller_cs.py",
         "slaves/pythonfmu3_controller_cs.py"]


@pytest.mark.parametrize("name", FILES)
def test_the_foreign_side_imports_nothing_from_fltrack(name):
    """What the foreign FMUs are made of imports no fltrack module (and the equations, which
    the pythonfmu FMUs bundle, only the standard library: pythonfmu bundles no numpy)."""
    tree = ast.parse((exporters.HERE / name).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
    assert not [m for m in imported if m.split(".")[0] == "fltrack"], imported
    if name.startswith("paper_"):
        assert all(m.split(".")[0] in sys.stdlib_module_names for m in imported), imported
    elif name.startswith("slaves/"):
        assert {m.split(".")[0] for m in imported} <= {"pythonfmu", "pythonfmu3",
                                                       Path(name).stem + "_lib"}
