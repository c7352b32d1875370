"""Events in the coupled ME master: time events, step events, the event iteration across
connected FMUs and state events, with hand-written C fixtures compiled here
(system_tests/fixtures/): `ticker` (FMI 2.0: dx/dt = u; a time event every T samples x and
u; a completed step with x >= x_reset asks for an event that sets x back to 0) and `ball`
(a bouncing ball with the event indicator z = h; FMI 2.0 and 3.0 from one library).
fltrack's own models have no events, so without these fixtures the master's event handling
would be untested.

Bounds: with a constant u the ticker's solution between events is linear, which every
Runge-Kutta method integrates exactly, so the recorded x must equal u (t - t_reset) to
rounding (1e-12); time events must be hit exactly (the solver is stopped there, not
interpolated over); a reset must come at the first step end with x >= x_reset, so x before
it lies in [x_reset, x_reset + u max_step].  The ball's bounds are at its tests.
"""
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fltrack.master import MeExperiment, ModelExchange
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario
from fltrack.ssp import ComponentDef, Connection, Parameter, SystemDef
from fltrack.studies.verify import me_variant
from fltrack.testing import build_fixture as _build_fixture

FIXTURES = Path(__file__).parent / "fixtures"
T, X_RESET, MAX_STEP = 0.35, 0.455, 0.01


def build_fixture(name, folder, fmi3=False):
    return _build_fixture(FIXTURES / name, folder, fmi3)


@pytest.fixture(scope="module")
def ticker(tmp_path_factory):
    return build_fixture("ticker", tmp_path_factory.mktemp("ticker"))


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    return build_fixture("ball", tmp_path_factory.mktemp("ball"))


@pytest.fixture(scope="module")
def ball3(tmp_path_factory):
    return build_fixture("ball", tmp_path_factory.mktemp("ball3"), fmi3=True)


def system(comps, connections=()):
    return SystemDef("events", [ComponentDef(n, str(p), p) for n, p in comps],
                     [Connection(*c) for c in connections])


def real(values):
    """An SSP parameter set {"component.variable": Parameter} of Real values."""
    return {k: Parameter("Real", float(v), origin="test") for k, v in values.items()}


OUTPUTS = ("x", "x_at_tick", "u_at_tick", "ticks", "t_tick", "resets", "t_reset")


def outputs(*names):
    return [f"{n}.{v}" for n in names for v in OUTPUTS]


def run(sysdef, tmp_path, stop=2.0, record=(), params=None, **ex):
    names = [c.name for c in sysdef.components if Path(c.path).stem == "ticker"]
    me = ModelExchange(sysdef, [real(params)] if params else [], outputs(*names) + list(record))
    result = me.run(MeExperiment(0.0, stop, 0.1, max_step=ex.pop("max_step", MAX_STEP), **ex),
                    tmp_path / "events.csv")
    return result, (Results(result.csv_path) if result.rows else None)


def resets_of(res, name="ticker"):
    return sorted(set(res[f"{name}.t_reset"]) - {0.0})


def test_fixtures_are_valid_fmus(ticker, ball, ball3):
    for fmu, binary in ((ticker, "linux64/ticker"), (ball, "linux64/ball"),
                        (ball3, "x86_64-linux/ball")):
        assert validate_fmu(str(fmu)) == [], fmu
        with zipfile.ZipFile(fmu) as zf:
            assert f"binaries/{binary}.so" in zf.namelist()


def test_time_and_step_events(ticker, tmp_path):
    result, res = run(system([("ticker", ticker)]), tmp_path,
                      params={"ticker.T": T, "ticker.x_reset": X_RESET})
    assert result.completed, result.error
    t = res.time
    x, t_reset = res["ticker.x"], res["ticker.t_reset"]
    # between events x = u (t - t_reset), u = 1: the states were re-read after each reset
    assert np.abs(x - (t - t_reset)).max() <= 1e-12
    # step events: the first completed step with x >= x_reset, at most max_step late
    resets = resets_of(res)
    gaps = np.diff([0.0] + resets)
    assert len(resets) == 4 and np.all(gaps >= X_RESET - 1e-12) and np.all(gaps <= X_RESET + MAX_STEP + 1e-12), gaps
    assert res["ticker.resets"][-1] == len(resets)
    # time events at k T exactly; a row at a tick's time (0.7 s, 1.4 s) holds the count
    # before the tick (one row per time: the left limit)
    ticks, t_tick = res["ticker.ticks"], res["ticker.t_tick"]
    assert np.array_equal(ticks, np.floor((t + 1e-9) / T) - (np.abs(t / T - np.round(t / T)) < 1e-9) * (t > 0))
    done = ticks > 0
    assert np.abs(t_tick[done] - ticks[done] * T).max() <= 1e-12
    # x sampled at the tick: the tick time minus the last reset before it
    for tk, xk in zip(t_tick[done], res["ticker.x_at_tick"][done]):
        last = max([0.0] + [r for r in resets if r <= tk])
        assert abs(xk - (tk - last)) <= 1e-12, (tk, xk, last)


def test_event_iteration_propagates_discrete_outputs(ticker, tmp_path):
    """b.u = a.x_at_tick, both ticking at the same instants: in the event iteration b's input
    is set from a's output after a's update, so b samples a's new value.  b is listed first:
    the order is the feedthrough order (b.u_at_tick depends on b.u), not the system's."""
    sysdef = system([("b", ticker), ("a", ticker)], [("a", "x_at_tick", "b", "u")])
    result, res = run(sysdef, tmp_path, record=["b.u"],
                      params={"a.T": T, "b.T": T, "a.x_reset": X_RESET, "b.x_reset": 10.0})
    assert result.completed, result.error
    a_tick, b_tick = res["a.x_at_tick"], res["b.u_at_tick"]
    assert np.array_equal(a_tick, b_tick) and a_tick[-1] > 0
    assert np.array_equal(res["b.u"], a_tick)
    # b integrates a's held samples: x_b(t) = sum of a's samples over the tick intervals
    for t, xb in zip(res.time, res["b.x"]):
        k = int(np.floor(t / T + 1e-9))
        samples = [a_tick[np.searchsorted(res.time, (j + 1) * T + 1e-9)] for j in range(k)]
        want = sum(s * (min(t, (j + 2) * T) - (j + 1) * T) for j, s in enumerate(samples))
        assert abs(xb - want) <= 1e-12, (t, xb, want)


def test_events_beside_the_quadrotor_loop(ticker, fmus3, tmp_path):
    """A ticker sampling plant.o_world[1] in the case (iii) loop of fltrack's FMI 3.0 FMUs
    (pythonfmu3): every instance goes through event mode and back at each tick and reset,
    the solver restarts from the states they report, and the vehicle's trajectory stays that
    of the run without events (to the solver's tolerance, 1e-10)."""
    sc = load_scenario("case_iii")
    base = me_variant(sc.system)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    me = ModelExchange(base, sc.parameter_sets())
    plain = me.run(MeExperiment(0.0, 3.0, 0.05), tmp_path / "a" / "plain.csv")  # ticks on its grid
    assert plain.completed, plain.error
    sysdef = me_variant(sc.system)
    sysdef.components.append(ComponentDef("ticker", str(ticker), ticker))
    sysdef.connections.append(Connection("plant", "o_world[1]", "ticker", "u"))
    me = ModelExchange(sysdef, sc.parameter_sets() + [real({"ticker.T": T, "ticker.x_reset": 1e9})],
                       outputs("ticker"))
    events = me.run(MeExperiment(0.0, 3.0, 0.1), tmp_path / "b" / "events.csv")
    assert events.completed, events.error
    a, b = Results(plain.csv_path), Results(events.csv_path)
    assert np.array_equal(a.time[::2], b.time)
    assert np.abs(a.vector("plant.o_world")[::2] - b.vector("plant.o_world")).max() <= 1e-7
    assert b["ticker.ticks"][-1] == 8                       # 0.35, 0.70, ..., 2.80
    # the input sampled at each tick is o_world[1] at that instant
    o1 = dict(zip(np.round(a.time, 9), a["plant.o_world[1]"]))
    for tk, uk in zip(b["ticker.t_tick"], b["ticker.u_at_tick"]):
        if tk > 0:
            assert abs(uk - o1[round(tk, 9)]) <= 1e-7, (tk, uk)


def test_an_fmu_error_in_initialization_is_reported_with_its_log(ticker, tmp_path):
    result, _ = run(system([("ticker", ticker)]), tmp_path, params={"ticker.T": 0.0})
    assert not result.completed
    msg = str(result.error)
    assert "component 'ticker'" in msg and "fmi2EnterInitializationMode" in msg, msg
    assert "T = 0: the tick period must be finite and nonzero" in msg, msg
    assert (tmp_path / "error.txt").is_file()


def test_a_time_event_in_the_past_is_refused(ticker, tmp_path):
    """T < 0: the first event iteration ticks at t = 0 and announces the next tick at t = 2 T,
    before the start."""
    result, _ = run(system([("ticker", ticker)]), tmp_path, params={"ticker.T": -1.0})
    assert not result.completed and result.rows == 0
    assert ("component 'ticker' announced a time event at t = -2 s, not after the current time "
            "0 s") in str(result.error)


# ------------------------------------------------------------------ state events
H0, E, G = 1.0, 0.8, 9.81


def bounce_times(stop):
    """Closed form: the first impact at sqrt(2 h0 / g) with speed v1 = g t1, then flights of
    2 e^k v1 / g."""
    v1 = math.sqrt(2.0 * G * H0)
    t, out, k = v1 / G, [], 1
    while t < stop:
        out.append(t)
        t += 2.0 * E ** k * v1 / G
        k += 1
    return out


def ball_analytic(t, times):
    """(h, v) of the bouncing ball at t from the closed-form bounce times."""
    v1 = math.sqrt(2.0 * G * H0)
    past = [tb for tb in times if tb <= t]
    if not past:
        return H0 - 0.5 * G * t * t, -G * t
    k = len(past)
    s = t - past[-1]
    v0 = E ** k * v1
    return v0 * s - 0.5 * G * s * s, v0 - G * s


@pytest.mark.parametrize("method, version", [("DOP853", 2), ("Radau", 2), ("DOP853", 3)])
def test_state_events_are_located(ball, ball3, tmp_path, method, version):
    """Bounces: an event indicator z = h.  The master locates each crossing by bisection on
    the dense output (1e-12 relative) and the FMU bounces in event mode.  Both solvers
    integrate a parabola exactly up to rounding and tolerance (rtol = atol = 1e-10), so the
    bounce times and heights match the closed form to 1e-9 (measured: DOP853 4.1e-11 s and
    5.5e-11 m, Radau 3.1e-11 s and 4.2e-11 m; BDF 1.4e-9 s, LSODA 6.6e-10 s).  The FMI 3.0
    build of the same model goes through fmi3GetEventIndicators and fmi3UpdateDiscreteStates'
    valuesOfContinuousStatesChanged instead."""
    stop = 3.0
    sysdef = system([("ball", ball if version == 2 else ball3)])
    me = ModelExchange(sysdef, [], ["ball.h", "ball.v", "ball.bounces", "ball.t_bounce"])
    result = me.run(MeExperiment(0.0, stop, 0.01, method=method), tmp_path / "ball.csv")
    assert result.completed, result.error
    res = Results(result.csv_path)
    want = bounce_times(stop)
    got = sorted(set(res["ball.t_bounce"]) - {0.0})
    tol = 1e-9
    assert len(got) == len(want) == 6 and result.stats["events"]["state"] == 6, (got, want)
    assert np.abs(np.array(got) - want).max() <= tol, np.array(got) - want
    h_want = np.array([ball_analytic(t, want)[0] for t in res.time])
    assert np.abs(res["ball.h"] - h_want).max() <= tol
    assert res["ball.h"].min() >= -1e-9                    # never stepped through the floor
    assert res["ball.bounces"][-1] == 6


def test_state_events_beside_time_events_and_the_quadrotor(ball, ticker, fmus3, tmp_path):
    """A ball and a ticker beside the case (iii) loop: all event kinds in one run, through
    pythonfmu3 instances in event mode; the bounce times and the vehicle are unchanged."""
    sc = load_scenario("case_iii")
    sysdef = me_variant(sc.system)
    sysdef.components += [ComponentDef("ball", str(ball), ball),
                          ComponentDef("ticker", str(ticker), ticker)]
    sysdef.connections.append(Connection("ball", "h", "ticker", "u"))
    me = ModelExchange(sysdef, sc.parameter_sets() + [real({"ticker.T": T, "ticker.x_reset": 0.3})],
                       ["ball.t_bounce"] + outputs("ticker"))
    result = me.run(MeExperiment(0.0, 3.0, 0.05), tmp_path / "all.csv")
    assert result.completed, result.error
    ev = result.stats["events"]
    assert ev["state"] == 6 and ev["time"] == 8 and ev["step"] >= 1, ev
    res = Results(result.csv_path)
    got = sorted(set(res["ball.t_bounce"]) - {0.0})
    assert np.abs(np.array(got) - bounce_times(3.0)).max() <= 1e-9
    (tmp_path / "plain").mkdir()
    plain = ModelExchange(me_variant(sc.system), sc.parameter_sets()).run(
        MeExperiment(0.0, 3.0, 0.05), tmp_path / "plain" / "plain.csv")
    d = np.abs(Results(plain.csv_path).vector("plant.o_world") - res.vector("plant.o_world")).max()
    assert d <= 1e-7, d


def test_zeno_behaviour_is_stopped_with_a_message(ball, tmp_path):
    """e = 0.5: the bounces accumulate at t = t1 (1 + 2 e / (1 - e)) = 1.3546 s."""
    result, _ = run(system([("ball", ball)]), tmp_path, stop=2.0, params={"ball.e": 0.5},
                    max_step=float("inf"))
    assert not result.completed
    msg = str(result.error)
    assert "state events accumulate" in msg and "'ball'" in msg, msg
    t_inf = math.sqrt(2.0 * H0 / G) * (1.0 + 2.0 * 0.5 / 0.5)
    assert abs(result.time - t_inf) <= 1e-6, result.time


# ------------------------------------------- the same fixtures in the co-simulation master
def cosim_run(sysdef, tmp_path, stop, h, record, params=None, options=None, **ex):
    """The co-simulation master stepping the ME-only fixtures (integrated by the master over
    each communication step, inputs held)."""
    from fltrack.master import CoSimulation, Experiment
    sim = CoSimulation(sysdef, [real(params)] if params else [], record,
                       component_options=options)
    result = sim.run(Experiment(0.0, stop, h, **ex), tmp_path / "cosim.csv")
    return sim, result, (Results(result.csv_path) if result.rows else None)


@pytest.mark.parametrize("version", [2, 3])
def test_state_events_inside_a_communication_step(ball, ball3, tmp_path, version):
    """The bouncing ball (ME only) in the co-simulation master at h = 0.1 s, DOP853 at
    rtol = atol = 1e-10: each bounce falls inside a communication step, where the wrapped
    integrator locates it as the coupled ME master does (same code); bounce times and
    heights at the communication points match the closed form to 1e-9."""
    stop = 3.0
    sysdef = system([("ball", ball if version == 2 else ball3)])
    sim, result, res = cosim_run(sysdef, tmp_path, stop, 0.1,
                                 ["ball.h", "ball.v", "ball.bounces", "ball.t_bounce"],
                                 options={"ball": {"rtol": 1e-10, "atol": 1e-10}})
    assert sim.kinds == {"ball": "me"}
    assert result.completed, result.error
    want = bounce_times(stop)
    got = sorted(set(res["ball.t_bounce"]) - {0.0})
    assert len(got) == len(want) == 6, (got, want)
    assert np.abs(np.array(got) - want).max() <= 1e-9, np.array(got) - want
    h_want = np.array([ball_analytic(t, want)[0] for t in res.time])
    assert np.abs(res["ball.h"] - h_want).max() <= 1e-9
    assert res["ball.bounces"][-1] == 6


def test_time_and_step_events_inside_communication_steps(ticker, tmp_path):
    """The ticker (ME only) in the co-simulation master, h = 0.1 s, max_step 0.01 s for its
    integrator: the time events at k T (T = 0.35 s, inside steps) and the step events
    (x >= x_reset after a completed integrator step, then reset) happen as in the coupled ME
    master, and the two masters agree on every recorded value at the communication points
    (but at tick times, below) to rounding (same integration code, both solvers on the same 10 ms grid -- the wrapped one
    restarted at every communication point --, the ticker's input is its start value:
    nothing to hold)."""
    sysdef = system([("ticker", ticker)])
    params = {"ticker.T": T, "ticker.x_reset": X_RESET}
    sim, result, res = cosim_run(sysdef, tmp_path, 2.0, 0.1, outputs("ticker"), params,
                                 {"ticker": {"max_step": MAX_STEP, "rtol": 1e-10,
                                             "atol": 1e-10}})
    assert sim.kinds == {"ticker": "me"}
    assert result.completed, result.error
    me_result, me_res = run(sysdef, tmp_path, params=params)
    assert me_result.completed
    resets = resets_of(res)
    assert len(resets) == 4 and np.abs(np.array(resets) - resets_of(me_res)).max() <= 1e-12
    # a row at a tick's time (0.7 s, 1.4 s: communication points) holds the values after
    # the tick here -- the FMU has handled the event by the end of the step, the right limit
    # a co-simulation reports -- where the coupled ME master records the left limit
    at_tick = np.abs(res.time / T - np.round(res.time / T)) < 1e-9
    at_tick &= res.time > 0
    assert list(np.round(res.time[at_tick], 9)) == [0.7, 1.4]
    assert np.array_equal(res["ticker.ticks"][at_tick], np.round(res.time[at_tick] / T))
    for name in OUTPUTS:
        diff = np.abs(res[f"ticker.{name}"] - me_res[f"ticker.{name}"])[~at_tick]
        assert diff.max() <= 1e-12, name


def test_component_options_are_checked(ticker, fmus):
    from fltrack.master import CoSimulation, MasterError
    sysdef = system([("ticker", ticker)])
    with pytest.raises(MasterError, match=r"component 'ticker': unknown option\(s\) \['tol'\]"):
        CoSimulation(sysdef, component_options={"ticker": {"tol": 1e-6}})
    with pytest.raises(MasterError, match="component 'ticker': unknown method 'Euler'"):
        CoSimulation(sysdef, component_options={"ticker": {"method": "Euler"}})
    with pytest.raises(MasterError, match="has no Co-Simulation interface"):
        CoSimulation(sysdef, component_options={"ticker": {"interface": "cs"}})
    with pytest.raises(MasterError, match="no component named 'tick'.*did you mean 'ticker'"):
        CoSimulation(sysdef, component_options={"tick": {}})
    plant = system([("plant", fmus["plant"])])
    with pytest.raises(MasterError, match=r"option\(s\) \['rtol'\] apply to Model Exchange"):
        CoSimulation(plant, component_options={"plant": {"rtol": 1e-6}})
