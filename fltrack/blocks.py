"""The one registry of fltrack's blocks, and the project folders they live in.

A block is a folder under one of the three kinds of block at the top of the project:
``plant/<vehicle>/``, ``controller/<vehicle>/`` (quadrotor, pvtol, unicycle, rigidbody) and the
shared ``exosystem/``.  The registry names each block by its folder (``plant/quadrotor``) and by
its short name (``plant``, ``pvtol_plant``: the FMU file ``<name>.fmu``, the model identifier
``fltrack_<name>``, the SSD contract annotation's block); both are accepted by :func:`block`.
A block is installed as the package ``fltrack.<name>`` (``plant/pvtol/`` is ``fltrack.pvtol_plant``)
and has the same file set:

* ``core.py``       the model core: the equations, no FMI (a :class:`fltrack.contract.ModelCore`)
* ``interface.py``  ``INTERFACE``, the block's interface contract (variables and states)
* ``fmi2.py``       the FMI 2.0 adapter class (a ``fltrack.fmi2_runtime.BlockSlave``)
* ``fmi3.py``       the FMI 3.0 adapter class (a ``fltrack.fmi3_runtime.BlockSlave3``)
* ``experiment.py`` host side: its reference experiment (EXPERIMENT) and the probes of the
  tests over every block (PROBE); not bundled into the FMUs
* ``tests/``        unit tests of the core, FMU-level tests

Everything that needs the list of blocks reads :data:`BLOCKS`: the FMU builds, the
in-process cores of the masters, the reference results, the interface docs, the packaging
(``setup.py``) -- so adding a vehicle is a folder under ``plant/``, one under ``controller/`` and
one line here for each (CONTRIBUTING.md).

Standard library only, and importable on its own (``setup.py`` loads this file by path).
"""
import importlib
import os
from dataclasses import dataclass
from pathlib import Path

#: the installed package's folder (fltrack/)
PACKAGE_DIR = Path(__file__).resolve().parent
#: True in a checkout (a clone, or an editable install of one): the package folder sits
#: beside setup.py and the block folders; False in an installed wheel or sdist
IN_CHECKOUT = ((PACKAGE_DIR.parent / "setup.py").is_file()
               and (PACKAGE_DIR.parent / "plant" / "quadrotor" / "interface.py").is_file())
#: the project folder: in a checkout the clone (the block folders, scenarios/, fmus/, docs/
#: sit here); in an installed tree the package folder, which holds the shipped data
ROOT = PACKAGE_DIR.parent if IN_CHECKOUT else PACKAGE_DIR

#: the data folders shipped in the wheel and sdist: {name: (folder in a checkout, folder in
#: an installed tree)}, both relative to ROOT: the scenarios, the C host's source (package data
#: of fltrack.toolchains, beside the code that builds and runs it), the C plant's sources (the
#: witness of the quadrotor plant's contract, beside the Python plants; setup.py installs it
#: as fltrack/c_plant/), the compiled FMUs' C layer (package data of fltrack.build), the
#: documentation (docs/*.md and its figures: <site-packages>/fltrack/docs when installed)
DATA = {"scenarios": ("scenarios", "scenarios"),
        "c_host": ("fltrack/toolchains/c", "toolchains/c"),
        "c_plant": ("plant/quadrotor_c", "c_plant"),
        "c_layer": ("fltrack/build/c", "build/c"),
        "docs": ("docs", "docs")}


def data_dir(name: str) -> Path:
    """The folder of shipped data `name` (one of :data:`DATA`): its checkout folder in a
    clone, <site-packages>/fltrack/<installed folder> in an installed tree.  The one place
    that decides where fltrack's own files are read from."""
    if name not in DATA:
        raise KeyError(f"{name!r} is not shipped data; the data folders are {', '.join(DATA)}")
    return ROOT / DATA[name][0 if IN_CHECKOUT else 1]


def user_home() -> Path:
    """An installed fltrack's user folder (where ``fltrack build`` writes the FMUs):
    $FLTRACK_HOME, else $XDG_DATA_HOME/fltrack, else ~/.local/share/fltrack."""
    if os.environ.get("FLTRACK_HOME"):
        return Path(os.environ["FLTRACK_HOME"]).expanduser().resolve()
    xdg = os.environ.get("XDG_DATA_HOME")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".local" / "share"
    return (base / "fltrack").resolve()


#: where ``fltrack build`` writes the FMUs (FMI 3 variants in fmus/fmi3/) and the shipped
#: scenarios find them: <clone>/fmus in a checkout, user_home()/fmus when installed
FMU_DIR = ROOT / "fmus" if IN_CHECKOUT else user_home() / "fmus"
#: where scenarios are looked up by name
SCENARIO_DIR = data_dir("scenarios")
#: where the scenarios a command generates go by default (fltrack formation): the clone's
#: scenarios/ in a checkout (the committed files), the current folder when installed
SCENARIO_OUT = SCENARIO_DIR if IN_CHECKOUT else Path(".")
#: how a system file written into SCENARIO_OUT/<system>/ names fltrack's FMU folder
FMU_SOURCE_DIR = "../../fmus" if IN_CHECKOUT else FMU_DIR.as_posix()
#: the default parent of a run's or a study's output folder: <clone>/results in a checkout,
#: ./results (the current folder's) when installed
RESULTS_DIR = ROOT / "results" if IN_CHECKOUT else Path("results")
#: where the commands that regenerate the project's own files (fltrack docs: docs/*.md,
#: fltrack refs: crosscheck/) write by default: the clone in a checkout (the committed
#: files), the current folder when installed (never into site-packages)
GENERATED_DIR = ROOT if IN_CHECKOUT else Path(".")


def shipped_fmu(path: Path) -> Path:
    """A component source of a shipped scenario, resolved: the shipped scenarios name their
    FMUs ``../../fmus/<file>`` relative to their system file, i.e. <ROOT>/fmus/<file>; in an
    installed tree that folder is the user's :data:`FMU_DIR`, so such a path is rebased
    there.  Any other path (and every path in a checkout) is returned as it is."""
    path = Path(path)
    if IN_CHECKOUT or not path.is_relative_to(ROOT / "fmus"):
        return path
    return FMU_DIR / path.relative_to(ROOT / "fmus")


@dataclass(frozen=True)
class Block:
    """One block: its folder, its short name and the classes its modules define."""
    name: str       #: package ``fltrack.<name>``, FMU file ``<name>.fmu``, SSD contract block
    path: str       #: its folder in the project, ``<kind>/<vehicle>`` (``plant/quadrotor``)
    core: str       #: model core class in ``<path>/core.py``
    fmi2: str       #: FMI 2.0 adapter class in ``<path>/fmi2.py``
    fmi3: str       #: FMI 3.0 adapter class in ``<path>/fmi3.py``
    #: also generated as a compiled, Python-free FMU (fltrack/build/compiled.py)
    compiled: bool = False

    @property
    def package(self) -> str:
        return f"fltrack.{self.name}"

    @property
    def folder(self) -> Path:
        """Where the block's modules are: <project>/<path>/ in a checkout (installed as
        fltrack.<name>), site-packages/fltrack/<name>/ in an installed wheel."""
        return Path(importlib.import_module(self.package).__file__).resolve().parent

    @property
    def model_name(self) -> str:
        """modelName of its FMUs (also ``INTERFACE.model_name``)."""
        return f"fltrack_{self.name}"

    @property
    def fmu_file(self) -> str:
        return f"{self.name}.fmu"

    def module(self, kind: str):
        """The imported module ``fltrack.<name>.<kind>`` (core, interface, fmi2, fmi3)."""
        return importlib.import_module(f"{self.package}.{kind}")

    @property
    def interface(self):
        return self.module("interface").INTERFACE

    @property
    def core_class(self):
        return getattr(self.module("core"), self.core)

    def adapter_class(self, fmi: str):
        """The FMI 2 ('fmi2') or FMI 3 ('fmi3') adapter class."""
        return getattr(self.module(fmi), getattr(self, fmi))

    @property
    def experiment(self):
        """The block's ``experiment.py`` as a dict (EXPERIMENT: its reference experiment;
        PROBE: what the tests over every block read), or None if it has none.  Host side
        only: no FMU adapter imports it."""
        try:
            mod = self.module("experiment")
        except ModuleNotFoundError as exc:
            if exc.name != f"{self.package}.experiment":
                raise
            return None
        return {k: getattr(mod, k) for k in ("EXPERIMENT", "PROBE") if hasattr(mod, k)}

    @property
    def probe(self):
        """PROBE of the block's experiment.py (KeyError naming the file if it has none)."""
        ex = self.experiment or {}
        if "PROBE" not in ex:
            raise KeyError(f"{self.path}/experiment.py defines no PROBE (the tests over every "
                           "block read it: CONTRIBUTING.md, adding a block)")
        return ex["PROBE"]


#: the blocks, in the order they are built and documented
BLOCKS = (
    Block("plant", "plant/quadrotor", core="PlantCore", fmi2="PlantFmi2", fmi3="PlantFmi3", compiled=True),
    Block("exosystem", "exosystem", core="ExosystemCore", fmi2="ExosystemFmi2", fmi3="ExosystemFmi3",
          compiled=True),
    Block("controller", "controller/quadrotor", core="ControllerCore", fmi2="ControllerFmi2", fmi3="ControllerFmi3",
          compiled=True),
    Block("pvtol_plant", "plant/pvtol", core="PvtolPlantCore", fmi2="PvtolPlantFmi2", fmi3="PvtolPlantFmi3",
          compiled=True),
    Block("pvtol_controller", "controller/pvtol", core="PvtolControllerCore", fmi2="PvtolControllerFmi2",
          fmi3="PvtolControllerFmi3", compiled=True),
    Block("unicycle_plant", "plant/unicycle", core="UnicyclePlantCore", fmi2="UnicyclePlantFmi2",
          fmi3="UnicyclePlantFmi3", compiled=True),
    Block("unicycle_controller", "controller/unicycle", core="UnicycleControllerCore", fmi2="UnicycleControllerFmi2",
          fmi3="UnicycleControllerFmi3", compiled=True),
    Block("rigidbody_plant", "plant/rigidbody", core="RigidBodyPlantCore", fmi2="RigidBodyPlantFmi2",
          fmi3="RigidBodyPlantFmi3", compiled=True),
    Block("rigidbody_controller", "controller/rigidbody", core="RigidBodyControllerCore", fmi2="RigidBodyControllerFmi2",
          fmi3="RigidBodyControllerFmi3", compiled=True),
)

NAMES = tuple(b.name for b in BLOCKS)
#: the blocks' folders (``plant/quadrotor``, ...), in the order of :data:`BLOCKS`
PATHS = tuple(b.path for b in BLOCKS)
#: the three kinds of block: the folders at the top of the project that hold the blocks
KINDS = ("plant", "controller", "exosystem")


class UnknownBlock(KeyError):
    """A name that is not one of the blocks of :data:`BLOCKS`."""

    def __str__(self):
        return self.args[0]


def block(name: str) -> Block:
    """The block called name ('plant'), by its folder ('plant/quadrotor') or by its model
    name ('fltrack_plant')."""
    for b in BLOCKS:
        if name in (b.name, b.path, b.model_name):
            return b
    raise UnknownBlock(f"unknown block {name!r}; the blocks are {', '.join(NAMES)} "
                       f"(by folder: {', '.join(PATHS)})")


def by_model_name(model_name: str):
    """The block whose FMUs have this modelName, or None (an FMU fltrack did not build)."""
    return next((b for b in BLOCKS if b.model_name == model_name), None)


def built_by_fltrack(path) -> bool:
    """True if path is fmus/ (FMU_DIR, fmus/fmi3/, fmus/compiled/) or one of the FMUs
    'fltrack build' writes there (a block's FMU, its FMI 3 variant, its compiled FMU,
    c_plant.fmu): only then is "run 'fltrack build' first" the fix for a missing file."""
    p, root = Path(path).resolve(), FMU_DIR.resolve()
    files = {b.fmu_file for b in BLOCKS}
    built = ({root / f for f in files} | {root / "fmi3" / f for f in files}
             | {root / "compiled" / b.fmu_file for b in BLOCKS if b.compiled}
             | {root / "c_plant.fmu", root, root / "fmi3", root / "compiled"})
    return p in built


def kind_of(path) -> str:
    """What path is, for a message: 'a folder', 'a FIFO (named pipe)', 'a socket', 'a
    device', 'a file', 'a broken symbolic link' or 'missing'."""
    import stat
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a broken symbolic link" if os.path.islink(path) else "missing"
    except OSError as exc:
        return f"unreadable ({exc.strerror or exc})"
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a device"),
                       (stat.S_ISBLK, "a device"), (stat.S_ISREG, "a file")):
        if test(mode):
            return name
    return "not a regular file"


def not_found(path, what: str = "") -> str:
    """The message for a missing file: the build hint for what fltrack builds, else what it is."""
    if built_by_fltrack(path):
        return f"{path} not found: run 'fltrack build' first" + _compiled_hint(path)
    return f"{what + ' ' if what else ''}{path} not found"


#: how CasADi, which generates the compiled FMUs, is installed with fltrack
COMPILED_EXTRA = "pip install 'fltrack[compiled]'"


def has_casadi() -> bool:
    """Whether CasADi (the compiled FMUs' generator: the [compiled] extra) can be imported."""
    import importlib.util
    return importlib.util.find_spec("casadi") is not None


def _compiled_hint(path) -> str:
    """For a compiled FMU fltrack builds, what its build needs that is missing here (CasADi:
    the [compiled] extra; gcc), else ''."""
    import shutil
    root = (FMU_DIR / "compiled").resolve()
    if root not in (p := Path(path).resolve(), *p.parents):
        return ""
    needs = ([] if has_casadi() else [f"CasADi ({COMPILED_EXTRA})"]) + (
        [] if shutil.which("gcc") else ["gcc"])
    return f" (the compiled FMUs need {' and '.join(needs)}, missing here)" if needs else ""


def not_a_file(path, what: str = "") -> str:
    """The message for a path where a file was expected that is none: what it is instead (a
    folder, a FIFO, ...), or, missing, :func:`not_found`'s."""
    kind = kind_of(path)
    if kind in ("missing", "a file"):
        return not_found(path, what)
    return f"{what + ' ' if what else ''}{path} is {kind}, not a file"
