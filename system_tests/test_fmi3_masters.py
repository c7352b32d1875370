"""Which independent masters take the compiled FMI 3.0 set (fmus/compiled/fmi3/): checked by
running it, case (iii) packed as an SSP (`fltrack pack`) of the three compiled FMI 3 FMUs.

* ecos (ecospy) runs it: over 40 s its CSV is the same bytes as ecos's run of the packed
  case_iii_compiled (the compiled FMI 2.0 set).  Derived bound 0: the FMI 2 and FMI 3
  layers call the same generated code through the same block_core.c (their outputs are
  bit-identical in fltrack's master: system_tests/test_compiled_loop.py), and ecos steps
  both with the same fixed step and time arithmetic.
* libcosim (libcosimpy) refuses it: its FMU loader reads FMI 1.0 and 2.0 only; the run
  fails naming the FMU and the unsupported FMI version (no silent run).
(The plain C host takes it too: system_tests/test_c_host.py.)
"""
import importlib
import os

import pytest

from fltrack.ssp.sets import COMPILED, scenario_in_set

STOP = 40.0
H = 0.01
VARIABLES = ([f"plant.o_world[{i}]" for i in (1, 2, 3)]
             + [f"exosystem.target_pos[{i}]" for i in (1, 2, 3)]
             + ["controller.thrust"] + [f"controller.torque_body[{i}]" for i in (1, 2, 3)])


def _tool(module):
    try:
        importlib.import_module(module)
        if module == "libcosimpy.CosimExecution":
            importlib.import_module("libcosimpy._internal").libcosimc()
    except Exception as exc:
        why = (f"{module} cannot be imported ({type(exc).__name__}: {exc}); "
               "pip install libcosimpy ecospy; apt-get install -y libtbb12")
        if os.environ.get("FLTRACK_REQUIRE_ALL"):
            pytest.fail(why + " (FLTRACK_REQUIRE_ALL=1)")
        pytest.skip(why)


@pytest.fixture(scope="module")
def packed(fmus, compiled_fmus, compiled3, tmp_path_factory):
    """{"fmi3": the packed case (iii) of the compiled FMI 3 FMUs, "fmi2": case_iii_compiled}."""
    from fltrack.cli import main
    from fltrack.testing import loop_blocks, scenario_with_fmus
    folder = tmp_path_factory.mktemp("fmi3_ssp")
    loop = {b.name for b in loop_blocks()}
    toml3 = scenario_with_fmus(folder / "cc3", {b: p for b, p in compiled3.items() if b in loop})
    out = {}
    for std, scenario in (("fmi3", str(toml3)), ("fmi2", scenario_in_set("case_iii", COMPILED))):
        out[std] = folder / f"{std}.ssp"
        assert main(["pack", scenario, "--out", str(out[std])]) == 0
    return out


def test_ecos_runs_the_compiled_fmi3_set_as_the_fmi2_one(packed, tmp_path):
    _tool("ecospy")
    from fltrack.toolchains.libcosim_ecos import run_ecos
    csv = {}
    for std, ssp in packed.items():
        csv[std] = tmp_path / f"ecos_{std}.csv"
        info = run_ecos(ssp, H, STOP, VARIABLES, csv[std])
        assert info["rows"] == round(STOP / H) + 1
    assert csv["fmi3"].read_bytes() == csv["fmi2"].read_bytes()


def test_libcosim_refuses_fmi3_by_name(packed, tmp_path):
    _tool("libcosimpy.CosimExecution")
    from fltrack.toolchains.libcosim_ecos import run_libcosim
    with pytest.raises(RuntimeError) as err:
        run_libcosim(packed["fmi3"], H, 1.0, VARIABLES, tmp_path / "libcosim.csv")
    assert "Unsupported FMI version for FMU" in str(err.value)
    assert any(f"{c}.fmu" in str(err.value) for c in ("plant", "exosystem", "controller"))
