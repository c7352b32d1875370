"""docs/wiring.md: generated (not stale), and its plain-fmpy snippet does what it says."""
import re

import numpy as np

from fltrack.build.docs import SINGLE_FMU_SNIPPET, wiring_markdown


def test_wiring_doc_is_generated(root):
    assert (root / "docs" / "wiring.md").read_text() == wiring_markdown(), (
        "docs/wiring.md is stale: run 'fltrack docs'")


def test_wiring_doc_tables_match_the_system_file(root):
    """The connection rows add up to the SSDs' connections (the paper's loop, and the
    general case's system, which declares the exosystem's turning frame and offset); case
    (iii)'s mass and the controller's k_Omega are where the SSP files put them."""
    from fltrack.ssp import read_system
    text = wiring_markdown()
    n = sum(len(read_system(root / "scenarios" / folder / "SystemStructure.ssd").connections)
            for folder in ("quadrotor", "quadrotor_general"))
    rows = re.findall(r"^\| `[^`]+` \| `[^`]+` \| (\d+) \|$", text, re.M)
    assert sum(map(int, rows)) == n
    assert "| `plant.M` | 1 |  |  | 2 |" in text
    assert re.search(r"^\| `controller.k_Omega` \| 4 \| 10 \| 10 \| 10 \|$", text, re.M)
    assert re.search(r"^\| `controller.k_Omega` \| 4 \| 10 \|$", text, re.M)


def test_single_fmu_snippet_reproduces_the_closed_loop_plant(fmus, tmp_path, capsys):
    """The snippet, as docs/wiring.md shows it, with its two paths pointed at this test's
    run (case (iii), every step recorded, 10 s instead of 40 to keep the test short): the
    plant FMU alone with the scenario's start values and the recorded inputs follows the
    closed loop's vehicle to rounding (measured 5.9e-12 m over 40 s); without the start
    values (the FMU's defaults) it is metres off."""
    from fltrack.cli import main
    assert "```python\n" + SINGLE_FMU_SNIPPET.rstrip() + "\n```" in wiring_markdown()
    out = tmp_path / "run"
    assert main(["run", "case_iii", "--output-interval", "0.01", "--no-plots", "--stop-time",
                 "10", "--out", str(out), "--quiet"]) == 0
    code = (SINGLE_FMU_SNIPPET
            .replace('"results/case_iii-10ms/results.csv"', repr(str(out / "results.csv")))
            .replace('"fmus/plant.fmu"', repr(str(fmus["plant"]))))
    ns = {}
    exec(compile(code, "docs/wiring.md", "exec"), ns)
    dev = np.abs(ns["o"] - ns["r"].vector("plant.o_world")).max()
    assert dev < 1e-9, dev
    assert "max |o_world(plant alone) - o_world(closed loop)|" in capsys.readouterr().out
    res = ns["simulate_fmu"](str(fmus["plant"]), input=ns["u"], stop_time=ns["r"].time[-1],
                             output_interval=0.01, output=["o_world[1]"])
    assert np.abs(res["o_world[1]"] - ns["r"]["plant.o_world[1]"]).max() > 1.0
