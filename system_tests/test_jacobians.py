"""The FMUs' Jacobians in the coupled ME master and in `fltrack linearize`, through real FMUs.

* The chain-rule Jacobian (fltrack/master/jacobian.py) of case (iii) -- the compiled plant and
  controller with exact directional derivatives, the Python exosystem by its own central
  differences; and the all-Python FMI 3 loop -- against central differences of the whole
  coupled right-hand side.  Bound 1e-6 relative to max |J|: the whole-system differences
  have truncation error ~ h^2 |F'''| with h ~ 6e-6 (1e-10 relative for O(1) third
  derivatives, times the law's large gains) and rounding ~ u |F| / h ~ 4e-11 |F|; measured
  9e-11.
* Radau with the FMUs' Jacobians reproduces the coupled-ME DOP853 result within 1e-4 m over
  5 s (the bound of test_model_exchange.test_radau_agrees: Radau at rtol = atol = 1e-8 on
  positions of up to 100 m).
* `fltrack linearize case_i_hover --at 10` finds the 15 eigenvalues of (s + 5)^5 per axis and
  the yaw-rate pole -k_Omega/I0_33 = -5 within p (31 eps)^(1/5) (fltrack/studies/linearize.py:
  a root of multiplicity 5 moves like eps^(1/5)); bad input gets a named error, exit 2, no
  traceback.
"""
import numpy as np
import pytest

from fltrack.cli import main
from fltrack.master import MeExperiment, ModelExchange
from fltrack.master.jacobian import central_differences
from fltrack.studies.linearize import EPS_EXACT, EPS_FD, pole_bound
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario
from fltrack.studies.verify import me_variant
from fltrack.testing import compiled_scenario


@pytest.fixture(scope="module")
def compiled_iii(fmus, fmus3, compiled_plant_fmu, compiled_controller_fmu, tmp_path_factory):
    return compiled_scenario(tmp_path_factory.mktemp("compiled_iii"), "case_iii")


def _at(toml, t_at, inspect):
    sc = load_scenario(toml)
    me = ModelExchange(me_variant(sc.system), sc.parameter_sets())
    ex = MeExperiment(0.0, 40.0, 0.1)
    return me, me.state_at(ex, t_at, lambda t, X: inspect(me, t, X))


@pytest.mark.parametrize("which", ["compiled", "python"])
def test_chain_rule_jacobian_of_the_real_fmus(which, compiled_iii, tmp_path):
    toml = compiled_iii if which == "compiled" else "case_iii"

    def inspect(me, t, X):
        return me.jacobian(t, X, "fmu"), central_differences(me.rhs, t, X), dict(
            (n, i.provides_derivatives) for n, i in me.instances.items())

    me, (J, Jfd, exact) = _at(toml, 2.0, inspect)
    assert exact == ({"plant": True, "exosystem": False, "controller": True}
                     if which == "compiled" else
                     {"plant": False, "exosystem": False, "controller": False})
    err = np.abs(J - Jfd).max() / np.abs(Jfd).max()
    print(f"{which}: max |J_chain - J_fd| / max |J| = {err:.3g}, max |J| = {np.abs(J).max():.4g}")
    assert err < 1e-6
    # the couplings are in it: the controller's states drive the plant's derivatives
    sl = {n: s for n, s in zip(me.coupling.order, me._slices)}
    assert np.abs(J[sl["plant"], sl["controller"]]).max() > 1.0
    st = me.jac_stats
    assert st.evaluations == 1 and (st.directional_calls > 0) == (which == "compiled")


def test_radau_with_fmu_jacobians_reproduces_the_coupled_me_result(compiled_iii, tmp_path):
    sc = load_scenario(compiled_iii)
    runs = {}
    for key, method, tol, jac in (("dop", "DOP853", 1e-10, "auto"), ("fmu", "Radau", 1e-8, "fmu"),
                                  ("fd", "Radau", 1e-8, "fd")):
        me = ModelExchange(me_variant(sc.system), sc.parameter_sets())
        r = me.run(MeExperiment(0.0, 5.0, 0.1, method, tol, tol, jacobian=jac),
                   tmp_path / f"{key}.csv")
        assert r.completed, r.error
        runs[key] = r
    o = {k: Results(r.csv_path).vector("plant.o_world") for k, r in runs.items()}
    d_fmu = float(np.abs(o["fmu"] - o["dop"]).max())
    d_fd = float(np.abs(o["fd"] - o["dop"]).max())
    s_fmu, s_fd = runs["fmu"].stats, runs["fd"].stats
    print(f"Radau fmu: {d_fmu:.3g} m, {s_fmu['njev']} Jacobians, {s_fmu['nfev']} RHS; "
          f"Radau fd: {d_fd:.3g} m, {s_fd['njev']} Jacobians, {s_fd['nfev']} RHS")
    assert d_fmu < 1e-4 and d_fd < 1e-4
    assert s_fmu["jacobian"] == "fmu" and s_fmu["njev"] > 0
    assert s_fmu["jacobian_evaluations"] == s_fmu["njev"] and s_fmu["jacobian_directional_calls"] > 0
    assert s_fd["jacobian"] == "fd" and s_fd["jacobian_evaluations"] == 0
    # scipy's own differences cost a whole right-hand side per state and Jacobian
    assert s_fd["nfev"] - s_fmu["nfev"] > 0.8 * 86 * s_fd["njev"]


def _loop_eigs(npz):
    data = np.load(npz)
    names = [str(n) for n in data["names"]]
    loop = [i for i, n in enumerate(names) if n.split(".")[0] in ("plant", "controller")]
    A = data["A"]
    assert not A[np.ix_([i for i in range(len(names)) if i not in loop], loop)].any()
    return np.linalg.eigvals(A[np.ix_(loop, loop)]), float(np.abs(data["dX"]).max())


def test_linearize_finds_the_pole_placement(fmus, fmus3, tmp_path, capsys):
    """Python FMUs (central differences): eps = EPS_FD + max|dX/dt| / p."""
    out = tmp_path / "lin.npz"
    assert main(["linearize", "case_i_hover", "--at", "10", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "plant.R: on SO(3), linearized in the tangent space" in text
    assert "an equilibrium" in text and ": 16 (expected 16)" in text
    assert "exogenous: exosystem.oV_world[1]" in text
    ev, dx = _loop_eigs(out)
    assert len(ev) == 17 and dx < 1e-8            # 12 plant tangent + 5 controller states
    bound = pole_bound(5.0, EPS_FD + dx / 5.0)
    dist = np.sort(np.abs(ev + 5.0))
    print(f"16 nearest -5 within {dist[15]:.3g} (bound {bound:.3g}); yaw angle {dist[16]:.3g} away")
    assert dist[15] <= bound and abs(dist[16] - 5.0) < 1e-6      # the free yaw angle: 0


def test_linearize_with_exact_derivatives(fmus, fmus3, compiled_plant_fmu,
                                          compiled_controller_fmu, tmp_path, capsys):
    toml = compiled_scenario(tmp_path / "c", "case_i_hover")
    out = tmp_path / "lin.npz"
    assert main(["linearize", str(toml), "--at", "10", "--rtol", "1e-12", "--atol", "1e-12",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "plant: 12 states [0:12], partial derivatives by exact directional derivatives" in text
    assert ": 16 (expected 16)" in text
    ev, dx = _loop_eigs(out)
    bound = pole_bound(5.0, EPS_EXACT + dx / 5.0)
    dist = np.sort(np.abs(ev + 5.0))
    print(f"exact: 16 nearest -5 within {dist[15]:.3g} (bound {bound:.3g})")
    assert dist[15] <= bound


def test_linearize_off_equilibrium_says_so(fmus, fmus3, capsys):
    assert main(["linearize", "case_i", "--at", "10"]) == 0
    assert "NOT an equilibrium" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["case_nope", "--at", "1"], "scenario 'case_nope' not found"),
    (["case_i_hover", "--at", "25"], "--at 25.0: outside the run of scenario 'case_i_hover' (0 .. 20 s)"),
    (["case_i_hover", "--at", "-1"], "outside the run"),
    (["case_i_hover", "--at", "0", "--out", "lin.txt"], "--out lin.txt: write .npz or .csv"),
    (["case_i_hover", "--at", "5", "--set", "controller.f_min=1.2"],
     "the run stopped before t = 5 s: component 'controller'"),
])
def test_linearize_bad_input(fmus, fmus3, capsys, args, message):
    assert main(["linearize", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_me_component_in_the_cosimulation_uses_its_fmus_jacobian(compiled_iii, tmp_path,
                                                                  monkeypatch):
    """[components.plant] interface = "me", method = "Radau": the co-simulation master
    integrates the compiled plant's ME interface over each step with the plant's own exact
    Jacobian (states only: its inputs are held over the step), or with scipy's differences;
    the two agree to rounding (1e-9 m: both are Radau at rtol 1e-9 from the same states)."""
    from dataclasses import replace

    from fltrack.master import CoSimulation
    from fltrack.master.model_exchange import MeCsInstance
    from fltrack.studies.scenario import with_options
    calls = []
    original = MeCsInstance.jacobian

    def counted(self, t, X, mode="fmu", central=True):
        calls.append(mode)
        return original(self, t, X, mode, central)

    monkeypatch.setattr(MeCsInstance, "jacobian", counted)
    sc = with_options(load_scenario(compiled_iii), stop=1.0)
    o = {}
    for jac in ("fmu", "fd"):
        calls.clear()
        opts = {"interface": "me", "method": "Radau", "rtol": 1e-9, "atol": 1e-9, "jacobian": jac}
        sc2 = replace(sc, components={"plant": opts})
        sim = CoSimulation(sc2.system, sc2.parameter_sets(), [], **sc2.master_options())
        r = sim.run(sc2.experiment, tmp_path / f"{jac}.csv")
        assert r.completed, r.error
        o[jac] = Results(r.csv_path).vector("plant.o_world")
        assert (len(calls) > 50) == (jac == "fmu") and set(calls) <= {"fmu"}
    assert np.abs(o["fmu"] - o["fd"]).max() < 1e-9


@pytest.mark.parametrize("method", ["LSODA", "BDF"])
def test_run_model_exchange_reports_the_jacobian(fmus, fmus3, tmp_path, capsys, method):
    """`fltrack run --model-exchange --method M`: the Jacobian mode and counts in summary.json
    (plain ints: LSODA's own counters are numpy ints) and on the screen."""
    import json
    assert main(["run", "case_iii", "--stop-time", "0.5", "--model-exchange", "--method", method,
                 "--rtol", "1e-8", "--atol", "1e-8", "--no-plots", "--quiet",
                 "--out", str(tmp_path)]) == 0
    solver = json.loads((tmp_path / "summary.json").read_text())["solver"]
    assert solver["jacobian"] == "fmu" and isinstance(solver["njev"], int)
    assert solver["njev"] == solver["jacobian_evaluations"]
    assert f"solver: {method}," in capsys.readouterr().out
