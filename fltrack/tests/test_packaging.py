"""Where fltrack's files are read and written: a checkout's folders, or an installed tree's
(fltrack/blocks.py decides; system_tests/test_wheel.py runs a real installed wheel)."""
from pathlib import Path

import pytest

from fltrack import blocks


def test_checkout_folders_are_the_clones():
    root = Path(__file__).resolve().parents[2]
    assert blocks.IN_CHECKOUT and blocks.ROOT == root
    assert blocks.FMU_DIR == root / "fmus" and blocks.SCENARIO_DIR == root / "scenarios"
    assert blocks.data_dir("c_plant") == root / "plant" / "quadrotor_c"
    assert blocks.data_dir("c_host") == root / "fltrack" / "toolchains" / "c"
    assert blocks.data_dir("docs") == root / "docs"      # shipped too (issue 24)
    assert blocks.GENERATED_DIR == root
    with pytest.raises(KeyError, match="not shipped data"):
        blocks.data_dir("fmus")


def test_every_data_file_is_packaged():
    """Each file of a data folder the code reads (fltrack/build/c and the docs among them) is
    matched by a package-data pattern (setup.py): what the wheel would miss fails here."""
    text = (blocks.ROOT / "setup.py").read_text()
    ns = {}
    exec(text[text.index("PACKAGE_DATA = {"):text.index("assert set(PACKAGE_DATA)")], ns)
    patterns = {f"fltrack/{blocks.DATA[k][1]}": v for k, v in ns["PACKAGE_DATA"].items()}
    wanted = {"fltrack/scenarios": [p for p in blocks.SCENARIO_DIR.rglob("*") if p.is_file()],
              "fltrack/toolchains/c": list(blocks.data_dir("c_host").glob("*.c")),
              "fltrack/c_plant": [blocks.data_dir("c_plant") / "modelDescription.xml",
                                  *(blocks.data_dir("c_plant") / "src").iterdir()],
              "fltrack/build/c": list(blocks.data_dir("c_layer").iterdir()),
              "fltrack/docs": [p for p in blocks.data_dir("docs").rglob("*") if p.is_file()]}
    data = {f"fltrack/{installed}": name for name, (_, installed) in blocks.DATA.items()}
    for pkg, files in wanted.items():
        folder = blocks.data_dir(data[pkg])
        for f in files:
            rel = f.relative_to(folder)
            assert any(rel.match(p) for p in patterns[pkg]), f"{f} is not package data of {pkg}"


def test_installed_tree_reads_the_data_from_the_package(monkeypatch, tmp_path):
    """Installed, every data folder is under the package (setup.py puts it there)."""
    monkeypatch.setattr(blocks, "IN_CHECKOUT", False)
    monkeypatch.setattr(blocks, "ROOT", tmp_path / "fltrack")
    assert blocks.data_dir("c_plant") == tmp_path / "fltrack" / "c_plant"
    assert blocks.data_dir("c_host") == tmp_path / "fltrack" / "toolchains" / "c"
    assert blocks.data_dir("scenarios") == tmp_path / "fltrack" / "scenarios"
    assert blocks.data_dir("docs") == tmp_path / "fltrack" / "docs"


def test_installed_tree_rebases_the_shipped_fmu_folder(monkeypatch, tmp_path):
    site = tmp_path / "site-packages" / "fltrack"
    home = tmp_path / "home" / "fmus"
    monkeypatch.setattr(blocks, "IN_CHECKOUT", False)
    monkeypatch.setattr(blocks, "ROOT", site)
    monkeypatch.setattr(blocks, "FMU_DIR", home)
    # a shipped scenario's ../../fmus/plant.fmu, from scenarios/quadrotor/
    shipped = (site / "scenarios" / "quadrotor" / "../../fmus/fmi3/plant.fmu").resolve()
    assert blocks.shipped_fmu(shipped) == home / "fmi3" / "plant.fmu"
    # anything else is left as it is (the trust rule then judges it)
    for other in (site / "scenarios" / "x.fmu", tmp_path / "fmus" / "plant.fmu",
                  (site / "fmus" / ".." / ".." / "evil.fmu").resolve()):
        assert blocks.shipped_fmu(other) == other


def test_user_home(monkeypatch, tmp_path):
    monkeypatch.setenv("FLTRACK_HOME", str(tmp_path / "h"))
    assert blocks.user_home() == tmp_path / "h"
    monkeypatch.delenv("FLTRACK_HOME")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert blocks.user_home() == tmp_path / "xdg" / "fltrack"
    monkeypatch.setenv("XDG_DATA_HOME", "relative")   # ignored, as the XDG spec says
    monkeypatch.setenv("HOME", str(tmp_path))
    assert blocks.user_home() == tmp_path / ".local" / "share" / "fltrack"
