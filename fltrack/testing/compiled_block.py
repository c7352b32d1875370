"""What every compiled block's tests check against the Python core it was generated from
(fmus/compiled/<block>.fmu, fltrack.build.compiled; docs/compiled.md): steps with the
direct-feedthrough outputs, ME derivatives and outputs, the parameter checks' messages, the
run-time checks (guards) against the Python FMU, the directional derivatives.  Each returns
what it measured; the block's tests (plant/pvtol/tests/test_compiled.py, ...) assert it."""

import random
import zlib

import pytest

from ..contract import ModelError
from .runners import (FmuRunner, core_parameter_message, directional_derivative_gap,
                      model_exchange_evaluation, model_exchange_instance, serialized_state_replay)

OK, DISCARD, ERROR = 0, 2, 3


def compiled_fmu_fixture(block):
    """The module fixture `fmu` of a block's compiled tests: compiled_fmus[block] (the
    session's build of fmus/compiled/<block>.fmu, conftest.py)."""
    @pytest.fixture(scope="module", name="fmu")
    def fmu(compiled_fmus):
        return compiled_fmus[block]
    return fmu


def rel_diff(a, b):
    """max |a - b| / max(1, |b|) over the entries (0.0 for bit-identical lists)."""
    return max((abs(x - y) / max(1.0, abs(y)) for x, y in zip(a, b)), default=0.0)


def bit_identical(a, b):
    """True if every value is the same double (nan equal to nan)."""
    return len(a) == len(b) and all(x == y or (x != x and y != y) for x, y in zip(a, b))


def steps_against_the_core(fmu, core_class, params, inputs, h, steps=5, name="step"):
    """Outputs read after each set (before the step: direct feedthrough) and after each of
    `steps` doSteps of h, the inputs inputs(k) set before step k, against core_class's
    outputs and step from the same state and inputs.  A step the core refuses (ModelError)
    must be refused by the FMU with the core's message (fmi2Discard for a guard of the law,
    fmi2Error for a non-finite state).  Returns (max relative difference, number of values
    that are not bit-identical, the core's model errors reproduced)."""
    iface = core_class.interface
    core = core_class(params)
    x, t = core.initial_state(), 0.0
    r = FmuRunner(fmu, name)
    assert r.init(**params) == [OK] * (3 + len(params)), r.messages("error")
    u0 = [iface.var(n).start for n in iface.inputs]
    pairs = [(r.get(*iface.outputs), core.outputs(0.0, x, u0))]
    errors = []
    for k in range(steps):
        u = inputs(k)
        assert r.set_many(dict(zip(iface.inputs, u))) == [OK] * len(u)
        pairs.append((r.get(*iface.outputs), core.outputs(t, x, u)))
        try:
            x = core.step(t, h, x, u)
        except ModelError as exc:
            assert r.step(h) in (DISCARD, ERROR)
            assert r.messages("error")[-1][1] == f"{iface.model_name}: {exc}"
            errors.append(str(exc))
            break
        assert r.step(h) == OK, r.messages("error")
        t += h
        pairs.append((r.get(*iface.outputs), core.outputs(t, x, u)))
    r.free()
    worst = max(rel_diff(a, b) for a, b in pairs)
    differ = sum(not bit_identical([p], [q]) for a, b in pairs for p, q in zip(a, b))
    return worst, differ, errors


def model_exchange_against_the_core(fmu, core_class, params, points, tally=None):
    """fmi2GetDerivatives, the der(x.*) variables and the outputs at points [(t, x, u)]
    against the core's derivatives and outputs; returns (max relative difference, number of
    values that are not bit-identical), and with tally(core, t, x, u) -> bool the number of
    points it is true at as a third.  The initial state is the core's, bit for bit."""
    from fmpy.fmi2 import fmi2Real
    iface = core_class.interface
    md, m, vr = model_exchange_instance(fmu, "me", params)
    core = core_class(params)
    n = iface.n_states
    x = (fmi2Real * n)()
    m.getContinuousStates(x, n)
    assert list(x) == core.initial_state()
    worst, differ, tallied = 0.0, 0, 0
    for t, xs, u in points:
        tallied += bool(tally and tally(core, t, xs, u))
        dx, y = model_exchange_evaluation(m, vr, iface, t, xs, u)
        der = m.getReal([vr[f"der({v.name})"] for v in md.modelVariables
                         if v.name.startswith("x.")])
        assert der == dx
        want_dx, want_y = core.derivatives(t, xs, u), core.outputs(t, xs, u)
        worst = max(worst, rel_diff(dx, want_dx), rel_diff(y, want_y))
        differ += sum(not bit_identical([a], [b]) for a, b in zip(dx + y, want_dx + want_y))
    m.terminate()
    m.freeInstance()
    return (worst, differ) if tally is None else (worst, differ, tallied)


def bad_parameters_message(fmu, core_class, bad):
    """(the core's ParameterError message for the start values with `bad`, the compiled
    FMU's first error message, fmi2ExitInitializationMode's status, the next doStep's)."""
    p = dict(core_class.interface.start_values(), **bad)
    want = core_parameter_message(core_class, p)
    r = FmuRunner(fmu, "bad")
    st = r.init(**bad)
    got = [m for _, m in r.messages("error")][:1]
    step = r.step(0.01)
    r.free()
    return want, got[0] if got else None, st[-1], step


def core_failure(core_class, p, h, u, steps):
    """(index of the step the core refuses, '<model name>: ' + its ModelError), the inputs u
    held; AssertionError if it steps `steps` times without one."""
    core = core_class(p)
    x, t = core.initial_state(), 0.0
    for k in range(steps):
        try:
            x = core.step(t, h, x, u)
        except ModelError as exc:
            return k, f"{core_class.interface.model_name}: {exc}"
        t += h
    raise AssertionError("the core did not fail")


#: the thrust floor f_min and the zero crossing of f (geometry.guard) of the controllers with
#: the quadrotor's thrust chain (the quadrotor's and the PVTOL's, which inherits it):
#: (what, parameters, h)
THRUST_GUARD_FAILURES = [
    ("below f_min in a stage", {"f0": 0.0105, "f0_rate": -1.0, "f_min": 0.01}, 0.01),
    ("below f_min after 4 steps", {"f0": 1.0, "f0_rate": -40.0, "f_min": 0.04}, 0.01),
    ("crossed zero", {"f0": 0.01, "f0_rate": -5.0, "f_min": 1e-9}, 0.01),
    ("crossed zero, 4 substeps", {"f0": 0.2, "f0_rate": -20.0, "f_min": 1e-9}, 0.04),
    ("crossed zero, 4 substeps, second step", {"f0": 1.0, "f0_rate": -40.0, "f_min": 1e-9}, 0.04)]


def law_failure_in_both(fmus, core_class, p, h, u, steps=200):
    """A run-time check of the law that fails (a geometry.guard): the step the core fails
    at, then the compiled and the Python FMU ({"compiled": path, "python": path}) from the
    same parameters with the inputs u: OK steps until then, fmi2Discard with the core's
    message and terminated, then 'cannot step: ...' and fmi2Discard.  Returns
    {kind: the error messages logged}."""
    iface = core_class.interface
    at, want = core_failure(core_class, dict(iface.start_values(), **p), h, u, steps)
    seen = {}
    for kind, fmu in fmus.items():
        r = FmuRunner(fmu, f"law_{kind}")
        assert r.init(**p) == [OK] * (3 + len(p))
        assert r.set_many(dict(zip(iface.inputs, u))) == [OK] * len(u)
        for _ in range(at):
            assert r.step(h) == OK, (kind, r.messages("error"))
        assert r.step(h) == DISCARD, kind
        assert [m for _, m in r.messages("error")] == [want], kind
        assert r.terminated() == (OK, True), kind
        assert r.step(h) == DISCARD
        seen[kind] = r.messages("error")
        assert seen[kind][-1][1] == f"{iface.model_name}: cannot step: {want}"
        r.free()
    return seen


def jacobian_against_finite_differences(fmu, core_class, params, xs, u, eps=1e-6,
                                        relative=True):
    """fmi2GetDirectionalDerivative (ME) of the derivatives and outputs with respect to the
    states and inputs at (xs, u), t = 0, against central differences of the core's
    derivatives and outputs (step eps); returns (max difference, the instance's (m, vr))
    -- the caller frees m after its exact entries."""
    from fmpy.fmi2 import fmi2Real
    iface = core_class.interface
    md, m, vr = model_exchange_instance(fmu, "jac", params)
    assert md.modelExchange.providesDirectionalDerivative
    assert md.coSimulation.providesDirectionalDerivative
    core = core_class(params)
    n = iface.n_states
    m.setContinuousStates((fmi2Real * n)(*xs), n)
    m.setReal([vr[k] for k in iface.inputs], u)
    states = [v.name for v in md.modelVariables if v.name.startswith("x.")]
    unknowns = [vr[f"der({s})"] for s in states] + [vr[k] for k in iface.outputs]
    knowns = [vr[s] for s in states] + [vr[k] for k in iface.inputs]

    def f(z):
        return list(core.derivatives(0.0, z[:n], z[n:])) + list(core.outputs(0.0, z[:n], z[n:]))

    worst = directional_derivative_gap(m, unknowns, knowns, f, list(xs) + list(u), eps, relative)
    return worst, m, vr


def exact_entries_and_free(m, vr, entries):
    """The directional derivatives d unknown / d known (seed 1.0) for entries [(unknown,
    known)] by variable name, as [[value]], then the ME instance m terminated and freed."""
    got = [list(m.getDirectionalDerivative([vr[y]], [vr[x]], [1.0])) for y, x in entries]
    m.terminate()
    m.freeInstance()
    return got


def steps_in_random_trials(fmu, core_class, random_params, random_inputs, what, h, extra,
                           trials=4):
    """steps_against_the_core for `trials` parameter sets random_params(rng, **extra), new
    inputs random_inputs(rng) at each step, rng seeded by crc32(what) (a case's own
    sequence): [(max relative difference, values not bit-identical, model errors)]."""
    rng = random.Random(zlib.crc32(what.encode()))
    return [steps_against_the_core(fmu, core_class, random_params(rng, **extra),
                                   lambda k: random_inputs(rng), h, name=f"step{trial}")
            for trial in range(trials)]


def model_exchange_at_random_points(fmu, core_class, random_params, random_inputs, extra,
                                    points=20, seed=7, tally=None):
    """model_exchange_against_the_core at `points` random (t in [0, 10], the initial state
    +-0.5, random_inputs(rng)) of one parameter set random_params(rng, **extra)."""
    rng = random.Random(seed)
    p = random_params(rng, **extra)
    x0 = core_class(p).initial_state()
    at = [(rng.uniform(0, 10), [v + rng.uniform(-0.5, 0.5) for v in x0], random_inputs(rng))
          for _ in range(points)]
    return model_exchange_against_the_core(fmu, core_class, p, at, tally)


def jacobian_at_a_random_point(fmu, core_class, random_params, random_inputs, relative,
                               seed=11):
    """jacobian_against_finite_differences at the initial state +-0.3 and random inputs of
    one parameter set random_params(rng): (max difference, m, vr, the parameters)."""
    rng = random.Random(seed)
    p = random_params(rng)
    xs = [v + rng.uniform(-0.3, 0.3) for v in core_class(p).initial_state()]
    worst, m, vr = jacobian_against_finite_differences(fmu, core_class, p, xs,
                                                       random_inputs(rng), relative=relative)
    return worst, m, vr, p


def state_round_trip(fmu, iface, random_params, random_inputs, extra=None, seed=3):
    """serialized_state_replay (fmi2Get/Set/SerializeFMUstate) of an instance initialized
    with random_params(rng, **extra), random_inputs(rng) set, rng seeded by `seed`:
    (the outputs after the steps, the outputs replayed from the saved state)."""
    r = FmuRunner(fmu, "state")
    rng = random.Random(seed)
    r.init(**random_params(rng, **(extra or {})))
    r.set_many(dict(zip(iface.inputs, random_inputs(rng))))
    after, replayed = serialized_state_replay(r, iface.outputs)
    r.free()
    return after, replayed


def diverging_state(fmu, inputs, h=1.0, steps=50):
    """Inputs that overflow the state, set after fmi2Init, then doSteps of h until one is
    not OK (at most `steps`): (the init statuses, that step's status, the error messages,
    the next doStep's status)."""
    r = FmuRunner(fmu, "diverge")
    init = r.init()
    r.set_many(inputs)
    st = OK
    for _ in range(steps):
        st = r.step(h)
        if st != OK:
            break
    msgs = [m for _, m in r.messages("error")]
    after = r.step(h)
    r.free()
    return init, st, msgs, after


def validation_problems(fmu):
    """fmpy.validation.validate_fmu's problems with the FMU (a list, [] if clean)."""
    from fmpy.validation import validate_fmu
    return validate_fmu(str(fmu))


def rebuilt_bytes(block, tmp_path):
    """The bytes of `block` built again into tmp_path, traced and compiled anew (not the
    process's cached sources): equal to the first build's if the build is reproducible."""
    from ..build import compiled
    compiled.clear_caches()
    return compiled.build_compiled(block, tmp_path).read_bytes()


def stage_overshoot_in_both(fmus, core_class, p, h=0.01, steps=5):
    """A thrust-chain controller started at p (start values + p) whose first substep
    overshoots f = 0 only at its RK4 stages (asserted on the core): each FMU of
    {kind: path} steps OK `steps` times and its outputs equal the core's to the bit."""
    iface = core_class.interface
    core = core_class(dict(iface.start_values(), **p))
    u = [iface.var(n).start for n in iface.inputs]
    x = core.initial_state()
    x1, stages = core._rk4(0.0, h, x, u)
    assert x1[0] > 0.0 and min(stages) <= 0.0   # a stage overshoot at the full substep
    want = []
    for k in range(steps):
        x = core.step(k * h, h, x, u)
        want.append(core.outputs((k + 1) * h, x, u))
    for kind, fmu in fmus.items():
        r = FmuRunner(fmu, f"overshoot_{kind}")
        assert r.init(**p) == [OK] * (3 + len(p))
        for k in range(steps):
            assert r.step(h) == OK, r.messages("error")
            assert r.get(*iface.outputs) == want[k], kind
        r.free()


def nearly_orthonormal_r0(fmu, core_class, off=3e-7):
    """The start values with R0[1,2] = off (R0 = I off SO(3)): (the core's projected initial
    R (asserted to differ from the parameters), the FMU's R after fmi2Init)."""
    p = dict(core_class.interface.start_values(), **{"R0[1,2]": off})
    want = core_class(p).initial_state()[0:9]
    assert want != [p[f"R0[{i},{j}]"] for i in (1, 2, 3) for j in (1, 2, 3)]
    r = FmuRunner(fmu, "nearly")
    assert r.init(**{"R0[1,2]": off}) == [OK] * 4
    got = r.get(*[f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)])
    r.free()
    return want, got


def non_finite_inputs(fmu, bad, h=0.01):
    """After fmi2Init and one doStep of h, set the inputs `bad` ({name: non-finite value}):
    (their statuses, the error messages, the inputs read back, the next doStep's status)."""
    r = FmuRunner(fmu, "nan_input")
    assert r.init() == [OK] * 3
    assert r.step(h) == OK
    st = r.set_many(bad)
    msgs = [m for _, m in r.messages("error")]
    back = r.get(*bad)
    step = r.step(h)
    r.free()
    return st, msgs, back, step
