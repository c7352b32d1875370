"""Generate SSP systems from the block interfaces (nobody writes them by hand).

The quadrotor is VEHICLES["quadrotor"] (vehicles.py: the generic wiring).
``quadrotor_system()`` is the paper's Section IV loop: plant, exosystem and controller with
every measured output wired to the controller and the controller's thrust and torques to the
plant; its bindings hold the values common to cases (i)-(iii).  ``paper_cases()`` are the
per-case parameter sets.  ``write_quadrotor(folder)`` writes SystemStructure.ssd and
case_i/ii/iii.ssv; the committed copies under scenarios/quadrotor are checked against this
generator by a test.
"""
from pathlib import Path

from .. import blocks
from . import vehicles
from .files import ssd_bytes
from .sets import FMU_SETS, PYTHON
# the generic helpers, imported from here by older code (formation.py, tests)
from .vehicles import connectors_of, parameters_of, typed, vector_values, wire  # noqa: F401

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


def paper_cases():
    """{case name: {"component.variable": value}} for Section IV (i)-(iii)."""
    return {"case_i": _case(1.0, False), "case_ii": _case(1.0, True), "case_iii": _case(2.0, True)}


def loop_connections(plant="plant", exo="exosystem", ctrl="controller"):
    return vehicles.loop_connections(vehicles.vehicle("quadrotor"), plant, exo, ctrl)


def quadrotor_system(fmu_dir="../../fmus", fmu_set=PYTHON):
    """The Section IV loop (VEHICLES["quadrotor"]); its components' sources are the FMUs of
    fmu_set (sets.py)."""
    return vehicles.vehicle_system(vehicles.vehicle("quadrotor"), fmu_dir, fmu_set)


def cases():
    """The parameter sets of scenarios/quadrotor: Section IV (i)-(iii) and the general case."""
    return {**paper_cases(), "general": general_case()}


INTERFACES = {"plant": PLANT, "exosystem": EXOSYSTEM, "controller": CONTROLLER}


def write_quadrotor(folder, fmu_dir="../../fmus", fmu_sets=FMU_SETS):
    """Write SystemStructure.ssd and case_*.ssv into folder, and the system of every other
    set of fmu_sets into its own folder beside it (quadrotor_compiled/SystemStructure.ssd:
    only the sources differ; the .ssv sets are shared); returns the paths."""
    return vehicles.write_vehicle(folder, vehicles.vehicle("quadrotor"), cases(), fmu_dir, fmu_sets)


def write_quadrotor_scenarios(scenario_dir, source_dir=blocks.SCENARIO_DIR, fmu_sets=FMU_SETS):
    """The set variants (case_iii_compiled.toml, ...) of source_dir's scenarios on
    quadrotor/SystemStructure.ssd (case_i, case_ii, case_iii, general: written by hand),
    written into scenario_dir, which holds quadrotor/ and its set folders; returns the paths."""
    from .sets import scenarios_on, write_set_scenarios
    return write_set_scenarios(scenarios_on(source_dir, "quadrotor"), "quadrotor",
                               out_dir=scenario_dir, fmu_sets=[s for s in fmu_sets if s != PYTHON])


# ------------------------------------------------------------------ the independent C plant
#: the C plant (c_plant/, built by fltrack.build.c_plant) swapped in for the Python plant
C_PLANT_FMU = "c_plant.fmu"
#: scenario name -> (parameter set of scenarios/quadrotor, description)
C_PLANT_CASES = {
    "case_i_cplant": ("case_i", "Section IV case (i) with the independent C plant "
                                "(fmus/c_plant.fmu): nominal model, no disturbances"),
    "case_iii_cplant": ("case_iii", "Section IV case (iii) with the independent C plant "
                                    "(fmus/c_plant.fmu): M = 2 M0, I = 2 I0 and the "
                                    "disturbances of case (ii)"),
}


def quadrotor_c_system(fmu_dir="../../fmus"):
    """quadrotor_system() with the plant component's source replaced by the C plant: the
    only difference (connectors, bindings and connections are the contract's, by name)."""
    from dataclasses import replace
    sysdef = quadrotor_system(fmu_dir)
    comps = [replace(c, source=f"{fmu_dir}/{C_PLANT_FMU}") if c.name == "plant" else c
             for c in sysdef.components]
    return replace(sysdef, components=comps)


def write_quadrotor_c(folder, scenario_dir=None, fmu_dir="../../fmus", case_dir=None):
    """Write folder/SystemStructure.ssd (the Section IV loop with the C plant) and, if
    scenario_dir is given, the scenario TOMLs of C_PLANT_CASES there, which use the
    parameter sets case_*.ssv of case_dir (default: folder's sibling "quadrotor").  Returns
    the paths."""
    import os
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(ssd_bytes(quadrotor_c_system(fmu_dir)))
    paths = [ssd]
    if scenario_dir is not None:
        scenario_dir = Path(scenario_dir)
        scenario_dir.mkdir(parents=True, exist_ok=True)
        case_dir = Path(case_dir) if case_dir is not None else folder.parent / "quadrotor"
        sysrel = Path(os.path.relpath(folder.resolve(), scenario_dir.resolve())).as_posix()
        caserel = Path(os.path.relpath(case_dir.resolve(), scenario_dir.resolve())).as_posix()
        for name, (case, description) in C_PLANT_CASES.items():
            toml = scenario_dir / f"{name}.toml"
            toml.write_text(
                f'description = "{description}"\n'
                f'system = "{sysrel}/SystemStructure.ssd"\n'
                f'parameter_sets = ["{caserel}/{case}.ssv"]\n\n'
                "[experiment]\nstart = 0.0\nstop = 40.0\nstep = 0.01\noutput_interval = 0.05\n"
                'algorithm = "gauss-seidel"\n')
            paths.append(toml)
    return paths
