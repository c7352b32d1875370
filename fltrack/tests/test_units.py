"""Units by definition (fltrack.master.units): the SI-name parser, definition-based
equality, factor and offset conversion, incompatible dimensions, and the unit definitions
of real FMI 2 and FMI 3 FMUs as fmpy reads them."""
import math

import pytest
from fmpy import read_model_description
from fmpy.model_description import BaseUnit, ModelDescription, ModelVariable, SimpleType, Unit

from fltrack.master.units import (Conversion, UnitDef, UnitError, conversion, describe,
                                  parse_si, unit_definitions, variable_unit)
NEWTON = (1, 1, -2, 0, 0, 0, 0, 0)
ACCEL = (0, 1, -2, 0, 0, 0, 0, 0)
ACCEL_DEF = UnitDef("meterPerSecondSquared", ACCEL)   # a name only its definition explains


# ---------------------------------------------------------------- parse_si

@pytest.mark.parametrize("name, exps, factor", [
    ("kg.m2", (1, 2, 0, 0, 0, 0, 0, 0), 1.0),
    ("N.m", (1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    ("N*m", (1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    ("J", (1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    ("W", (1, 2, -3, 0, 0, 0, 0, 0), 1.0),
    ("Pa", (1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    ("V", (1, 2, -3, -1, 0, 0, 0, 0), 1.0),
    ("m2", (0, 2, 0, 0, 0, 0, 0, 0), 1.0),
    ("m^2", (0, 2, 0, 0, 0, 0, 0, 0), 1.0),
    ("s-1", (0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    ("s^-2", (0, 0, -2, 0, 0, 0, 0, 0), 1.0),
    ("1/s", (0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    ("Hz", (0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    ("1/s5", (0, 0, -5, 0, 0, 0, 0, 0), 1.0),
    ("N.m.s/rad", (1, 2, -1, 0, 0, 0, 0, -1), 1.0),
    ("rad/s2", (0, 0, -2, 0, 0, 0, 0, 1), 1.0),
    ("kg/(m.s2)", (1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    ("A", (0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    ("mol/K", (0, 0, 0, 0, -1, 1, 0, 0), 1.0),
    ("cd", (0, 0, 0, 0, 0, 0, 1, 0), 1.0),
    ("1", (0,) * 8, 1.0),
    ("g", (1, 0, 0, 0, 0, 0, 0, 0), 1e-3),
    ("km", (0, 1, 0, 0, 0, 0, 0, 0), 1e3),
    ("mm", (0, 1, 0, 0, 0, 0, 0, 0), 1e-3),
    ("ms", (0, 0, 1, 0, 0, 0, 0, 0), 1e-3),       # millisecond, not metre-second
    ("km2", (0, 2, 0, 0, 0, 0, 0, 0), 1e6),       # the prefix binds before the exponent
    ("kN.m", (1, 2, -2, 0, 0, 0, 0, 0), 1e3),
    ("deg", (0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180),
    ("deg/s", (0, 0, -1, 0, 0, 0, 0, 1), math.pi / 180),
])
def test_parse_si(name, exps, factor):
    u = parse_si(name)
    assert u is not None and u.defined and u.name == name
    assert u.exponents == exps
    assert math.isclose(u.factor, factor, rel_tol=1e-12) and u.offset == 0.0


def test_parse_si_degC_has_offset():
    u = parse_si("degC")
    assert u.exponents == (0, 0, 0, 0, 1, 0, 0, 0) and u.factor == 1.0 and u.offset == 273.15


@pytest.mark.parametrize("name", [
    "", "foo", "meterPerSecondSquared", "Nm", "N m", " m", "m/s/s", "m/s.kg", "m^", "m^^2",
    "m2.5", "m.", ".m", "/s", "m/", "1.m", "(m)", "m/(s", "degC/s", "degC2", "kkg", "kdeg",
    "bar", "min", "%", None,
])
def test_parse_si_rejects(name):
    assert parse_si(name) is None


def test_definition_based_equality():
    a, b = parse_si("m/s^2"), parse_si("m/s2")
    assert a != b                                   # different names ...
    assert a.equivalent(b) and b.equivalent(ACCEL_DEF) and ACCEL_DEF.equivalent(a)
    for src, dst in [(a, b), (b, ACCEL_DEF), (ACCEL_DEF, a)]:
        conv, warning = conversion(src, dst)
        assert conv.identity and warning is None and conv.apply(9.81) == 9.81
    assert not a.equivalent(parse_si("N"))
    assert not parse_si("km").equivalent(parse_si("m"))
    assert not UnitDef("x", defined=False).equivalent(UnitDef("x", defined=False))


# ---------------------------------------------------------------- conversion

def test_factor_conversions():
    conv, warning = conversion(parse_si("km"), parse_si("m"))
    assert warning is None and not conv.identity
    assert conv.apply(2.5) == pytest.approx(2500.0)
    conv, _ = conversion(parse_si("m"), parse_si("km"))
    assert conv.apply(2500.0) == pytest.approx(2.5)
    conv, _ = conversion(parse_si("deg"), UnitDef("rad", (0, 0, 0, 0, 0, 0, 0, 1)))
    assert conv.apply(180.0) == pytest.approx(math.pi)
    conv, _ = conversion(parse_si("rad/s"), parse_si("deg/s"))
    assert conv.apply(math.pi) == pytest.approx(180.0)


def test_offset_conversions():
    kelvin, celsius = parse_si("K"), parse_si("degC")
    to_k, w1 = conversion(celsius, kelvin)
    to_c, w2 = conversion(kelvin, celsius)
    assert w1 is None and w2 is None
    assert to_k.apply(0.0) == pytest.approx(273.15)
    assert to_k.apply(-273.15) == pytest.approx(0.0, abs=1e-12)
    assert to_c.apply(300.0) == pytest.approx(26.85)
    assert to_c.apply(to_k.apply(21.5)) == pytest.approx(21.5)
    fahrenheit = UnitDef("degF", (0, 0, 0, 0, 1, 0, 0, 0), 5 / 9, 273.15 - 32 * 5 / 9)  # FMI table
    assert conversion(fahrenheit, celsius)[0].apply(212.0) == pytest.approx(100.0)
    assert conversion(celsius, fahrenheit)[0].apply(-40.0) == pytest.approx(-40.0)
    # relativeQuantity: a temperature *difference* ignores offsets
    assert conversion(celsius, kelvin, relative=True)[0].apply(10.0) == pytest.approx(10.0)
    assert conversion(celsius, fahrenheit, relative=True)[0].apply(10.0) == pytest.approx(18.0)


def test_conversion_dataclass():
    assert Conversion().identity and Conversion().apply(3.0) == 3.0
    c = Conversion(2.0, 1.0)
    assert not c.identity and c.apply(3.0) == 7.0
    with pytest.raises(Exception):
        c.factor = 3.0                                 # frozen


def test_incompatible_dimensions_raise_with_both_names():
    with pytest.raises(UnitError) as info:
        conversion(parse_si("m/s2"), parse_si("N"))
    assert isinstance(info.value, ValueError)
    assert "m/s2 [m s-2] vs N [kg m s-2]" in str(info.value)
    with pytest.raises(UnitError, match=r"meterPerSecondSquared \[m s-2\] vs s \[s\]"):
        conversion(ACCEL_DEF, parse_si("s"))


def test_rad_is_a_base_unit_for_connections():
    with pytest.raises(UnitError, match=r"rad/s \[s-1 rad\] vs 1/s \[s-1\]"):
        conversion(parse_si("rad/s"), parse_si("1/s"))
    with pytest.raises(UnitError):
        conversion(parse_si("Hz"), parse_si("rad/s"))
    with pytest.raises(UnitError):
        conversion(parse_si("rad"), parse_si("1"))


def test_missing_unit_warns_and_passes_value_unchanged():
    conv, warning = conversion(None, parse_si("m"))
    assert conv.identity and conv.apply(4.0) == 4.0
    assert "source declares no unit" in warning and "m [m]" in warning
    conv, warning = conversion(parse_si("N"), None)
    assert conv.identity and "destination declares no unit" in warning and "source" not in warning
    assert conversion(None, None) == (Conversion(), None)


def test_unknown_unit_warns():
    odd = UnitDef("furlongPerFortnight", defined=False)
    conv, warning = conversion(odd, parse_si("m/s"))
    assert conv.identity and "source unit 'furlongPerFortnight' is unknown" in warning
    conv, warning = conversion(parse_si("m/s"), odd)
    assert conv.identity and "destination unit 'furlongPerFortnight' is unknown" in warning
    # both unknown with different names: warning naming both sides
    _, warning = conversion(odd, UnitDef("parsec", defined=False))
    assert "source unit" in warning and "destination unit 'parsec'" in warning
    # same unknown name on both sides: nothing to say
    assert conversion(odd, UnitDef("furlongPerFortnight", defined=False)) == (Conversion(), None)


def test_describe():
    assert describe(parse_si("N")) == "N [kg m s-2]"
    assert describe(parse_si("1")) == "1 [1]"
    assert describe(parse_si("km")) == "km [m; factor 1000]"
    assert describe(parse_si("degC")) == "degC [K; offset 273.15]"
    assert describe(UnitDef("foo", defined=False)) == "foo [undefined]"
    assert describe(None) == "(no unit)"


# ---------------------------------------------------------------- fmpy model descriptions

def test_unit_definitions_and_variable_unit_with_fmpy_classes():
    md = ModelDescription()
    md.unitDefinitions = [
        Unit(name="meterPerSecondSquared", baseUnit=BaseUnit(m=1, s=-2)),
        Unit(name="bar", baseUnit=BaseUnit(kg=1, m=-1, s=-2, factor=1e5)),
        Unit(name="N.m"),                     # known name, no BaseUnit -> parse_si
        Unit(name="thing"),                   # known name, no BaseUnit, not SI
    ]
    units = unit_definitions(md)
    assert units["meterPerSecondSquared"] == UnitDef("meterPerSecondSquared", ACCEL)
    assert units["bar"].factor == 1e5 and units["bar"].defined
    assert not units["N.m"].defined and not units["thing"].defined

    def var(unit=None, declared=None):
        v = ModelVariable(name="v", type="Real")
        v.unit, v.declaredType = unit, declared
        return v

    acc_type = SimpleType(name="Acceleration", type="Real", unit="meterPerSecondSquared")
    assert variable_unit(units, var(declared=acc_type)).equivalent(parse_si("m/s2"))
    assert variable_unit(units, var("bar", acc_type)).name == "bar"   # variable overrides type
    assert variable_unit(units, var("N.m")).exponents == (1, 2, -2, 0, 0, 0, 0, 0)
    assert variable_unit(units, var("m/s^2")).equivalent(ACCEL_DEF)   # not listed at all
    thing = variable_unit(units, var("thing"))
    assert thing.name == "thing" and not thing.defined
    assert variable_unit(units, var()) is None
    assert variable_unit(units, var(declared=SimpleType(name="T", type="Real"))) is None
    assert unit_definitions(ModelDescription()) == {}        # a tool that writes no units
    assert variable_unit({}, var("N")).exponents == NEWTON
    assert conversion(variable_unit(units, var("bar")), parse_si("Pa"))[0].apply(1.0) == 1e5


FMI2_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{0}" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="m"/>
  <UnitDefinitions>
    <Unit name="meterPerSecondSquared"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="degF"><BaseUnit K="1" factor="0.5555555555555556" offset="255.3722222222222"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Acceleration"><Real unit="meterPerSecondSquared"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="a" valueReference="1" causality="output"><Real declaredType="Acceleration"/></ScalarVariable>
    <ScalarVariable name="T" valueReference="2" causality="output"><Real unit="degF"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="output"><Real unit="1"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/><Unknown index="2"/><Unknown index="3"/><Unknown index="4"/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def test_fmi2_xml_read_by_fmpy(tmp_path):
    path = tmp_path / "modelDescription.xml"
    path.write_text(FMI2_XML)
    md = read_model_description(str(path))
    units = unit_definitions(md)
    by_name = {v.name: v for v in md.modelVariables}
    a = variable_unit(units, by_name["a"])
    assert a.name == "meterPerSecondSquared" and a.equivalent(parse_si("m/s^2"))
    temp = variable_unit(units, by_name["T"])
    assert conversion(temp, parse_si("degC"))[0].apply(32.0) == pytest.approx(0.0, abs=1e-9)
    assert variable_unit(units, by_name["k"]) == UnitDef("1")     # '1' has no BaseUnit
    assert variable_unit(units, by_name["x"]) is None


@pytest.fixture(params=["fmi2", "fmi3"])
def plant(request, fmus, fmus3):
    return read_model_description(str((fmus if request.param == "fmi2" else fmus3)["plant"]))


def test_real_plant_units_all_resolve(plant):
    units = unit_definitions(plant)
    assert units["N"] == UnitDef("N", NEWTON)
    assert units["m/s2"].equivalent(parse_si("m/s^2"))
    with_unit = [v for v in plant.modelVariables if v.unit is not None or v.declaredType]
    assert len(with_unit) > 50
    for v in with_unit:
        u = variable_unit(units, v)
        assert u is not None and u.defined, v.name
        if units[u.name].defined:                       # FMU definition == parse of its name
            assert parse_si(u.name).equivalent(u), v.name
    thrust = next(v for v in plant.modelVariables if v.name == "thrust")
    assert variable_unit(units, thrust).exponents == NEWTON
    assert describe(variable_unit(units, thrust)) == "N [kg m s-2]"


def test_real_fmi2_and_fmi3_plants_connect(fmus, fmus3):
    md2 = read_model_description(str(fmus["plant"]))
    md3 = read_model_description(str(fmus3["plant"]))
    assert md2.fmiVersion == "2.0" and md3.fmiVersion == "3.0"
    u2, u3 = unit_definitions(md2), unit_definitions(md3)
    vars3 = {v.name: v for v in md3.modelVariables}
    checked = 0
    for v in md2.modelVariables:
        if v.name in vars3 and v.unit is not None:
            conv, warning = conversion(variable_unit(u2, v), variable_unit(u3, vars3[v.name]))
            assert conv.identity and warning is None, v.name
            checked += 1
    assert checked > 50
