"""Packaging: the block folders (plant/quadrotor/, exosystem/, controller/pvtol/, ...) are
installed as ``fltrack.<block>`` (fltrack.plant, fltrack.pvtol_controller, ...), the list taken
from the block registry (fltrack/blocks.py, loaded by
path: nothing else of fltrack is imported).  Everything else is in pyproject.toml."""
import importlib.util
from pathlib import Path

from setuptools import find_packages, setup

_spec = importlib.util.spec_from_file_location(
    "_fltrack_blocks", Path(__file__).parent / "fltrack" / "blocks.py")
_blocks = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_blocks)

packages = find_packages(include=["fltrack", "fltrack.*"], exclude=["fltrack.tests"])
package_dir = {"fltrack": "fltrack"}
for b in _blocks.BLOCKS:
    packages.append(f"fltrack.{b.name}")
    package_dir[f"fltrack.{b.name}"] = b.path
# the shipped data (blocks.DATA: scenarios, the C sources, the docs) in the installed tree's
# folder blocks.DATA names, where blocks.data_dir finds them.  Every folder holding such files
# is a data package of its own (fltrack.scenarios, fltrack.scenarios.quadrotor,
# fltrack.toolchains.c, fltrack.docs.figures, ...; no __init__.py), listed here with its files:
# a data folder left to be found as package data of its parent makes setuptools warn, at
# every build, that the importable 'package' it sees is absent from `packages`
PACKAGE_DATA = {
    "scenarios": ["*.toml", "*/*.ssd", "*/*.ssv", "sweeps/*.toml"],
    "c_host": ["*.c"],
    "c_plant": ["modelDescription.xml", "src/*.c"],
    "c_layer": ["*.c", "*.h"],          # the FMI 2/3 layers and core glue of fltrack.build.compiled
    "docs": ["*.md", "figures/*.png"],  # the documentation: fltrack/docs/ when installed
}
assert set(PACKAGE_DATA) == set(_blocks.DATA), "blocks.DATA and setup.py's PACKAGE_DATA differ"
HERE = Path(__file__).resolve().parent
package_data = {}
for name, patterns in PACKAGE_DATA.items():
    checkout, installed = _blocks.DATA[name]
    for pattern in patterns:
        for f in sorted((HERE / checkout).glob(pattern)):
            sub = f.parent.relative_to(HERE / checkout).parts
            pkg = ".".join(("fltrack", *Path(installed).parts, *sub))
            if pkg not in package_data:
                package_data[pkg] = []
                if pkg not in packages:
                    packages.append(pkg)
                if not checkout.startswith("fltrack/"):   # fltrack/... maps by its parent
                    package_dir[pkg] = Path(checkout, *sub).as_posix()
            package_data[pkg].append(f.name)

setup(packages=packages, package_dir=package_dir, package_data=package_data)
