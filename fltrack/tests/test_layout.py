"""The layout rules of the tree (CONTRIBUTING.md), checked rather than hoped for:

* the top of fltrack/ is what goes into the FMUs (standard library only), plus the two entry
  points blocks.py and cli.py; everything else is in a subpackage and runs on the host;
* the host-side subpackages import each other without a cycle, no two host modules import
  each other (through any chain, function-level imports included), and no module imports a
  private name of another;
* every block folder (plant/<vehicle>/, controller/<vehicle>/, exosystem/) is in the
  registry, with the block file set (the top level itself: test_tree.py).
"""
import ast
import sys

import pytest

from fltrack import blocks
from fltrack.build.bundle import bundle_sources

PKG = blocks.ROOT / "fltrack"
ENTRY_POINTS = {"__init__.py", "__main__.py", "blocks.py", "cli.py"}


def _imports(path):
    """(module, names, level) of every import in a file, function-level ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], 0) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            out.append((node.module or "", [a.name for a in node.names], node.level))
    return out


def _resolve(path, module, level):
    """Dotted name an import refers to, from the file at path inside fltrack/."""
    if level == 0:
        return module
    parts = list(path.relative_to(blocks.ROOT).with_suffix("").parts)
    base = parts[:-level]
    return ".".join(base + ([module] if module else []))


def test_top_level_modules_are_the_bundled_ones():
    top = {p.name for p in PKG.glob("*.py")} - ENTRY_POINTS
    bundled = set()
    for b in blocks.NAMES:
        for adapter in ("fmi2", "fmi3"):
            bundled |= {n for n in bundle_sources(b, adapter) if "/" not in n}
    assert top == bundled - {"__init__.py"}, (
        "the top of fltrack/ holds what goes into the FMUs; host-side modules belong in a "
        f"subpackage (not bundled: {sorted(top - bundled)})")
    stdlib = set(sys.stdlib_module_names)
    for name in sorted(top | {"blocks.py"}):
        for module, _, level in _imports(PKG / name):
            if level == 0:
                assert module.split(".")[0] in stdlib, f"fltrack/{name} imports {module}"


def _host_modules():
    return [p for p in PKG.rglob("*.py")
            if p.parent != PKG and "tests" not in p.relative_to(PKG).parts]


def test_subpackages_import_each_other_without_a_cycle():
    subs = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    graph = {s: set() for s in subs}
    for path in _host_modules():
        mine = path.relative_to(PKG).parts[0]
        for module, names, level in _imports(path):
            target = _resolve(path, module, level).split(".")
            if target[0] == "fltrack" and len(target) > 1 and target[1] in subs \
                    and target[1] != mine:
                graph[mine].add(target[1])
    # Kahn: an acyclic graph empties
    left = dict(graph)
    while left:
        free = [s for s, deps in left.items() if not deps & set(left)]
        assert free, f"import cycle among fltrack subpackages: {sorted(left)} ({left})"
        for s in free:
            del left[s]


def _module_graph():
    """{module: {module it imports}} of fltrack's host modules and of the block folders'
    modules (as installed: plant/pvtol/core.py is fltrack.pvtol_plant.core), tests left out,
    function-level imports included; ``from X import y`` is an edge to X.y where that is a
    module, to X otherwise; an import of something outside fltrack is no edge."""
    skip = set(blocks.NAMES) | set(blocks.DATA)
    mods = {}       # dotted name -> (path, its package's dotted name)
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG).parts
        if rel[0] in skip or "tests" in rel:
            continue
        parts = list(path.relative_to(blocks.ROOT).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = (path, ".".join(parts[:-1]))
    for b in blocks.BLOCKS:
        for path in (blocks.ROOT / b.path).rglob("*.py"):
            rel = list(path.relative_to(blocks.ROOT / b.path).with_suffix("").parts)
            if "tests" in rel:
                continue
            package = ".".join([b.package, *rel[:-1]])
            mods[package if rel[-1] == "__init__" else f"{package}.{rel[-1]}"] = (path, package)
    assert "fltrack.pvtol_plant.core" in mods, "the block folders are walked"
    graph = {}
    for name, (path, package) in mods.items():
        graph[name] = set()
        for module, names, level in _imports(path):
            if level == 0:
                base = module
            else:
                up = package.split(".")[:len(package.split(".")) - (level - 1)]
                base = ".".join(up + ([module] if module else []))
            for target in ([f"{base}.{n}" for n in names] or [base]):
                while target and target not in mods:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def test_no_import_cycle_between_fltrack_modules():
    """Module by module, the block folders' modules included, not only between subpackages:
    a cycle through a function-level
    import (the vehicle table <-> the vehicle modules, the ecos command line <-> its API, as
    measured before the shared bases existed) is a cycle too."""
    graph = _module_graph()
    assert "fltrack.ssp.vehicle_base" in graph and graph["fltrack.ssp.vehicles"], "graph"
    left = {m: set(deps) for m, deps in graph.items()}
    while left:                     # Kahn: an acyclic graph empties
        free = [m for m, deps in left.items() if not deps & set(left)]
        if not free:
            # one cycle to name: walk from any module left until a module repeats
            path = [next(iter(left))]
            while path[-1] not in path[:-1]:
                path.append(sorted(left[path[-1]] & set(left))[0])
            cycle = path[path.index(path[-1]):]
            raise AssertionError("import cycle between fltrack modules: " + " -> ".join(cycle))
        for m in free:
            del left[m]


def test_variant_resolution_is_decided_in_one_module():
    """Which FMU a component loads (its ME variant, fltrack's own, its contract twin, the FMU
    set's scenario) is fltrack.master.variants': the study modules that used to define these
    only re-export them (the same objects), and no host module outside variants.py defines
    a function of the same name."""
    import importlib
    from fltrack.master import variants
    names = {"me_variant", "me_twin", "missing_me", "is_fltrack_model", "contract_twin",
             "core_system", "missing_core", "set_twin"}
    for mod in ("fltrack.studies.verify", "fltrack.studies.convergence"):
        m = importlib.import_module(mod)
        for n in names & set(vars(m)):
            assert getattr(m, n) is getattr(variants, n), f"{mod}.{n} is not variants.{n}"
    for path in _host_modules():
        if path.name == "variants.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef):
                assert node.name not in names, (
                    f"{path.relative_to(blocks.ROOT)} defines {node.name}: variant resolution "
                    "belongs in fltrack/master/variants.py")


#: the most lines a module of fltrack/ or system_tests/ may have (CONTRIBUTING.md: split by job)
MAX_LINES = 600


def test_no_module_is_over_600_lines():
    """fltrack's host and bundled modules, the block folders (plant/, controller/,
    exosystem/: cores, adapters, their tests), the tests and the system tests stay under
    MAX_LINES."""
    skip = set(blocks.NAMES) | set(blocks.DATA)
    paths = [p for p in PKG.rglob("*.py") if p.relative_to(PKG).parts[0] not in skip]
    for top in ("system_tests", "plant", "controller", "exosystem"):
        paths += list((blocks.ROOT / top).rglob("*.py"))
    assert len(paths) > 150, "the walk found the modules"
    long = {str(p.relative_to(blocks.ROOT)): n for p in paths
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines (split them by job): {long}"


def test_no_module_imports_a_private_name_of_another():
    for path in [p for p in PKG.rglob("*.py") if "tests" not in p.relative_to(PKG).parts]:
        for module, names, level in _imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert not private, f"{path.relative_to(blocks.ROOT)} imports {private} from {module}"


def _block_folders():
    """Every folder that looks like a block (an interface.py) at the top of the project or
    one level under it (plant/quadrotor/), as a path relative to the project."""
    found = [*blocks.ROOT.glob("*/interface.py"), *blocks.ROOT.glob("*/*/interface.py")]
    return sorted(p.parent.relative_to(blocks.ROOT).as_posix() for p in found
                  if p.parent.relative_to(blocks.ROOT).parts[0] != "fltrack")


def test_the_registry_names_a_folder_per_block_under_its_kind():
    """plant/<vehicle>, controller/<vehicle>, exosystem: the path says the kind of block."""
    assert sorted(blocks.PATHS) == _block_folders()
    for b in blocks.BLOCKS:
        kind = b.path.split("/")[0]
        assert kind in blocks.KINDS, f"{b.path}: not under one of {blocks.KINDS}"
        assert b.folder == (blocks.ROOT / b.path).resolve(), f"{b.package} is not {b.path}/"
        assert blocks.block(b.path) is b and blocks.block(b.name) is b


@pytest.mark.parametrize("folder", _block_folders())
def test_every_block_folder_is_registered_with_the_block_file_set(folder):
    assert folder in blocks.PATHS, f"{folder}/ looks like a block: add it to fltrack/blocks.py"
    b = blocks.block(folder)
    for f in ("__init__.py", "core.py", "interface.py", "fmi2.py", "fmi3.py", "experiment.py"):
        assert (b.folder / f).is_file(), f"{folder}/{f} missing"
    probe = b.probe
    assert set(probe) == {"output", "parameter", "state_start", "me_tol"}, f"{folder}: PROBE"
    iface = b.interface
    assert iface.var(probe["output"]).causality == "output"
    assert iface.var(probe["parameter"][0]).causality == "parameter"
    assert probe["parameter"][1] != probe["parameter"][2]
    assert all(n in iface.index for n in probe["state_start"]), f"{folder}: PROBE state_start"
    assert b.interface.model_name == b.model_name
    assert b.core_class.interface is b.interface
    assert b.core_class.n_states == b.interface.n_states
    for fmi in ("fmi2", "fmi3"):
        assert b.adapter_class(fmi).core_class is b.core_class
