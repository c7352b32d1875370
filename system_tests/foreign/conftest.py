"""Fixtures of the foreign-FMU tests: each frozen foreign FMU built once per session by its own
tool (exporters.py).

A missing exporter skips the tests that need it, unless FLTRACK_REQUIRE_ALL is set (then they
fail).  The exosystem's foreign FMU and its tests live in exosystem/ (their own helper)."""
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_common import REQUIRE_ALL, exporters  # noqa: E402


@pytest.fixture(scope="session")
def foreign_fmu(tmp_path_factory):
    """foreign_fmu(fmu_id) -> path: each foreign FMU of exporters.BUILDERS built once per
    session; foreign_fmu.seconds(fmu_id) is how long its build took."""
    cache = {}

    def get(fmu_id):
        if fmu_id not in cache:
            t0 = time.perf_counter()
            try:
                path = exporters.BUILDERS[fmu_id](tmp_path_factory.mktemp(fmu_id))
                cache[fmu_id] = (path, time.perf_counter() - t0)
            except exporters.ExporterMissing as exc:
                cache[fmu_id] = (exc, 0.0)
        result, _ = cache[fmu_id]
        if isinstance(result, exporters.ExporterMissing):
            if REQUIRE_ALL:
                pytest.fail(f"{fmu_id}: {result} (FLTRACK_REQUIRE_ALL is set)")
            pytest.skip(f"{fmu_id}: {result}")
        return result

    get.seconds = lambda fmu_id: cache[fmu_id][1]
    return get

