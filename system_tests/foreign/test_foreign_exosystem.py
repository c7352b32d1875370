"""A foreign exosystem (foreign_exosystem.py: the paper's virtual structure written from the
paper, pythonfmu 0.7.0, FMI 2.0 CS, no units, no dependencies, 22 parameters and the 15
outputs case (iii) reads) swapped into case (iii) alone -- fltrack's plant and controller
-- in `fltrack run`, `fltrack verify` and the packed .ssp in libcosim, by three routes:

* ``core_only``: a copy of the committed system file with the exosystem's source changed
  and its connectors and bindings cut down to the frozen table's (what a system file that
  binds only what the case uses looks like; runs whatever the committed file declares);
* ``hand_edited``: the committed system file with only the source changed (docs/byo_block.md's
  promise).  A strict xfail while the committed file declares exosystem connectors beyond
  the frozen table (273 of them before issue 20's `tiers` work);
* ``swap``: ``fltrack swap case_iii exosystem=PATH --out DIR``.  A strict xfail while
  there is no swap command (issue 20's `optional` work).

The guard (every core variable of the exosystem contract is in the frozen table) is a
strict xfail while the contract has no extensions; the ref_pos metric check while
fltrack.master.optional does not exist.  Every xfail expects an AssertionError only.

Tracking: within 5 % of fltrack's own loop (issue 20), measured on max ||y|| over the last
10 s (fltrack's case (iii): 5.5516 m; measured with this exosystem 5.551620 m, the same to
the digits printed; libcosim 5.526876 m, as with fltrack's own exosystem there) and
directly on the target against fltrack's exosystem (max |difference| 4.4e-11 m).  The FMU
runs only in subprocesses (`python -m fltrack.cli`): the stock pythonfmu 0.7.0 binary
touches freed memory at process exit (test_foreign_fmus.py).
"""
import ast
import importlib.util
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fltrack.blocks import SCENARIO_DIR, block
from fltrack.studies.results import Results
from fltrack.testing import cli, scenario_with_fmus, swapped_scenario

HERE = Path(__file__).resolve().parent


def _load(name, file):
    spec = importlib.util.spec_from_file_location(name, HERE / file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


TABLE = _load("fltrack_foreign_exosystem_table", "exosystem_interface.py")
EXO = _load("fltrack_foreign_exosystem_builder", "foreign_exosystem.py")

#: fltrack's case (iii), max ||y|| over the last 10 s of the paper's 40 s (docs/results.md)
PAPER_CASE_III = 5.5516
#: the issue's tracking criterion against fltrack's own loop
TRACKING = 0.05
GROUPS = ("target_pos", "target_vel", "target_acc", "target_jerk", "target_snap")
RECORDED = [f"exosystem.{g}[{i}]" for g in GROUPS[1:] for i in (1, 2, 3)]
#: what the libcosim runs record
LIBCOSIM_VARIABLES = ([f"plant.o_world[{i}]" for i in (1, 2, 3)]
                      + [f"exosystem.target_pos[{i}]" for i in (1, 2, 3)])


# --------------------------------------------------------------------------- probes
def _committed_exosystem_connectors():
    root = ET.parse(SCENARIO_DIR / "quadrotor" / "SystemStructure.ssd").getroot()
    ns = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
    comp = next(c for c in root.iter(f"{ns}Component") if c.get("name") == "exosystem")
    return {c.get("name") for c in comp.iter(f"{ns}Connector")}


#: connectors of the committed system file the foreign exosystem lacks (the refusal today)
BEYOND_CORE = sorted(_committed_exosystem_connectors() - {r[0] for r in TABLE.VARIABLES})
HAS_SWAP = cli("swap", "--help")[0] == 0
#: the masters' handling of optional variables an FMU lacks (issue 20: `optional`)
HAS_OPTIONAL = importlib.util.find_spec("fltrack.master.optional") is not None

ROUTES = [
    "core_only",
    pytest.param("hand_edited", marks=pytest.mark.xfail(
        bool(BEYOND_CORE), strict=True, raises=AssertionError,
        reason=f"the committed SSD declares {len(BEYOND_CORE)} exosystem connectors the "
               "paper's core lacks (issue 20: `tiers`)")),
    pytest.param("swap", marks=pytest.mark.xfail(
        not HAS_SWAP, strict=True, raises=AssertionError, reason="no `fltrack swap` yet (issue 20: `optional`)")),
]


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def foreign_exo(tmp_path_factory):
    """The foreign exosystem FMU, built once per test session."""
    try:
        return EXO.build_pythonfmu_exosystem_cs(tmp_path_factory.mktemp("foreign_exo"))
    except EXO.ExporterMissing as exc:
        if os.environ.get("FLTRACK_REQUIRE_ALL"):
            pytest.fail(str(exc))
        pytest.skip(str(exc))


def _with_record(toml, variables):
    """The scenario TOML toml with [record] variables (it has none: the paper's cases)."""
    text = toml.read_text()
    assert "[record]" not in text, toml
    toml.write_text(text + "\n[record]\nvariables = " + json.dumps(variables) + "\n")
    return toml


def core_only_system(ssd, keep):
    """Cut the exosystem component of the system file ssd down to the connectors and the
    parameter bindings named in keep, and the connections to its outputs in keep."""
    text = ssd.read_text()
    start = text.index('<ssd:Component name="exosystem"')
    end = text.index("</ssd:Component>", start)
    comp = re.sub(r'\s*<ssd:Connector name="([^"]+)"[^>]*>.*?</ssd:Connector>',
                  lambda m: m.group(0) if m.group(1) in keep else "", text[start:end], flags=re.S)
    comp = re.sub(r'\s*<ssv:Parameter name="([^"]+)">.*?</ssv:Parameter>',
                  lambda m: m.group(0) if m.group(1) in keep else "", comp, flags=re.S)
    text = re.sub(r'\s*<ssd:Connection startElement="exosystem" startConnector="([^"]+)"[^>]*/>',
                  lambda m: m.group(0) if m.group(1) in keep else "", text[:start] + comp
                  + text[end:])
    ssd.write_text(text)


@pytest.fixture(scope="module")
def scenarios(fmus, foreign_exo, tmp_path_factory):
    """scenarios(route) -> the scenario TOML of case (iii) with the foreign exosystem."""
    cache = {}

    def make(route):
        if route in cache:
            return cache[route]
        folder = tmp_path_factory.mktemp(route)
        if route == "swap":
            out = folder / "swapped"
            rc, text = cli("swap", "case_iii", f"exosystem={foreign_exo}", "--out", out)
            assert rc == 0, text
            # the report checks the FMU against the contract and says what is absent
            assert "exosystem" in text and ("ref_pos" in text or "diagnostics" in text), text
            tomls = sorted(out.glob("*.toml"))
            assert len(tomls) == 1, (tomls, text)
            cache[route] = tomls[0]
        else:
            toml = swapped_scenario(folder, "exosystem", foreign_exo)
            if route == "core_only":
                core_only_system(folder / "SystemStructure.ssd", {r[0] for r in TABLE.VARIABLES})
                _with_record(toml, RECORDED)
            cache[route] = toml
        return cache[route]

    return make


@pytest.fixture(scope="module")
def own(fmus, tmp_path_factory):
    """fltrack's own case (iii) through `fltrack run` (its summary.json and Results, every
    target derivative recorded), and its packed .ssp."""
    folder = tmp_path_factory.mktemp("own")
    toml = _with_record(scenario_with_fmus(folder / "scenario", {}, name="case_iii_own.toml"),
                        RECORDED)
    rc, text = cli("run", toml, "--quiet", "--no-plots", "--out", folder / "run")
    assert rc == 0, text
    summary = json.loads((folder / "run" / "summary.json").read_text())
    return {"summary": summary, "results": Results(folder / "run" / "results.csv"),
            "toml": toml, "folder": folder}


def _libcosim(ssp, csv):
    """Run the packed .ssp in libcosim (in a subprocess: the pythonfmu binary) -> Results."""
    pytest.importorskip("libcosimpy")
    code = ("import sys; from fltrack.toolchains.libcosim_ecos import run_libcosim; "
            "run_libcosim(sys.argv[1], 0.01, 40.0, sys.argv[3:], sys.argv[2])")
    r = subprocess.run([sys.executable, "-c", code, str(ssp), str(csv), *LIBCOSIM_VARIABLES],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return Results(csv)


def _max_y_last_10s(res):
    t = res.time
    ny = np.linalg.norm(res.vector("plant.o_world") - res.vector("exosystem.target_pos"), axis=1)
    return float(ny[t >= t[-1] - 10.0 - 1e-9].max())


# --------------------------------------------------------------------------- the FMU itself
def _md(fmu):
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_the_fmu_is_pythonfmus_with_its_defaults_and_the_frozen_table(foreign_exo):
    """What the builder wrote: FMI 2.0 Co-Simulation only, no unit anywhere, outputs without
    dependencies, no InitialUnknowns; the variables are the frozen table's, in its order,
    with its causality, variability and start values."""
    md = _md(foreign_exo)
    assert md.get("fmiVersion") == "2.0" and md.get("generationTool") == "PythonFMU 0.7.0"
    assert md.find("CoSimulation") is not None and md.find("ModelExchange") is None
    assert md.find("UnitDefinitions") is None
    assert not [e for e in md.iter() if "unit" in e.attrib or "declaredType" in e.attrib]
    outputs = md.find("ModelStructure/Outputs")
    assert len(outputs) == 15 and not [u for u in outputs if "dependencies" in u.attrib]
    assert md.find("ModelStructure/InitialUnknowns") is None
    svs = md.findall("ModelVariables/ScalarVariable")
    assert [s.get("name") for s in svs] == [r[0] for r in TABLE.VARIABLES]
    for sv, (name, causality, variability, _type, _unit, start, _text) in zip(svs,
                                                                             TABLE.VARIABLES):
        assert (sv.get("causality"), sv.get("variability")) == (causality, variability), name
        real = sv.find("Real")
        assert real is not None, name
        assert (None if real.get("start") is None else float(real.get("start"))) == start, name


def test_nothing_of_fltrack_is_in_the_table_the_builder_or_the_fmu(foreign_exo):
    """The frozen table imports nothing at all; the builder and the slave script import no
    fltrack module; no file in the FMU names or contains fltrack's packages."""
    table = ast.parse((HERE / "exosystem_interface.py").read_text())
    assert not [n for n in ast.walk(table) if isinstance(n, (ast.Import, ast.ImportFrom))]
    for tree in (ast.parse((HERE / "foreign_exosystem.py").read_text()),
                 ast.parse(EXO.script_text())):
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        assert names and not [m for m in names if m.split(".")[0] == "fltrack"], names
    with zipfile.ZipFile(foreign_exo) as z:
        py = [n for n in z.namelist() if n.endswith(".py")]
        # the builder's own runtime (resources/pythonfmu/) and the two files given to it
        own = sorted(n for n in py if not n.startswith("resources/pythonfmu/"))
        assert own == ["resources/foreign_exo_table.py", f"resources/{EXO.EXOSYSTEM_ID}.py"]
        assert not [n for n in z.namelist() if "fltrack" in n.lower()]
        for n in py:
            assert not re.search(r"\b(import|from)\s+fltrack", z.read(n).decode()), n


def test_the_frozen_table_is_what_fltracks_contract_documents():
    """Each row of the frozen table is a variable of fltrack's exosystem contract with the
    same causality, type, unit and start value (the copy by hand was faithful)."""
    iface = block("exosystem").interface
    for name, causality, _variability, type_, unit, start, _text in TABLE.VARIABLES:
        v = iface.var(name)
        assert (v.causality, v.type, v.unit, v.start) == (causality, type_, unit, start), name


@pytest.mark.xfail(not block("exosystem").interface.extensions, strict=True,
                   raises=AssertionError,
                   reason="the exosystem contract has no tiers yet: every variable is core "
                          "(issue 20: `tiers`)")
def test_guard_every_core_variable_of_the_contract_is_in_the_frozen_table():
    """The guard: a contract change that grows (or re-types, re-units) the exosystem's core
    makes a frozen paper-interface FMU stop loading, and this test fail.  Each core
    variable (Interface.core) must be a row of the frozen table with the same causality,
    type and unit (a parameter 'fixed', an output 'continuous')."""
    iface = block("exosystem").interface
    rows = {r[0]: r for r in TABLE.VARIABLES}
    missing = [v.name for v in iface.core if v.name not in rows]
    assert not missing, (f"the core contract grew beyond the paper's exosystem by "
                         f"{len(missing)} variable(s): {', '.join(missing[:8])}"
                         + (" ..." if len(missing) > 8 else ""))
    for v in iface.core:
        _, causality, variability, type_, unit, _, _ = rows[v.name]
        assert (v.causality, v.type, v.unit) == (causality, type_, unit), v.name
        assert variability == {"parameter": "fixed", "output": "continuous"}[v.causality]


_BAD_PARAMETER_PROBE = """
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu = sys.argv[1]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), instanceName="exo",
              modelIdentifier=md.coSimulation.modelIdentifier)
s.instantiate(loggingOn=True)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.setReal([vr["k1"]], [float("nan")])
s.exitInitializationMode()
try:
    s.doStep(0.0, 0.01)
    print("STEPPED")
except Exception as exc:
    print("REFUSED", exc)
"""


def test_a_non_finite_parameter_is_refused_by_the_fmu_naming_it(foreign_exo):
    """fltrack's masters refuse a non-finite parameter themselves; another master may not:
    the FMU logs an error naming the parameter and its value, and refuses to step (fmpy
    directly, in a subprocess)."""
    r = subprocess.run([sys.executable, "-c", _BAD_PARAMETER_PROBE, str(foreign_exo)],
                       capture_output=True, text=True, timeout=300)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text
    assert f"{EXO.EXOSYSTEM_ID}: parameter k1 = nan is not finite" in text, text
    assert "REFUSED fmi2DoStep failed" in text and "STEPPED" not in text, text


# --------------------------------------------------------------------------- in the loop
@pytest.mark.parametrize("route", ROUTES)
def test_fltrack_run(scenarios, own, tmp_path, route, record_property):
    """`fltrack run` over the paper's 40 s: completed; max ||y|| over the last 10 s within
    5 % of fltrack's own loop (and of the documented 5.5516 m); the vehicle's path and the
    target against fltrack's own.

    The target: fltrack's exosystem steps exactly (exp(A h)), this one by RK4 in 2 ms
    substeps; the reference (27) is exact in both.  RK4's error on the fastest filter mode
    (s^2 + 10 s + 10: |lambda| h = 0.018) is ~(lambda h)^5 / 120 = 1.6e-11 of the transient
    per substep, and the modes decay: bound 1e-6 m on target_pos (1.4e-8 of its 70 m peak;
    a wrong gain, sign or phase gives metres), and 1e-8 of each derivative's peak.  The
    plant follows the target: the same bound for o_world."""
    toml = scenarios(route)
    out = tmp_path / "run"
    rc, text = cli("run", toml, "--quiet", "--no-plots", "--out", out)
    assert rc == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] and summary["components"]["exosystem"] == "cs2", summary
    mine, ref = summary["max_norm_y_last_10s"], own["summary"]["max_norm_y_last_10s"]
    record_property("max_norm_y_last_10s", mine)
    assert abs(ref - PAPER_CASE_III) <= 5e-5
    assert abs(mine - ref) <= TRACKING * ref, (mine, ref)
    res, base = Results(out / "results.csv"), own["results"]
    assert len(res.time) == len(base.time) == 801
    groups = GROUPS if route == "core_only" else GROUPS[:1]
    for g in groups:
        d = float(np.abs(res.vector(f"exosystem.{g}") - base.vector(f"exosystem.{g}")).max())
        peak = float(np.abs(base.vector(f"exosystem.{g}")).max())
        record_property(f"max_diff_{g}", d)
        assert d <= (1e-6 if g == "target_pos" else 1e-8 * peak), (g, d, peak)
    d = float(np.linalg.norm(res.vector("plant.o_world") - base.vector("plant.o_world"),
                             axis=1).max())
    record_property("max_diff_o_world", d)
    assert d <= 1e-6, d
    if route != "core_only":
        _paper_metric_is_computed_or_skipped_with_a_note(summary, own["summary"])
        # which extensions were assumed inert for the exosystem (its diagnostics: ref_pos)
        assert "diagnostics" in json.dumps(summary.get("extensions", {})), summary


def _paper_metric_is_computed_or_skipped_with_a_note(summary, ref):
    """max ||o_A - o_r|| needs ref_pos, which the foreign exosystem lacks: summary.json
    either has it computed from what the system provides (then as fltrack's own, within
    the tracking criterion) or says it was skipped, naming ref_pos -- never silently
    missing (issue 20, item 3)."""
    key = "max_norm_oA_minus_or_last_10s"
    if key in summary:
        assert abs(summary[key] - ref[key]) <= TRACKING * ref[key], (summary[key], ref[key])
        return
    notes = json.dumps({k: v for k, v in summary.items() if "note" in k or "skip" in k})
    assert "ref_pos" in notes, f"{key} silently missing from summary.json: {summary}"


@pytest.mark.xfail(not HAS_OPTIONAL, strict=True, raises=AssertionError,
                   reason="summary.json drops the ref_pos metric silently (issue 20 item 3: "
                          "the `optional` work)")
def test_the_paper_metric_without_ref_pos_is_never_silently_missing(scenarios, own, tmp_path):
    """The core-only route (runs today): the metric that needs ref_pos is computed another
    way or skipped with a note naming ref_pos."""
    out = tmp_path / "run"
    rc, text = cli("run", scenarios("core_only"), "--quiet", "--no-plots", "--out", out)
    assert rc == 0, text
    _paper_metric_is_computed_or_skipped_with_a_note(
        json.loads((out / "summary.json").read_text()), own["summary"])


@pytest.fixture(scope="module")
def own_verify(own):
    """fltrack's own case (iii) in `fltrack verify` (coupled model exchange reference)."""
    out = own["folder"] / "verify"
    rc, text = cli("verify", own["toml"], "--stop-time", 4, "--steps", 0.0025, 0.005, 0.01,
                   "--out", out)
    assert rc == 0, text
    return json.loads((out / "verify.json").read_text())


@pytest.mark.parametrize("route", ROUTES)
def test_fltrack_verify(scenarios, own_verify, tmp_path, route):
    """`fltrack verify`: the CS-only foreign exosystem has no ME, so the reference is the
    Richardson extrapolation of the co-simulation (estimated error 4e-5 m); first order
    as with fltrack's blocks, and every deviation within 5 % of fltrack's own loop's
    against coupled model exchange (measured: 0.007064 against 0.007076 m at 10 ms,
    Gauss-Seidel)."""
    out = tmp_path / "verify"
    rc, text = cli("verify", scenarios(route), "--stop-time", 4, "--steps", 0.0025, 0.005,
                   0.01, "--out", out)
    assert rc == 0, text
    assert "Reference: **Richardson extrapolation of the co-simulation" in text, text
    rep = json.loads((out / "verify.json").read_text())
    assert rep["ok"] and rep["monolithic_check"]["status"] == "skipped", rep
    assert 0.9 <= rep["fits"]["gauss-seidel"]["order"] <= 1.1, rep["fits"]
    for alg, rows in own_verify["table"].items():
        mine = {r["h"]: r["max_dev_o"] for r in rep["table"][alg]}
        for r in rows:
            assert abs(mine[r["h"]] - r["max_dev_o"]) <= TRACKING * r["max_dev_o"], (alg, r)


@pytest.fixture(scope="module")
def own_libcosim(own):
    """fltrack's own case (iii), packed, in libcosim."""
    ssp = own["folder"] / "own.ssp"
    rc, text = cli("pack", own["toml"], "--out", ssp)
    assert rc == 0, text
    return _libcosim(ssp, own["folder"] / "libcosim.csv")


@pytest.mark.parametrize("route", ROUTES)
def test_packed_ssp_in_libcosim(scenarios, own, own_libcosim, tmp_path, route,
                                record_property):
    """`fltrack pack`, then libcosim (its own master: Jacobi, feedthrough one step late):
    max ||y|| over the last 10 s within 5 % of fltrack's own loop (measured 5.5269 m
    against 5.5516 m), and against fltrack's own blocks in libcosim the same bounds as in
    `fltrack run` (the coupling is the same; measured 1.7e-11 m)."""
    ssp = tmp_path / "foreign_exo.ssp"
    rc, text = cli("pack", scenarios(route), "--out", ssp)
    assert rc == 0, text
    with zipfile.ZipFile(ssp) as z:
        assert any(n.endswith(f"{EXO.EXOSYSTEM_ID}.fmu") for n in z.namelist()), z.namelist()
    res = _libcosim(ssp, tmp_path / "libcosim.csv")
    assert len(res.time) == 4001 and res.time[-1] == pytest.approx(40.0)
    y = _max_y_last_10s(res)
    record_property("libcosim_max_norm_y_last_10s", y)
    ref = own["summary"]["max_norm_y_last_10s"]
    assert abs(y - ref) <= TRACKING * ref, (y, ref)
    for g in ("plant.o_world", "exosystem.target_pos"):
        d = float(np.abs(res.vector(g) - own_libcosim.vector(g)).max())
        record_property(f"libcosim_max_diff_{g}", d)
        assert d <= 1e-6, (g, d)
