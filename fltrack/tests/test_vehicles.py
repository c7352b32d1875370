"""The vehicle table and its generic wiring (fltrack/ssp/vehicles.py)."""
import pytest

from fltrack.contract import Interface, Var, matrix3, vector
from fltrack.ssp import vehicles
from fltrack.ssp.files import ssd_bytes
from fltrack.ssp.quadrotor import quadrotor_system
from fltrack.ssp.vehicles import VEHICLES, vehicle, vehicle_system, wire


def _iface(name, *variables):
    return Interface(name, name, list(variables))


def test_a_shorter_input_group_reads_the_leading_elements():
    """A planar controller's target_pos[1..2] from the exosystem's 3-vector: elements 1, 2."""
    exo = _iface("exo", vector("target_pos", "output", "m", "target", start=None))
    ctrl = _iface("ctrl", vector("target_pos", "input", "m", "target", size=2, start=(0.0, 0.0)))
    cons = wire("exosystem", exo, "controller", ctrl, ["target_pos"])
    assert [(c.start_connector, c.end_connector) for c in cons] == [
        ("target_pos[1]", "target_pos[1]"), ("target_pos[2]", "target_pos[2]")]


def test_matrix_elements_are_wired_by_subscript_not_position():
    """A 2x2 block of a 3x3 matrix is R[1,1], R[1,2], R[2,1], R[2,2]: not the first four."""
    plant = _iface("p", matrix3("R", "output", "1", "attitude"))
    ctrl = _iface("c", *[Var(f"R[{i},{j}]", "input", "1", "R", start=0.0, group="R") for i in (1, 2) for j in (1, 2)])
    cons = wire("plant", plant, "controller", ctrl, ["R"])
    assert [c.start_connector for c in cons] == ["R[1,1]", "R[1,2]", "R[2,1]", "R[2,2]"]
    assert [c.end_connector for c in cons] == ["R[1,1]", "R[1,2]", "R[2,1]", "R[2,2]"]


def test_an_input_element_the_output_lacks_is_a_named_error():
    short = _iface("short", vector("o_world", "output", "m", "o", start=None, size=2))
    long = _iface("long", vector("o_world", "input", "m", "o"))
    with pytest.raises(KeyError, match=r"long\.o_world\[3\]: short has no element \(3,\)"):
        wire("plant", short, "controller", long, ["o_world"])
    with pytest.raises(KeyError, match="no variable group 'v_world'"):
        wire("plant", short, "controller", long, ["v_world"])


def test_the_quadrotor_is_the_first_vehicle_and_its_loop_is_the_section_iv_loop():
    q = VEHICLES["quadrotor"]
    assert next(iter(VEHICLES)) == "quadrotor" and vehicle("quadrotor") is q
    assert q.blocks == {"plant": "plant", "exosystem": "exosystem", "controller": "controller"}
    assert q.compiled and q.fmu_sets() == ("python", "compiled")
    assert ssd_bytes(vehicle_system(q, "fmus")) == ssd_bytes(quadrotor_system("fmus"))
    assert len(vehicle_system(q).connections) == 18 + 15 + 4


def test_every_vehicle_has_its_blocks_groups_and_cases():
    """Every entry names registered blocks, groups its interfaces have, the force and torque
    among its commands, a nominal scenario, and its module's cases bind known variables."""
    from fltrack.blocks import SCENARIO_DIR
    for v in VEHICLES.values():
        assert v.dimension in (2, 3), v.name
        assert {v.force, v.torque} <= set(v.commands), v.name
        assert (SCENARIO_DIR / f"{v.nominal}.toml").is_file(), v.name
        vehicle_system(v)      # every group wired (KeyError otherwise)
        for case, values in vehicles.vehicle_cases(v).items():
            vehicles.typed(v.interfaces, values)


def test_an_unknown_vehicle_names_the_known_ones():
    with pytest.raises(KeyError, match="unknown vehicle 'boat'; the vehicles are quadrotor"):
        vehicle("boat")


def test_a_vehicle_no_module_registered_is_refused_by_name():
    """The generic code reads the cases and SYSTEMS from the registry the vehicle modules
    fill: a table entry nobody registered is named, not taken as a vehicle without cases."""
    from dataclasses import replace
    boat = replace(VEHICLES["pvtol"], name="boat")
    for call in (vehicles.vehicle_cases, lambda v: vehicles.vehicle_systems(v, {})):
        with pytest.raises(KeyError, match="vehicle 'boat': no vehicle module registered it"):
            call(boat)
