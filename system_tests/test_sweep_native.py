"""A sweep's native runs (fltrack.toolchains.sweep_native: the C host as a library, the figures
computed in C while it steps) give the master's rows.

The C host makes the master's FMI calls in the master's order (its CSV is the master's byte
for byte: test_c_host.py) and fmi2_batch.c computes the figures with numpy's operations in
numpy's order, so no bound is needed: the figures are equal to the last bit, before and
after the rounding to 12 digits that runs.csv keeps.  A run whose FMU fails is run again
through the master (its row is then the master's by construction); a run that diverges is
found by the same check on the same values (same message).  The master's side of each
comparison is the same worker function with FLTRACK_SWEEP_NATIVE=0."""
import math

import pytest

from fltrack.studies.scenario import with_options
from fltrack.studies.sweep import engine, load_sweep
from fltrack.studies.sweep.spec import run_scenario_of
from fltrack.blocks import SCENARIO_DIR
from fltrack.toolchains import sweep_native as native

WHERE = ("wall_s", "worker")          # where and how long: not results
MONTE_CARLO = SCENARIO_DIR / "sweeps" / "monte_carlo_case_iii.toml"
DIVERGENCE = SCENARIO_DIR / "sweeps" / "divergence_pole_step.toml"


def same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def rows_of(ctx, runs, monkeypatch, native_on):
    monkeypatch.setenv(native.ENV, "1" if native_on else "0")
    engine.drop_cache()
    try:
        rows = [engine.run_one(ctx, run) for run in runs]
        used = [s for s in native._SYSTEMS.values() if s is not None]
    finally:
        engine.drop_cache()
    return rows, used


def assert_rows_equal(master, ours):
    assert len(master) == len(ours)
    for a, b in zip(master, ours):
        assert a.keys() == b.keys()
        diff = {k: (a[k], b[k]) for k in a if k not in WHERE and not same(a[k], b[k])}
        assert not diff, (a["run"], diff)


@pytest.fixture(scope="module")
def monte_carlo(compiled_fmus):
    """The shipped compiled Monte Carlo of case (iii), its first 50 samples, stopped at 12 s
    (the 10 s window then covers 2..12 s: the figures still come from a window, not the
    whole run; the master takes ~0.1 s a run on a loaded machine)."""
    sw = load_sweep(MONTE_CARLO)
    ctx = dict(engine.context(sw), native=native.native_row)
    ctx["scenario"] = with_options(sw.scenario, stop=12.0)
    return ctx, sw.runs[:50]


def test_native_rows_equal_the_masters_on_50_monte_carlo_runs(monte_carlo, monkeypatch):
    ctx, runs = monte_carlo
    master, none = rows_of(ctx, runs, monkeypatch, native_on=False)
    assert none == [], "FLTRACK_SWEEP_NATIVE=0 still ran natively"
    ours, used = rows_of(ctx, runs, monkeypatch, native_on=True)
    assert len(used) == 1, "the compiled system did not run natively"
    assert_rows_equal(master, ours)
    assert {r["status"] for r in ours} <= {"converged", "bounded"}
    assert all(r["max_y_last"] > 0 and r["peak_thrust"] > 0 for r in ours)


def test_native_figures_equal_the_streamed_ones_to_the_last_bit(monte_carlo, tmp_path):
    """Before the rounding: the C figures of a run against fltrack.studies.metrics'
    (the master's streamed figures of the same run)."""
    from fltrack.master import CoSimulation
    from fltrack.studies.metrics import RunMetrics
    ctx, runs = monte_carlo
    window = ctx["window"]
    system = native.NativeSystem(run_scenario_of(ctx["scenario"], runs[0]))
    try:
        for run in runs[:4]:
            sc = run_scenario_of(ctx["scenario"], run)
            error, _, t_end = system.run(sc, run, window)
            assert error is None
            got = system.last
            m = RunMetrics(last=window, kind="vehicle")
            sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record, **sc.master_options())
            result = sim.run(sc.experiment, tmp_path / "results.csv", tap=m)
            assert result.completed, result.error
            want = m.figures()
            for name, key in ((f"max_norm_y_last_{window:g}s", "max_y_last"),
                              (f"max_norm_oA_minus_or_last_{window:g}s", "max_track_last"),
                              ("peak_thrust", "peak_thrust"), ("peak_torque", "peak_torque"),
                              ("t_end", "t_end"), ("rows", "rows")):
                assert getattr(got, key) == want[name], (run.index, name)
            assert t_end == want["t_end"]
    finally:
        system.close()


def test_diverged_and_failed_runs_equal_the_masters(compiled_fmus, monkeypatch):
    """The divergence sweep's runs at h = 0.05 s: the loop loses the flip (the controller's
    step returns discard at the singularity: run again through the master) or explodes
    (the divergence check, in C, with the master's message)."""
    sw = load_sweep(DIVERGENCE)
    ctx = dict(engine.context(sw), native=native.native_row)
    runs = [r for r in sw.runs if r.experiment.get("step") == 0.05]
    assert runs
    master, _ = rows_of(ctx, runs, monkeypatch, native_on=False)
    ours, used = rows_of(ctx, runs, monkeypatch, native_on=True)
    assert len(used) == 1
    assert_rows_equal(master, ours)
    reasons = [r["reason"] for r in ours if r["status"] == "diverged"]
    assert any(r.startswith("the run diverged at t = ") for r in reasons), reasons
    assert any(r.startswith("singularity") for r in reasons), reasons


def test_a_system_with_a_python_fmu_goes_through_the_master(fmus, monkeypatch):
    from fltrack.studies.scenario import load_scenario
    sw = load_sweep(MONTE_CARLO)
    ctx = dict(engine.context(sw), native=native.native_row)
    ctx["scenario"] = with_options(load_scenario("case_iii"), stop=0.5)   # the Python set
    ctx["fmu_set"] = "python"
    monkeypatch.setenv(native.ENV, "1")
    engine.drop_cache()
    try:
        row = engine.run_one(ctx, sw.runs[0])
        assert list(native._SYSTEMS.values()) == [None]
        assert engine._SIMS, "the master did not run it"
    finally:
        engine.drop_cache()
    assert row["status"] in ("converged", "bounded"), row
