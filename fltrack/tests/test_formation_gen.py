"""The formation generator: graphs, checks, the generated system."""
import pytest

from fltrack.ssp.formation import (FormationError, formation_cases, formation_system,
                                  make_formation)
from fltrack.master.model_info import model_info_from_interface
from fltrack.master.wiring import check_coupling
from fltrack.ssp import Parameter, component_parameters
from fltrack.ssp.quadrotor import CONTROLLER, EXOSYSTEM, PLANT


def test_wheel_of_seven():
    f = make_formation()
    assert f.leader == "a0" and f.listens["a0"] == []
    assert f.listens["a1"] == ["a0", "a6", "a2"] and f.listens["a4"] == ["a0", "a3", "a5"]
    assert f.offsets[1] == (10.0, 0.0, 0.0)
    assert abs(f.offsets[4][0] + 10.0) < 1e-12


@pytest.mark.parametrize("graph", ["wheel", "ring", "line", "star", "complete"])
def test_every_named_graph_reaches_everybody(graph):
    f = make_formation(5, 8.0, graph)
    assert all(f.listens[a] for a in f.names[1:])


def test_edges_and_errors():
    f = make_formation(3, edges="a0>a1,a1-a2")
    assert f.listens == {"a0": [], "a1": ["a0", "a2"], "a2": ["a1"]}
    with pytest.raises(FormationError, match="no agent named 'a9'"):
        make_formation(3, edges="a0>a9")
    with pytest.raises(FormationError, match="listens to 8 agents"):
        make_formation(9, graph="complete")
    with pytest.raises(FormationError, match="unknown graph 'tree'"):
        make_formation(3, graph="tree")
    with pytest.raises(FormationError, match="letters, digits"):
        make_formation(2, names=["lead", "a.b"])


def test_generated_system_passes_the_masters_checks():
    f = make_formation(4, 10.0, "ring", phase_error=0.5)
    system = formation_system(f, "fmus")
    assert len(system.components) == 12
    infos = {}
    for c in system.components:
        iface = {"plant": PLANT, "exosystem": EXOSYSTEM, "controller": CONTROLLER}[c.name.split("_")[-1]]
        infos[c.name] = model_info_from_interface(iface)
    # with its nominal case's values, as a run has them (the .ssv binds the plants'
    # disturbance inputs, core inputs that an undriven input check refuses unbound)
    nominal = {k: Parameter({bool: "Boolean", int: "Integer"}.get(type(v), "Real"), v)
               for k, v in formation_cases(f)["nominal"].items()}
    coupling = check_coupling(system, infos, component_parameters(system, [nominal]))
    # the exosystems feed through nothing from their neighbours: no algebraic loop in the ring
    assert coupling.order.index("a1_controller") > coupling.order.index("a1_exosystem")
    params = component_parameters(system)
    assert params["a2_exosystem"]["leader"].value is False
    assert params["a2_exosystem"]["nbr2_weight"].value == 1.0
    assert "leader" not in params["a0_exosystem"]          # the default (true) is not restated
