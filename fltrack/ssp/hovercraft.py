"""VEHICLES["hovercraft"]: the planar vehicle without gravity, with drag (values and its table
entry in pvtol.py)."""
from .pvtol import hovercraft_cases as cases  # noqa: F401
