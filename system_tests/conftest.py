"""System-test helpers: run the paper's scenarios through the real FMUs and the master."""
import pytest

from fltrack.master import CoSimulation
from fltrack.studies.results import Results
from fltrack.studies.scenario import load_scenario, with_options


@pytest.fixture(scope="session")
def run_case(fmus, tmp_path_factory):
    """run_case(case, h=0.01, overrides=None, algorithm=None, stop=None, record=()) ->
    (Result, Results): one co-simulation through the FMUs, output at every step."""
    folder = tmp_path_factory.mktemp("runs")
    counter = iter(range(10 ** 6))

    def run(case, h=0.01, overrides=None, algorithm=None, stop=None, record=(), check=True):
        sc = with_options(load_scenario(case), step=h, output_interval=h, overrides=overrides,
                          algorithm=algorithm, stop=stop)
        sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record + list(record))
        csv = folder / f"{case}-{next(counter)}.csv"
        result = sim.run(sc.experiment, csv)
        if check:
            assert result.completed, result.error
        return result, (Results(csv) if result.rows else None)

    return run
