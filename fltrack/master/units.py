"""Compare and convert FMI units by their definitions, not by their names.

FMI 2.0 / 3.0 rule (``<UnitDefinitions><Unit><BaseUnit>``): a unit is defined by the integer
exponents of the SI base units kg, m, s, A, K, mol, cd plus ``rad``, and by ``factor`` and
``offset`` with

    value_in_base_units = factor * value_in_unit + offset

The name of a unit is free text (``N.m``, ``N*m``, ``Nm`` may all be the same unit).  For a
connection v1 -> v2 the spec requires identical exponents when both sides have a BaseUnit, and
allows the conversion ``factor1*v1 + offset1 = factor2*v2 + offset2`` (offsets are ignored for a
``relativeQuantity``).  If a side has no BaseUnit, the spec says ``v2 = v1``.

On ``rad``: FMI lists ``rad`` as a base unit.  For *connections* the exponents must be identical,
so ``rad/s`` and ``1/s`` (or ``Hz``) are different here and raise :class:`UnitError`; the spec's
"treat rad as 1" applies only to dimensional analysis of equations, which this module does not do.

Extension to the spec: a unit name with no BaseUnit (or no ``<Unit>`` entry at all, as written by
tools that emit no UnitDefinitions) is parsed as an SI name by :func:`parse_si` (strict; it
returns None rather than guess).  ``Hz`` is parsed as SI ``s-1``; note that the spec's example
table shows a tool that defines ``Hz`` as ``rad/s`` with factor 2*pi, and an FMU's own BaseUnit
always takes precedence over parsing.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")   # FMI order of the BaseUnit exponents
DIMENSIONLESS = (0,) * 8


class UnitError(ValueError):
    """Connected variables have units of different dimensions (BaseUnit exponents)."""


@dataclass(frozen=True)
class UnitDef:
    """A unit: ``value_in_base_units = factor * value + offset``.

    ``exponents`` are those of (kg, m, s, A, K, mol, cd, rad).  ``defined`` is False when the
    unit is only a name (no BaseUnit and not a recognised SI name); then exponents, factor and
    offset mean nothing.  ``==`` compares every field including the name; use
    :meth:`equivalent` for definition-based equality.
    """
    name: str
    exponents: tuple = DIMENSIONLESS
    factor: float = 1.0
    offset: float = 0.0
    defined: bool = True

    def equivalent(self, other: UnitDef, rel_tol: float = 1e-12) -> bool:
        """True if both are defined with the same exponents, factor and offset (names ignored)."""
        return (self.defined and other.defined and self.exponents == other.exponents
                and math.isclose(self.factor, other.factor, rel_tol=rel_tol)
                and math.isclose(self.offset, other.offset, rel_tol=rel_tol, abs_tol=1e-12))


def _exps(**kw) -> tuple:
    return tuple(kw.get(b, 0) for b in BASE)


def dimensions(exponents: tuple) -> str:
    """Readable dimensions, e.g. ``kg m s-2``; ``1`` when dimensionless."""
    parts = [b if e == 1 else f"{b}{e}" for b, e in zip(BASE, exponents) if e]
    return " ".join(parts) or "1"


def describe(u: UnitDef | None) -> str:
    """Unit for messages: ``m/s2 [m s-2]``, ``km [m; factor 1000]``, ``foo [undefined]``."""
    if u is None:
        return "(no unit)"
    if not u.defined:
        return f"{u.name} [undefined]"
    extra = []
    if u.factor != 1.0:
        extra.append(f"factor {u.factor:.12g}")
    if u.offset != 0.0:
        extra.append(f"offset {u.offset:.12g}")
    dims = dimensions(u.exponents)
    return f"{u.name} [{dims}{'; ' + ', '.join(extra) if extra else ''}]"


# ---------------------------------------------------------------- FMU definitions (fmpy)

def unit_definitions(md) -> dict[str, UnitDef]:
    """``{name: UnitDef}`` from an fmpy ModelDescription (FMI 1.0, 2.0 or 3.0).

    A ``<Unit>`` with a ``<BaseUnit>`` gives a defined UnitDef; one without (and every FMI 1.0
    unit, which fmpy reads without BaseUnit) gives ``defined=False`` ("known name, no definition").
    """
    result = {}
    for unit in getattr(md, "unitDefinitions", None) or []:
        bu = getattr(unit, "baseUnit", None)
        if bu is None:
            result[unit.name] = UnitDef(unit.name, DIMENSIONLESS, defined=False)
        else:
            result[unit.name] = UnitDef(
                unit.name, tuple(int(getattr(bu, b, 0) or 0) for b in BASE),
                float(getattr(bu, "factor", 1.0)), float(getattr(bu, "offset", 0.0)))
    return result


def variable_unit(md_units: dict[str, UnitDef], var) -> UnitDef | None:
    """The unit of an fmpy ModelVariable, or None if it declares none.

    The name is ``var.unit``, else ``var.declaredType.unit`` (the variable's attribute overrides
    its type's).  It is resolved through ``md_units`` (see :func:`unit_definitions`); a name with
    no BaseUnit there falls back to :func:`parse_si`, and failing that is ``defined=False``.
    """
    name = getattr(var, "unit", None)
    if name is None and getattr(var, "declaredType", None) is not None:
        name = getattr(var.declaredType, "unit", None)
    if name is None:
        return None
    known = md_units.get(name)
    if known is not None and known.defined:
        return known
    return parse_si(name) or UnitDef(name, DIMENSIONLESS, defined=False)


# ---------------------------------------------------------------- strict SI name parser

_SYMBOLS = {  # symbol -> (exponents, factor); prefixes allowed on these
    "g": (_exps(kg=1), 1e-3), "m": (_exps(m=1), 1.0), "s": (_exps(s=1), 1.0),
    "A": (_exps(A=1), 1.0), "K": (_exps(K=1), 1.0), "mol": (_exps(mol=1), 1.0),
    "cd": (_exps(cd=1), 1.0), "rad": (_exps(rad=1), 1.0), "N": (_exps(kg=1, m=1, s=-2), 1.0),
    "J": (_exps(kg=1, m=2, s=-2), 1.0), "W": (_exps(kg=1, m=2, s=-3), 1.0),
    "Pa": (_exps(kg=1, m=-1, s=-2), 1.0), "Hz": (_exps(s=-1), 1.0),
    "V": (_exps(kg=1, m=2, s=-3, A=-1), 1.0),
}
_UNPREFIXED = {"kg": (_exps(kg=1), 1.0), "deg": (_exps(rad=1), math.pi / 180)}
_PREFIXES = {"G": 1e9, "M": 1e6, "k": 1e3, "c": 1e-2, "m": 1e-3, "u": 1e-6, "n": 1e-9}
_OFFSET_UNITS = {"degC": UnitDef("degC", _exps(K=1), 1.0, 273.15)}  # only valid standing alone
_FACTOR = re.compile(r"([A-Za-z]+)(?:\^?([+-]?\d+))?")


def _symbol(sym: str):
    if sym in _UNPREFIXED or sym in _SYMBOLS:
        return (_UNPREFIXED.get(sym) or _SYMBOLS[sym])
    if len(sym) > 1 and sym[0] in _PREFIXES and sym[1:] in _SYMBOLS:
        exps, factor = _SYMBOLS[sym[1:]]
        return exps, factor * _PREFIXES[sym[0]]
    return None


def _product(text: str):
    """``kg.m2``, ``N*m``, ``s^-2`` -> (exponents, factor), or None."""
    exps, factor = [0] * 8, 1.0
    for part in re.split(r"[.*]", text):
        match = _FACTOR.fullmatch(part)
        found = match and _symbol(match.group(1))
        if not found:
            return None
        power = int(match.group(2) or 1)
        exps = [a + power * b for a, b in zip(exps, found[0])]
        factor *= found[1] ** power
    return exps, factor


def contract_unit(unit: str) -> UnitDef | None:
    """The UnitDef of a unit of fltrack's contracts (fltrack.contract.UNITS: exponents of the
    SI base units, factor 1); None for '' (no unit)."""
    from ..contract import UNITS
    return UnitDef(unit, tuple(UNITS[unit].get(b, 0) for b in BASE)) if unit else None


def parse_si(name: str) -> UnitDef | None:
    """Parse a common SI unit name; None for anything not understood (never guesses).

    Grammar: ``numerator[/denominator]``; numerator is ``1`` or a product of factors joined by
    ``.`` or ``*``; denominator is one factor or a parenthesised product (``kg/(m.s2)``, as in
    Modelica; ``m/s.kg`` and ``m/s/s`` are ambiguous and rejected).  A factor is a symbol
    (kg g m s A K mol cd rad N J W Pa Hz V deg, with prefixes G M k c m u n on the SI ones)
    and an optional integer exponent written ``2``, ``^2``, ``-1`` or ``^-2``.  ``1`` is
    dimensionless, ``deg`` is rad with factor pi/180, ``degC`` (alone only) is K + 273.15.
    """
    if not isinstance(name, str):
        return None
    if name in _OFFSET_UNITS:
        return _OFFSET_UNITS[name]
    if name == "1":
        return UnitDef("1")
    num, slash, den = name.partition("/")
    if slash:
        if den.startswith("(") and den.endswith(")"):
            den = den[1:-1]
        elif re.search(r"[.*]", den):
            return None
        if not den or "/" in den:
            return None
    if re.search(r"[()]", num + den):
        return None
    top = ([0] * 8, 1.0) if num == "1" and slash else _product(num)
    bottom = _product(den) if slash else ([0] * 8, 1.0)
    if top is None or bottom is None:
        return None
    exps = tuple(a - b for a, b in zip(top[0], bottom[0]))
    return UnitDef(name, exps, top[1] / bottom[1], 0.0)


# ---------------------------------------------------------------- conversion

@dataclass(frozen=True)
class Conversion:
    """``dst_value = factor * src_value + offset``."""
    factor: float = 1.0
    offset: float = 0.0

    def apply(self, x):
        """Convert a source value (float, or anything supporting ``*`` and ``+``)."""
        return x if self.identity else self.factor * x + self.offset

    @property
    def identity(self) -> bool:
        return math.isclose(self.factor, 1.0, rel_tol=1e-12) and abs(self.offset) <= 1e-12


def conversion(src: UnitDef | None, dst: UnitDef | None, *,
               relative: bool = False) -> tuple[Conversion, str | None]:
    """Conversion of a value in ``src`` to ``dst`` and a warning text (or None).

    Both defined: exponents must be identical (``rad`` included, see module docstring), else
    :class:`UnitError`; then ``dst = (src.factor*x + src.offset - dst.offset) / dst.factor``
    (offsets dropped if ``relative``, FMI ``relativeQuantity``).  Otherwise the FMI rule
    ``v2 = v1`` applies: identity, with a warning naming the side that declares no unit or an
    unknown one; no warning if neither side has a unit or both have the same unknown name.
    """
    if src is not None and dst is not None and src.defined and dst.defined:
        if src.exponents != dst.exponents:
            raise UnitError(f"incompatible units: {describe(src)} vs {describe(dst)}")
        offset = 0.0 if relative else (src.offset - dst.offset) / dst.factor
        return Conversion(src.factor / dst.factor, offset), None
    if src is None and dst is None:
        return Conversion(), None
    if src is not None and dst is not None and src.name == dst.name:
        return Conversion(), None
    problems = []
    for side, u in (("source", src), ("destination", dst)):
        if u is None:
            problems.append(f"{side} declares no unit")
        elif not u.defined:
            problems.append(f"{side} unit {u.name!r} is unknown (no BaseUnit, not an SI name)")
    return Conversion(), (f"{'; '.join(problems)}: cannot check {describe(src)} -> "
                          f"{describe(dst)}, value passed unchanged")
