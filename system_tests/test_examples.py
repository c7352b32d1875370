"""The examples a newcomer starts from (issue 24): examples/api.py runs as a script and
examples/quickstart.ipynb executes top to bottom in a real Jupyter kernel (nbclient and
ipykernel, the [test] extras): a scenario with overrides, its results as a numpy table, a
plot, a swapped block.  Both on the compiled set, 4 s runs."""
import os
import subprocess
import sys

import pytest

from fltrack.blocks import ROOT

REQUIRE_ALL = bool(os.environ.get("FLTRACK_REQUIRE_ALL"))
EXAMPLES = ROOT / "examples"


def test_api_example_runs(fmus, compiled_fmus, tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLES / "api.py"), str(tmp_path)],
                       capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "pole 4: completed" in r.stdout and "pole 6: completed" in r.stdout, r.stdout
    assert "81 rows x 33 columns" in r.stdout, r.stdout      # 4 s at the 50 ms output interval
    # the swap: the Python plant for the compiled one, generated from the same core
    assert "the same rows as the compiled plant's: True" in r.stdout, r.stdout
    assert (tmp_path / "errors.png").stat().st_size > 10_000
    assert (tmp_path / "swapped" / "swap.json").is_file()


def test_quickstart_notebook_executes(fmus, compiled_fmus, tmp_path):
    try:
        import nbclient
        import nbformat
    except ImportError as exc:
        if REQUIRE_ALL:
            raise
        pytest.skip(f"{exc.name} missing: pip install -e '.[test]'")
    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        "commit the notebook without outputs"
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert not [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
                if o.output_type == "error"]
    assert "pole 4: completed" in text and "pole 6: completed" in text, text
    assert "(81, 33)" in text, text
    assert "the same rows as the compiled plant's: True" in text, text
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if "image/png" in o.get("data", {})]
    assert len(images) == 1, "the plot cell shows its figure"
    assert (tmp_path / "quickstart_results" / "pole6" / "results.csv").is_file()
