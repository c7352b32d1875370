"""The C plant's tests share c_plant_testlib.py (pytest runs with --import-mode=importlib,
which puts no test folder on sys.path: this one is put there for it)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
