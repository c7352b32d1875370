"""fltrack init's copy of the scenarios holds no absolute path: its system files name their
FMUs ../../fmus/<file> as the shipped ones do, and the folder's fmus.toml (shared config)
says that means fltrack's FMU folder; the folder, moved, still runs (issue 24).  The
installed side (the FMU folder moved too) is in system_tests/test_wheel.py."""
import shutil

from fltrack.blocks import FMU_DIR, ROOT, SCENARIO_DIR
from fltrack.testing import cli


def test_an_initialized_folder_runs_after_a_move(compiled_fmus, tmp_path):
    rc, text = cli("init", tmp_path / "mine")
    assert rc == 0, text
    copied = [p for p in (tmp_path / "mine").rglob("*") if p.is_file()]
    assert len(copied) == len([p for p in SCENARIO_DIR.rglob("*") if p.suffix in
                               (".toml", ".ssd", ".ssv")]) + 1       # + fmus.toml
    for p in copied:      # before: every SSD named FMU_DIR by its absolute path
        content = p.read_text()
        for absolute in (str(FMU_DIR), str(ROOT), str(tmp_path)):
            assert absolute not in content, (p, absolute)
    assert (tmp_path / "mine" / "quadrotor_compiled" / "SystemStructure.ssd").read_bytes() == \
        (SCENARIO_DIR / "quadrotor_compiled" / "SystemStructure.ssd").read_bytes()
    shutil.move(tmp_path / "mine", tmp_path / "elsewhere")
    rc, text = cli("run", tmp_path / "elsewhere" / "case_iii_compiled.toml", "--stop-time", "1",
                   "--no-plots", "--quiet", "--out", tmp_path / "run")
    assert rc == 0, text
    assert f"{FMU_DIR / 'compiled' / 'plant.fmu'} (plant)" in text     # fltrack's FMUs
    # fmus.toml pointing at a folder of the user's own, inside the moved folder
    own = tmp_path / "elsewhere" / "my_fmus" / "compiled"
    own.mkdir(parents=True)
    for f in (FMU_DIR / "compiled").glob("*.fmu"):
        shutil.copy(f, own)
    (tmp_path / "elsewhere" / "fmus.toml").write_text('folder = "my_fmus"\n')
    rc, text = cli("run", tmp_path / "elsewhere" / "case_iii_compiled.toml", "--stop-time", "1",
                   "--no-plots", "--quiet", "--out", tmp_path / "run2")
    assert rc == 0, text
    assert f"{own / 'plant.fmu'} (plant)" in text
    (tmp_path / "elsewhere" / "fmus.toml").write_text("folder = 3\n")
    rc, text = cli("run", tmp_path / "elsewhere" / "case_iii_compiled.toml", "--out",
                   tmp_path / "run3")
    assert rc != 0 and 'fmus.toml: folder must be "fltrack"' in text, text
