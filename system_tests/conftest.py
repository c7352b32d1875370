"""System-test helpers: run the paper's scenarios through the real FMUs and the master.

Every test that runs a scenario through ``run_case`` runs twice, once per FMU set
(fltrack/ssp/sets.py): ``[python]`` on fltrack's Python FMUs (fmus/), ``[compiled]`` on
the compiled set (fmus/compiled/ for every block the registry marks compiled, the Python
FMU for the others), by running the scenario's generated twin ``<case>_compiled``; the
test bodies and their bounds are the same.  ``run_scenario`` runs a scenario as named,
once (for tests about one particular FMU, such as the C plant's)."""
import pytest

from fltrack.master import CoSimulation
from fltrack.ssp.sets import FMU_SETS, scenario_in_set
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.testing import assert_fmu_set


@pytest.fixture(scope="session", params=FMU_SETS)
def fmu_set(request):
    """'python' or 'compiled': the FMU set of the tests that use it (the compiled FMUs are
    built first for the compiled set)."""
    if request.param != FMU_SETS[0]:
        request.getfixturevalue("compiled_fmus")
    return request.param


@pytest.fixture(scope="session")
def run_scenario(fmus, tmp_path_factory):
    """run_scenario(case, h=0.01, overrides=None, algorithm=None, stop=None, record=(),
    fmu_set=None) -> (Result, Results): one co-simulation of the scenario `case` (a name
    under scenarios/ or a .toml path) through the FMUs, output at every step; with fmu_set,
    the run is checked to load that set's FMUs (fltrack.testing.assert_fmu_set)."""
    folder = tmp_path_factory.mktemp("runs")
    counter = iter(range(10 ** 6))

    def run(case, h=0.01, overrides=None, algorithm=None, stop=None, record=(), check=True,
            fmu_set=None):
        sc = with_options(load_scenario(case), step=h, output_interval=h, overrides=overrides,
                          algorithm=algorithm, stop=stop)
        sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record + list(record))
        if fmu_set is not None:
            assert_fmu_set(sim, fmu_set)
        csv = folder / f"{sc.name}-{next(counter)}.csv"
        result = sim.run(sc.experiment, csv)
        if check:
            assert result.completed, result.error
        return result, (Results(csv) if result.rows else None)

    return run


@pytest.fixture(scope="session")
def run_case(run_scenario, fmu_set):
    """run_case(case, ...) -> (Result, Results): run_scenario of `case` in the FMU set of
    the test ('case_iii' runs 'case_iii_compiled' for the compiled set)."""
    def run(case, *args, **kwargs):
        return run_scenario(scenario_in_set(case, fmu_set), *args, fmu_set=fmu_set, **kwargs)
    return run
