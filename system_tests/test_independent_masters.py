"""The packed case_iii SSP in two independent masters, libcosim and ecos, against ours.

Both OSP-style tools step the FMUs *Jacobi-style without resolving direct feedthrough*: the
controller's torque (which depends algebraically on the plant's state) reaches the plant one
communication step late (see fltrack/toolchains/libcosim_ecos.py for the details read from their
sources).  Our master resolves feedthrough at every communication point, in both its
Gauss-Seidel and its Jacobi mode.  So the results differ by an O(h) co-simulation error,
not by rounding.  Three things pin that down:

1. ``test_tool_is_its_documented_algorithm``: re-running case_iii through our own FMI
   wrappers with each tool's scheme (and its time arithmetic) reproduces the tool's CSV.
   Measured: bit-identical (max |difference| 0.0 for all 13 variables, both tools); the
   bound is 1e-9 of each column's peak.
2. ``test_tool_against_our_master``: the differences from our master are those of two
   first-order methods.  Measured at h = 10 ms over 0..40 s (max |difference|, and when):

   =======================  ============  ============  ============  ============
   variable                 libcosim-GS   libcosim-Jac  ecos-GS       ecos-Jac
   =======================  ============  ============  ============  ============
   plant.o_world[1..3]      5.3e-2 (3.5s) 4.1e-2 (24s)  5.3e-2        4.1e-2
   exosystem.target_pos     4.7e-11       4.7e-11       1.2e-10       1.2e-10
   controller.thrust        0.73 (23 s)   0.88 (0.3 s)  0.73          0.88
   controller.torque_body   4252 (0.16s)  3093 (0.16s)  3155 (0.16s)  1996 (0.16s)
   ... for t >= 2 s         0.46          0.10          1.47          1.30
   controller.y[1..3]       7.9e-2 (24 s) 7.6e-2        5.3e-2        4.1e-2
   =======================  ============  ============  ============  ============

   Bounds (about twice the largest measured value): positions and y 0.1 m, which is also
   the size of every master's own error at h = 10 ms against the monolithic reference
   (max |o_world - reference|: ours GS 0.021 m, ours Jacobi 0.059 m, libcosim and ecos
   0.069 m); thrust 1.5 N; torque 3 N.m for t >= 2 s; target_pos 1e-9 m (the exosystem has
   no connected inputs: only the tools' time arithmetic, integer ns in libcosim and an
   accumulated t += h in ecos, differs).  The torque during the initial flip (t < 2 s) is
   not bounded against our master: its peak is 1.2e3 N.m with our Gauss-Seidel, 3.2e3 with
   our Jacobi, 5.2e3 in libcosim and 4.1e3 in ecos (the high-gain attitude loop is where a
   one-step delay matters most); test 1 pins it exactly instead.
3. ``test_difference_is_first_order``: halving h halves the position difference (measured
   ratio 1.97 against our Gauss-Seidel, 1.86 against our Jacobi, 10 ms -> 5 ms).

The same tests run on the packed compiled set (fixture fmu_set, case_iii_compiled): the
tools' results are then compared with the emulation and with our master on the *Python*
FMUs, under the same bounds (measured: the compiled set's CSVs equal the Python set's, max
|difference| 0.0, as the compiled FMUs are bit-identical to the Python ones).  The ecos
command line (``ecos simulate``, run_ecos_cli) runs both sets too, with libpython preloaded
only while a Python FMU is in the SSP, and a packed system of compiled FMUs alone with
nothing preloaded.

The parameters of the SSD took effect in both tools: thrust(0) = f0 = 3.0 N (the FMU's
default is 1.5), o_world(0) = (-50, -50, -50) m, and the thrust history agrees with ours
to < 1 N where plant.M = 1 instead of 2 changes it by 86 N; the runners also read every
SSD parameter back from the FMUs.
"""
import zipfile

import numpy as np
import pytest

from fltrack.testing import loop_blocks
from fltrack.testing.osp_emulation import TOOLS, needs as _needs
from fltrack.testing.osp_emulation import emulate as osp_emulate
from fltrack.master import CoSimulation
from fltrack.ssp.sets import COMPILED, scenario_in_set
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options

VARIABLES = ([f"plant.o_world[{i}]" for i in (1, 2, 3)]
             + [f"exosystem.target_pos[{i}]" for i in (1, 2, 3)]
             + ["controller.thrust"]
             + [f"controller.torque_body[{i}]" for i in (1, 2, 3)]
             + [f"controller.y[{i}]" for i in (1, 2, 3)])
STOP = 40.0
TOLERANCE = {"plant.o_world": 0.1, "exosystem.target_pos": 1e-9, "controller.thrust": 1.5,
             "controller.torque_body": 3.0, "controller.y": 0.1}
TRANSIENT = 2.0   # s: torque compared from here on




def _pack(case, folder):
    from fltrack.cli import main
    path = folder / f"{case}.ssp"
    assert main(["pack", case, "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def packed(fmus, fmu_set, tmp_path_factory):
    """The packed case_iii of the test's FMU set (case_iii_compiled for the compiled set)."""
    return _pack(scenario_in_set("case_iii", fmu_set), tmp_path_factory.mktemp("ssp"))


@pytest.fixture(scope="module")
def python_packed(fmus, tmp_path_factory):
    """The packed case_iii of the Python FMUs (for the tests of the tools' SSD reading)."""
    return _pack("case_iii", tmp_path_factory.mktemp("ssp-python"))


@pytest.fixture(scope="module")
def ours(fmus, tmp_path_factory):
    """ours(algorithm, h) -> Results of our master, recorded at every step."""
    folder = tmp_path_factory.mktemp("ours")
    cache = {}

    def run(algorithm, h=0.01):
        if (algorithm, h) not in cache:
            sc = with_options(load_scenario("case_iii"), step=h, output_interval=h,
                              algorithm=algorithm)
            csv_path = folder / f"{algorithm}-{h}.csv"
            result = CoSimulation(sc.system, sc.parameter_sets(), VARIABLES).run(sc.experiment,
                                                                                csv_path)
            assert result.completed, result.error
            cache[algorithm, h] = Results(csv_path)
        return cache[algorithm, h]

    return run


@pytest.fixture(scope="module")
def tool_run(packed, tmp_path_factory):
    """tool_run(tool, h) -> (Results, info) of the packed SSP in that tool."""
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_libcosim
    folder = tmp_path_factory.mktemp("tools")
    cache = {}

    def run(tool, h=0.01):
        if (tool, h) not in cache:
            runner = run_libcosim if tool == "libcosim" else run_ecos
            csv_path = folder / f"{tool}-{h}.csv"
            info = runner(packed, h, STOP, VARIABLES, csv_path)
            cache[tool, h] = Results(csv_path), info
        return cache[tool, h]

    return run


def emulate(tool, h=0.01):
    """case_iii through our own FMU wrappers, stepped with the tool's algorithm
    (fltrack.testing.osp_emulation)."""
    return osp_emulate(tool, "case_iii", VARIABLES, STOP, h)


def _base(variable):
    return variable.split("[")[0]


def _max_diff(a, b, variable, after=None):
    d = np.abs(a[variable] - b[variable])
    if after is not None:
        d = d[a.time >= after - 1e-9]
    return float(d.max())


@pytest.mark.parametrize("tool", TOOLS)
def test_tool_runs_the_packed_ssp_with_its_parameters(tool, tool_run):
    r, info = tool_run(tool)
    assert len(r.time) == 4001
    assert np.abs(r.time - 0.01 * np.arange(4001)).max() < 1e-9
    assert r["controller.thrust"][0] == 3.0          # controller.f0 (FMU default: 1.5)
    for i in (1, 2, 3):
        assert r[f"plant.o_world[{i}]"][0] == -50.0  # plant.o0_world (FMU default: 0)
    assert np.isfinite(r.data).all()
    # fltrack's SSP runs unchanged: the runners had nothing to rewrite (see the last tests)
    assert info["changes"] == [], info


@pytest.mark.parametrize("tool", TOOLS)
def test_tool_is_its_documented_algorithm(tool, tool_run, fmus):
    r, _ = tool_run(tool)
    e = emulate(tool)
    assert np.abs(r.time - e["time"]).max() <= 1e-12
    for v in VARIABLES:
        scale = max(1.0, float(np.abs(e[v]).max()))
        assert np.abs(r[v] - e[v]).max() <= 1e-9 * scale, v


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("tool", TOOLS)
def test_tool_against_our_master(tool, algorithm, tool_run, ours):
    r, _ = tool_run(tool)
    o = ours(algorithm)
    assert np.abs(r.time - o.time).max() < 1e-9
    for v in VARIABLES:
        after = TRANSIENT if _base(v) == "controller.torque_body" else None
        d = _max_diff(r, o, v, after)
        assert d <= TOLERANCE[_base(v)], (v, d)
    # the thrust history is the mass's fingerprint: M = 1 kg instead of 2 kg moves it by 86 N
    assert _max_diff(r, o, "controller.thrust") < 1.5


@pytest.mark.parametrize("tool", TOOLS)
def test_difference_is_first_order(tool, tool_run, ours):
    """Halving h halves the difference: two consistent first-order schemes, no bug."""
    pos = [f"plant.o_world[{i}]" for i in (1, 2, 3)]
    for algorithm, (lo, hi) in {"gauss-seidel": (1.7, 2.3), "jacobi": (1.6, 2.2)}.items():
        d = {}
        for h in (0.01, 0.005):
            r, _ = tool_run(tool, h)
            o = ours(algorithm, h)
            d[h] = max(_max_diff(r, o, v) for v in pos)
        assert lo <= d[0.01] / d[0.005] <= hi, (algorithm, d)


def _variant(packed, tmp_path, edit):
    """A copy of the packed SSP with its SystemStructure.ssd edited."""
    out = tmp_path / f"variant-{packed.name}"
    with zipfile.ZipFile(packed) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "SystemStructure.ssd":
                new = edit(data.decode())
                assert new != data.decode()
                data = new.encode()
            dst.writestr(item, data)
    return out


@_needs("libcosim")
def test_libcosim_rejects_a_namespace_declaration_on_osp_algorithm(python_packed, tmp_path):
    """Why ssd_bytes declares xmlns:osp on the root element: libcosim refuses any attribute
    on <osp:Algorithm>, even the namespace declaration, with 'Unknown algorithm: <xmlattr>'
    (the same XML information, written the other way lxml would by default).  run_libcosim
    moves such a declaration, so SSDs from other tools still run."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy._internal import get_last_error_message
    from fltrack.toolchains.libcosim_ecos import _ssd_for_libcosim, run_libcosim
    osp = 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'

    def declare_on_algorithm(text):
        return text.replace(" " + osp, "", 1).replace("<osp:Algorithm>", f"<osp:Algorithm {osp}>")

    variant = _variant(python_packed, tmp_path, declare_on_algorithm)
    log_output_level(CosimLogLevel.WARNING)
    with zipfile.ZipFile(python_packed) as zf:
        assert _ssd_for_libcosim(zf.read("SystemStructure.ssd").decode())[0] is None
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(str(variant), step_size=10_000_000)
    assert "Unknown algorithm: <xmlattr>" in get_last_error_message()
    info = run_libcosim(variant, 0.01, 1.0, ["controller.thrust"], tmp_path / "v.csv")
    assert len(info["changes"]) == 1 and "namespace declaration" in info["changes"][0]
    assert Results(tmp_path / "v.csv")["controller.thrust"][0] == 3.0


@_needs("ecos")
def test_ecos_applies_one_named_parameter_set(python_packed, tmp_path):
    """Why every component's parameter set carries the system's name: ecos applies exactly
    one named set (none by default), grouped by name across components.  With per-component
    names, as fltrack wrote them before, the SSD's values silently do not reach the FMUs;
    run_ecos renames such sets, so SSDs from other tools still run."""
    import re
    from ecospy import EcosLib, EcosSimulation
    from fltrack.toolchains.libcosim_ecos import _bindings, _read_ssd, run_ecos
    bindings, _ = _bindings(*_read_ssd(python_packed, "ecos"), "ecos")
    names = sorted({name for name, _, _ in bindings.values()})
    assert len(names) == 1, names
    EcosLib.set_log_level("warn")
    with EcosSimulation(step_size=0.01, ssp_path=str(python_packed)) as sim:
        assert sim.init(0.0, names[0])
        assert (sim.get_real("plant::M"), sim.get_real("controller::f0")) == (2.0, 3.0)
        sim.terminate()

    def per_component(text):
        parts = re.split(r'(<ssd:Component name="(\w+)")', text)
        out, comp = parts[0], None
        for k in range(1, len(parts), 3):
            comp = parts[k + 1]
            out += parts[k] + re.sub(r'(<ssv:ParameterSet[^>]*\bname=)"[^"]*"',
                                     rf'\1"{comp}"', parts[k + 2])
        return out

    variant = _variant(python_packed, tmp_path, per_component)
    with EcosSimulation(step_size=0.01, ssp_path=str(variant)) as sim:
        assert sim.init(0.0, None)
        assert sim.get_real("plant::M") == 1.0        # the FMU's default, not the SSD's 2.0
        assert sim.get_real("controller::f0") == 1.5  # the FMU's default, not the SSD's 3.0
        sim.terminate()
    with EcosSimulation(step_size=0.01, ssp_path=str(variant)) as sim:
        assert sim.init(0.0, "plant")                 # one component's set only
        assert sim.get_real("plant::M") == 2.0
        assert sim.get_real("controller::f0") == 1.5
        sim.terminate()
    info = run_ecos(variant, 0.01, 1.0, ["controller.thrust"], tmp_path / "v.csv")
    assert len(info["changes"]) == 1 and "parameter sets" in info["changes"][0]
    assert Results(tmp_path / "v.csv")["controller.thrust"][0] == 3.0


@pytest.mark.parametrize("tool", [pytest.param("ecos", marks=_needs("ecos"))])
def test_ecos_command_line_as_documented(packed, tmp_path, tool):
    """docs/toolchains.md's ecos command (python -m fltrack.toolchains.ecos_cli: the execute
    bit the wheel drops, libpython preloaded), 1 s instead of 40: exit 0 and a CSV of
    t = 0 .. 1 s at 10 ms, with the SSD's parameters applied (thrust(0) = f0 = 3 N)."""
    import subprocess
    import sys
    cmd = [sys.executable, "-m", "fltrack.toolchains.ecos_cli", "simulate", "--path",
           str(packed), "--stepSize", "0.01", "--stopTime", "1.005", "--parameterSet",
           "quadrotor"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    csvs = sorted(tmp_path.glob("*.csv"))   # one, named by ecos (case_iii, ... of the set)
    assert len(csvs) == 1, csvs
    lines = csvs[0].read_text().splitlines()
    header = lines[0].split(", ")
    assert len(lines) == 1 + 101, len(lines)
    thrust = header.index("controller::thrust[REAL]")
    assert float(lines[1].split(", ")[thrust]) == 3.0
# ------------------------------------------------------------------ the ecos command line
def _python_left(fmu_set):
    return fmu_set != COMPILED or not all(b.compiled for b in loop_blocks())


@_needs("ecos")
def test_ecos_command_line_runs_the_packed_ssp(fmu_set, packed, tool_run, tmp_path):
    """`ecos simulate` on the packed SSP gives ecospy's numbers to its CSV's 6 decimals
    (|difference| <= 5e-7, measured 5.0e-7), with libpython preloaded only while a Python
    FMU is in the SSP."""
    from fltrack.toolchains.libcosim_ecos import run_ecos_cli
    info = run_ecos_cli(packed, 0.01, STOP, VARIABLES, tmp_path / "cli.csv")
    assert (info["preloaded"] is not None) == _python_left(fmu_set), info
    cli, (api, _) = Results(tmp_path / "cli.csv"), tool_run("ecos")
    assert len(cli.time) == 4001 and np.abs(cli.time - api.time).max() < 1e-9
    for v in VARIABLES:
        assert np.abs(cli[v] - api[v]).max() <= 5e-7 * (1 + 1e-9), v


def _compiled_only_ssp(compiled_fmus, folder):
    """A packed SSP of the registry's compiled FMUs alone: case (iii)'s loop without the
    components that have no compiled FMU (their outputs stay at the inputs' start values)."""
    from dataclasses import replace
    from fltrack.ssp.files import packed as pack, ssd_bytes, write_ssp
    from fltrack.ssp.quadrotor import quadrotor_system, paper_cases, typed, INTERFACES
    system = quadrotor_system(str(next(iter(compiled_fmus.values())).parent.parent), COMPILED)
    keep = set(compiled_fmus)
    system = replace(system, components=[c for c in system.components if c.name in keep],
                     connections=[c for c in system.connections
                                  if c.start_element in keep and c.end_element in keep])
    for c in system.components:
        c.path = compiled_fmus[c.name]
    out, resources = pack(system, [typed(INTERFACES, paper_cases()["case_iii"])], 0.0, 2.0)
    return write_ssp(folder / "compiled_only.ssp", ssd_bytes(out, step=0.01), resources)


@_needs("ecos")
def test_ecos_command_line_runs_compiled_fmus_without_python(compiled_fmus, tmp_path):
    """With no Python FMU in the SSP nothing is preloaded, and `ecos simulate` (a C++
    program with no Python in it) agrees with ecospy's API to the CSV's 6 decimals."""
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_ecos_cli, ssp_needs_libpython
    ssp = _compiled_only_ssp(compiled_fmus, tmp_path)
    assert not ssp_needs_libpython(ssp)
    variables = [v for v in VARIABLES if v.split(".")[0] in compiled_fmus]
    info = run_ecos_cli(ssp, 0.01, 2.0, variables, tmp_path / "cli.csv")
    assert info["preloaded"] is None, info
    run_ecos(ssp, 0.01, 2.0, variables, tmp_path / "api.csv")
    cli, api = Results(tmp_path / "cli.csv"), Results(tmp_path / "api.csv")
    assert len(cli.time) == 201 and cli["controller.thrust"][0] == 3.0
    for v in variables:
        assert np.abs(cli[v] - api[v]).max() <= 5e-7 * (1 + 1e-9), v
