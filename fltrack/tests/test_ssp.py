"""SSP reading and writing: bindings at component and system level, .ssv sources, packed
.ssp archives, errors with file and line."""
import zipfile

import pytest

from fltrack.ssp import (Parameter, SspError, component_parameters, read_ssv, read_system,
                         ssd_bytes, ssv_bytes, write_ssp)
from fltrack.ssp.quadrotor import quadrotor_system


def test_round_trip_of_the_quadrotor_system(tmp_path):
    (tmp_path / "SystemStructure.ssd").write_bytes(ssd_bytes(quadrotor_system("fmus")))
    s = read_system(tmp_path)
    assert [c.name for c in s.components] == ["plant", "exosystem", "controller"]
    assert s.component("plant").path == (tmp_path / "fmus" / "plant.fmu").resolve()
    # the paper's loop binds core parameters only: the optional reference kind and the
    # coefficients switch are at their start values, so unbound (contract tiers)
    assert "reference" not in s.component("exosystem").parameters
    assert "use_coefficients" not in s.component("controller").parameters
    assert s.component("plant").contract == ("plant", 1)
    assert (s.start_time, s.stop_time) == (0.0, 40.0)


def test_round_trip_of_integer_and_boolean_bindings(tmp_path):
    """An Integer binding (the PVTOL's exosystem: reference kind 4, the helix) and a Boolean
    one (a formation follower's exosystem: leader false) read back typed."""
    from fltrack.ssp.formation import formation_system, make_formation
    from fltrack.ssp.vehicles import vehicle, vehicle_system
    (tmp_path / "SystemStructure.ssd").write_bytes(ssd_bytes(vehicle_system(vehicle("pvtol"), "fmus")))
    s = read_system(tmp_path)
    p = s.component("exosystem").parameters["reference"]
    assert p == Parameter("Integer", 4, "", p.origin)
    (tmp_path / "SystemStructure.ssd").write_bytes(ssd_bytes(formation_system(make_formation(3), "fmus")))
    s = read_system(tmp_path)
    assert s.component("a1_exosystem").parameters["leader"].value is False


def test_system_level_bindings_override_component_level(tmp_path):
    system = quadrotor_system("fmus")
    (tmp_path / "case.ssv").write_bytes(ssv_bytes("case", {"plant.M": Parameter("Real", 7.0, "kg")}))
    data = ssd_bytes(system, system_bindings=[("case.ssv", None),
                                              ("inline", {"controller.pole": Parameter("Real", 3.0)})])
    (tmp_path / "SystemStructure.ssd").write_bytes(data)
    s = read_system(tmp_path / "SystemStructure.ssd")
    params = component_parameters(s)
    assert params["plant"]["M"].value == 7.0
    assert params["controller"]["pole"].value == 3.0
    # and extra sets (a scenario's) override both
    params = component_parameters(s, [{"plant.M": Parameter("Real", 9.0)}])
    assert params["plant"]["M"].value == 9.0


def test_packed_ssp(tmp_path, fmus):
    ssd = ssd_bytes(quadrotor_system("resources"))
    p = write_ssp(tmp_path / "q.ssp", ssd, {f"resources/{b}.fmu": f for b, f in fmus.items()})
    with zipfile.ZipFile(p) as zf:
        assert "SystemStructure.ssd" in zf.namelist()
    s = read_system(p)
    assert s.component("controller").path.is_file()


def test_ssv_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "bad.ssv"
    bad.write_text('<?xml version="1.0"?>\n<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                   'SystemStructureParameterValues" version="1.0" name="x">\n<ssv:Parameters>\n'
                   '<ssv:Parameter name="plant.M">\n<ssv:Real value="heavy"/>\n</ssv:Parameter>\n'
                   '</ssv:Parameters>\n</ssv:ParameterSet>\n')
    with pytest.raises(SspError, match=r"bad.ssv:5: parameter 'plant.M': 'heavy' is not a valid Real"):
        read_ssv(bad)


def test_missing_system_file_and_wrong_root(tmp_path):
    with pytest.raises(SspError, match="not found"):
        read_system(tmp_path / "nothing.ssd")
    wrong = tmp_path / "x.ssd"
    wrong.write_text('<root/>')
    with pytest.raises(SspError, match="root element must be ssd:SystemStructureDescription"):
        read_system(wrong)


def test_duplicate_component_names(tmp_path):
    system = quadrotor_system("fmus")
    system.components[2].name = "plant"
    (tmp_path / "SystemStructure.ssd").write_bytes(ssd_bytes(system))
    with pytest.raises(SspError, match="duplicate component name 'plant'"):
        read_system(tmp_path)
