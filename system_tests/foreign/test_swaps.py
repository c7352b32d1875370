"""The frozen foreign FMUs swapped into the paper's case (iii), alone and together, with no
hand edit but the component's source (issue 20, item 5): through a copy of the committed
system file with that one attribute changed ("hand"), and through `fltrack swap SCENARIO
COMPONENT=PATH.fmu --out DIR` ("swap"); then `fltrack run`, `fltrack verify` and, for the
FMI 2 Co-Simulation ones, the packed .ssp in libcosim.  "all_foreign" swaps all three blocks
at once (the pythonfmu plant and controller and the foreign exosystem of
foreign_exosystem.py): nothing of fltrack's in the loop but the master.

These FMUs expose the paper's interface only (paper_interface.py): no actuator limits, no
anti-windup, no diagnostics.  The masters must take them with every extension inert at its
default and say so (issue 20, item 3); until the `tiers` and `optional` work is on the branch
they are refused ("connector 'max_substep': the FMU has no variable 'max_substep'"), and
`fltrack swap` does not exist: these tests then fail, as they should.  (Checked on a trial
merge with the tiers at a5050c7 and optional at 7910329: all 32 pass, 129 s.)

**What "tracks case (iii) within 5 % of fltrack's own loop" means here.**  The criterion of
the issue is the paper's figure, max ||o - p|| over the last 10 s of the 40 s run (fltrack:
5.5516 m): it must be within 5 % of fltrack's own loop.  Measured on this machine (scratch
system files with the extension connectors removed, the only way to run them before the
masters accept them): 6.9e-8 (CasADi plant), 5.7e-8 (pythonfmu plant, also with the
pythonfmu controller), 6.7e-16 (pythonfmu and pythonfmu3 controllers) relative -- the plants
integrate with other 4th-order methods (DOP853 under the master, RK4 at 5 ms with
re-orthonormalization) than fltrack's (RKMK4 at 10 ms); the controllers' 3/8-rule step at
10 ms gives RK4's step on the thrust chain to rounding; nothing else differs.  5 % is what the issue
asks and what a user can expect of an independent implementation with any consistent
integrator: it is 10x fltrack's own coupling-scheme spread (Jacobi instead of Gauss-Seidel:
-0.34 %, libcosim's fixed-step master: -0.45 %).  But 5 % does *not* catch a wrong convention:
Delta_T added inside I^-1 instead of after it moves the figure by -2.8 %, Delta_chi read as a
body-frame vector by +3.7 % (both measured with mutants of the pythonfmu plant).  So each
swap must also stay within TRAJECTORY = 1e-3 m of fltrack's own loop at every output point
over the whole run: 170x the largest measured difference (6.0e-6 m, the CasADi plant; in
libcosim 6.2e-5 m against fltrack's own packed case, both pythonfmu FMUs), 78x below the
Gauss-Seidel/Jacobi difference (0.078 m), and 460x below the mutants (0.46 m, 0.69 m).
test_a_wrong_convention_is_within_5_percent_but_not_the_trajectory_bound shows both.

The pythonfmu FMUs run only in subprocesses (python -m fltrack.cli, or a probe): their stock
binaries touch freed memory at process exit (test_foreign_fmus.py).
"""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from foreign_common import exporters

from fltrack.master import CoSimulation
from fltrack.studies.scenario import load_scenario
from fltrack.testing import cli, scenario_with_fmus

CASADI, PFMU, PCTRL, PCTRL3 = (exporters.CASADI_PLANT_ID, exporters.PYTHONFMU_PLANT_ID,
                               exporters.PYTHONFMU_CONTROLLER_ID,
                               exporters.PYTHONFMU3_CONTROLLER_ID)
#: the foreign exosystem (foreign_exosystem.py, built by its own module, not exporters.py)
EXO = "pythonfmu_exosystem_cs"
#: the swaps: name -> {block: foreign FMU id}
COMBOS = {"casadi_plant": {"plant": CASADI},
          "pythonfmu_plant": {"plant": PFMU},
          "pythonfmu_controller": {"controller": PCTRL},
          "pythonfmu3_controller": {"controller": PCTRL3},
          "casadi_plant+pythonfmu_controller": {"plant": CASADI, "controller": PCTRL},
          "pythonfmu_plant+pythonfmu_controller": {"plant": PFMU, "controller": PCTRL},
          # all three blocks foreign at once: nothing of fltrack's in the loop but the master
          "all_foreign": {"plant": PFMU, "controller": PCTRL, "exosystem": EXO}}
#: the swaps of FMI 2 Co-Simulation FMUs only (libcosim takes no FMI 3, no Model Exchange)
CS2 = [c for c, s in COMBOS.items() if not {CASADI, PCTRL3} & set(s.values())]
ROUTES = ("hand", "swap")
#: an extension each block's foreign FMU lacks, which the masters must report as inert
INERT = {"plant": "actuator_limits", "controller": "anti_windup",
         "exosystem": "reference_kinds"}

PAPER_FIGURE = 5.5516     # m: fltrack's max ||o - p|| over the last 10 s of case (iii)
RELATIVE = 0.05           # the criterion on that figure
TRAJECTORY = 1e-3         # m: see the module docstring
VERIFY_STOP = 4.0         # s: verify over the flip, where the co-simulation error peaks
VERIFY_STEPS = ("0.0025", "0.005", "0.01")


def load_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(rows[0])}


def position(d, name="plant.o_world"):
    return np.stack([d[f"{name}[{i}]"] for i in (1, 2, 3)], axis=1)


def paper_figure(d):
    """max ||o - p|| over the last 10 s of the run."""
    t = d["time"]
    err = np.linalg.norm(position(d) - position(d, "exosystem.target_pos"), axis=1)
    return float(err[t >= t[-1] - 10.0 - 1e-9].max())


def trajectory_gap(a, b):
    """max ||o_a - o_b|| over the output points both have (the same grid)."""
    assert np.array_equal(a["time"], b["time"])
    return float(np.linalg.norm(position(a) - position(b), axis=1).max())


def assert_tracks(d, own, what):
    figure, ref = paper_figure(d), paper_figure(own)
    assert abs(figure - ref) <= RELATIVE * ref, (what, figure, ref)
    gap = trajectory_gap(d, own)
    assert gap <= TRAJECTORY, (what, gap)
    return figure, gap


# ------------------------------------------------------------------------------ fixtures

@pytest.fixture(scope="module")
def own(fmus, tmp_path_factory):
    """fltrack's own case (iii) over 40 s (Gauss-Seidel, the scenario's grid): the columns."""
    sc = load_scenario("case_iii")
    path = tmp_path_factory.mktemp("own") / "results.csv"
    result = CoSimulation(sc.system, sc.parameter_sets(), sc.record).run(sc.experiment, path)
    assert result.completed, result.error
    d = load_csv(path)
    assert round(paper_figure(d), 4) == PAPER_FIGURE
    return d


def _swap(source, block, fmu, out):
    """`fltrack swap source block=fmu --out out`: the scenario TOML it wrote."""
    rc, text = cli("swap", source, f"{block}={fmu}", "--out", out)
    assert rc == 0, text
    assert "Traceback" not in text, text
    written = sorted(out.glob("*.toml"))
    assert len(written) == 1, (written, text)
    return written[0], text


@pytest.fixture(scope="module")
def any_foreign(foreign_fmu, tmp_path_factory):
    """any_foreign(fmu_id) -> path: exporters.py's FMUs, and the foreign exosystem (EXO)."""
    built = {}

    def get(fmu_id):
        if fmu_id != EXO:
            return foreign_fmu(fmu_id)
        if EXO not in built:
            import importlib.util
            from pathlib import Path
            spec = importlib.util.spec_from_file_location(
                "fltrack_foreign_exosystem_builder",
                Path(__file__).resolve().parent / "foreign_exosystem.py")
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            built[EXO] = module.build_pythonfmu_exosystem_cs(tmp_path_factory.mktemp(EXO))
        return built[EXO]

    return get


@pytest.fixture(scope="module")
def scenario(any_foreign, fmus, tmp_path_factory):
    """scenario(combo, route) -> the scenario TOML of that swap, written once."""
    cache = {}

    def get(combo, route):
        if (combo, route) not in cache:
            swaps = {block: any_foreign(fmu_id) for block, fmu_id in COMBOS[combo].items()}
            folder = tmp_path_factory.mktemp(f"{route}-{combo.replace('+', '-')}")
            if route == "hand":
                cache[combo, route] = scenario_with_fmus(folder, swaps)
            else:
                source = "case_iii"
                for k, (block, fmu) in enumerate(swaps.items()):
                    source, text = _swap(source, block, fmu, folder / str(k))
                    # the report names what the FMU lacks and that it is optional
                    assert INERT[block] in text, text
                cache[combo, route] = source
        return cache[combo, route]

    return get


# ------------------------------------------------------------------------------ fltrack run

@pytest.mark.parametrize("route", ROUTES)
@pytest.mark.parametrize("combo", list(COMBOS))
def test_fltrack_run(scenario, own, tmp_path, combo, route):
    out = tmp_path / "run"
    rc, text = cli("run", scenario(combo, route), "--quiet", "--no-plots", "--out", out)
    assert rc == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"], summary
    for block in COMBOS[combo]:
        # which extension is assumed inert, for which component: console and summary
        assert INERT[block] in text, text
        assert INERT[block] in json.dumps(summary), summary
    kinds = summary["components"]
    assert kinds["plant"] == ("me" if COMBOS[combo].get("plant") == CASADI else "cs2")
    assert kinds["controller"] == ("cs3" if COMBOS[combo].get("controller") == PCTRL3
                                   else "cs2")
    assert kinds["exosystem"] == "cs2"
    assert_tracks(load_csv(out / "results.csv"), own, (combo, route))
    assert abs(summary["max_norm_y_last_10s"] - PAPER_FIGURE) <= RELATIVE * PAPER_FIGURE


def test_a_wrong_convention_is_within_5_percent_but_not_the_trajectory_bound(
        fmus, own, tmp_path):
    """A pythonfmu plant with Delta_T added inside I^-1 (the paper's (5) adds it after): the
    paper figure moves by -2.8 % (within the issue's 5 %), the trajectory by 0.46 m (far out
    of TRAJECTORY): the trajectory bound is what tells a wrong implementation."""
    old = ("acc = mat_vec(I_inv, (IWxW[0] + tau[0], IWxW[1] + tau[1], IWxW[2] + tau[2]))\n"
           "    dW = (acc[0] + d_T[0], acc[1] + d_T[1], acc[2] + d_T[2])")
    new = ("acc = mat_vec(I_inv, (IWxW[0] + tau[0] + d_T[0], IWxW[1] + tau[1] + d_T[1], "
           "IWxW[2] + tau[2] + d_T[2]))\n    dW = acc")
    try:
        fmu = exporters.build_pythonfmu_plant_cs(tmp_path / "fmu",
                                                 edits={"paper_plant": [(old, new)]})
    except exporters.ExporterMissing as exc:
        pytest.skip(str(exc))
    toml = scenario_with_fmus(tmp_path / "sc", {"plant": fmu})
    rc, text = cli("run", toml, "--quiet", "--no-plots", "--out", tmp_path / "run")
    assert rc == 0, text
    d = load_csv(tmp_path / "run" / "results.csv")
    figure, ref = paper_figure(d), paper_figure(own)
    assert 0.01 * ref < abs(figure - ref) <= RELATIVE * ref, (figure, ref)
    assert trajectory_gap(d, own) > 100 * TRAJECTORY


def test_an_actuator_limit_with_a_core_only_plant_is_refused(scenario, tmp_path):
    """Setting the plant's limits on (away from the extension's inert default) with a plant
    that has no limits: refused before stepping, naming the extension; no traceback."""
    toml = scenario("pythonfmu_plant", "hand")
    rc, text = cli("run", toml, "--quiet", "--no-plots", "--set", "plant.limits=true",
                   "--out", tmp_path / "run")
    assert rc != 0, text
    assert "actuator_limits" in text and "plant" in text and "Traceback" not in text, text
    assert not (tmp_path / "run" / "results.csv").is_file() or \
        len((tmp_path / "run" / "results.csv").read_text().splitlines()) <= 1


# ------------------------------------------------------------------------------ fltrack verify

@pytest.fixture(scope="module")
def own_verify(fmus, tmp_path_factory):
    """own_verify(reference) -> verify.json of fltrack's own case (iii) ('me' or
    'richardson'), over VERIFY_STOP with VERIFY_STEPS."""
    cache = {}

    def get(reference):
        if reference not in cache:
            out = tmp_path_factory.mktemp(f"verify-own-{reference}")
            rc, text = cli("verify", "case_iii", "--reference", reference, "--stop-time",
                           VERIFY_STOP, "--steps", *VERIFY_STEPS, "--out", out, "--force")
            assert rc == 0, text
            cache[reference] = json.loads((out / "verify.json").read_text())
        return cache[reference]

    return get


@pytest.mark.parametrize("route", ROUTES)
@pytest.mark.parametrize("combo", list(COMBOS))
def test_fltrack_verify(scenario, own_verify, tmp_path, combo, route):
    """verify takes the swapped system as it is: coupled model exchange where every block has
    ME (the CasADi plant alone; its monolithic check then uses fltrack's plant core, the core
    contract it implements), else the Richardson extrapolation of the co-simulation; the
    co-simulation error is first order as for fltrack's own blocks and its constant C within
    5 % of fltrack's own verify against the same kind of reference (measured: CasADi plant
    0.7319 against 0.7314 m/s, the pythonfmu plant 0.749044 against 0.749042 m/s)."""
    out = tmp_path / "verify"
    rc, text = cli("verify", scenario(combo, route), "--stop-time", VERIFY_STOP, "--steps",
                   *VERIFY_STEPS, "--out", out)
    assert rc == 0, text
    rep = json.loads((out / "verify.json").read_text())
    me = COMBOS[combo] == {"plant": CASADI}
    assert rep["reference"]["kind"] == ("model_exchange" if me else "richardson"), rep["reference"]
    if me:
        # the CasADi plant implements the plant's core contract: the coupled ME result is
        # checked against the monolithic solution with fltrack's plant core (verify's bound)
        assert rep["monolithic_check"]["status"] == "ok", rep["monolithic_check"]
    ref = own_verify("me" if me else "richardson")
    for alg in ("gauss-seidel", "jacobi"):
        fit, own_fit = rep["fits"][alg], ref["fits"][alg]
        assert 0.9 <= fit["order"] <= 1.1, (alg, fit)
        assert abs(fit["C_fit"] - own_fit["C_fit"]) <= RELATIVE * own_fit["C_fit"], \
            (alg, fit, own_fit)


# ------------------------------------------------------------------------------ libcosim

def _libcosim_missing():
    try:
        import libcosimpy._internal as internal
        internal.libcosimc()
    except Exception as exc:
        return (f"libcosim cannot be imported ({type(exc).__name__}: {exc}); pip install "
                "libcosimpy; apt-get install -y libtbb12")
    return None


_LIBCOSIM = _libcosim_missing()
needs_libcosim = pytest.mark.skipif(_LIBCOSIM is not None and not os.environ.get(
    "FLTRACK_REQUIRE_ALL"), reason=str(_LIBCOSIM))

_LIBCOSIM_PROBE = r'''
import sys
from fltrack.toolchains.libcosim_ecos import run_libcosim
V = [f"plant.o_world[{i}]" for i in (1, 2, 3)] + [f"exosystem.target_pos[{i}]" for i in (1, 2, 3)]
run_libcosim(sys.argv[1], 0.01, 40.0, V, sys.argv[2])
'''


def libcosim(ssp, out_csv):
    """The packed system in libcosim (40 s at 10 ms), in a child process (the pythonfmu
    binaries' exit-time defect): the columns."""
    r = subprocess.run([sys.executable, "-c", _LIBCOSIM_PROBE, str(ssp), str(out_csv)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    d = load_csv(out_csv)
    keep = np.isclose(d["time"] / 0.05, np.round(d["time"] / 0.05))  # the 0.05 s output grid
    return {k: v[keep] for k, v in d.items()}


def pack(toml, ssp):
    rc, text = cli("pack", toml, "--out", ssp)
    assert rc == 0, text
    return ssp


@pytest.fixture(scope="module")
def own_libcosim(fmus, tmp_path_factory):
    folder = tmp_path_factory.mktemp("libcosim-own")
    return libcosim(pack("case_iii", folder / "case_iii.ssp"), folder / "own.csv")


@needs_libcosim
@pytest.mark.parametrize("route", ROUTES)
@pytest.mark.parametrize("combo", CS2)
def test_libcosim_runs_the_packed_ssp(scenario, own, own_libcosim, tmp_path, combo, route):
    """The swapped scenario packed by `fltrack pack` and run by libcosim: within 5 % of
    fltrack's own loop on the paper figure (libcosim's own master moves it by -0.45 %), and
    within TRAJECTORY of fltrack's own packed case (iii) in libcosim (measured 5.2e-5 m with
    the pythonfmu plant, 1.6e-5 m with the controller, 6.2e-5 m with both)."""
    ssp = pack(scenario(combo, route), tmp_path / "swapped.ssp")
    d = libcosim(ssp, tmp_path / "libcosim.csv")
    figure, ref = paper_figure(d), paper_figure(own)
    assert abs(figure - ref) <= RELATIVE * ref, (figure, ref)
    assert trajectory_gap(d, own_libcosim) <= TRAJECTORY
