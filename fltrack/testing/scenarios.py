"""Scenarios for tests: one with a block's FMU swapped or other FMUs, the compiled set, the
``fltrack`` command line in a child process, the blocks of a vehicle's loop."""
import shutil
import subprocess
import sys
from pathlib import Path


def swapped_scenario(folder, block, fmu, case="case_iii"):
    """A copy of the paper's scenario `case` in folder whose system has fltrack's FMU of
    `block` replaced by `fmu` -- only that component's source in the system file changes
    (the other sources point at fltrack's fmus/).  Returns the scenario TOML's path."""
    return scenario_with_fmus(folder, {block: fmu}, case, f"{case}_foreign_{block}.toml")


def _source_beside(folder, fmu):
    """The source attribute for fmu in a system file in folder: an FMU from outside fmus/
    is copied beside the system file (component sources are confined to its folder and
    fmus/: fltrack.master.system)."""
    from ..blocks import FMU_DIR
    fmu = Path(fmu)
    if fmu.resolve().is_relative_to(FMU_DIR.resolve()):
        return fmu
    if fmu.resolve() != (folder / fmu.name).resolve():
        shutil.copyfile(fmu, folder / fmu.name)
    return Path(fmu.name)


def scenario_with_fmus(folder, fmus, case="case_iii", name=None):
    """A copy of the paper's scenario `case` in folder whose system takes the FMU of each
    block in `fmus` ({block: path}) instead of fltrack's fmus/<block>.fmu -- only those
    components' sources in the system file change (the others point at fltrack's fmus/).
    Returns the scenario TOML's path (folder/name, default <case>_with_<blocks>.toml)."""
    import re
    import tomllib
    from ..blocks import FMU_DIR, SCENARIO_DIR
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    text = (SCENARIO_DIR / f"{case}.toml").read_text()
    # the case's own system (quadrotor/, or quadrotor_limited/ etc. for a case that uses
    # optional extensions: fltrack.ssp.vehicles.vehicle_systems)
    system = tomllib.loads(text)["system"]
    ssd = (SCENARIO_DIR / system).read_text()
    for block, fmu in fmus.items():
        old = f'source="../../fmus/{block}.fmu"'
        assert ssd.count(old) == 1, old
        ssd = ssd.replace(old, f'source="{_source_beside(folder, fmu)}"')
    ssd = ssd.replace('source="../../fmus/', f'source="{FMU_DIR}/')
    (folder / "SystemStructure.ssd").write_text(ssd)
    text = text.replace(f'"{system}"', f'"{folder / "SystemStructure.ssd"}"')
    # the parameter sets, relative to scenarios/, made absolute
    text = re.sub(r'"([A-Za-z0-9_]+)/', lambda m: f'"{SCENARIO_DIR / m.group(1)}/', text)
    toml = folder / (name or f"{case}_with_{'_'.join(fmus)}.toml")
    toml.write_text(text)
    return toml


def swap_second(toml, block, fmu):
    """Swap a second block into a scenario of swapped_scenario: its source in that
    scenario's system file becomes fmu (the way swapped_scenario swaps the first)."""
    from ..blocks import FMU_DIR
    ssd = Path(toml).parent / "SystemStructure.ssd"
    text = ssd.read_text()
    old = f'source="{FMU_DIR}/{block}.fmu"'
    assert text.count(old) == 1, old
    ssd.write_text(text.replace(old, f'source="{_source_beside(ssd.parent, fmu)}"'))
    return toml


def compiled_scenario(folder, case="case_iii"):
    """The paper's scenario `case` with the compiled plant and controller
    (fmus/compiled/, FMI 2.0 ME + CS with exact directional derivatives) in place of the
    Python FMUs; the exosystem stays fltrack's Python FMU.  Returns the TOML's path."""
    from ..blocks import FMU_DIR
    toml = swapped_scenario(folder, "plant", FMU_DIR / "compiled" / "plant.fmu", case)
    return swap_second(toml, "controller", FMU_DIR / "compiled" / "controller.fmu")


def cli(*args, timeout=900):
    """`python -m fltrack.cli ARGS` in a subprocess (for FMUs that must not be loaded into
    the test process): (returncode, stdout + stderr)."""
    from ..blocks import ROOT
    r = subprocess.run([sys.executable, "-m", "fltrack.cli", *map(str, args)],
                       capture_output=True, text=True, cwd=ROOT, timeout=timeout)
    return r.returncode, r.stdout + r.stderr


def assert_fmu_set(sim, fmu_set):
    """Fail unless every component of a loaded CoSimulation ``sim`` that is one of fltrack's
    blocks runs the FMU of ``fmu_set`` (fltrack/ssp/sets.py): the compiled FMU
    (modelIdentifier ``<model name>_compiled``) for a block the registry marks compiled in the
    compiled set, the Python FMU otherwise -- so that a test of the compiled set cannot pass
    on the Python FMUs by accident."""
    from ..blocks import by_model_name
    from ..ssp.sets import COMPILED
    seen = 0
    for name, info in sim.infos.items():
        block = by_model_name(info.model_name)
        if block is None:
            continue
        want = block.model_name + ("_compiled" if fmu_set == COMPILED and block.compiled else "")
        assert info.model_identifier == want, (
            f"component '{name}' runs {info.model_identifier}, not {want} ({fmu_set} set)")
        seen += 1
    assert seen, f"no component of fltrack's blocks in the system ({fmu_set} set)"


def loop_blocks(vehicle="quadrotor"):
    """The registry's Blocks of one vehicle's loop (plant, exosystem, controller; the
    vehicle table, fltrack/ssp/vehicles.py): the blocks a test of that loop is about, not
    every block of fltrack.blocks.BLOCKS."""
    from ..blocks import block
    from ..ssp.vehicles import vehicle as entry
    return [block(n) for n in entry(vehicle).blocks.values()]
