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
# the shipped data (blocks.DATA: scenarios, the C host's and the C plant's sources) in the
# installed tree's folder blocks.DATA names, where blocks.data_dir finds them.  The data folders
# outside fltrack/ (no __init__.py) are installed as package data of an entry of their own
# (fltrack.scenarios, fltrack.c_plant); the C host's source fltrack/toolchains/c/ is package data
# of fltrack.toolchains
PACKAGE_DATA = {
    "scenarios": ["*.toml", "*/*.ssd", "*/*.ssv", "sweeps/*.toml"],
    "c_host": ["*.c"],
    "c_plant": ["modelDescription.xml", "src/*.c"],
}
assert set(PACKAGE_DATA) == set(_blocks.DATA), "blocks.DATA and setup.py's PACKAGE_DATA differ"
package_data = {}
for name, patterns in PACKAGE_DATA.items():
    checkout, installed = _blocks.DATA[name]
    if checkout.startswith("fltrack/"):      # inside a package of fltrack: its package data
        owner = "fltrack." + ".".join(Path(checkout).parent.relative_to("fltrack").parts)
        package_data.setdefault(owner, []).extend(f"{Path(checkout).name}/{p}" for p in patterns)
        continue
    packages.append(f"fltrack.{installed}")
    package_dir[f"fltrack.{installed}"] = checkout
    package_data[f"fltrack.{installed}"] = patterns

setup(packages=packages, package_dir=package_dir, package_data=package_data)
