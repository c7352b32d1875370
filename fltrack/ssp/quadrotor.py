"""Generate SSP systems from the block interfaces (nobody writes them by hand).

The quadrotor is VEHICLES["quadrotor"] (:data:`QUADROTOR`, registered here; vehicle_base.py:
the generic wiring).
``quadrotor_system()`` is the paper's Section IV loop: plant, exosystem and controller with
every measured output wired to the controller and the controller's thrust and torques to the
plant; its bindings hold the values common to cases (i)-(iii), and it names core
variables only (the contract tiers: fltrack/contract.py).  ``paper_cases()`` are the
per-case parameter sets.  ``write_quadrotor(folder)`` writes SystemStructure.ssd and
case_i/ii/iii.ssv, and beside it the systems of the cases that set optional variables
(``SYSTEMS``: quadrotor_limited/, quadrotor_general/, quadrotor_hover/); the committed
copies under scenarios/ are checked against this generator by a test.
"""
import math
from pathlib import Path

from .. import blocks
from . import vehicle_base
from .files import ssd_bytes
from .sets import FMU_SETS, PYTHON
# the generic helpers, imported from here by older code (formation.py, tests)
from .vehicle_base import (Vehicle, connectors_of, parameters_of, register, typed,  # noqa: F401
                           vector_values, wire)

PLANT = blocks.block("plant").interface
EXOSYSTEM = blocks.block("exosystem").interface
CONTROLLER = blocks.block("controller").interface

#: plant outputs measured by the controller, and exosystem outputs it tracks
MEASUREMENTS = ("o_world", "R", "v_world", "Omega_body")
TARGET = ("target_pos", "target_vel", "target_acc", "target_jerk", "target_snap")
COMMANDS = ("thrust", "torque_body")

UPSIDE_DOWN = (1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)


def _mat(name, m):
    return {f"{name}[{i + 1},{j + 1}]": float(m[3 * i + j]) for i in range(3) for j in range(3)}


def _inertia(name, diag):
    return {f"{name}[1,1]": diag[0], f"{name}[2,2]": diag[1], f"{name}[3,3]": diag[2],
            f"{name}[1,2]": 0.0, f"{name}[1,3]": 0.0, f"{name}[2,3]": 0.0}


#: Section IV values common to the three cases (g = 1, M0 = 1, I0 = diag(1, 1, 2), ...).
#: Choices the paper leaves open are marked; docs/math.md gives the reasons.
SECTION_IV = {
    "plant": {
        "M": 1.0, **_inertia("I", (1.0, 1.0, 2.0)), "g": 1.0,
        **vector_values("o0_world", (-50.0, -50.0, -50.0)), **_mat("R0", UPSIDE_DOWN),
        **vector_values("V0_body", (0.0, 0.0, 0.0)), **vector_values("Omega0_body", (0.0, 0.0, 0.0)),
        "max_substep": 0.01,
        **vector_values("dist_accel_world", (0.0, 0.0, 0.0)), **vector_values("dist_angaccel_body", (0.0, 0.0, 0.0)),
    },
    "exosystem": {
        "k1": 10.0, "k2": 10.0, "kv": 0.5, "kp": 0.5,
        "reference": 1, **vector_values("ref_center", (0.0, 0.0, 0.0)), "ref_radius": 50.0,
        "ref_rate": 1.0, "ref_phase": 0.0,
        # choice: the virtual structure starts at rest at the vehicle
        **vector_values("oV0_world", (-50.0, -50.0, -50.0)), **vector_values("VV0_world", (0.0, 0.0, 0.0)),
        **vector_values("chiV0_world", (0.0, 0.0, 0.0)), **vector_values("chiV0_rate_world", (0.0, 0.0, 0.0)),
    },
    "controller": {
        "M0": 1.0, **_inertia("I0", (1.0, 1.0, 2.0)), "g": 1.0,
        "pole": 5.0, "use_coefficients": False,
        "k_Omega": 10.0,           # choice: yaw pole at p, k_Omega = p I0_33
        "f0": 1.5,                 # paper: f/M_A = 1.5 g; choice: M_A, see paper_cases()
        "f0_rate": 0.0, **vector_values("yI0", (0.0, 0.0, 0.0)),  # choice: int(y)(0) = 0
        "f_min": 1e-3, "max_substep": 0.01,
    },
}

DISTURBED = {**{f"plant.{k}": v for k, v in vector_values("dist_accel_world", (2.0, 0.0, 0.0)).items()},
             **{f"plant.{k}": v for k, v in vector_values("dist_angaccel_body", (2.0, 2.0, 2.0)).items()}}
UNDISTURBED = {**{f"plant.{k}": v for k, v in vector_values("dist_accel_world", (0.0, 0.0, 0.0)).items()},
               **{f"plant.{k}": v for k, v in vector_values("dist_angaccel_body", (0.0, 0.0, 0.0)).items()}}


def _case(mass_factor, disturbed, g=1.0):
    M = 1.0 * mass_factor
    values = {"plant.M": M,
              **{f"plant.{k}": v for k, v in _inertia("I", tuple(mass_factor * d for d in (1.0, 1.0, 2.0))).items()},
              **(DISTURBED if disturbed else UNDISTURBED),
              # the paper gives chi_u(0) = f(0)/M_A = 1.5 g for the vehicle itself
              "controller.f0": 1.5 * g * M}
    return values


def general_case():
    """The generalized tracking problem (1) for one vehicle: the virtual structure turns at
    0.2 rad/s about its e3 axis and the target is the point b_r of it, moving from (5, 0, 0)
    to (8, 3, 0) m during [5, 10] s; the vehicle starts upside down at that point."""
    b0 = (5.0, 0.0, 0.0)
    return {"exosystem.Rr_rate": 0.2, **{f"exosystem.{k}": v for k, v in vector_values("Rr_axis", (0.0, 0.0, 1.0)).items()},
            **{f"exosystem.{k}": v for k, v in vector_values("br0", b0).items()},
            **{f"exosystem.{k}": v for k, v in vector_values("br1", (8.0, 3.0, 0.0)).items()},
            "exosystem.br_t0": 5.0, "exosystem.br_duration": 5.0,
            **{f"exosystem.{k}": v for k, v in vector_values("bV0", b0).items()},
            **{f"plant.{k}": v for k, v in vector_values("o0_world", (-50.0 + b0[0], -50.0, -50.0)).items()}}


#: case (iii) with actuator limits (docs/actuators.md derives every number): the thrust box
#: [0.1 M_A g, 2 M_A g_earth] (2x hover thrust of a real vehicle, as an acceleration
#: f_max/M_A = 2 x 9.81 m/s^2 against the paper's pole), |tau_1,2| <= l f_max with the arm
#: l = sqrt(2 I_A11/M_A), |tau_3| <= 2 I_A33 |Delta_T3| (twice the yaw disturbance's torque)
LIMITED_THRUST = (0.2, 2.0 * 2.0 * 9.81)
LIMITED_TORQUE = (math.sqrt(2.0 * 2.0 / 2.0) * LIMITED_THRUST[1],) * 2 + (2.0 * 4.0 * 2.0,)
#: the reference the limits allow: the paper's circle at 0.1 rad/s (at 1 rad/s it needs
#: r w^2 = 50 m/s^2), the virtual structure on it from the start and the vehicle, upside
#: down at rest, LIMITED_OFFSET m beside it (the paper's start needs 43 m/s^2 at once)
LIMITED_RATE = 0.1
LIMITED_OFFSET = 2.0


def limited_case(anti_windup):
    """Case (iii) with the actuator limits in the plant and, if anti_windup, the
    controller's conditional integration with the same (nominal) limits."""
    r = SECTION_IV["exosystem"]["ref_radius"]
    start = (r, 0.0, 0.0)
    limits = {"thrust_min": LIMITED_THRUST[0], "thrust_max": LIMITED_THRUST[1],
              **vector_values("torque_max", LIMITED_TORQUE)}
    return {**_case(2.0, True),
            "plant.limits": True, **{f"plant.{k}": v for k, v in limits.items()},
            **{f"plant.{k}": v for k, v in vector_values(
                "o0_world", (start[0] - LIMITED_OFFSET, 0.0, 0.0)).items()},
            "exosystem.ref_rate": LIMITED_RATE,
            **{f"exosystem.{k}": v for k, v in vector_values("oV0_world", start).items()},
            **{f"exosystem.{k}": v for k, v in vector_values(
                "VV0_world", (0.0, r * LIMITED_RATE, 0.0)).items()},
            "controller.anti_windup": 1 if anti_windup else 0,
            **{f"controller.{k}": v for k, v in limits.items()}}


def paper_cases():
    """{case name: {"component.variable": value}} for Section IV (i)-(iii)."""
    return {"case_i": _case(1.0, False), "case_ii": _case(1.0, True), "case_iii": _case(2.0, True)}


def loop_connections(plant="plant", exo="exosystem", ctrl="controller"):
    return vehicle_base.loop_connections(QUADROTOR, plant, exo, ctrl)


def quadrotor_system(fmu_dir="../../fmus", fmu_set=PYTHON):
    """The Section IV loop (VEHICLES["quadrotor"]); its components' sources are the FMUs of
    fmu_set (sets.py)."""
    return vehicle_base.vehicle_system(QUADROTOR, fmu_dir, fmu_set)


def hover_case():
    """On top of case (i): the hover reference (kind 2) at the start point and an upright
    start, so that the closed loop settles on an equilibrium (case_i_hover.toml says why)."""
    return {"exosystem.reference": 2,
            **{f"exosystem.{k}": v for k, v in vector_values("ref_center", (-50.0, -50.0, -50.0)).items()},
            "plant.R0[1,1]": 1.0, "plant.R0[2,2]": 1.0, "plant.R0[3,3]": 1.0}


def cases():
    """The parameter sets of the quadrotor's systems: Section IV (i)-(iii) (core variables
    only: scenarios/quadrotor), the general case (the exosystem's turning frame and offset),
    case (iii) with actuator limits, without and with anti-windup, and the hover reference
    (each on the system SYSTEMS names, which declares what it sets)."""
    return {**paper_cases(), "general": general_case(),
            "case_iii_limited": limited_case(False), "case_iii_limited_aw": limited_case(True),
            "hover": hover_case()}


#: the systems of the cases that use optional extensions (vehicle_base.vehicle_systems):
#: scenarios/quadrotor_<name>/; the paper's cases (i)-(iii) run on scenarios/quadrotor
SYSTEMS = {"general": "general", "case_iii_limited": "limited", "case_iii_limited_aw": "limited",
           "hover": "hover"}


INTERFACES = {"plant": PLANT, "exosystem": EXOSYSTEM, "controller": CONTROLLER}

#: the vehicle table's entry (fltrack/ssp/vehicles.py)
QUADROTOR = register(
    Vehicle("quadrotor", plant="plant", controller="controller", dimension=3,
            measurements=MEASUREMENTS, commands=COMMANDS, target=TARGET,
            force="thrust", torque="torque_body", defaults=SECTION_IV,
            description="Maithripala & Berg Section IV: one quadrotor tracking (27)",
            nominal="case_i"),
    cases, SYSTEMS)


def write_quadrotor(folder, fmu_dir="../../fmus", fmu_sets=FMU_SETS):
    """Write SystemStructure.ssd and case_*.ssv into folder (the paper's cases, core
    variables only), the systems of the cases that use optional extensions beside it
    (quadrotor_limited/, ...: SYSTEMS), and each system of every other set of fmu_sets into
    its own folder beside it (quadrotor_compiled/SystemStructure.ssd: only the sources
    differ; the .ssv sets are shared); returns the paths."""
    return vehicle_base.write_vehicle(folder, QUADROTOR, cases(), fmu_dir, fmu_sets)


def write_quadrotor_scenarios(scenario_dir, source_dir=blocks.SCENARIO_DIR, fmu_sets=FMU_SETS):
    """The set variants (case_iii_compiled.toml, ...) of source_dir's scenarios on the
    quadrotor's systems (quadrotor/SystemStructure.ssd: case_i, case_ii, case_iii;
    quadrotor_general/, quadrotor_limited/, quadrotor_hover/: written by hand), written into
    scenario_dir, which holds the system folders and their set folders; returns the paths."""
    return vehicle_base.write_vehicle_scenarios(scenario_dir, QUADROTOR,
                                            source_dir, fmu_sets)


# ------------------------------------------------------------------ the independent C plant
#: the C plant (plant/quadrotor_c/, built by fltrack.build.c_plant) swapped in for the Python plant
C_PLANT_FMU = "c_plant.fmu"
#: scenario name -> (parameter set of a quadrotor system, description)
C_PLANT_CASES = {
    "case_i_cplant": ("case_i", "Section IV case (i) with the independent C plant "
                                "(fmus/c_plant.fmu): nominal model, no disturbances"),
    "case_iii_cplant": ("case_iii", "Section IV case (iii) with the independent C plant "
                                    "(fmus/c_plant.fmu): M = 2 M0, I = 2 I0 and the "
                                    "disturbances of case (ii)"),
    "case_iii_limited_aw_cplant": ("case_iii_limited_aw",
                                   "case (iii) with actuator limits and anti-windup "
                                   "(docs/actuators.md) with the independent C plant "
                                   "(fmus/c_plant.fmu), its own saturation"),
}


def _system_of(case):
    """(system folder name, used) of the quadrotor system case runs on."""
    for name, (used, members) in vehicle_base.vehicle_systems(QUADROTOR,
                                                           cases()).items():
        if case in members:
            return name, used
    raise KeyError(f"no quadrotor case {case!r}")


def quadrotor_c_system(fmu_dir="../../fmus", used=None):
    """quadrotor_system() (with the optional variables used declares) with the plant
    component's source replaced by the C plant: the only difference (connectors, bindings
    and connections are the contract's, by name)."""
    from dataclasses import replace
    sysdef = vehicle_base.vehicle_system(QUADROTOR, fmu_dir, used=used)
    comps = [replace(c, source=f"{fmu_dir}/{C_PLANT_FMU}") if c.name == "plant" else c
             for c in sysdef.components]
    return replace(sysdef, components=comps)


def write_quadrotor_c(folder, scenario_dir=None, fmu_dir="../../fmus", case_dir=None):
    """Write folder/SystemStructure.ssd (the Section IV loop with the C plant) and, for a
    case of C_PLANT_CASES on another quadrotor system (quadrotor_limited/), that system with
    the C plant in the folder beside (quadrotor_c_limited/); if scenario_dir is given, the
    scenario TOMLs of C_PLANT_CASES there, which use the parameter sets <case>.ssv of the
    quadrotor systems beside case_dir (default: folder's sibling "quadrotor").  Returns the
    paths."""
    import os
    folder = Path(folder)
    case_dir = Path(case_dir) if case_dir is not None else folder.parent / "quadrotor"
    systems = {}
    for name, (case, _) in C_PLANT_CASES.items():
        system, used = _system_of(case)
        systems.setdefault(system, (used, []))[1].append(name)
    paths, where = [], {}
    for system, (used, names) in systems.items():
        suffix = system[len("quadrotor"):]
        sysdir = folder.with_name(folder.name + suffix)
        sysdir.mkdir(parents=True, exist_ok=True)
        ssd = sysdir / "SystemStructure.ssd"
        ssd.write_bytes(ssd_bytes(quadrotor_c_system(fmu_dir, used)))
        paths.append(ssd)
        for n in names:
            where[n] = (sysdir, case_dir.with_name(case_dir.name + suffix))
    if scenario_dir is not None:
        scenario_dir = Path(scenario_dir)
        scenario_dir.mkdir(parents=True, exist_ok=True)
        for name, (case, description) in C_PLANT_CASES.items():
            sysdir, cdir = where[name]
            sysrel = Path(os.path.relpath(sysdir.resolve(), scenario_dir.resolve())).as_posix()
            caserel = Path(os.path.relpath(cdir.resolve(), scenario_dir.resolve())).as_posix()
            toml = scenario_dir / f"{name}.toml"
            toml.write_text(
                f'description = "{description}"\n'
                f'system = "{sysrel}/SystemStructure.ssd"\n'
                f'parameter_sets = ["{caserel}/{case}.ssv"]\n\n'
                "[experiment]\nstart = 0.0\nstop = 40.0\nstep = 0.01\noutput_interval = 0.05\n"
                'algorithm = "gauss-seidel"\n')
            paths.append(toml)
    return paths
