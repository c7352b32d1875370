"""The per-run report (fltrack.studies.report): ``fltrack run`` writes report.md and a
self-contained report.html; a real headless browser (chromium) opens the HTML and decodes
every plot; ``fltrack report DIR`` writes the same files again."""
import json
import os
import re
import shutil
import subprocess
import zipfile
from xml.etree import ElementTree as ET

import pytest

from fltrack.testing import cli

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
NEED = pytest.mark.skipif(CHROMIUM is None and not os.environ.get("FLTRACK_REQUIRE_ALL"),
                          reason="chromium (apt: chromium) is not installed")


@pytest.fixture(scope="module")
def run_dir(compiled_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "run"
    rc, text = cli("run", "case_iii_compiled", "--out", out, "--stop-time", "4", "--quiet")
    assert rc == 0, text
    return out


def test_report_md_shows_the_run(run_dir):
    md = (run_dir / "report.md").read_text()
    info = json.loads((run_dir / "summary.json").read_text())
    side = json.loads((run_dir / "results.columns.json").read_text())
    for key in ("max_norm_y_last_10s", "peak_thrust", "peak_torque"):
        assert re.search(rf"^\| {key} \| {info[key]:.6g} \| {re.escape(side['summary'][key]['unit'])} \|",
                         md, re.M), key
    from fltrack.ssp.files import read_ssv
    for f in info["parameter_sets"]:
        assert f"`{f}`" in md
        for name in read_ssv(f):
            assert f"| {name} |" in md, name
    for comp, path in info["fmus"].items():
        with zipfile.ZipFile(path) as zf:
            guid = ET.fromstring(zf.read("modelDescription.xml")).get("guid")
        assert f"| {comp} | `{path}` |" in md and f"`{guid}`" in md
    pngs = sorted(p.name for p in run_dir.glob("*.png"))
    assert pngs and all(f"![{p}]({p})" in md for p in pngs)
    assert "note: the run covers 4 s" in md


@NEED
def test_report_html_opens_in_a_headless_browser_with_every_plot(run_dir, tmp_path):
    """chromium loads the page from the file alone (the plots are data URIs: the file is
    copied away from the run's folder first) and reports, once loaded, each image's decoded
    width: every plot of the folder is there and decoded."""
    assert CHROMIUM, "chromium is required here (FLTRACK_REQUIRE_ALL)"
    page = (run_dir / "report.html").read_text()
    probe = page.replace("</body>", "<script>window.addEventListener('load', () => "
                         "document.body.setAttribute('data-images', Array.from(document.images)"
                         ".map(i => i.complete ? i.naturalWidth : 0).join(',')))</script></body>")
    (tmp_path / "alone.html").write_text(probe)
    r = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                        "--virtual-time-budget=10000", "--dump-dom",
                        (tmp_path / "alone.html").as_uri()],
                       capture_output=True, text=True, timeout=180)
    m = re.search(r'data-images="([0-9,]*)"', r.stdout)
    assert m, r.stdout[-2000:] + r.stderr[-2000:]
    widths = [int(w) for w in m.group(1).split(",") if w]
    assert len(widths) == len(list(run_dir.glob("*.png"))) and all(w > 0 for w in widths), widths
    assert "Run report: case_iii_compiled" in r.stdout


def test_fltrack_report_writes_the_same_files_again(run_dir, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    want = {n: (copy / n).read_text().replace(str(run_dir), str(copy))
            for n in ("report.md", "report.html")}
    for n in want:
        (copy / n).unlink()
    rc, text = cli("report", copy)
    assert rc == 0, text
    for n, body in want.items():
        assert (copy / n).read_text() == body, n
    rc, text = cli("report", tmp_path / "nothing_here")
    assert rc == 2 and text.count("\n") == 1 and "summary.json" in text, text


@pytest.mark.parametrize("summary, columns", [
    ({"parameter_sets": None, "fmus": [1, 2], "components": "x", "notes": "a note",
      "warnings": {"a": 1}, "overrides": [], "extensions": 3}, None),
    ({}, {"columns": [], "summary": ["max_norm_y_last_10s"]}),
    ({}, {"columns": {}, "summary": {"max_norm_y_last_10s": "m"}}),
    ({}, [1, 2, 3]),
])
def test_fltrack_report_on_a_summary_of_another_shape_is_no_traceback(run_dir, tmp_path,
                                                                      summary, columns):
    """A summary.json or results.columns.json edited by hand (valid JSON, other shapes): the
    report leaves out what it cannot read, or refuses in one line; never a traceback."""
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    info = json.loads((copy / "summary.json").read_text())
    (copy / "summary.json").write_text(json.dumps({**info, **summary}))
    if columns is not None:
        (copy / "results.columns.json").write_text(json.dumps(columns))
    rc, text = cli("report", copy)
    assert rc in (0, 2) and "Traceback" not in text, text
    assert rc == 2 or (copy / "report.md").read_text().startswith("# Run report: ")


def test_the_report_shows_the_runs_warnings(run_dir, tmp_path):
    """summary.json's warnings (what the wiring check let pass, undriven inputs) are in the
    report's warnings."""
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    info = json.loads((copy / "summary.json").read_text())
    info["warnings"] = ["component 'x': input 'u' is driven by nothing (start value 0 used)"]
    (copy / "summary.json").write_text(json.dumps(info))
    rc, text = cli("report", copy)
    assert rc == 0, text
    assert "input 'u' is driven by nothing" in (copy / "report.md").read_text()
