"""Decentralized formations: the SSP system of N agents, each with its own plant, controller
and exosystem FMU instance, whose exosystems coordinate only through connections to their
neighbours in a communication graph.

The leader's exosystem tracks the reference (27); every follower's exosystem runs a
distributed observer of the leader's reference generator (exosystem/core.py), fed by the
generator states of the agents it listens to.  All virtual-structure copies therefore reach
consensus on one motion, and agent i's target is o_V + R_V b_i: its slot in the rigid
formation.  ``write_formation`` generates the system for any N, radius and graph, so nobody
writes a 21-component file by hand; the graph is checked first (unique names, a path from
the leader to every agent, at most 6 neighbours per agent).

The agents are of one vehicle class of the vehicle table (fltrack/ssp/vehicles.py,
``Formation.vehicle``; the quadrotor by default): its plant and controller blocks, its
values, its cases; a planar vehicle's formation lies in the x-y plane (every exosystem
planar, dimension = 2).
"""
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..exosystem.interface import GEN_GROUPS, N_PORTS
from .files import (ComponentDef, Connection, SspError, SystemDef, ssd_bytes, ssv_bytes,
                    write_files)
from .sets import FMU_SETS, PYTHON, fmu_source, set_folder, set_scenario_files
from .vehicles import (component_values, connectors_of, loop_connections, parameters_of, typed,
                       vector_values, vehicle_cases)

GRAPHS = ("wheel", "ring", "line", "star", "complete")
START = (-50.0, -50.0, -50.0)


class FormationError(SspError):
    """A formation that cannot be built; the message names the agent or edge at fault."""


@dataclass
class Formation:
    names: list                  # agent names; names[0] is the leader
    offsets: list                # b_i in the virtual body frame [m]
    listens: dict                # agent -> [agents it listens to], in port order
    radius: float = 10.0
    graph: str = "custom"
    start: tuple = START
    kappa: float = 5.0
    phase_error: float = 0.0
    extra: dict = field(default_factory=dict)
    #: the agents' vehicle class: a name in the vehicle table (fltrack/ssp/vehicles.py)
    vehicle: str = "quadrotor"

    @property
    def leader(self):
        return self.names[0]

    def components(self, agent):
        return f"{agent}_plant", f"{agent}_exosystem", f"{agent}_controller"


def polygon_offsets(n, radius):
    """Agent 0 at the centre, agents 1..n-1 on a regular polygon of the given radius in the
    virtual body's x-y plane."""
    out = [(0.0, 0.0, 0.0)]
    m = n - 1
    for k in range(m):
        a = 2.0 * math.pi * k / m
        out.append((radius * math.cos(a), radius * math.sin(a), 0.0))
    return out


def graph_edges(kind, names):
    """{agent: [agents it listens to]} for a named graph; names[0] is the leader, which
    listens to nobody."""
    lead, rest = names[0], names[1:]
    listens = {a: [] for a in names}
    if kind == "wheel":          # ring of the followers, and every follower hears the leader
        for i, a in enumerate(rest):
            listens[a] = [lead] + ([rest[i - 1], rest[(i + 1) % len(rest)]] if len(rest) > 2
                                   else [b for b in rest if b != a])
    elif kind == "ring":         # one ring through everybody; the leader only speaks
        ring = names
        for i, a in enumerate(ring[1:], start=1):
            listens[a] = [ring[i - 1]] + ([ring[(i + 1) % len(ring)]]
                                          if ring[(i + 1) % len(ring)] != lead else [])
    elif kind == "line":         # a path leader - a1 - a2 - ...
        for i, a in enumerate(names[1:], start=1):
            listens[a] = [names[i - 1]] + ([names[i + 1]] if i + 1 < len(names) else [])
    elif kind == "star":
        for a in rest:
            listens[a] = [lead]
    elif kind == "complete":
        for a in rest:
            listens[a] = [b for b in names if b != a]
    else:
        raise FormationError(f"unknown graph {kind!r}; choose one of {', '.join(GRAPHS)} or give "
                             "edges")
    return {a: list(dict.fromkeys(v)) for a, v in listens.items()}


def parse_edges(text, names):
    """'a0>a1, a1-a2' -> listens: 'x>y' means y listens to x, 'x-y' both ways."""
    listens = {a: [] for a in names}
    for item in filter(None, (s.strip() for s in text.split(","))):
        if ">" in item:
            src, dst = (s.strip() for s in item.split(">", 1))
            pairs = [(src, dst)]
        elif "-" in item:
            a, b = (s.strip() for s in item.split("-", 1))
            pairs = [(a, b), (b, a)]
        else:
            raise FormationError(f"edge {item!r}: write 'a>b' (b listens to a) or 'a-b' (both)")
        for src, dst in pairs:
            for n in (src, dst):
                if n not in listens:
                    raise FormationError(f"edge {item!r}: no agent named {n!r} "
                                         f"(agents: {', '.join(names)})")
            if src == dst:
                raise FormationError(f"edge {item!r}: an agent cannot listen to itself")
            if dst != names[0] and src not in listens[dst]:
                listens[dst].append(src)
    return listens


def make_formation(n=7, radius=10.0, graph="wheel", names=None, edges=None, kappa=5.0,
                   start=None, phase_error=0.0, vehicle="quadrotor"):
    """The formation of n agents of a vehicle class; start: the virtual structure's
    initial position (default START, in the x-y plane for a planar vehicle)."""
    v = _vehicle(vehicle)
    if start is None:
        start = START if v.dimension == 3 else (START[0], START[1], 0.0)
    if names is None:
        names = [f"a{i}" for i in range(n)]
    names = list(names)
    if len(names) != n:
        raise FormationError(f"{len(names)} names given for {n} agents")
    listens = parse_edges(edges, names) if edges else graph_edges(graph, names)
    f = Formation(names, polygon_offsets(n, radius), listens, radius,
                  "custom" if edges else graph, tuple(start), kappa, phase_error, vehicle=v.name)
    check_formation(f)
    return f


def check_formation(f):
    """Named errors for what would make a formation meaningless or unbuildable."""
    if not f.names:
        raise FormationError("a formation needs at least one agent")
    seen = set()
    for a in f.names:
        if a in seen:
            raise FormationError(f"duplicate agent name {a!r}: every agent needs its own name")
        if not a or not all(ch.isalnum() or ch == "_" for ch in a):
            raise FormationError(f"agent name {a!r}: use letters, digits and '_' only")
        seen.add(a)
    for a, srcs in f.listens.items():
        if a == f.leader and srcs:
            raise FormationError(f"the leader {a!r} tracks the reference and listens to nobody")
        if len(srcs) > N_PORTS:
            raise FormationError(f"agent {a!r} listens to {len(srcs)} agents; an exosystem has "
                                 f"{N_PORTS} neighbour ports")
    # every agent must hear the leader through some path
    reached, todo = {f.leader}, [f.leader]
    while todo:
        src = todo.pop()
        for a, srcs in f.listens.items():
            if src in srcs and a not in reached:
                reached.add(a)
                todo.append(a)
    lost = [a for a in f.names if a not in reached]
    if lost:
        raise FormationError(f"no path from the leader {f.leader!r} to {', '.join(lost)} in the "
                             "communication graph: they could never learn the reference")


def _initial_estimate(exo, phase_error):
    """A follower's first estimate of the leader's generator: the planned reference (27),
    phase_error radians late (0: the plan exactly).  Not zero: a zero estimate (hovering at
    the origin) asks the upside-down vehicles to climb at once, so the thrust must pass
    through zero, where the law is singular (measured; docs/formation.md)."""
    from ..exosystem import references as refs
    from ..exosystem.interface import INTERFACE
    get = lambda n: exo.get(n, INTERFACE.var(n).start)  # noqa: E731
    c = tuple(get(f"ref_center[{i}]") for i in (1, 2, 3))
    z = refs.builtin(get("reference"), c, get("ref_radius"), get("ref_rate"),
                     get("ref_phase") + phase_error, get("ref_climb_rate")).generator(0.0)
    out = {}
    for k, g in enumerate(GEN_GROUPS):
        out.update(vector_values(f"gen0_{g}", z[3 * k:3 * k + 3]))
    return out


def formation_system(f, fmu_dir="../../fmus", fmu_set=PYTHON):
    """The SystemDef: 3 components per agent, the loop wiring, the consensus wiring.
    Components declare connectors only for the variables that are connected or bound; their
    sources are the FMUs of fmu_set (sets.py)."""
    v = _vehicle(f.vehicle)
    ifaces, blocks = v.interfaces, v.blocks
    dim = sum(1 for x in ifaces["plant"].variables if x.group == v.start_position)
    comps, cons = [], []
    for a, b in zip(f.names, f.offsets):
        plant, exo, ctrl = f.components(a)
        # R_V(0) = R_r(0) = I; a planar plant's position has the first two elements
        start = tuple(s + bi for s, bi in zip(f.start, b))[:dim]
        leader = a == f.leader
        ports = {f"nbr{k + 1}_weight": 1.0 for k in range(len(f.listens[a]))}
        exo_values = {**component_values(v, "exosystem"), **vector_values("oV0_world", f.start),
                      **vector_values("br0", b), **vector_values("br1", b), **vector_values("bV0", b),
                      "leader": leader, "kappa": f.kappa, **ports}
        if not leader:
            exo_values.update(_initial_estimate(exo_values, f.phase_error))
        values = {"plant": {**component_values(v, "plant"), **vector_values(v.start_position, start)},
                  "exosystem": exo_values, "controller": component_values(v, "controller")}
        for comp, name in zip(("plant", "exosystem", "controller"), (plant, exo, ctrl)):
            comps.append(ComponentDef(name, fmu_source(fmu_dir, blocks[comp], fmu_set), Path(),
                                      connectors_of(ifaces[comp]),
                                      parameters_of(ifaces[comp], values[comp]),
                                      contract=(blocks[comp], ifaces[comp].version)))
        cons += loop_connections(v, plant, exo, ctrl)
    for a in f.names:
        for k, src in enumerate(f.listens[a], start=1):
            cons.append(Connection(f"{src}_exosystem", "coord_t", f"{a}_exosystem", f"nbr{k}_t"))
            for g in GEN_GROUPS:
                for i in (1, 2, 3):
                    cons.append(Connection(f"{src}_exosystem", f"coord_{g}[{i}]",
                                           f"{a}_exosystem", f"nbr{k}_{g}[{i}]"))
    used = {}
    for c in cons:
        used.setdefault(c.start_element, set()).add(c.start_connector)
        used.setdefault(c.end_element, set()).add(c.end_connector)
    for comp, iface in zip(comps, [ifaces[c] for c in ("plant", "exosystem", "controller")] * len(f.names)):
        # bind only what differs from the FMU's own start values, declare only what is used
        comp.parameters = {n: p for n, p in comp.parameters.items() if p.value != iface.var(n).start}
        keep = used.get(comp.name, set()) | set(comp.parameters)
        comp.connectors = [con for con in comp.connectors if con.name in keep]
    agents = "" if v.name == "quadrotor" else f" of {v.name}s"
    desc = (f"{len(f.names)}-agent formation{agents}, radius {f.radius:g} m, graph {f.graph}, leader "
            f"{f.leader}: decentralized virtual structure (Maithripala & Berg Fig. 5)")
    return SystemDef("formation", comps, cons, {}, 0.0, 40.0, description=desc)


def _vehicle(name):
    from .vehicles import vehicle
    try:
        return vehicle(name)
    except KeyError as exc:
        raise FormationError(str(exc.args[0])) from None


#: a formation's cases and the vehicle's case each is made of (the first it has): the
#: quadrotor's Section IV (i)-(iii), or a vehicle's own nominal/disturbed/mismatch
FORMATION_CASES = {"nominal": ("case_i", "nominal"), "disturbed": ("case_ii", "disturbed"),
                   "mismatch": ("case_iii", "mismatch")}


def formation_cases(f, g=1.0):
    """Per-case parameter values for every agent: nominal, disturbed (Section IV (ii)),
    mismatch (Section IV (iii)), from the vehicle's cases (FORMATION_CASES)."""
    own = vehicle_cases(_vehicle(f.vehicle))
    cases = {}
    for label, names in FORMATION_CASES.items():
        case = next((c for c in names if c in own), None)
        if case is None:
            continue
        values = {}
        for a in f.names:
            for full, val in own[case].items():
                comp, var = full.split(".", 1)
                values[f"{a}_{comp}.{var}"] = val
        cases[label] = values
    return cases


def interfaces_of(f):
    ifaces = _vehicle(f.vehicle).interfaces
    out = {}
    for a in f.names:
        plant, exo, ctrl = f.components(a)
        out.update({plant: ifaces["plant"], exo: ifaces["exosystem"], ctrl: ifaces["controller"]})
    return out


def formation_record(f):
    """What the formation plots need beyond the always-recorded positions."""
    rec = []
    for a in f.names:
        exo = f.components(a)[1]
        rec += [f"{exo}.vs_offset[{i}]" for i in (1, 2, 3)]
        rec += [f"{exo}.vs_R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
    return rec


def write_formation(folder, f, fmu_dir="../../fmus", scenario_dir=None, prefix="formation",
                    cases=("nominal", "disturbed", "mismatch"), force=False, unchanged=None,
                    fmu_sets=FMU_SETS):
    """Write SystemStructure.ssd and the cases' .ssv (nominal, disturbed, mismatch) into
    folder and, if scenario_dir is given, one scenario TOML per case there; for every other
    set of fmu_sets, its system in its own folder beside folder (formation_compiled/) and
    its scenarios (<prefix>_<case>_compiled.toml, sets.py).  Returns the paths.  Existing
    files with other content (the committed scenarios) are overwritten only with force
    (:func:`fltrack.ssp.files.write_files`)."""
    folder = Path(folder)
    # the sets the vehicle exists in (a vehicle of Python blocks only has no compiled twin)
    others = [s for s in _vehicle(f.vehicle).fmu_sets(fmu_sets) if s != PYTHON]
    files = {folder / "SystemStructure.ssd": ssd_bytes(formation_system(f, fmu_dir))}
    for fmu_set in others:
        files[set_folder(folder, fmu_set) / "SystemStructure.ssd"] = ssd_bytes(
            formation_system(f, fmu_dir, fmu_set))
    ifaces = interfaces_of(f)
    made = formation_cases(f)
    missing = [c for c in cases if c not in made]
    if missing:
        raise FormationError(f"vehicle {f.vehicle!r} has no case for {', '.join(missing)} "
                             f"(its cases give {', '.join(made) or 'none'})")
    for label, values in made.items():
        if label in cases:
            files[folder / f"{label}.ssv"] = ssv_bytes(label, typed(ifaces, values))
    if scenario_dir is not None:
        scenario_dir = Path(scenario_dir)
        sysrel = Path(os.path.relpath(folder.resolve(), scenario_dir.resolve()))
        rec = ",\n    ".join(f'"{r}"' for r in formation_record(f))
        for label in cases:
            files[scenario_dir / f"{prefix}_{label}.toml"] = (
                f'description = "{len(f.names)}-agent formation ({f.graph} graph, radius '
                f'{f.radius:g} m), {label}: every agent as {_case_text(f, label)}"\n'
                f'system = "{sysrel.as_posix()}/SystemStructure.ssd"\n'
                f'parameter_sets = ["{sysrel.as_posix()}/{label}.ssv"]\n\n'
                "[experiment]\nstart = 0.0\nstop = 40.0\nstep = 0.01\noutput_interval = 0.05\n"
                'algorithm = "gauss-seidel"\n\n'
                f"[record]\nvariables = [\n    {rec},\n]\n").encode()
        tomls = {p: data.decode() for p, data in files.items() if p.suffix == ".toml"}
        files.update(set_scenario_files(tomls, sysrel.as_posix(), fmu_sets=others,
                                        used=tuple(_vehicle(f.vehicle).blocks.values())))
    return write_files(files, force, unchanged)


_CASE_TEXT = {"nominal": "(i)", "disturbed": "(ii)", "mismatch": "(iii)"}


def _case_text(f, label):
    if f.vehicle == "quadrotor":
        return f"Section IV {_CASE_TEXT[label]}"
    return f"a {f.vehicle} of its {label} case"
