"""Reference results: the cross-check folders and the FMI-LS-REF files inside each FMU
reproduce when the FMU is simulated again."""
import warnings
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_ref_opt_file
from lxml import etree

from fltrack.blocks import NAMES
from fltrack.master.instances import core_for
from fltrack.build.ref_results import CROSSCHECK, EXPERIMENTS, LS_REF, read_csv, simulate


@pytest.mark.parametrize("block", NAMES)
def test_cross_check_folder_reproduces(fmus, block):
    """Re-simulate from <model>_ref.opt and <model>_in.csv alone (as a cross-check tool
    would) and compare with <model>_ref.csv: fmpy's cross-check tube, and the largest
    difference (the same code gives the same numbers: measured 0)."""
    from fmpy.cross_check import validate_result
    model = core_for(block).interface.model_name
    folder = CROSSCHECK / model
    opts = read_ref_opt_file(folder / f"{model}_ref.opt")
    inputs = read_csv(folder / f"{model}_in.csv")
    ref = read_csv(folder / f"{model}_ref.csv")
    result = simulate_fmu(str(fmus[block]), start_time=opts["StartTime"], stop_time=opts["StopTime"],
                          step_size=opts["StepSize"], output_interval=opts["StepSize"],
                          start_values=EXPERIMENTS[block]["parameters"], input=inputs,
                          output=list(ref.dtype.names[1:]), validate=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        problem = validate_result(result, ref, opts["StartTime"], opts["StopTime"])
    assert not problem, problem
    assert len(result) == len(ref)
    for name in ref.dtype.names[1:]:
        scale = 1.0 + np.abs(ref[name]).max()
        assert np.abs(result[name] - ref[name]).max() <= opts["RelTol"] * scale, name


@pytest.mark.parametrize("block", NAMES)
def test_fmu_carries_its_reference_results(fmus, block):
    with zipfile.ZipFile(fmus[block]) as zf:
        names = set(zf.namelist())
        manifest = etree.fromstring(zf.read(f"{LS_REF}/fmi-ls-manifest.xml"))
        ns = "http://fmi-standard.org/fmi-ls-manifest"
        assert manifest.get(f"{{{ns}}}fmi-ls-name") == "org.fmi-standard.fmi-ls-ref"
        for rel in manifest.findall("Related"):
            target = (f"{LS_REF}/" + rel.get("source")).replace(f"{LS_REF}/../../", "")
            assert target in names, target
        roles = {r.get("role") for r in manifest.findall("Related")}
        assert {"parameter", "result", "testcase", "document"} <= roles
        shipped = zf.read(f"{LS_REF}/reference_result.csv").decode()
    model = core_for(block).interface.model_name
    assert shipped == (CROSSCHECK / model / f"{model}_ref.csv").read_text()


def test_reference_run_is_the_documented_experiment(fmus):
    outputs, result = simulate("plant", fmus["plant"])
    assert result["time"][-1] == EXPERIMENTS["plant"]["stop"]
    # upside down at the start, as documented
    assert result["R[3,3]"][0] == -1.0 and result["o_world[3]"][0] == -50.0
