"""The project's top level and docs/architecture.md, checked rather than hoped for:

* the top level is the card's (pyproject.toml, README.md, fmus/, plant/, controller/,
  exosystem/, system_tests/) plus what a Python project needs beside them, nothing else;
* plant/ and controller/ hold one folder a vehicle, every one a registered block (or the
  C plant, registered as shipped data), and exosystem/ is itself the one shared block;
* every folder and file docs/architecture.md names exists, so the picture cannot drift from
  the tree unnoticed.
"""
import re
import subprocess
from types import SimpleNamespace

import pytest

from fltrack import blocks

ROOT = blocks.ROOT

#: the card's top level, and what a Python project needs beside it (issue 21)
CARD = {"pyproject.toml", "README.md", "fmus", "plant", "controller", "exosystem", "system_tests"}
BESIDE = {"fltrack", "scenarios", "docs", "examples", "benchmarks", "scripts", "crosscheck", ".ci",
          "Makefile",
          "setup.py", "MANIFEST.in", "CONTRIBUTING.md", "conftest.py", ".gitignore"}


def _tracked_top_level():
    """The first path component of every file git tracks (what a clone holds): build
    products, caches and virtual environments (gitignored) are not the tree."""
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip(f"not a git checkout ({out.stderr.strip()})")
    return {line.split("/")[0] for line in out.stdout.splitlines() if line}


def test_the_top_level_is_the_cards():
    top = _tracked_top_level()
    assert top <= CARD | BESIDE, f"not part of the project's top level: {sorted(top - CARD - BESIDE)}"
    assert CARD <= top | {"fmus"} and "fltrack" in top, f"missing at the top: {sorted(CARD - top)}"


def test_the_kind_folders_hold_only_blocks():
    """Every folder under plant/ and controller/ is a registered block or the C plant's
    shipped data; the exosystem is one block, not a folder of them."""
    c_plant = blocks.DATA["c_plant"][0]
    for kind in ("plant", "controller"):
        for d in sorted(p for p in (ROOT / kind).iterdir() if p.is_dir() and p.name != "__pycache__"):
            rel = d.relative_to(ROOT).as_posix()
            assert rel in blocks.PATHS or rel == c_plant, f"{rel}/ is neither a block nor shipped data"
        assert not (ROOT / kind / "__init__.py").exists(), f"{kind}/ is a kind, not a package"
    assert "exosystem" in blocks.PATHS
    assert {b.path.split("/")[0] for b in blocks.BLOCKS} == set(blocks.KINDS)


#: a path in docs/architecture.md: in backticks, or a word of its picture, with a slash
#: or a file suffix (placeholders like <vehicle> and globs are not paths)
_SUFFIX = (".py", ".c", ".h", ".md", ".xml", ".toml", ".fmu", ".txt")


def _named_paths(text, top):
    """The project paths the page names: words whose first folder is one of the project's
    top level (`plant/quadrotor/core.py`, `fltrack/master/`), and the block file set's bare
    names (`core.py`).  Paths inside an FMU (`resources/...`), relative to a folder the same
    row names (`src/c_plant.c`) or examples (`../../x.fmu`) are not the tree's."""
    picture = text[text.index("```") + 3:text.index("```", text.index("```") + 3)]
    words = set(re.findall(r"`([^`\s]+)`", text)) | set(picture.split())
    out = set()
    for w in words:
        w = w.rstrip(".,;:)").lstrip("(")
        if "<" in w or "*" in w or "{" in w or "=" in w or w.startswith(("fltrack.", "$", "~", "-")):
            continue
        if ("/" in w and w.split("/")[0] in top) or ("/" not in w and w.endswith(_SUFFIX)):
            out.add(w)
    return out


def _exists(word):
    """A path of the page, from the project's top; a bare file name exists in every block
    folder (`core.py`), at the top of the project or of fltrack/, or in the C plant's folder
    (`modelDescription.xml`)."""
    if "/" in word:
        return (ROOT / word).exists()
    return (all((b.folder / word).exists() for b in blocks.BLOCKS)
            or any((d / word).exists() for d in (ROOT, ROOT / "fltrack", blocks.data_dir("c_plant"))))


def test_every_path_docs_architecture_names_exists():
    text = (ROOT / "docs" / "architecture.md").read_text()
    named = _named_paths(text, _tracked_top_level() | {"fmus"})
    # the page names the block folders, the registry and the layers' folders
    assert {"plant/quadrotor/", "controller/pvtol/", "exosystem/", "plant/quadrotor_c/",
            "fltrack/blocks.py", "fltrack/master/", "fltrack/toolchains/c/"} <= named, sorted(named)
    missing = sorted(w for w in named if not w.startswith("fmus/") and not _exists(w))
    assert not missing, f"docs/architecture.md names paths that do not exist: {missing}"
    # the build outputs it names are what fltrack build writes
    for w in named:
        if w.startswith("fmus/") and w.endswith(".fmu"):
            assert blocks.built_by_fltrack(blocks.ROOT / w), f"{w}: not an FMU fltrack builds"


def test_every_block_folder_is_in_the_picture():
    """A new vehicle's folders go into the picture too (the page is the tree's map)."""
    picture = (ROOT / "docs" / "architecture.md").read_text().split("```")[1]
    for path in blocks.PATHS + (blocks.DATA["c_plant"][0],):
        assert f"{path}/" in picture, f"{path}/ is not in docs/architecture.md's picture"


@pytest.mark.parametrize("name", ["pvtol_controller", "controller/pvtol"])
def test_a_contract_annotation_names_a_block_by_its_short_name_or_its_folder(name):
    """Users' SSDs carry block="pvtol_controller" (what fltrack writes): it keeps working, and
    the folder name means the same block; anything else is refused naming the known ones."""
    from fltrack.master.errors import MasterError
    from fltrack.master.optional import contract_interface
    comp = SimpleNamespace(name="controller", origin="x.ssd", contract=(name, "1"))
    assert contract_interface(comp) is blocks.block("pvtol_controller").interface
    comp.contract = ("controller/pvtol_x", "1")
    with pytest.raises(MasterError, match=r"unknown block 'controller/pvtol_x'.*controller/pvtol"):
        contract_interface(comp)
