"""Packaging: the block folders (plant/, exosystem/, controller/, ...) are installed as
``fltrack.<block>``, the list taken from the block registry (fltrack/blocks.py, loaded by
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
for name in _blocks.NAMES:
    packages.append(f"fltrack.{name}")
    package_dir[f"fltrack.{name}"] = name
# the shipped data (blocks.DATA: scenarios, the C host's and the C plant's sources) as
# fltrack/<name>/ of the installed tree, where blocks.data_dir finds them; data folders
# (no __init__.py): setuptools installs each as package data of its own entry
PACKAGE_DATA = {
    "scenarios": ["*.toml", "*/*.ssd", "*/*.ssv", "sweeps/*.toml"],
    "c_host": ["*.c"],
    "c_plant": ["modelDescription.xml", "src/*.c"],
}
assert set(PACKAGE_DATA) == set(_blocks.DATA), "blocks.DATA and setup.py's PACKAGE_DATA differ"
package_data = {}
for name, patterns in PACKAGE_DATA.items():
    packages.append(f"fltrack.{name}")
    package_dir[f"fltrack.{name}"] = name
    package_data[f"fltrack.{name}"] = patterns

setup(packages=packages, package_dir=package_dir, package_data=package_data)
