"""VEHICLES["hovercraft"]: the planar vehicle without gravity, with drag (values in pvtol.py)."""
from .pvtol import hovercraft_cases as cases  # noqa: F401
