"""`fltrack verify` / `fltrack convergence` with the Richardson reference (issue 10, item 4).

* On fltrack's own case (iii), ``--reference richardson`` against the coupled-ME reference.
* With a Co-Simulation-only FMU that fltrack did not build (so no Model Exchange, no fltrack
  FMI 3 twin, no in-process core): verify's reference is the Richardson extrapolation of the
  co-simulation, the reports say so and why, the monolithic check is skipped with its
  reason, and no "run 'fltrack build'" advice appears.  The FMU: fltrack's controller core
  behind pythonfmu 0.7.0's own builder (system_tests/foreign/exporters.py,
  build_pythonfmu_controller_cs); the plant has no feedthrough, so pythonfmu's missing
  dependency information (read as "every output depends on every input") makes no
  algebraic loop with it.  The plant of exporters.py does, with the controller's
  feedthrough: the master solves that loop by iteration.
* The guard: unstable coarse steps of the halving are reported and skipped; too few stable
  runs, or no asymptotic range, are reported (status, exit code 1), not a crash.

The pythonfmu FMUs run only in subprocesses (``python -m fltrack.cli``): their stock binary
touches freed memory at process exit (docs/architecture.md).
"""
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from fltrack.studies.convergence import (common_interval, markdown, richardson_reference,
                                         richardson_steps, study)
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.studies.verify import verify
from fltrack.testing import cli, swapped_scenario

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
_spec = importlib.util.spec_from_file_location("fltrack_foreign_exporters_r",
                                               HERE / "foreign" / "exporters.py")
exporters = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = exporters
_spec.loader.exec_module(exporters)

STOP = 10.0        # contains the flip (over by ~2 s), where the co-simulation error peaks
FOREIGN_ID = exporters.PYTHONFMU_CONTROLLER_ID

@pytest.fixture(scope="module")
def ready(fmus, fmus3):
    return True


@pytest.fixture(scope="module")
def foreign_controller(ready, tmp_path_factory):
    try:
        return exporters.build_pythonfmu_controller_cs(tmp_path_factory.mktemp("foreign_ctrl"))
    except exporters.ExporterMissing as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def richardson_iii(ready, tmp_path_factory):
    """verify(case (iii), 10 s, reference="richardson"): also computes the coupled ME."""
    sc = with_options(load_scenario("case_iii"), stop=STOP)
    return verify(sc, steps=(0.0025, 0.005, 0.01), algorithms=("gauss-seidel",),
                  out_dir=tmp_path_factory.mktemp("rich_iii"), progress=lambda *_: None,
                  reference="richardson")


def test_richardson_reference_agrees_with_the_coupled_me_reference(richardson_iii):
    """Case (iii) over 10 s (the flip, where the co-simulation error peaks, and the approach):
    runs at h = 10, 5, 2.5, 1.25 ms (Gauss-Seidel).

    The bound.  With o(h) = o* + C h^p + D h^(p+1) + ..., the finest run's error is
    C h_f^p (h_f = 1.25 ms; C fitted from d_k = C h_k^p (1 - 2^-p)), and the extrapolation
    cancels that leading term, leaving R - o* = O(h^(p+1)), for p = 1
    R - o* = -D (2 h_f)^2 / 2 = -2 (D/C) h_f * C h_f (plus a term of the same order from the
    fitted p).  So ||R - o*|| <= 0.05 C h_f^p as long as |D/C| <= 0.05 / (2 h_f) = 20 1/s,
    i.e. the first-order error coefficient varies on time scales above 50 ms (the flip takes
    ~1 s).  The coupled-ME reference is o* to its tolerances (1e-10; it matches the
    monolithic solution to 0 m), so the bound is on ||R - o_ME||.  Second, the reference's own
    error estimate, max ||R' - R|| (R' one level coarser), which exceeds the error by
    2^(p+1) - 1 = 3 if the remainder is of order p + 1, must cover it.

    Measured: p = 0.998, C = 2.157 m/s, C h_f = 2.74e-3 m, ||R - o_ME|| = 1.52e-5 m (0.56 % of
    C h_f: margin 9x on the 5 % bound), estimate 4.5e-5 m (margin 3.0x); finest run
    2.73e-3 m from o_ME."""
    rep = richardson_iii
    ref = rep["reference"]
    assert ref["kind"] == "richardson" and ref["status"] == "ok", ref
    assert ref["used_steps"] == [0.01, 0.005, 0.0025, 0.00125]
    assert 0.95 <= ref["order"] <= 1.05 and ref["asymptotic"], ref
    leading = ref["C"] * ref["used_steps"][-1] ** ref["order"]
    diff = ref["vs_model_exchange"]["max_diff_m"]
    assert diff <= 0.05 * leading, (diff, leading)
    assert diff <= ref["error_estimate"], (diff, ref["error_estimate"])
    # the check of the coupled-ME reference ran as usual
    chk = rep["monolithic_check"]
    assert chk["status"] == "ok" and chk["max_diff_m"] <= 1e-6, chk
    assert rep["ok"]
    # the table against the Richardson reference is first order, as against ME
    rows = rep["table"]["gauss-seidel"]
    assert all(r["stable"] for r in rows)
    devs = [r["max_dev_o"] for r in rows]
    assert devs == sorted(devs) and 0.9 <= rep["fits"]["gauss-seidel"]["order"] <= 1.1


def test_unstable_coarse_steps_are_reported_and_skipped(ready):
    """Halving from h = 80 ms (Gauss-Seidel diverges in the flip above 52 ms,
    docs/convergence.md): the 80 ms run is reported with the controller's thrust-singularity
    message; the sequence goes on from 40 ms and, as 40/20/10/5 ms are not yet in the
    asymptotic range (observed orders 3.15, 1.12), one level further (measured: orders 1.12,
    1.03 at 20/10/5/2.5 ms)."""
    sc = with_options(load_scenario("case_iii"), stop=4.0)
    h0 = 0.08
    grid = common_interval(richardson_steps(h0))
    o_ref, info = richardson_reference(sc, ["plant"], grid, h0, progress=lambda *_: None)
    first = info["runs"][0]
    assert first["h"] == 0.08 and not first["stable"]
    assert "thrust" in first["error"] and "singular" in first["error"], first
    assert info["status"] == "ok" and o_ref is not None, info
    assert info["used_steps"] == [0.02, 0.01, 0.005, 0.0025], info["runs"]
    assert "unstable at h = 0.08 s" in info["note"]


def test_too_few_stable_runs_or_no_asymptotic_range_are_reported(ready):
    """From h = 100 ms with 3 levels and no extra halving: 100 ms diverges, 50 and 25 ms run,
    so no order can be fitted: status "failed", with the reason.  Jacobi from 20 ms with no
    extra halving: observed orders 2.04 and 1.01 (measured): "not asymptotic"."""
    sc = with_options(load_scenario("case_iii"), stop=4.0)
    grid = common_interval(richardson_steps(0.1, 3, 0))
    o_ref, info = richardson_reference(sc, ["plant"], grid, 0.1, levels=3, extra=0,
                                       progress=lambda *_: None)
    assert o_ref is None and info["status"] == "failed"
    assert "only 2 stable run(s) of the 3 tried" in info["failure"]
    assert "unstable at h = 0.1 s" in info["failure"]
    jac = with_options(sc, algorithm="jacobi")
    grid = common_interval(richardson_steps(0.02, 4, 0))
    o_ref, info = richardson_reference(jac, ["plant"], grid, 0.02, extra=0,
                                       progress=lambda *_: None)
    assert o_ref is not None and info["status"] == "not asymptotic", info
    assert "not in the asymptotic range" in info["note"]


def test_verify_a_cs_only_fmu_fltrack_did_not_build(foreign_controller, tmp_path, richardson_iii):
    """The swapped system's reference is Richardson (the reason names the component), the
    monolithic check is skipped with its reason, no ME CSV; exit 0.  The foreign controller
    runs fltrack's controller core, so the co-simulation is the same as case (iii)'s: its
    deviations agree with those against case (iii)'s Richardson reference (measured:
    identical, difference 0.0 m; bound 1e-9 m)."""
    toml = swapped_scenario(tmp_path, "controller", foreign_controller)
    out = tmp_path / "v"
    rc, text = cli("verify", toml, "--stop-time", STOP, "--steps", 0.0025, 0.005, 0.01, "--out", out)
    assert rc == 0, text
    assert "run 'fltrack build'" not in text
    assert ("Reference: **Richardson extrapolation of the co-simulation (gauss-seidel) at h = "
            "0.01, 0.005, 0.0025, 0.00125 s, fitted order p = ") in text
    assert (f"because component 'controller' ({FOREIGN_ID}.fmu, FMI 2.0) has no Model Exchange "
            "interface and is not one of fltrack's FMUs") in text
    assert "Monolithic check skipped: there is no coupled-ME result to check" in text
    assert "asymptotic range reached" in text
    rep = json.loads((out / "verify.json").read_text())
    assert rep["reference"]["kind"] == "richardson" and rep["reference"]["status"] == "ok"
    assert rep["model_exchange"] is None and rep["monolithic_check"]["status"] == "skipped"
    assert (out / "verify.md").is_file() and (out / "verify.png").is_file()
    assert not (out / "model_exchange.csv").exists()
    mine = {r["h"]: r["max_dev_o"] for r in rep["table"]["gauss-seidel"]}
    theirs = {r["h"]: r["max_dev_o"] for r in richardson_iii["table"]["gauss-seidel"]}
    assert mine.keys() == theirs.keys()
    assert all(abs(mine[h] - theirs[h]) <= 1e-9 for h in mine), (mine, theirs)
    assert rep["reference"]["order"] == pytest.approx(richardson_iii["reference"]["order"], abs=1e-9)


def test_convergence_of_a_cs_only_fmu_fltrack_did_not_build(foreign_controller, tmp_path):
    """The foreign controller declares no units but has the controller's variables and
    causalities: it implements that contract (units not declared are no contradiction), so
    by default the reference is the monolithic solution with fltrack's controller core; with
    --reference richardson, the co-simulation's own extrapolation, without any core."""
    toml = swapped_scenario(tmp_path, "controller", foreign_controller)
    out = tmp_path / "c"
    rc, text = cli("convergence", toml, "--steps", 0.005, 0.01, "--no-bisect", "--out", out)
    assert rc == 0, text
    assert "Reference: **the monolithic solution of the model cores" in text
    assert "its contract is fltrack_controller's" in text
    out = tmp_path / "c-richardson"      # (a folder of its own: an earlier study's is refused)
    rc, text = cli("convergence", toml, "--steps", 0.005, 0.01, "--no-bisect", "--reference",
                   "richardson", "--out", out)
    assert rc == 0, text
    assert "Reference: **Richardson extrapolation" in text
    rep = json.loads((out / "convergence.json").read_text())
    assert rep["reference"]["kind"] == "richardson" and rep["reference"]["status"] == "ok"
    gs = rep["table"]["gauss-seidel"]
    assert all(r["stable"] for r in gs) and 1.8 <= gs[1]["max_dev_o"] / gs[0]["max_dev_o"] <= 2.2


def test_the_coupled_me_master_says_why_it_cannot_take_the_fmu(foreign_controller, tmp_path):
    """`--reference me` (and `fltrack run --model-exchange`) with the foreign CS-only FMU:
    the message says it is not one of fltrack's FMUs, not "run 'fltrack build'"."""
    toml = swapped_scenario(tmp_path, "controller", foreign_controller)
    rc, text = cli("verify", toml, "--stop-time", 1, "--steps", 0.01, "--reference", "me",
                   "--out", tmp_path / "v")
    assert rc == 2 and "is not one of fltrack's FMUs" in text and "fltrack build" not in text, text
    rc, text = cli("run", toml, "--model-exchange", "--stop-time", 1, "--no-plots", "--quiet",
                   "--out", tmp_path / "r")
    assert rc == 2 and "is not one of fltrack's FMUs" in text and "fltrack build" not in text, text


def test_convergence_measures_the_c_plant_against_its_contracts_core(ready, c_plant_fmu):
    """The C plant is not one of fltrack's models but implements the plant's contract, so the
    monolithic reference uses fltrack's plant core (it used to stop: "no in-process model
    core for c_plant.fmu"); the report says so."""
    sc = with_options(load_scenario("case_iii_cplant"), stop=4.0)
    rep = study(sc, steps=(0.01,), algorithms=("gauss-seidel",), bisect=False,
                progress=lambda *_: None)
    ref = rep["reference"]
    assert ref["kind"] == "monolithic" and "contract is fltrack_plant's" in ref["substitutions"][0]
    assert rep["table"]["gauss-seidel"][0]["stable"]
    md = markdown(rep)
    assert "Reference: **the monolithic solution of the model cores" in md
    assert "is not an fltrack model; its contract is fltrack_plant's" in md


def test_verify_the_pythonfmu_plant_of_the_foreign_exporters(ready, tmp_path):
    """The CS-only plant of system_tests/foreign/exporters.py (pythonfmu's builder, no
    dependency information, no units): with the controller's feedthrough the master sees an
    algebraic loop (plant, controller), solves it at every communication point, and verify
    uses the Richardson reference and says so."""
    try:
        fmu = exporters.build_pythonfmu_plant_cs(tmp_path / "fmu")
    except exporters.ExporterMissing as exc:
        pytest.skip(str(exc))
    toml = swapped_scenario(tmp_path, "plant", fmu)
    out = tmp_path / "v"
    rc, text = cli("verify", toml, "--stop-time", 4, "--steps", 0.0025, 0.005, 0.01, "--out", out)
    assert rc == 0, text
    assert "Reference: **Richardson extrapolation of the co-simulation" in text
    assert "component 'plant' (pythonfmu_plant_cs.fmu, FMI 2.0) has no Model Exchange" in text
    assert "run 'fltrack build'" not in text
    rep = json.loads((out / "verify.json").read_text())
    assert rep["reference"]["status"] == "ok" and rep["monolithic_check"]["status"] == "skipped"
    assert np.isfinite(rep["fits"]["gauss-seidel"]["order"])
