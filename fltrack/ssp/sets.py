"""FMU sets: which FMU files a generated system file's components point at.

A scenario selects its FMUs through its system file alone.  Every generated system exists
once per set, written by the same generator (quadrotor.py, formation.py):

* ``python``:   fltrack's Python FMUs, ``fmus/<block>.fmu`` (folder ``quadrotor/``);
* ``compiled``: the compiled, Python-free FMU ``fmus/compiled/<block>.fmu`` of every block
  the registry marks ``compiled`` (fltrack/blocks.py), the Python FMU for the others
  (folder ``quadrotor_compiled/``, next to ``quadrotor/``).

A scenario ``case_iii.toml`` on a generated system has a generated twin
``case_iii_compiled.toml``: the same file with its ``system`` pointing at the set's folder
(:func:`write_set_scenarios`); parameter sets (.ssv) are shared, they do not depend on the
FMU files.  So "the compiled set" is a property of the system file's generation, and a new
compiled block joins every ``*_compiled`` scenario by its registry flag and a regeneration
(``fltrack systems``, ``fltrack formation``), never by editing a scenario.
"""
import posixpath
import re
import tomllib
from pathlib import Path

from .. import blocks

PYTHON = "python"
COMPILED = "compiled"
#: the FMU sets, the first is the default (the folders and scenarios without a suffix)
FMU_SETS = (PYTHON, COMPILED)


def _check(fmu_set):
    if fmu_set not in FMU_SETS:
        raise ValueError(f"unknown FMU set {fmu_set!r}; the sets are {', '.join(FMU_SETS)}")
    return fmu_set


def fmu_source(fmu_dir, block, fmu_set=PYTHON):
    """The component source of `block` ('plant') in a set: '<fmu_dir>/compiled/plant.fmu'
    for a compiled block in the compiled set, '<fmu_dir>/plant.fmu' otherwise."""
    b = blocks.block(block)
    if _check(fmu_set) == COMPILED and b.compiled:
        return f"{fmu_dir}/{COMPILED}/{b.fmu_file}"
    return f"{fmu_dir}/{b.fmu_file}"


def in_set(name, fmu_set):
    """A system folder's or a scenario's name in a set: 'quadrotor' -> 'quadrotor_compiled'
    (the python set's names have no suffix)."""
    return name if _check(fmu_set) == PYTHON else f"{name}_{fmu_set}"


def set_folder(folder, fmu_set):
    """The folder of a system's variant in a set: quadrotor/ -> quadrotor_compiled/ beside it."""
    folder = Path(folder)
    return folder.with_name(in_set(folder.name, fmu_set))


def scenario_in_set(ref, fmu_set):
    """A scenario reference (a name under scenarios/ or a .toml path) in a set:
    'case_iii' -> 'case_iii_compiled', '/x/line_nominal.toml' -> '/x/line_nominal_compiled.toml'."""
    ref = str(ref)
    if ref.endswith(".toml"):
        p = Path(ref)
        return str(p.with_name(in_set(p.stem, fmu_set) + ".toml"))
    return in_set(ref, fmu_set)


_SYSTEM_LINE = re.compile(r'^system\s*=\s*"([^"]*)"\s*$', re.M)
_DESCRIPTION_LINE = re.compile(r'^description\s*=\s*"([^"]*)"\s*$', re.M)


def set_description(fmu_set, used=None):
    """What a set's scenarios add to their description: the compiled blocks among `used`
    (the system's block names; None: every block of the registry), and those of `used`
    that stay their Python FMUs (a block without a compiled FMU)."""
    names = [b.name for b in blocks.BLOCKS if used is None or b.name in set(used)]
    compiled = [n for n in names if blocks.block(n).compiled]
    python = [n for n in names if not blocks.block(n).compiled] if used is not None else []
    return (f"compiled FMU set: {', '.join(compiled)} from fmus/compiled/"
            + (f", {', '.join(python)} as Python FMUs" if python else ""))


def scenario_variant(text, system_folder, fmu_set, origin="scenario", used=None):
    """The text of a scenario TOML (on `system_folder`/SystemStructure.ssd) in another set:
    its system line points at the set's folder, its description says which set (of the
    system's blocks `used`: set_description).  Everything else (parameter sets, experiment,
    record, coupling) is kept as written."""
    system = tomllib.loads(text).get("system")
    want = f"{system_folder}/SystemStructure.ssd"
    matches = _SYSTEM_LINE.findall(text)
    if system != want or matches != [want]:
        raise ValueError(f"{origin}: its system is {system!r} (one line system = \"...\"), "
                         f"expected {want!r}")
    head, name = posixpath.split(posixpath.normpath(system_folder))
    if name in ("", ".", ".."):
        raise ValueError(f"{origin}: system folder {system_folder!r} has no name to give its "
                         f"{fmu_set} variant (write the scenarios outside the system's folder)")
    new = _SYSTEM_LINE.sub(
        f'system = "{posixpath.join(head, in_set(name, fmu_set))}/SystemStructure.ssd"',
        text, count=1)
    desc = _DESCRIPTION_LINE.search(new)
    if desc:
        new = (new[:desc.start(1)] + f"{desc.group(1)} [{set_description(fmu_set, used)}]"
               + new[desc.end(1):])
    return new


def scenarios_on(scenario_dir, system_folder):
    """The scenario TOMLs of scenario_dir (not set variants) whose system is
    `system_folder`/SystemStructure.ssd, sorted."""
    out = []
    variants = tuple(f"_{s}" for s in FMU_SETS[1:])
    for path in sorted(Path(scenario_dir).glob("*.toml")):
        if path.stem.endswith(variants):
            continue
        system = tomllib.loads(path.read_text()).get("system")
        if system == f"{system_folder}/SystemStructure.ssd":
            out.append(path)
    return out


def set_scenario_files(sources, system_folder, out_dir=None, fmu_sets=FMU_SETS[1:], used=None):
    """{path: bytes} of the variants <stem>_<set>.toml, for every set of fmu_sets, of the
    scenario TOMLs sources ({path: text}, all on `system_folder`/SystemStructure.ssd, e.g.
    'quadrotor', whose blocks are `used`), beside each or in out_dir (the relative paths
    stay valid when out_dir mirrors the TOMLs' folder)."""
    out = {}
    for fmu_set in fmu_sets:
        for src, text in sources.items():
            src = Path(src)
            dst = Path(out_dir if out_dir is not None else src.parent) / f"{in_set(src.stem, fmu_set)}.toml"
            out[dst] = scenario_variant(text, system_folder, _check(fmu_set), src.name,
                                        used).encode()
    return out


def write_set_scenarios(tomls, system_folder, out_dir=None, fmu_sets=FMU_SETS[1:], used=None):
    """Write the variants of set_scenario_files for the scenario TOML files tomls; returns
    the paths."""
    files = set_scenario_files({Path(t): Path(t).read_text() for t in tomls}, system_folder,
                               out_dir, fmu_sets, used)
    for dst, data in files.items():
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(data)
    return list(files)
