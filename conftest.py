"""Shared test fixtures: the FMUs are (re)built once per test session into fmus/ (the build is
deterministic, so this is idempotent), and the paper's scenarios are available by name."""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent

#: fixtures that build FMUs: a test that uses none of them (directly or through another
#: fixture) and is not a system test is a unit test (``make unit``)
FMU_FIXTURES = {"fmus", "fmus3", "c_plant_fmu", "compiled_plant_fmu", "compiled_controller_fmu",
                "compiled3", "compiled_exosystem_fmu", "compiled_fmus"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        rel = Path(item.fspath).resolve().relative_to(ROOT)
        if (rel.parts[0] != "system_tests" and rel.parts[:2] != ("plant", "quadrotor_c")
                and not FMU_FIXTURES & set(getattr(item, "fixturenames", ()))):
            item.add_marker(pytest.mark.unit)


@pytest.fixture(scope="session")
def fmus():
    """{block: path} of freshly built FMUs in fmus/ (where the scenarios' SSD points)."""
    from fltrack.blocks import NAMES
    from fltrack.build.fmi2 import build_fmu
    return {b: build_fmu(b, ROOT / "fmus") for b in NAMES}


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def fmus3(fmus):
    """{block: path} of the FMI 3.0 (Model Exchange + Co-Simulation) FMUs in fmus/fmi3/."""
    from fltrack.build.fmi3 import build_fmu3
    from fltrack.blocks import NAMES
    return {b: build_fmu3(b, ROOT / "fmus" / "fmi3") for b in NAMES}


@pytest.fixture(scope="session")
def c_plant_fmu():
    """fmus/c_plant.fmu: the independent C plant (FMI 2.0 ME + CS), compiled by gcc."""
    from fltrack.build.c_plant import build_c_plant
    return build_c_plant(ROOT / "fmus")


@pytest.fixture(scope="session")
def compiled_plant_fmu(compiled_fmus):
    """fmus/compiled/plant.fmu: the plant generated from its core (needs CasADi and gcc,
    like the C plant: without them the tests fail with the build's message)."""
    return compiled_fmus["plant"]


@pytest.fixture(scope="session")
def compiled_controller_fmu(compiled_fmus):
    """fmus/compiled/controller.fmu: the controller generated from its core (CasADi, gcc)."""
    return compiled_fmus["controller"]


@pytest.fixture(scope="session")
def compiled3():
    """{block: path} of fmus/compiled/fmi3/<block>.fmu, the compiled FMI 3.0 FMUs of the
    registry's compiled blocks (CasADi, gcc)."""
    from fltrack.build.compiled import COMPILED_BLOCKS, build_compiled3
    return {b: build_compiled3(b, ROOT / "fmus" / "compiled" / "fmi3") for b in COMPILED_BLOCKS}


@pytest.fixture(scope="session")
def compiled_fmus():
    """{block: path} of the compiled FMUs in fmus/compiled/, one for every block the
    registry marks compiled (fltrack/blocks.py; CasADi and gcc needed)."""
    from fltrack.blocks import BLOCKS
    from fltrack.build.compiled import build_compiled
    return {b.name: build_compiled(b.name, ROOT / "fmus" / "compiled") for b in BLOCKS
            if b.compiled}


@pytest.fixture(scope="session")
def compiled_exosystem_fmu(compiled_fmus):
    """fmus/compiled/exosystem.fmu: the exosystem generated from its core (CasADi, gcc)."""
    return compiled_fmus["exosystem"]
