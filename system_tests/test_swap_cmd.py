"""`fltrack swap` and the masters' handling of optional variables an FMU lacks (issue 20).

The core-only FMUs here are fltrack's own FMUs with every optional-extension variable deleted
from their modelDescription.xml (fltrack.testing.core_only_fmu): the binaries are unchanged
and map variables by value reference, so the variables left behave as before and the
deleted ones stay at their start values -- a real, runnable stand-in for a core-only FMU
another tool exported (the frozen foreign FMUs of system_tests/foreign are the other
helpers' part).  With the plant's actuator_limits extension inert (limits = false, its
start value) the plant computes exactly what fltrack's plant computes, so the swapped run's
results.csv must be byte-identical to fltrack's own loop.
"""
import json
import re
import zipfile

import numpy as np
import pytest

from fltrack.cli import main
from fltrack.blocks import FMU_DIR, SCENARIO_DIR
from fltrack.studies.limits import applied, tracking_error
from fltrack.ssp import read_system
from fltrack.studies.plots import plot_run
from fltrack.studies.metrics import summary
from fltrack.studies.results import Results
from fltrack.testing import core_only_fmu

STOP = "4"
#: what a core-only copy of fltrack's plant / controller lacks: every one of its extensions
PLANT_INERT = {e: "absent: assumed inert" for e in ("numerics", "actuator_limits", "diagnostics")}
CONTROLLER_INERT = {e: "absent: assumed inert"
                    for e in ("coefficients", "numerics", "anti_windup", "diagnostics")}


@pytest.fixture(scope="module")
def core_plant(fmus, tmp_path_factory):
    """fltrack's FMI 2 plant without its optional variables (every extension's)."""
    return core_only_fmu(fmus["plant"], tmp_path_factory.mktemp("core") / "core_plant.fmu")


def run(args, capsys):
    rc = main(args)
    out = capsys.readouterr()
    return rc, out.out + out.err


def test_swap_core_only_plant_runs_case_iii_byte_identical(fmus, core_plant, tmp_path, capsys):
    """swap writes a self-contained scenario (FMU copied beside the system file, report
    printed and written); `fltrack run` takes it as is, says which extension it assumes
    inert (console and summary.json), and gives fltrack's own numbers to the byte."""
    rc, text = run(["swap", "case_iii", f"plant={core_plant}", "--out", str(tmp_path / "s")],
                   capsys)
    assert rc == 0, text
    assert "extension actuator_limits: absent" in text
    assert "plant: optional extension 'actuator_limits' absent: assumed inert" in text
    toml = tmp_path / "s" / "case_iii_swapped.toml"
    assert (tmp_path / "s" / "core_plant.fmu").read_bytes() == core_plant.read_bytes()
    assert (tmp_path / "s" / "swap.txt").read_text().splitlines()[0].startswith("swap into")
    report = json.loads((tmp_path / "s" / "swap.json").read_text())
    assert report["components"]["plant"]["absent_extensions"]["actuator_limits"]
    ssd = (tmp_path / "s" / "SystemStructure.ssd").read_text()
    assert 'name="limits"' not in ssd and 'block="plant"' in ssd
    rc, text = run(["run", str(toml), "--stop-time", STOP, "--out", str(tmp_path / "r"),
                    "--no-plots"], capsys)
    assert rc == 0, text
    assert "plant: optional extension 'actuator_limits' absent: assumed inert" in text
    info = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert info["extensions"] == {"plant": PLANT_INERT}
    assert main(["run", "case_iii", "--stop-time", STOP, "--out", str(tmp_path / "own"),
                 "--no-plots", "--quiet"]) == 0
    _same_but(tmp_path / "r" / "results.csv", tmp_path / "own" / "results.csv",
              {"plant.orthonormality_error"})


def test_swap_fltracks_fmi3_plant_into_case_iii(fmus3, tmp_path, capsys):
    """fltrack's FMI 3 plant (CS + ME, the same core) swapped in: no extension absent,
    the run goes as fltrack's loop.  The same core does the same floating-point operations
    through fmi3DoStep: the positions agree to rounding (bound 1e-9 m; measured 0 m over
    4 s)."""
    rc, text = run(["swap", "case_iii", f"plant={fmus3['plant']}", "--out",
                    str(tmp_path / "s")], capsys)
    assert rc == 0, text
    assert "FMI 3.0" in text and "absent" not in text
    assert main(["run", str(tmp_path / "s" / "case_iii_swapped.toml"), "--stop-time", STOP,
                 "--out", str(tmp_path / "r"), "--no-plots", "--quiet"]) == 0
    assert main(["run", "case_iii", "--stop-time", STOP, "--out", str(tmp_path / "own"),
                 "--no-plots", "--quiet"]) == 0
    a, b = Results(tmp_path / "r" / "results.csv"), Results(tmp_path / "own" / "results.csv")
    d = np.abs(a.vector("plant.o_world") - b.vector("plant.o_world")).max()
    assert d <= 1e-9, d


def test_swap_refuses_a_missing_core_variable(fmus, tmp_path, capsys):
    """A plant without `thrust` (core): one line naming it and the contract, exit 2,
    nothing written."""
    fmu = core_only_fmu(fmus["plant"], tmp_path / "no_thrust.fmu", drop=["thrust"])
    rc, text = run(["swap", "case_iii", f"plant={fmu}", "--out", str(tmp_path / "s")], capsys)
    assert rc == 2
    line, = text.strip().splitlines()
    assert "core variable" in line and "thrust" in line and "plant contract" in line
    assert not (tmp_path / "s").exists()


def test_swap_refuses_case_iii_limited_with_a_core_only_plant(core_plant, tmp_path, capsys):
    """case_iii_limited switches the limits on (limits = true in its .ssv): a plant without
    the extension cannot run it; the one line names the component, the extension, the
    variable, the value and the scenario line; nothing written."""
    rc, text = run(["swap", "case_iii_limited", f"plant={core_plant}", "--out",
                    str(tmp_path / "s")], capsys)
    assert rc == 2
    line, = text.strip().splitlines()
    assert re.search(r"case_iii_limited\.ssv:\d+: component 'plant' has no optional extension "
                     r"'actuator_limits' .*limits = true", line), line
    assert not (tmp_path / "s").exists()


def test_run_refuses_an_absent_extension_set_by_set(core_plant, tmp_path, capsys):
    """The swapped scenario with --set plant.limits=true: refused before stepping (no row)."""
    assert main(["swap", "case_iii", f"plant={core_plant}", "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    rc, text = run(["run", str(tmp_path / "s" / "case_iii_swapped.toml"), "--stop-time", "1",
                    "--out", str(tmp_path / "r"), "--set", "plant.limits=true", "--quiet"],
                   capsys)
    assert rc == 2
    assert ("override (--set or a sweep axis): component 'plant' has no optional extension "
            "'actuator_limits' (its FMU lacks 'limits'), but the scenario sets limits = true"
            in text), text
    assert not (tmp_path / "r" / "results.csv").exists()


def _hand_edited(tmp_path, fmu, contract=True):
    """An "old SSD": case_iii's system as the generators wrote it before the contract tiers
    (every variable of every block declared as a connector, every parameter bound) with the
    plant's source replaced by hand, and (contract) the plant annotated with its block
    contract (else the plant carries no annotation)."""
    from fltrack import blocks
    from fltrack.ssp.files import ssd_bytes
    from fltrack.ssp.vehicles import connectors_of, parameters_of
    system = read_system(SCENARIO_DIR / "quadrotor" / "SystemStructure.ssd")
    for comp in system.components:
        iface = blocks.block(comp.contract[0]).interface
        comp.connectors = connectors_of(iface)
        comp.parameters = parameters_of(iface, {k: p.value for k, p in comp.parameters.items()})
        comp.source = str(FMU_DIR / comp.source.rsplit("/", 1)[-1])
    plant = system.component("plant")
    plant.source = fmu.name
    if not contract:
        plant.contract = None
    ssd = ssd_bytes(system).decode()
    assert 'name="limits"' in ssd and 'name="thrust_applied"' in ssd
    folder = tmp_path / ("annotated" if contract else "plain")
    folder.mkdir()
    (folder / fmu.name).write_bytes(fmu.read_bytes())
    (folder / "SystemStructure.ssd").write_text(ssd)
    toml = (SCENARIO_DIR / "case_iii.toml").read_text().replace(
        '"quadrotor/SystemStructure.ssd"', '"SystemStructure.ssd"').replace(
        '"quadrotor/', f'"{SCENARIO_DIR / "quadrotor"}/')
    (folder / "case.toml").write_text(toml)
    return folder / "case.toml"


def test_old_ssd_with_a_core_only_plant_runs_and_packs_without_the_absent_connectors(
        core_plant, tmp_path, capsys):
    """The old SSD declares and binds every limit variable: with the contract annotation
    the run goes on (the absent connectors and bindings dropped), and the packed .ssp
    declares none of them; without the annotation it is checked as before and refused."""
    toml = _hand_edited(tmp_path, core_plant)
    rc, text = run(["run", str(toml), "--stop-time", "1", "--out", str(tmp_path / "r"),
                    "--no-plots"], capsys)
    assert rc == 0, text
    assert "actuator_limits' absent: assumed inert" in text
    assert main(["pack", str(toml), "--out", str(tmp_path / "p.ssp")]) == 0
    plant = read_system(tmp_path / "p.ssp").component("plant")
    declared = {c.name for c in plant.connectors} | set(plant.parameters)
    for name in ("limits", "thrust_max", "thrust_applied", "torque_applied_body[1]"):
        assert name not in declared, name
    assert {"thrust", "M", "o_world[1]"} <= declared
    assert plant.contract == ("plant", 1)
    plain = _hand_edited(tmp_path, core_plant, contract=False)
    rc, text = run(["run", str(plain), "--stop-time", "1", "--out", str(tmp_path / "r2"),
                    "--quiet"], capsys)
    assert rc == 2 and "the FMU has no variable" in text, text


def _same_but(swapped, own, missing):
    """The swapped run's results.csv is fltrack's own, byte for byte in every column, but for
    the columns `missing` (the optional diagnostics outputs the core-only copies lack, which
    are recorded only where they exist)."""
    import csv as csvmod
    with open(swapped, newline="") as f:
        a = list(csvmod.reader(f))
    with open(own, newline="") as f:
        b = list(csvmod.reader(f))
    assert set(b[0]) - set(a[0]) == set(missing) and set(a[0]) <= set(b[0]), (a[0], b[0])
    keep = [i for i, c in enumerate(b[0]) if c not in missing]
    assert a == [[r[i] for i in keep] for r in b]


def _strip(csv, out, pattern):
    """A copy of a results CSV without the columns matching pattern (a regex)."""
    import csv as csvmod
    with open(csv, newline="") as f:
        rows = list(csvmod.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if not re.match(pattern, c)]
    with open(out, "w", newline="") as f:
        csvmod.writer(f, lineterminator="\n").writerows([[r[i] for i in keep] for r in rows])
    return out


def test_formation_plots_without_the_reference(fmus, tmp_path):
    """A formation whose exosystems record no ref_pos (an optional output): the metrics
    come from the vehicles and targets (the same shape error and ||y|| as with it), the
    reference is None, and the figures are drawn without it instead of a KeyError."""
    from fltrack.studies.plots import formation_metrics, plot_formation
    assert main(["run", "formation_nominal", "--stop-time", "1", "--out", str(tmp_path / "r"),
                 "--no-plots", "--quiet"]) == 0
    csv = tmp_path / "r" / "results.csv"
    stripped = _strip(csv, tmp_path / "s.csv", r".*exosystem\.ref_pos")
    full, m = formation_metrics(Results(csv)), formation_metrics(Results(stripped))
    assert full["reference"] is not None and m["reference"] is None
    assert np.array_equal(full["shape"], m["shape"])
    paths = plot_formation(stripped, tmp_path / "plots", gif=True, snapshots=(0.0, 1.0))
    assert paths and all(p.stat().st_size > 0 for p in paths)


def test_metrics_from_what_the_system_provides(fmus, tmp_path):
    """Without the optional outputs (the exosystem's ref_pos, the plant's thrust_applied,
    the controller's y): summary() computes ||y|| from o_world and target_pos and says
    why max ||o_A - o_r|| is missing; limit_numbers computes y = o_world - target_pos and
    takes applied = command (limits inert) -- y as the controller's own to rounding
    (1e-9 m: the same difference of the same doubles, up to the order of operations),
    applied exactly; the plots are drawn without the reference."""
    assert main(["run", "case_iii", "--stop-time", "2", "--out", str(tmp_path / "r"),
                 "--no-plots", "--quiet", "--step", "0.01"]) == 0
    csv = tmp_path / "r" / "results.csv"
    full = Results(csv)
    assert "plant.thrust_applied" not in full.columns
    stripped = _strip(csv, tmp_path / "stripped.csv", r"exosystem\.ref_pos|controller\.y\[")
    s_full, s = summary(full), summary(Results(stripped))
    assert s["max_norm_y"] == s_full["max_norm_y"]
    assert "max_norm_oA_minus_or_last_10s" not in s and "ref_pos" in s["notes"][0]
    from fltrack.studies.metrics import RunMetrics
    from fltrack.studies.sweep.engine import _figures   # a sweep's row: the same note
    rs = Results(stripped)
    streamed = RunMetrics(rs.columns, last=10.0, kind="vehicle")
    streamed.add_block(rs.data)
    f = _figures(streamed, 10.0)
    assert f["max_track_last"] is None and f["max_y_last"] is not None
    assert "ref_pos" in f["notes"][0]
    paths = plot_run(stripped, tmp_path / "plots")
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)
    # limits.py: y and the applied commands from what is recorded
    notes = []
    r = Results(stripped)
    y = tracking_error(r, notes)
    assert np.abs(y - full.vector("controller.y")).max() <= 1e-9
    act = applied(r, notes)
    assert np.array_equal(act[:, 0], full["controller.thrust"])
    assert any("o_world - exosystem.target_pos" in x for x in notes)
    assert any("taken as the commands" in x for x in notes)


@pytest.mark.parametrize("tool", ["libcosim", "ecos"])
def test_libcosim_and_ecos_run_the_packed_core_only_loop(core_plant, tmp_path, tool):
    """The .ssp packed from the old SSD with a core-only plant declares no absent connector,
    so libcosim and ecos load it and run it; the extension inert, the plant computes what
    fltrack's plant computes, so the tool gives the positions of fltrack's own packed case
    (iii) to the bit (bound 0 m: the same binaries stepped by the same tool)."""
    pytest.importorskip("libcosimpy" if tool == "libcosim" else "ecospy")
    from fltrack.toolchains.libcosim_ecos import run_ecos, run_libcosim
    runner = run_libcosim if tool == "libcosim" else run_ecos
    toml = _hand_edited(tmp_path, core_plant)
    assert main(["pack", str(toml), "--out", str(tmp_path / "core.ssp")]) == 0
    assert main(["pack", "case_iii", "--out", str(tmp_path / "own.ssp")]) == 0
    names = [f"plant.o_world[{i}]" for i in (1, 2, 3)]
    runner(tmp_path / "core.ssp", 0.01, 1.0, names, tmp_path / "core.csv")
    runner(tmp_path / "own.ssp", 0.01, 1.0, names, tmp_path / "own.csv")
    a, b = Results(tmp_path / "core.csv"), Results(tmp_path / "own.csv")
    assert len(a.time) == len(b.time) > 90
    assert np.array_equal(a.vector("plant.o_world"), b.vector("plant.o_world"))


def test_c_host_plan_and_container_of_the_core_only_loop(core_plant, tmp_path):
    """The C host's plan and the container FMU are written from the checked coupling, so
    the absent limit variables of a core-only plant named by the old SSD are in neither
    (no parameter line, no mapping for them), and the rest of the loop is."""
    from fltrack.studies.scenario import load_scenario
    from fltrack.toolchains.c_host import write_plan
    from fltrack.toolchains.container import build_container
    toml = _hand_edited(tmp_path, core_plant)
    plan, _ = write_plan(toml, tmp_path / "plan.txt", step=0.01, stop=0.1)
    text = plan.read_text()
    assert "fmu plant " in text and "link plant " in text
    assert "# plant: optional extension 'actuator_limits' absent: assumed inert" in text
    assert "param plant real" in text            # M, I, the initial state of case (iii)
    assert "param plant boolean" not in text     # limits, the plant's only Boolean: absent
    sc = load_scenario(toml)
    out = build_container(sc.system_def(), sc.parameter_sets(), 0.01, tmp_path / "c.fmu")
    with zipfile.ZipFile(out) as zf:
        md = zf.read("modelDescription.xml").decode()
    assert 'name="plant.M"' in md and "plant.limits" not in md and "plant.thrust_max" not in md


def test_verify_takes_the_swapped_scenario_as_is(fmus3, tmp_path, capsys):
    """`fltrack verify` on case (iii) with a core-only FMI 3 plant (CS + ME) swapped in:
    the same reference (coupled ME) and, the extension being inert, the same deviations as
    fltrack's own loop -- measured equal to the bit on this 2 s, two-step study (bound:
    equal); verify.json and the console say which extension is assumed inert."""
    fmu = core_only_fmu(fmus3["plant"], tmp_path / "core_plant3.fmu")
    assert main(["swap", "case_iii", f"plant={fmu}", "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    args = ["--stop-time", "2", "--steps", "0.01", "0.005"]
    rc, text = run(["verify", str(tmp_path / "s" / "case_iii_swapped.toml"), *args, "--out",
                    str(tmp_path / "v")], capsys)
    assert rc == 0, text
    assert "plant: optional extension 'actuator_limits' absent: assumed inert" in text
    assert main(["verify", "case_iii", *args, "--out", str(tmp_path / "own")]) == 0
    a = json.loads((tmp_path / "v" / "verify.json").read_text())
    b = json.loads((tmp_path / "own" / "verify.json").read_text())
    assert a["extensions"] == {"plant": PLANT_INERT}
    assert "extensions" not in b
    assert a["reference"]["kind"] == b["reference"]["kind"] == "model_exchange"
    for alg in b["table"]:
        assert ([r["max_dev_o"] for r in a["table"][alg]]
                == [r["max_dev_o"] for r in b["table"][alg]])


def test_a_sweep_axis_on_an_absent_extension_is_refused(core_plant, tmp_path, capsys):
    """A sweep over plant.limits of the swapped core-only scenario: refused when the sweep
    file is read (before any run), naming the axis, the component, the extension and the
    variable."""
    assert main(["swap", "case_iii", f"plant={core_plant}", "--out", str(tmp_path / "s")]) == 0
    (tmp_path / "s" / "sweep.toml").write_text(
        'scenario = "case_iii_swapped.toml"\n\n[[axis]]\nname = "plant.limits"\n'
        "values = [true, false]\n")
    capsys.readouterr()
    rc, text = run(["sweep", str(tmp_path / "s" / "sweep.toml"), "--out", str(tmp_path / "w")],
                   capsys)
    assert rc == 2
    assert ("axis 1 ('plant.limits'): component 'plant' has no optional extension "
            "'actuator_limits' (its FMU lacks 'limits')" in text), text
    assert not (tmp_path / "w" / "runs.csv").exists()


def test_swap_two_blocks_one_of_them_model_exchange_only(fmus3, tmp_path, capsys):
    """Two pairs in one call: a core-only, Model-Exchange-only plant (fltrack's FMI 3 plant,
    its extension variables and its CoSimulation element deleted) and fltrack's FMI 3
    controller.  The report says ME only and the scenario gets interface = "me"; the run
    integrates the plant over each step (DOP853, rtol = atol = 1e-8) instead of the CS
    plant's RKMK4 at 10 ms substeps: over 10 s that difference was measured 6.0e-6 m
    (system_tests/foreign/test_swaps.py, bound 1e-4 m there); here 4 s, same bound
    (measured 6.0e-6 m)."""
    plant = core_only_fmu(fmus3["plant"], tmp_path / "me_plant.fmu", me_only=True)
    rc, text = run(["swap", "case_iii", f"plant={plant}", f"controller={fmus3['controller']}",
                    "--out", str(tmp_path / "s")], capsys)
    assert rc == 0, text
    assert "FMI 3.0, Model Exchange)" in text and "Model Exchange only" in text
    assert "controller: controller.fmu" in text
    toml = tmp_path / "s" / "case_iii_swapped.toml"
    assert '[components.plant]\ninterface = "me"' in toml.read_text()
    rc, text = run(["run", str(toml), "--stop-time", STOP, "--out", str(tmp_path / "r"),
                    "--no-plots"], capsys)
    assert rc == 0, text
    assert "plant: Model Exchange, integrated by the master" in text
    assert main(["run", "case_iii", "--stop-time", STOP, "--out", str(tmp_path / "own"),
                 "--no-plots", "--quiet"]) == 0
    a, b = Results(tmp_path / "r" / "results.csv"), Results(tmp_path / "own" / "results.csv")
    d = np.linalg.norm(a.vector("plant.o_world") - b.vector("plant.o_world"), axis=1).max()
    assert d <= 1e-4, d


def test_core_only_controller_and_plant_together(fmus, core_plant, tmp_path, capsys):
    """A core-only controller (no anti_windup variables) and a core-only plant swapped in one
    call: both extensions assumed inert, case (iii)'s results.csv byte-identical to
    fltrack's own loop (the extensions are off in case (iii)); case_iii_limited_aw, which
    switches anti-windup on, is refused naming the controller's extension and its line."""
    ctrl = core_only_fmu(fmus["controller"], tmp_path / "core_ctrl.fmu", block="controller")
    assert main(["swap", "case_iii", f"controller={ctrl}", f"plant={core_plant}", "--out",
                 str(tmp_path / "s")]) == 0
    capsys.readouterr()
    rc, text = run(["run", str(tmp_path / "s" / "case_iii_swapped.toml"), "--stop-time", STOP,
                    "--out", str(tmp_path / "r"), "--no-plots"], capsys)
    assert rc == 0, text
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["extensions"] == {
        "plant": PLANT_INERT, "controller": CONTROLLER_INERT}
    assert main(["run", "case_iii", "--stop-time", STOP, "--out", str(tmp_path / "own"),
                 "--no-plots", "--quiet"]) == 0
    _same_but(tmp_path / "r" / "results.csv", tmp_path / "own" / "results.csv",
              {"plant.orthonormality_error", "controller.y[1]", "controller.y[2]",
               "controller.y[3]"})
    rc, text = run(["swap", "case_iii_limited_aw", f"controller={ctrl}", "--out",
                    str(tmp_path / "aw")], capsys)
    assert rc == 2 and not (tmp_path / "aw").exists()
    assert re.search(r"case_iii_limited_aw\.ssv:\d+: component 'controller' has no optional "
                     r"extension 'anti_windup' .*anti_windup = 1 \(start 0\)", text), text


@pytest.mark.parametrize("pair, expected", [
    ("plnt={plant}", "has no component 'plnt'"),
    ("plant={missing}", "FMU {missing} not found"),
    ("plant", "expected COMPONENT=PATH.fmu"),
    ("exosystem={plant}", "core variable(s) of the exosystem contract"),
])
def test_swap_errors_are_one_line_and_write_nothing(fmus, tmp_path, capsys, pair, expected):
    """Bad arguments: one line naming the thing at fault, exit 2, no folder written (the
    plant's FMU offered as the exosystem lacks the exosystem's core: its gains, the target
    outputs, ...)."""
    fill = {"plant": fmus["plant"], "missing": tmp_path / "nope.fmu"}
    rc, text = run(["swap", "case_iii", pair.format(**fill), "--out", str(tmp_path / "s")],
                   capsys)
    assert rc == 2
    line, = text.strip().splitlines()
    assert expected.format(**fill) in line, line
    assert not (tmp_path / "s").exists()


def test_the_contract_of_a_component_without_annotation():
    """swap's contract lookup: the annotation; else the block of the FMU the component names
    (by modelName); else, for another tool's FMU, the block of the component's name in the
    vehicle whose blocks the other components' FMUs are (a PVTOL loop's 'plant' is the
    pvtol_plant block, not the quadrotor's plant)."""
    from fltrack.master.model_info import ModelInfo
    from fltrack.ssp.files import ComponentDef
    from fltrack.studies.swap import contract_for
    comp = ComponentDef("plant", "x.fmu", None)
    pvtol = {"plant": ModelInfo("someone_elses_plant", {}),
             "controller": ModelInfo("fltrack_pvtol_controller", {}),
             "exosystem": ModelInfo("fltrack_exosystem", {})}
    assert contract_for(comp, pvtol)[0] == "pvtol_plant"
    assert contract_for(comp, {**pvtol, "plant": ModelInfo("fltrack_unicycle_plant", {})})[0] \
        == "unicycle_plant"
    assert contract_for(comp, {"plant": ModelInfo("someone_elses_plant", {})})[0] == "plant"
    comp.contract = ("rigidbody_plant", 1)
    assert contract_for(comp, pvtol)[0] == "rigidbody_plant"


def _edited(src, dest, old, new):
    """A copy of the FMU src whose modelDescription.xml has old replaced by new (once)."""
    with zipfile.ZipFile(src) as zf:
        files = {i.filename: zf.read(i) for i in zf.infolist()}
    md = files["modelDescription.xml"].decode()
    assert md.count(old) == 1, old
    files["modelDescription.xml"] = md.replace(old, new).encode()
    with zipfile.ZipFile(dest, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return dest


@pytest.mark.parametrize("old, new, expected", [
    ('name="M" valueReference="0" description="actual mass M_A of the vehicle" '
     'causality="parameter" variability="fixed" initial="exact">\n      <Real start="1.0" '
     'unit="kg" />',
     'name="M" valueReference="0" description="actual mass M_A of the vehicle" '
     'causality="parameter" variability="fixed" initial="exact">\n      <Real start="1.0" '
     'unit="m" />',
     "variable 'M' is in m [m], the contract's in kg: different dimensions"),
    ('name="M" valueReference="0" description="actual mass M_A of the vehicle" '
     'causality="parameter"',
     'name="M" valueReference="0" description="actual mass M_A of the vehicle" '
     'causality="input"',
     "variable 'M' has causality 'input', the contract's is 'parameter'"),
])
def test_swap_checks_units_by_definition_and_causality(core_plant, tmp_path, capsys, old, new,
                                                       expected):
    """A plant whose mass is declared in metres (a unit of another dimension, by its
    definition) or as an input: refused by swap in one line naming the variable, nothing
    written."""
    fmu = _edited(core_plant, tmp_path / "bad.fmu", old, new)
    rc, text = run(["swap", "case_iii", f"plant={fmu}", "--out", str(tmp_path / "s")], capsys)
    assert rc == 2
    line, = text.strip().splitlines()
    assert expected in line, line
    assert not (tmp_path / "s").exists()
