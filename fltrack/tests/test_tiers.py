"""Contract tiers (fltrack/contract.py): every block's core is frozen, every extension is
inert at its start values, and the generated system files name only what their cases use.

A core is what a block's FMU must have for the paper's loop (or the vehicle class's) to run:
its names, causalities and start values are written out literally below, so a change that
grows, shrinks or alters a core fails here unless the block's contract version is raised
(and the new core frozen): the rule of docs/byo_block.md, the core never grows without a new
contract version, an extension never breaks a core-only FMU.
"""
import math
import tomllib

import pytest

from fltrack import blocks
from fltrack.blocks import BLOCKS, SCENARIO_DIR
from fltrack.contract import ParameterError
from fltrack.ssp import read_ssv, read_system
from fltrack.ssp.vehicles import VEHICLES, loop_connections, vehicle_systems, \
    vehicle_cases

#: every block's core at contract version 1: "name=start" for the parameters and inputs,
#: names for the outputs, in table order (the quadrotor's three are the paper's Section IV
#: blocks; HELPERS.md of issue 20 fixes them; the others follow the same pattern)
FROZEN = {
    "plant": {
        "version": 1,
        "parameter": ("M=1.0 I[1,1]=1.0 I[2,2]=1.0 I[3,3]=2.0 I[1,2]=0.0 I[1,3]=0.0 I[2,3]=0.0 "
                      "g=1.0 o0_world[1]=0.0 o0_world[2]=0.0 o0_world[3]=0.0 R0[1,1]=1.0 "
                      "R0[1,2]=0.0 R0[1,3]=0.0 R0[2,1]=0.0 R0[2,2]=1.0 R0[2,3]=0.0 R0[3,1]=0.0 "
                      "R0[3,2]=0.0 R0[3,3]=1.0 V0_body[1]=0.0 V0_body[2]=0.0 V0_body[3]=0.0 "
                      "Omega0_body[1]=0.0 Omega0_body[2]=0.0 Omega0_body[3]=0.0"),
        "input": ("thrust=1.0 torque_body[1]=0.0 torque_body[2]=0.0 torque_body[3]=0.0 "
                  "dist_accel_world[1]=0.0 dist_accel_world[2]=0.0 dist_accel_world[3]=0.0 "
                  "dist_angaccel_body[1]=0.0 dist_angaccel_body[2]=0.0 "
                  "dist_angaccel_body[3]=0.0"),
        "output": ("o_world[1] o_world[2] o_world[3] R[1,1] R[1,2] R[1,3] R[2,1] R[2,2] R[2,3] "
                   "R[3,1] R[3,2] R[3,3] v_world[1] v_world[2] v_world[3] V_body[1] V_body[2] "
                   "V_body[3] Omega_body[1] Omega_body[2] Omega_body[3]"),
    },
    "exosystem": {
        "version": 1,
        "parameter": ("k1=10.0 k2=10.0 kv=0.5 kp=0.5 ref_center[1]=0.0 ref_center[2]=0.0 "
                      "ref_center[3]=0.0 ref_radius=50.0 ref_rate=1.0 ref_phase=0.0 "
                      "oV0_world[1]=0.0 oV0_world[2]=0.0 oV0_world[3]=0.0 VV0_world[1]=0.0 "
                      "VV0_world[2]=0.0 VV0_world[3]=0.0 chiV0_world[1]=0.0 chiV0_world[2]=0.0 "
                      "chiV0_world[3]=0.0 chiV0_rate_world[1]=0.0 chiV0_rate_world[2]=0.0 "
                      "chiV0_rate_world[3]=0.0"),
        "input": "",
        "output": ("target_pos[1] target_pos[2] target_pos[3] target_vel[1] target_vel[2] "
                   "target_vel[3] target_acc[1] target_acc[2] target_acc[3] target_jerk[1] "
                   "target_jerk[2] target_jerk[3] target_snap[1] target_snap[2] target_snap[3]"),
    },
    "controller": {
        "version": 1,
        "parameter": ("M0=1.0 I0[1,1]=1.0 I0[2,2]=1.0 I0[3,3]=2.0 I0[1,2]=0.0 I0[1,3]=0.0 "
                      "I0[2,3]=0.0 g=1.0 pole=5.0 k_Omega=4.0 f0=1.5 f0_rate=0.0 yI0[1]=0.0 "
                      "yI0[2]=0.0 yI0[3]=0.0"),
        "input": ("o_world[1]=0.0 o_world[2]=0.0 o_world[3]=0.0 R[1,1]=1.0 R[1,2]=0.0 "
                  "R[1,3]=0.0 R[2,1]=0.0 R[2,2]=1.0 R[2,3]=0.0 R[3,1]=0.0 R[3,2]=0.0 "
                  "R[3,3]=1.0 v_world[1]=0.0 v_world[2]=0.0 v_world[3]=0.0 Omega_body[1]=0.0 "
                  "Omega_body[2]=0.0 Omega_body[3]=0.0 target_pos[1]=0.0 target_pos[2]=0.0 "
                  "target_pos[3]=0.0 target_vel[1]=0.0 target_vel[2]=0.0 target_vel[3]=0.0 "
                  "target_acc[1]=0.0 target_acc[2]=0.0 target_acc[3]=0.0 target_jerk[1]=0.0 "
                  "target_jerk[2]=0.0 target_jerk[3]=0.0 target_snap[1]=0.0 "
                  "target_snap[2]=0.0 target_snap[3]=0.0"),
        "output": "thrust torque_body[1] torque_body[2] torque_body[3]",
    },
    "pvtol_plant": {
        "version": 1,
        "parameter": ("M=1.0 J=1.0 g=1.0 o0_world[1]=0.0 o0_world[2]=0.0 theta0=0.0 "
                      "v0_world[1]=0.0 v0_world[2]=0.0 omega0=0.0"),
        "input": ("thrust=1.0 torque=0.0 dist_accel_world[1]=0.0 dist_accel_world[2]=0.0 "
                  "dist_angaccel=0.0"),
        "output": ("o_world[1] o_world[2] v_world[1] v_world[2] V_body[1] V_body[2] theta "
                   "R[1,1] R[1,2] R[2,1] R[2,2] omega"),
    },
    "pvtol_controller": {
        "version": 1,
        "parameter": "M0=1.0 J0=1.0 g=1.0 pole=5.0 f0=1.5 f0_rate=0.0 yI0[1]=0.0 yI0[2]=0.0",
        "input": ("o_world[1]=0.0 o_world[2]=0.0 R[1,1]=1.0 R[1,2]=0.0 R[2,1]=0.0 R[2,2]=1.0 "
                  "v_world[1]=0.0 v_world[2]=0.0 omega=0.0 target_pos[1]=0.0 "
                  "target_pos[2]=0.0 target_vel[1]=0.0 target_vel[2]=0.0 target_acc[1]=0.0 "
                  "target_acc[2]=0.0 target_jerk[1]=0.0 target_jerk[2]=0.0 target_snap[1]=0.0 "
                  "target_snap[2]=0.0"),
        "output": "thrust torque",
    },
    "unicycle_plant": {
        "version": 1,
        "parameter": "M=1.0 J=1.0 o0_world[1]=0.0 o0_world[2]=0.0 theta0=0.0 v0=1.0 Omega0=0.0",
        "input": ("force=0.0 torque=0.0 dist_accel_world[1]=0.0 dist_accel_world[2]=0.0 "
                  "dist_angaccel=0.0"),
        "output": ("o_world[1] o_world[2] theta R[1,1] R[1,2] R[2,1] R[2,2] v_world[1] "
                   "v_world[2] v_forward Omega"),
    },
    "unicycle_controller": {
        "version": 1,
        "parameter": "M0=1.0 J0=1.0 pole=2.0 F0=0.0 yI0[1]=0.0 yI0[2]=0.0",
        "input": ("o_world[1]=0.0 o_world[2]=0.0 R[1,1]=1.0 R[1,2]=0.0 R[2,1]=0.0 R[2,2]=1.0 "
                  "v_world[1]=1.0 v_world[2]=0.0 Omega=0.0 target_pos[1]=0.0 "
                  "target_pos[2]=0.0 target_vel[1]=0.0 target_vel[2]=0.0 target_acc[1]=0.0 "
                  "target_acc[2]=0.0 target_jerk[1]=0.0 target_jerk[2]=0.0"),
        "output": "force torque",
    },
    "rigidbody_plant": {
        "version": 1,
        "parameter": ("M=1.0 I[1,1]=1.0 I[2,2]=1.0 I[3,3]=2.0 I[1,2]=0.0 I[1,3]=0.0 I[2,3]=0.0 "
                      "g=9.81 buoyancy=9.81 o0_world[1]=0.0 o0_world[2]=0.0 o0_world[3]=0.0 "
                      "R0[1,1]=1.0 R0[1,2]=0.0 R0[1,3]=0.0 R0[2,1]=0.0 R0[2,2]=1.0 R0[2,3]=0.0 "
                      "R0[3,1]=0.0 R0[3,2]=0.0 R0[3,3]=1.0 V0_body[1]=0.0 V0_body[2]=0.0 "
                      "V0_body[3]=0.0 Omega0_body[1]=0.0 Omega0_body[2]=0.0 Omega0_body[3]=0.0"),
        "input": ("force_body[1]=0.0 force_body[2]=0.0 force_body[3]=0.0 torque_body[1]=0.0 "
                  "torque_body[2]=0.0 torque_body[3]=0.0 dist_accel_world[1]=0.0 "
                  "dist_accel_world[2]=0.0 dist_accel_world[3]=0.0 dist_angaccel_body[1]=0.0 "
                  "dist_angaccel_body[2]=0.0 dist_angaccel_body[3]=0.0"),
        "output": ("o_world[1] o_world[2] o_world[3] R[1,1] R[1,2] R[1,3] R[2,1] R[2,2] R[2,3] "
                   "R[3,1] R[3,2] R[3,3] v_world[1] v_world[2] v_world[3] V_body[1] V_body[2] "
                   "V_body[3] Omega_body[1] Omega_body[2] Omega_body[3]"),
    },
    "rigidbody_controller": {
        "version": 1,
        "parameter": ("M0=1.0 g=9.81 buoyancy0=9.81 pole=2.0 k_R=4.0 k_Omega=4.0 Rd[1,1]=1.0 "
                      "Rd[1,2]=0.0 Rd[1,3]=0.0 Rd[2,1]=0.0 Rd[2,2]=1.0 Rd[2,3]=0.0 Rd[3,1]=0.0 "
                      "Rd[3,2]=0.0 Rd[3,3]=1.0 yI0[1]=0.0 yI0[2]=0.0 yI0[3]=0.0"),
        "input": ("o_world[1]=0.0 o_world[2]=0.0 o_world[3]=0.0 R[1,1]=1.0 R[1,2]=0.0 "
                  "R[1,3]=0.0 R[2,1]=0.0 R[2,2]=1.0 R[2,3]=0.0 R[3,1]=0.0 R[3,2]=0.0 "
                  "R[3,3]=1.0 v_world[1]=0.0 v_world[2]=0.0 v_world[3]=0.0 Omega_body[1]=0.0 "
                  "Omega_body[2]=0.0 Omega_body[3]=0.0 target_pos[1]=0.0 target_pos[2]=0.0 "
                  "target_pos[3]=0.0 target_vel[1]=0.0 target_vel[2]=0.0 target_vel[3]=0.0 "
                  "target_acc[1]=0.0 target_acc[2]=0.0 target_acc[3]=0.0"),
        "output": ("force_body[1] force_body[2] force_body[3] torque_body[1] torque_body[2] "
                   "torque_body[3]"),
    },
}


def _core_rows(iface, causality):
    out = []
    for v in iface.core:
        if v.causality != causality:
            continue
        if causality == "output":
            out.append(v.name)
        elif v.type == "Boolean":
            out.append(f"{v.name}={'true' if v.start else 'false'}")
        elif v.type == "Integer":
            out.append(f"{v.name}={int(v.start)}")
        else:
            out.append(f"{v.name}={float(v.start)!r}")
    return out


def test_every_block_is_frozen_here():
    assert set(FROZEN) == {b.name for b in BLOCKS}


@pytest.mark.parametrize("block", [b.name for b in BLOCKS])
def test_the_core_is_frozen_at_its_contract_version(block):
    """The core's names, causalities and start values are the frozen ones; a change needs a
    new contract version (Interface(version=...)) and its core frozen here."""
    iface = blocks.block(block).interface
    frozen = FROZEN[block]
    assert iface.version == frozen["version"], (
        f"{block}: contract version {iface.version}; freeze its core here")
    for causality in ("parameter", "input", "output"):
        assert _core_rows(iface, causality) == frozen[causality].split(), (
            f"{block}: its core {causality}s changed without a new contract version")


def test_the_quadrotor_cores_are_what_the_paper_blocks_need():
    """The plant's core takes thrust, body torque and the disturbances and gives the states
    the controller measures; the controller's reads those and the exosystem's 15 target
    outputs (its commands are the plant's inputs); the exosystem's core is what case (iii)
    sets and reads.  Nothing optional is among them (the actuator limits, the applied
    commands, the anti-windup, the formation ports, ...)."""
    P, E, C = (blocks.block(b).interface for b in ("plant", "exosystem", "controller"))
    assert {v.name for v in P.core if v.causality == "input"} == {
        "thrust", *(f"{g}[{i}]" for g in ("torque_body", "dist_accel_world",
                                          "dist_angaccel_body") for i in (1, 2, 3))}
    assert not {"limits", "thrust_min", "thrust_max", "thrust_applied", "max_substep",
                "orthonormality_error"} & {v.name for v in P.core}
    assert not {"anti_windup", "use_coefficients", "a0", "f_min", "max_substep", "y", "yI",
                "thrust_rate"} & {v.name for v in C.core}
    assert [v.name for v in E.core if v.causality == "output"] == [
        f"target_{d}[{i}]" for d in ("pos", "vel", "acc", "jerk", "snap") for i in (1, 2, 3)]
    assert not [v for v in E.core if v.causality == "input"]
    assert len(E.core) == 22 + 15 and len(E.variables) == 310


@pytest.mark.parametrize("vehicle", list(VEHICLES))
def test_a_vehicle_loop_connects_core_variables_only(vehicle):
    """Every connection of a vehicle loop (measurements, target, commands) is between core
    variables: a core-only FMU of any block fits every loop."""
    v = VEHICLES[vehicle]
    ifaces = {**v.interfaces}
    for con in loop_connections(v):
        for comp, var in ((con.start_element, con.start_connector),
                          (con.end_element, con.end_connector)):
            assert ifaces[comp].is_core(var), f"{vehicle}: {con} uses optional {comp}.{var}"


@pytest.mark.parametrize("block", [b.name for b in BLOCKS])
def test_every_extension_is_inert_at_its_start_values(block):
    """Interface.inert holds at the start values, an extension's description says where it
    is inert, and a switch decides alone: at its start value the extension is inert whatever
    its other variables hold, away from it not."""
    iface = blocks.block(block).interface
    start = iface.start_values()
    assert iface.extensions, f"{block}: no extensions declared"
    for name, ext in iface.extensions.items():
        assert iface.inert(name, start), (block, name)
        assert "inert" in ext.description, (block, name)
        others = {v.name: _moved(v) for v in iface.extension_variables(name)
                  if v.causality in ("parameter", "input") and v.name != ext.switch}
        if ext.switch:
            assert ext.switch in ext.description, (block, name)
            assert iface.inert(name, others), (block, name)
            assert not iface.inert(name, {ext.switch: _moved(iface.var(ext.switch))})
        else:
            for var, value in others.items():
                assert not iface.inert(name, {var: value}), (block, name, var)


def _moved(v):
    """A value of v away from its start value, valid for the checks the cores make of the
    optional parameters (limits stay a box, gains stay positive)."""
    if v.type == "Boolean":
        return not v.start
    if v.type == "Integer":
        return next(k for k in sorted(v.items) if k != v.start) if v.items else v.start + 1
    return v.start + 0.5


#: the variables a core refuses to see moved while their extension is inert (its
#: description says so): a leader's exosystem listens to no neighbour, so its nbr*_weight
#: must stay 0 (a nonsense value is refused, not ignored)
REFUSED_WHILE_INERT = {("exosystem", "formation"): "nbr"}


def _evaluate(block, params):
    """The outputs of the block's core with params at t = 0 and after two 0.1 s steps,
    inputs at their start values but for the probe's."""
    b = blocks.block(block)
    iface = b.interface
    core = b.core_class(params)
    probe = b.probe.get("state_start", {})
    u = [float(probe.get(n, iface.var(n).start)) for n in iface.inputs]
    x0 = core.initial_state()
    x1 = core.step(0.0, 0.1, x0, u)
    x2 = core.step(0.1, 0.1, x1, u)
    return core.outputs(0.0, x0, u), core.outputs(0.1, x1, u), core.outputs(0.2, x2, u)


@pytest.mark.parametrize("block, extension", [
    (b.name, name) for b in BLOCKS for name, e in b.interface.extensions.items() if e.switch])
def test_a_switched_extension_at_its_switch_changes_nothing(block, extension):
    """The block's core, with the extension's other parameters moved away from their start
    values but its switch at its start value, gives bit for bit the start values' outputs,
    at t = 0 and after two steps (e.g. the plant with limits false and other limits: the
    commands act unchanged; the controller with use_coefficients false and other a0..a4; a
    leader's exosystem with another gen0_*, a follower's initial estimate: its internal
    state differs, nothing it outputs)."""
    b = blocks.block(block)
    iface = b.interface
    params = {**{n: iface.var(n).start for n in iface.parameters},
              **(b.experiment or {}).get("EXPERIMENT", {}).get("parameters", {})}
    ext = iface.extensions[extension]
    moved = {v.name: _moved(v) for v in iface.extension_variables(extension)
             if v.causality == "parameter" and v.name != ext.switch
             and not v.name.startswith(REFUSED_WHILE_INERT.get((block, extension), "\0"))}
    assert moved or extension == "planar", f"{block}.{extension}: nothing to move"
    try:
        base = _evaluate(block, params)
    except ParameterError as exc:
        pytest.fail(f"{block}: the start values are refused: {exc}")
    other = _evaluate(block, {**params, **moved})
    for a, b_ in zip(base, other):
        assert len(a) == len(b_)
        assert all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b_)), (
            block, extension)


# ------------------------------------------------------------------ the system files
def _systems():
    """(scenario TOML, SystemDef, [parameter set values]) of every shipped scenario."""
    out = []
    for toml in sorted(SCENARIO_DIR.glob("*.toml")):
        data = tomllib.loads(toml.read_text())
        system = read_system(SCENARIO_DIR / data["system"])
        sets = [read_ssv(SCENARIO_DIR / s) for s in data.get("parameter_sets", [])]
        out.append((toml, system, sets, data.get("parameters", {})))
    return out


def test_every_component_names_its_block_contract():
    for toml, system, _, _ in _systems():
        for comp in system.components:
            assert comp.contract is not None, f"{toml.name}: {comp.name} names no contract"
            block, version = comp.contract
            assert version == blocks.block(block).interface.version, (toml.name, comp.name)


def test_a_system_declares_an_optional_variable_only_where_it_is_used():
    """Every connector of an optional variable is bound (away from its start value) by the
    system or a parameter set of a scenario on it, or connected; every optional variable a
    scenario sets away from its start value is declared by its system."""
    used = {}
    for toml, system, sets, params in _systems():
        key = system.path
        u = used.setdefault(key, set())
        for comp in system.components:
            iface = blocks.block(comp.contract[0]).interface
            u.update((comp.name, n) for n, p in comp.parameters.items()
                     if not iface.is_core(n) and not iface.var(n).at_start(p.value))
        for con in system.connections:
            u.update({(con.start_element, con.start_connector),
                      (con.end_element, con.end_connector)})
        declared = {(c.name, con.name) for c in system.components for con in c.connectors}
        for values in [*sets, params]:
            for full, p in values.items():
                comp, _, var = full.partition(".")
                iface = blocks.block(system.component(comp).contract[0]).interface
                value = p.value if hasattr(p, "value") else p
                if not iface.is_core(var) and not iface.var(var).at_start(value):
                    assert (comp, var) in declared, f"{toml.name}: {full} is not declared"
                    u.add((comp, var))
    for toml, system, _, _ in _systems():
        for comp in system.components:
            iface = blocks.block(comp.contract[0]).interface
            for con in comp.connectors:
                if not iface.is_core(con.name):
                    assert (comp.name, con.name) in used[system.path], (
                        f"{system.path}: {comp.name}.{con.name} is declared but never used")


@pytest.mark.parametrize("case", ["case_i", "case_ii", "case_iii"])
def test_the_paper_cases_name_core_variables_only(case):
    """scenarios/<case>.toml's system and parameter sets: every connector, binding and
    parameter value is of a core variable, so a block built from the paper alone runs it."""
    data = tomllib.loads((SCENARIO_DIR / f"{case}.toml").read_text())
    system = read_system(SCENARIO_DIR / data["system"])
    assert "parameters" not in data
    for comp in system.components:
        iface = blocks.block(comp.contract[0]).interface
        names = {con.name for con in comp.connectors} | set(comp.parameters)
        assert names and all(iface.is_core(n) for n in names), (case, comp.name)
    for ssv in data["parameter_sets"]:
        for full in read_ssv(SCENARIO_DIR / ssv):
            comp, _, var = full.partition(".")
            assert blocks.block(system.component(comp).contract[0]).interface.is_core(var)


def test_every_case_runs_on_a_system_that_declares_what_it_sets():
    """vehicle_systems puts a case that sets an optional variable the vehicle's own system
    lacks on a system of its own (quadrotor_limited, ...), and the paper's cases on the
    quadrotor's."""
    systems = vehicle_systems(VEHICLES["quadrotor"], vehicle_cases(VEHICLES["quadrotor"]))
    assert systems["quadrotor"] == ({}, ["case_i", "case_ii", "case_iii"])
    assert systems["quadrotor_limited"][1] == ["case_iii_limited", "case_iii_limited_aw"]
    assert systems["quadrotor_limited"][0]["plant"] >= {"limits", "thrust_max"}
