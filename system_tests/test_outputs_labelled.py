"""Every output of a run is labelled: results.columns.json beside results.csv gives the unit
and description of every CSV column (from the FMUs' model descriptions) and of every
headline number of summary.json (fltrack.studies.metrics.FIGURES), while the CSV's header
stays the plain names scripts read (issue: a newcomer's first hour)."""
import csv
import json

import pytest

from fltrack.studies.metrics import figure_units
from fltrack.testing import cli


@pytest.mark.parametrize("scenario", ["case_iii_compiled", "formation_nominal_compiled",
                                      "case_iii_limited_aw_compiled"])
def test_every_column_and_summary_number_has_a_unit(compiled_fmus, tmp_path, scenario):
    rc, text = cli("run", scenario, "--no-plots", "--quiet", "--out", tmp_path,
                   "--stop-time", "2")
    assert rc == 0, text
    with open(tmp_path / "results.csv", newline="") as fh:
        header = next(csv.reader(fh))
    side = json.loads((tmp_path / "results.columns.json").read_text())
    assert list(side["columns"]) == header          # every column, in the CSV's order
    assert header[0] == "time" and all("[" not in c.split(".")[0] for c in header)
    for name, meta in side["columns"].items():
        assert meta["unit"], name                     # every recorded variable declares one
        assert meta["description"], name
    assert side["columns"]["time"]["unit"] == "s"
    summary = json.loads((tmp_path / "summary.json").read_text())
    numbers = {k for k, v in summary.items()
               if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert numbers and numbers == set(side["summary"]), numbers ^ set(side["summary"])
    assert side["summary"] == figure_units(summary)
    if scenario.startswith("case_iii_limited"):     # the applied commands' figures too
        assert side["summary"]["peak_thrust_applied"]["unit"] == "N"
        assert side["summary"]["peak_torque_applied"]["unit"] == "N.m"
        assert side["summary"]["rows_at_limit"]["unit"] == "1"
    if scenario.startswith("case_iii"):
        assert side["summary"]["peak_thrust"]["unit"] == "N"
        assert side["summary"]["peak_torque"]["unit"] == "N.m"
        assert side["columns"]["plant.o_world[1]"]["unit"] == "m"
    else:
        assert side["summary"]["min_distance"]["unit"] == "m"


def test_a_run_shorter_than_the_window_says_so(compiled_fmus, tmp_path):
    """A 4 s run's max_norm_y_last_10s is over its whole 4 s: the summary says so (a note,
    printed and in summary.json); a 40 s run has no such note."""
    rc, text = cli("run", "case_iii_compiled", "--no-plots", "--out", tmp_path / "short",
                   "--stop-time", "4")
    assert rc == 0, text
    note = ("the run covers 4 s, less than the 10 s window of the *_last_* figures: they are "
            "over the whole run")
    assert f"note: {note}" in text
    assert note in json.loads((tmp_path / "short" / "summary.json").read_text())["notes"]
    rc, text = cli("run", "case_iii_compiled", "--no-plots", "--out", tmp_path / "long")
    assert rc == 0 and "window of the" not in text, text
