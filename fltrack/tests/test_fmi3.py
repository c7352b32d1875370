"""The FMI 3.0 FMUs (Model Exchange + Co-Simulation on pythonfmu3's binary): validation,
compliance, Co-Simulation bit-identical to the FMI 2 FMUs, Model Exchange against scipy,
errors, independence of instances, FMU state, many instantiations, the binary patch."""
import math
import sys
import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import fmi3Float64
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from fltrack.blocks import NAMES
from fltrack.blocks import block as block_of
from fltrack.build.bundle import bundle_sources
from fltrack.build.fmi3 import (build_fmu3, fmu3_files, instance_class, model_identifier,
                                pythonfmu3_binaries)
from fltrack.toolchains.compliance import audit
from fltrack.master.instances import core_for
from fltrack.fmi3_runtime import expand_states
from fltrack.build.ref_results import experiment, input_table, simulate
from fltrack.testing import staircase as _staircase
from fltrack.testing import Inst3
from fltrack.testing import quiet as _quiet

ORIGINAL3 = pythonfmu3_binaries()["x86_64-linux"].read_bytes()


# ---------------------------------------------------------------------- helpers (Inst3: fltrack.testing)
def _core(block, params):
    core_cls = core_for(block)
    iface = core_cls.interface
    p = {n: iface.var(n).start for n in iface.parameters}
    p.update(params)
    return core_cls(p), iface


def _zoh(block):
    """(names, table, u_at): the experiment's inputs held over each step, as fmpy's
    Co-Simulation (and the staircase table below) applies them."""
    ex = experiment(block)
    names, inp = input_table(block)
    iface = core_for(block).interface
    u0 = [iface.var(n).start for n in iface.inputs]
    idx = [iface.inputs.index(n) for n in names]
    table = [[float(inp[n][k]) for n in names] for k in range(len(inp))]

    def u_at(t):
        k = min(int(math.floor((t - ex["start"]) / ex["step"] + 1e-9)), len(table) - 1)
        u = list(u0)
        for i, v in zip(idx, table[k]):
            u[i] = v
        return u
    return names, inp, u_at




# ---------------------------------------------------------------------- the files
@pytest.mark.parametrize("block", NAMES)
def test_fmpy_validate_passes(fmus3, block):
    assert validate_fmu(str(fmus3[block])) == []


@pytest.mark.parametrize("block", NAMES)
def test_fmi3_fmus_pass_every_compliance_gate(fmus3, block):
    """fmpy validate, fmutool -check (it checks FMI 3.0 too), the structure audit and live
    probes of every declared capability, for Co-Simulation and Model Exchange."""
    assert audit(fmus3[block]) == []


@pytest.mark.parametrize("edit, expect", [
    (lambda s: s.replace('providesDirectionalDerivatives="false"',
                         'providesDirectionalDerivatives="true"'),
     "declares providesDirectionalDerivatives"),
    (lambda s: s.replace('maxOutputDerivativeOrder="0"', 'maxOutputDerivativeOrder="1"'),
     "declares maxOutputDerivativeOrder"),
    (lambda s: s.replace('initial="exact" declaredType="Float64_kg"', 'initial="exact"', 1),
     "variable 'M' (Real) has no unit"),
    (lambda s: s.replace('<InitialUnknown valueReference="48" ', '<Output valueReference="48" ', 1),
     "fmutool"),
])
def test_the_gates_catch_a_broken_fmi3_model_description(fmus3, tmp_path, edit, expect):
    src, dst = fmus3["plant"], tmp_path / "broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                changed = edit(data.decode())
                assert changed != data.decode()
                data = changed.encode()
            zout.writestr(item, data)
    problems = audit(dst)
    assert any(expect in p for p in problems), problems


@pytest.mark.parametrize("block", NAMES)
def test_model_description_matches_the_fmi2_fmu_and_the_core(fmus, fmus3, block):
    md2 = read_model_description(str(fmus[block]))
    md3 = read_model_description(str(fmus3[block]))
    cls = instance_class(block)
    iface = core_for(block).interface
    n_table, n = len(iface.variables), cls.core_class.n_states
    # the interface table: same names, value references, causalities, units, start values
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    v3 = {v.name: v for v in md3.modelVariables}
    for v in md2.modelVariables:
        w = v3[v.name]
        unit = w.declaredType.unit if w.declaredType is not None else None
        assert (w.valueReference, w.causality, unit, w.start, w.type) == \
               (v.valueReference, v.causality, v.unit, v.start, types[v.type]), v.name
    # time, the core's states and their derivatives follow the table
    assert md3.numberOfContinuousStates == n
    names = [s[0] for s in expand_states(cls.core_class.interface.states)]
    assert v3["time"].valueReference == n_table and v3["time"].causality == "independent"
    for k, name in enumerate(names):
        assert v3[name].valueReference == n_table + 1 + k
        d = v3[f"der({name})"]
        assert d.valueReference == n_table + 1 + n + k and d.derivative is v3[name]
    assert [u.variable.derivative.name for u in md3.derivatives] == names
    # outputs: the FMI 2 FMU's input dependencies exactly, plus the states (and time)
    deps2 = {u.variable.name: {d.name for d in u.dependencies} for u in md2.outputs}
    for u in md3.outputs:
        deps = {d.name for d in u.dependencies}
        assert {d for d in deps if v3[d].causality == "input"} == deps2[u.variable.name]
        assert set(names) <= deps
        assert ("time" in deps) == cls.time_in_outputs
    assert md3.modelExchange.modelIdentifier == md3.coSimulation.modelIdentifier \
        == model_identifier(iface) != md2.coSimulation.modelIdentifier


@pytest.mark.parametrize("block", NAMES)
def test_units_are_on_float64_types(fmus3, block):
    """As the Reference-FMUs write them (and fmi-sim 0.7.0 needs: it refuses a unit attribute
    on a Float64 variable): no variable carries unit=, every Float64 names with declaredType a
    <Float64Type> of TypeDefinitions whose unit is in UnitDefinitions; TypeDefinitions comes
    between UnitDefinitions and LogCategories (the schema's order)."""
    with zipfile.ZipFile(fmus3[block]) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    assert [c.tag for c in root][2:5] == ["UnitDefinitions", "TypeDefinitions", "LogCategories"]
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    types = {t.get("name"): t.get("unit") for t in root.find("TypeDefinitions")}
    assert set(types.values()) == units and all(t.tag == "Float64Type"
                                                for t in root.find("TypeDefinitions"))
    variables = list(root.find("ModelVariables"))
    assert all(v.get("unit") is None for v in variables)
    floats = [v for v in variables if v.tag == "Float64"]
    assert floats and all(v.get("declaredType") in types for v in floats)
    assert all(v.get("declaredType") is None for v in variables if v.tag != "Float64")


def test_bundles_have_names_unique_to_their_fmu(fmus, fmus3):
    tops = {}
    for kind, paths in (("fmi2", fmus), ("fmi3", fmus3)):
        for block, path in paths.items():
            with zipfile.ZipFile(path) as zf:
                tops[kind, block] = {n.split("/")[1].removesuffix(".py") for n in zf.namelist()
                                     if n.startswith("resources/") and not n.endswith(".txt")}
                binaries = [n for n in zf.namelist() if n.startswith("binaries/")]
            if kind == "fmi3":
                assert all(t.startswith(f"fltrack_{block}_fmi3_") for t in tops[kind, block])
                mid = read_model_description(str(path)).coSimulation.modelIdentifier
                assert sorted(binaries) == [f"binaries/x86_64-linux/{mid}.so",
                                            f"binaries/x86_64-windows/{mid}.dll"]
    everything = [t for names in tops.values() for t in names]
    assert len(everything) == len(set(everything))


@pytest.mark.parametrize("block", NAMES)
def test_bundle_needs_only_the_standard_library(block):
    import ast
    sources = bundle_sources(block, adapter="fmi3")
    assert f"{block}/fmi3.py" in sources and "fmi3_runtime.py" in sources
    for name, src in sources.items():
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in sys.stdlib_module_names for a in node.names), name
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                assert node.module.split(".")[0] in sys.stdlib_module_names, name


def test_build_is_reproducible_and_the_token_follows_the_sources(tmp_path, monkeypatch):
    one, two = fmu3_files("plant"), fmu3_files("plant")
    assert one == two
    assert b"generationDateAndTime" not in one["modelDescription.xml"]
    assert build_fmu3("plant", tmp_path / "a").read_bytes() == \
        build_fmu3("plant", tmp_path / "b").read_bytes()
    import fltrack.build.fmi3 as build3
    real = build3.bundle_sources

    def patched(block, adapter):
        src = real(block, adapter)
        src["plant/core.py"] += b"\n# changed\n"
        return src

    monkeypatch.setattr(build3, "bundle_sources", patched)
    token = lambda md: md.split(b'instantiationToken="')[1].split(b'"')[0]
    assert token(build3.fmu3_files("plant")["modelDescription.xml"]) != \
        token(one["modelDescription.xml"])


# ---------------------------------------------------------------------- running
@pytest.mark.parametrize("block", NAMES)
def test_cosimulation_is_bit_identical_to_the_fmi2_fmu(fmus, fmus3, block):
    """Same core, same step, same inputs: the reference experiment gives the same bits."""
    outputs2, r2 = simulate(block, fmus[block])
    outputs3, r3 = simulate(block, fmus3[block])
    assert outputs2 == outputs3 and len(r2) == len(r3)
    for name in ["time"] + outputs2:
        assert np.array_equal(r2[name], r3[name]), name


def _scipy_zoh(block):
    """The core's derivatives integrated by scipy (DOP853, 1e-12) with the experiment's inputs
    held over each step (one solve per step: no discontinuity inside a solve); the outputs at
    every step, with the inputs of that instant."""
    ex = experiment(block)
    core, iface = _core(block, ex["parameters"])
    _, inp, u_at = _zoh(block)
    t = [float(v) for v in inp["time"]]
    x = core.initial_state()
    ys = [core.outputs(t[0], x, u_at(t[0]))]
    for a, b in zip(t[:-1], t[1:]):
        u = u_at(a)
        sol = solve_ivp(lambda s, y: core.derivatives(s, list(y), u), (a, b), x, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        assert sol.success
        x = [float(v) for v in sol.y[:, -1]]
        ys.append(core.outputs(b, x, u_at(b)))
    return iface.outputs, np.array(ys)




@pytest.mark.parametrize("block", NAMES)
def test_model_exchange_agrees_with_scipy_on_the_reference_experiment(fmus3, block):
    ex = experiment(block)
    names, inp, _ = _zoh(block)
    res = _quiet(simulate_fmu, str(fmus3[block]), fmi_type="ModelExchange", start_time=ex["start"],
                 stop_time=ex["stop"], output_interval=ex["step"], relative_tolerance=1e-8,
                 start_values=dict(ex["parameters"]), input=_staircase(inp), record_events=False)
    outputs, ref = _scipy_zoh(block)
    assert len(res) == len(ref)
    assert np.array_equal(res["time"], inp["time"])
    err = max(float(np.max(np.abs(res[n] - ref[:, k]) / (1.0 + np.abs(ref[:, k]))))
              for k, n in enumerate(outputs))
    # the bound: the block's PROBE (<block>/experiment.py: CVode at rtol 1e-8, measured there)
    assert err < block_of(block).probe["me_tol"], err


@pytest.mark.parametrize("block", NAMES)
def test_simulate_fmu_runs_both_interfaces_on_the_reference_experiment(fmus3, block):
    """fmpy's own drivers with the plain input table (CVode at its default tolerance)."""
    ex = experiment(block)
    names, inp = input_table(block)
    for fmi_type in ("ModelExchange", "CoSimulation"):
        res = _quiet(simulate_fmu, str(fmus3[block]), fmi_type=fmi_type, start_time=ex["start"],
                     stop_time=ex["stop"], step_size=ex["step"], output_interval=ex["step"],
                     start_values=dict(ex["parameters"]), input=inp)
        assert len(res) == len(inp)
        for name in res.dtype.names:
            assert np.all(np.isfinite(res[name])), (fmi_type, name)


@pytest.mark.parametrize("block", NAMES)
def test_model_exchange_rhs_is_the_core(fmus3, block):
    """What a coupled ME master does at every right-hand-side evaluation -- set time, states
    and inputs, read derivatives and outputs -- gives the core's numbers bit for bit, so an
    integrator driven through the FMU retraces its run on the core exactly."""
    ex = experiment(block)
    core, iface = _core(block, ex["parameters"])
    _, _, u_at = _zoh(block)
    inst = Inst3(fmus3[block], f"{block}_rhs", me=True)
    assert inst.init(ex["parameters"]) is False
    in_vrs = [iface.index[n] for n in iface.inputs]
    out_vrs = [iface.index[n] for n in iface.outputs]
    seen = []

    def fmu_rhs(t, x):
        inst.fmu.setTime(t)
        inst.set_x(x)
        inst.fmu.setFloat64(in_vrs, u_at(t))
        d = inst.dx()
        seen.append((t, list(x), inst.fmu.getFloat64(out_vrs)))
        return d

    x0 = inst.x()
    assert x0 == core.initial_state()
    span, kw = (ex["start"], ex["start"] + 1.0), dict(method="RK45", rtol=1e-6, atol=1e-8)
    a = solve_ivp(fmu_rhs, span, x0, **kw)
    b = solve_ivp(lambda t, x: core.derivatives(t, list(x), u_at(t)), span, x0, **kw)
    assert a.success and np.array_equal(a.t, b.t) and np.array_equal(a.y, b.y)
    for t, x, y in seen[::7]:
        assert y == core.outputs(t, x, u_at(t))
    assert inst.errors() == []
    inst.free()


def test_coupled_model_exchange_of_case_iii_is_the_monolithic_reference(fmus3):
    """The three ME FMUs in one process, coupled at every right-hand-side evaluation by the
    exchange step (fltrack.master.exchange, in feedthrough order: outputs of plant and
    exosystem, then the controller's, then all inputs), integrated by scipy: the monolithic
    solution on the cores, bit for bit."""
    from fmpy.fmi3 import fmi3ValueReference
    from fltrack.master.monolithic import CoupledCores
    from fltrack.studies.scenario import load_scenario
    from fltrack.ssp import component_parameters, read_system
    sc = load_scenario("case_iii")
    cc = CoupledCores(sc.system, sc.parameter_sets())
    params = component_parameters(read_system(sc.system), sc.parameter_sets())
    plan = cc.plan
    insts = []
    for i, (name, core) in enumerate(zip(cc.order, cc.cores)):
        inst = Inst3(fmus3[name], f"coupled_{name}", me=True)
        assert inst.init({k: p.value for k, p in params.get(name, {}).items()}) is False
        iface = core.interface
        inst.ivr = (fmi3ValueReference * len(plan.inputs[i]))(*[iface.index[n] for n in plan.inputs[i]])
        inst.ovr = (fmi3ValueReference * len(plan.outputs[i]))(*[iface.index[n] for n in plan.outputs[i]])
        insts.append(inst)
    x0 = np.concatenate([inst.x() for inst in insts])
    assert np.array_equal(x0, cc.x0)

    def rhs(t, X):
        X = X.tolist()
        ins = [list(u) for u in cc.u0]    # the cores' input vectors, unconnected inputs set
        for i, inst in enumerate(insts):
            inst.fmu.fmi3SetTime(inst.fmu.component, t)
            inst.set_x(X[cc.slices[i]])

        def write(i):
            f, c, n = insts[i].fmu, insts[i].fmu.component, len(insts[i].ivr)
            f.fmi3SetFloat64(c, insts[i].ivr, n, (fmi3Float64 * n)(*ins[i]), n)

        def read(i):
            f, c, n = insts[i].fmu, insts[i].fmu.component, len(insts[i].ovr)
            y = (fmi3Float64 * n)()
            f.fmi3GetFloat64(c, insts[i].ovr, n, y, n)
            return list(y)

        plan.resolve(ins, read, write)
        return [d for inst in insts for d in inst.dx()]

    kw = dict(method="DOP853", rtol=1e-8, atol=1e-8)
    a = solve_ivp(rhs, (0.0, 1.0), x0, **kw)
    b = solve_ivp(cc.rhs, (0.0, 1.0), cc.x0, **kw)
    assert a.success and np.array_equal(a.t, b.t) and np.array_equal(a.y, b.y)
    assert [m for inst in insts for m in inst.errors()] == []
    for inst in insts:
        inst.free()


# ---------------------------------------------------------------------- errors
@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
@pytest.mark.parametrize("start, names", [({"M": -1.0}, "parameter 'M'"),
                                          ({"thrust": math.nan}, "input 'thrust' = nan")])
def test_errors_stop_the_run_with_a_message_naming_the_variable(fmus3, fmi_type, start, names):
    log = []
    with pytest.raises(Exception) as info:
        _quiet(simulate_fmu, str(fmus3["plant"]), fmi_type=fmi_type, stop_time=1.0,
               start_values=start, debug_logging=True,
               logger=lambda env, s, c, m: log.append((s, c.decode(), m.decode())))
    if fmi_type == "CoSimulation":   # fmi3DoStep returns fmi3Error
        assert isinstance(info.value, FMICallException) and "status 3" in str(info.value)
    else:                            # fmi3UpdateDiscreteStates requests termination
        assert "requested termination" in str(info.value)
    errors = [m for s, c, m in log if s == 3]
    assert errors and all(c == "logStatusError" for s, c, m in log if s == 3)
    assert names in errors[0], errors


def test_model_exchange_errors_while_running(fmus3):
    """A non-finite input, a singular control law, a non-finite state: an error message
    naming the cause, NaN derivatives (no integrator goes on from them), termination
    requested at the next event update; nothing raises into the binary."""
    inst = Inst3(fmus3["plant"], "plant_me_err", me=True)
    assert inst.init({"M": 2.0}) is False
    assert all(math.isfinite(v) for v in inst.dx())
    inst.fmu.setTime(0.5)
    inst.set({"torque_body[2]": math.inf})
    assert all(math.isnan(v) for v in inst.dx())
    assert any("input 'torque_body[2]' = inf is not finite (at t = 0.5 s)" in m
               for m in inst.errors()), inst.errors()
    assert inst.fmu.updateDiscreteStates()[1] is True
    inst.free()

    ctl = Inst3(fmus3["controller"], "ctl_me_err", me=True)
    assert ctl.init() is False
    x = ctl.x()
    ctl.set_x([1e-4] + x[1:])          # |f| below f_min = 1e-3 N
    assert all(math.isnan(v) for v in ctl.dx())
    assert any("fell below f_min" in m for m in ctl.errors()), ctl.errors()
    ctl.free()

    ctl = Inst3(fmus3["controller"], "ctl_me_err2", me=True)
    ctl.init()
    ctl.set_x([math.nan] + ctl.x()[1:])
    assert any("state x.f = nan" in m for m in ctl.errors()), ctl.errors()
    assert all(math.isnan(v) for v in ctl.dx())
    # states and derivatives are not inputs
    vr = ctl.vars["x.f_rate"].valueReference
    ctl2 = Inst3(fmus3["controller"], "ctl_me_err3", me=True)
    ctl2.init()
    ctl2.fmu.setFloat64([vr], [1.0])
    assert any("'x.f_rate' is a continuous state" in m for m in ctl2.errors()), ctl2.errors()
    ctl.free()
    ctl2.free()


def test_an_invalid_serialized_state_is_refused_with_a_message(fmus3):
    inst = Inst3(fmus3["plant"], "plant_bad_state")
    inst.init()
    inst.fmu.setFMUState(inst.fmu.deserializeFMUState(b"not json"))
    assert any("not a serialized FMU state" in m for m in inst.errors()), inst.errors()
    with pytest.raises(FMICallException):
        inst.step(0.01)
    inst.free()
