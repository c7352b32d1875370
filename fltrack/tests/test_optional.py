"""The one decision on optional variables an FMU lacks (fltrack/master/optional.py), on two
toy block contracts whose extensions have a switch (src: `on`) or none (dst): every rule of
the module docstring, through effective_system and through check_coupling (what every
master calls)."""
import pytest

from fltrack import blocks
from fltrack.contract import Extension, Interface, Var
from fltrack.master.errors import MasterError
from fltrack.master.model_info import model_info_from_interface
from fltrack.master.optional import INERT, effective_system
from fltrack.master.wiring import check_coupling
from fltrack.ssp.files import ComponentDef, Connection, Connector, Parameter, SystemDef

SRC = Interface("toy_src", "a source block", [
    Var("x", "output", "m", "core output"),
    Var("on", "parameter", "", "switch", start=False, type="Boolean", extension="ext"),
    Var("gain", "parameter", "1", "gain", start=1.0, extension="ext"),
    Var("z", "output", "m", "extension output", extension="ext")],
    extensions=[Extension("ext", "an extension with a switch", switch="on")])
DST = Interface("toy_dst", "a destination block", [
    Var("u", "input", "m", "core input", start=0.0),
    Var("w", "input", "m", "extension input", start=0.0, extension="aux")],
    extensions=[Extension("aux", "an extension without a switch")])


def core_only(iface):
    return Interface(iface.model_name, iface.description, [v for v in iface.variables
                                                            if v.extension is None])


@pytest.fixture(autouse=True)
def toy_blocks(monkeypatch):
    real = blocks.block

    class B:
        def __init__(self, iface):
            self.interface = iface
    monkeypatch.setattr(blocks, "block", lambda name: {"src": B(SRC), "dst": B(DST)}[name]
                        if name in ("src", "dst") else real(name))


def system(connections, src_params=None, contract=True, dst_contract=True):
    src = ComponentDef("a", "a.fmu", None, [Connector(v.name, v.causality) for v in SRC.variables],
                       dict(src_params or {}), "s.ssd:3", ("src", 1) if contract else None)
    dst = ComponentDef("b", "b.fmu", None, [Connector(v.name, v.causality) for v in DST.variables],
                       {}, "s.ssd:9", ("dst", 1) if dst_contract else None)
    cons = [Connection(*c.replace(" -> ", ".").split("."), origin=f"s.ssd:{20 + i}")
            for i, c in enumerate(connections)]
    return SystemDef("toy", [src, dst], cons, path="s.ssd")


def infos(src_core=True, dst_core=False):
    return {"a": model_info_from_interface(core_only(SRC) if src_core else SRC),
            "b": model_info_from_interface(core_only(DST) if dst_core else DST)}


def params(sysdef):
    return {c.name: dict(c.parameters) for c in sysdef.components}


def test_absent_inert_extension_is_dropped_and_reported():
    s = system(["a.x -> b.u", "a.z -> b.w"])
    eff = effective_system(s, infos(), params(s), ["a.z", "a.x"])
    assert eff.extensions == {"a": {"ext": INERT}}
    assert [str(c) for c in eff.system.connections] == ["a.x -> b.u"]
    assert {c.name for c in eff.system.component("a").connectors} == {"x"}
    assert eff.record == ["a.x"]
    assert any("a.z -> b.w dropped" in n for n in eff.notes)
    cp = check_coupling(s, infos(), params(s), ["a.x"])   # what every master calls
    assert cp.extensions == {"a": {"ext": INERT}} and [l.dst_var for l in cp.links["b"]] == ["u"]
    assert [str(c) for c in s.connections] == ["a.x -> b.u", "a.z -> b.w"]   # not mutated


def test_switch_at_start_makes_other_values_irrelevant():
    s = system(["a.x -> b.u"], {"gain": Parameter("Real", 5.0, origin="c.ssv:4"),
                                "on": Parameter("Boolean", False, origin="c.ssv:5")})
    eff = effective_system(s, infos(), params(s))
    assert eff.parameters["a"] == {} and eff.system.component("a").parameters == {}


def test_absent_switch_set_on_is_refused_naming_everything():
    s = system(["a.x -> b.u"], {"on": Parameter("Boolean", True, origin="c.ssv:5")})
    with pytest.raises(MasterError) as exc:
        check_coupling(s, infos(), params(s))
    text = str(exc.value)
    assert text.startswith("c.ssv:5: component 'a' has no optional extension 'ext'")
    assert "on = true" in text and "refused before stepping" in text and "\n" not in text


def test_connection_from_an_absent_output_to_a_core_input_is_refused():
    s = system(["a.z -> b.u"])
    with pytest.raises(MasterError, match=r"s.ssd:20: connection a.z -> b.u: 'a.z' is absent "
                                          r"\(optional extension 'ext' of 'a'\), but it drives "
                                          r"'b.u'"):
        effective_system(s, infos(), params(s))


def test_connection_into_an_absent_input_of_an_inert_extension_is_dropped():
    s = system(["a.x -> b.u", "a.x -> b.w"])
    eff = effective_system(s, infos(src_core=False, dst_core=True), params(s))
    assert eff.extensions == {"b": {"aux": INERT}}
    assert [str(c) for c in eff.system.connections] == ["a.x -> b.u"]


def test_connection_from_an_absent_output_of_a_switched_on_extension_is_refused():
    full = infos(src_core=False)
    # a has the switch but not z: the extension is on and z is missing
    from dataclasses import replace
    full["a"] = replace(full["a"], variables={k: v for k, v in full["a"].variables.items()
                                              if k != "z"})
    s = system(["a.x -> b.u", "a.z -> b.w"], {"on": Parameter("Boolean", True, origin="c:1")})
    with pytest.raises(MasterError, match="which the scenario switches on"):
        effective_system(s, full, params(s))


def test_missing_core_variable_is_refused_naming_the_contract():
    from dataclasses import replace
    bad = infos()
    bad["b"] = replace(bad["b"], variables={})
    s = system(["a.x -> b.u"])
    with pytest.raises(MasterError, match="a core variable of the dst contract"):
        effective_system(s, bad, params(s))


def test_without_a_contract_the_check_is_as_before():
    s = system(["a.x -> b.u"], contract=False)
    assert effective_system(s, infos(), params(s)).system is s
    with pytest.raises(MasterError, match="component 'a' connector 'on': the FMU has no variable"):
        check_coupling(s, infos(), params(s))


def test_another_contract_version_is_refused():
    s = system(["a.x -> b.u"])
    s.components[0].contract = ("src", 2)
    with pytest.raises(MasterError, match="implements the src contract version 2, this fltrack "
                                          "knows version 1"):
        effective_system(s, infos(), params(s))
