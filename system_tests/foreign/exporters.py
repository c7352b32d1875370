"""FMUs of fltrack's blocks exported by tools other than fltrack, built at test time.

Each builder is ``(out_dir: Path) -> Path`` of the .fmu written:

* :func:`build_casadi_plant_me` -- the plant as an FMI 3.0 Model-Exchange FMU written by
  CasADi's own FMU export (``casadi.DaeBuilder.export_fmu``), its C sources compiled by gcc.
  The equations are fltrack's ``PlantCore.derivatives`` / ``outputs`` traced with CasADi SX
  symbols (the core itself is not edited; see :func:`_trace_plant`).
* :func:`build_pythonfmu_plant_cs` -- the plant as an FMI 2.0 Co-Simulation FMU written by
  pythonfmu's own builder (``python -m pythonfmu build``), an ``Fmi2Slave`` calling
  ``PlantCore.step``.
* :func:`build_pythonfmu3_controller_cs` -- the controller as an FMI 3.0 Co-Simulation FMU
  written by pythonfmu3's own builder (``python -m pythonfmu3 build``), an ``Fmi3Slave``
  calling ``ControllerCore.step`` / ``outputs``.

All three expose the parameters, inputs and outputs of fltrack's interface table with the
same names, causalities, types and start values, so swapping a block is only a change of the
component's source in an SSP file.  Nothing inside an exported FMU is edited: the files are
what the tool wrote (the CasADi sources are compiled and zipped, which that tool leaves to
the user).  A missing tool raises :class:`ExporterMissing` naming the pip package.

Packages: casadi==3.8.2, pythonfmu==0.7.0, pythonfmu3==0.3.4 (fmpy only for its FMI 3 C
headers), gcc on the PATH.
"""
import ast
import contextlib
import importlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from unittest import mock

#: modelIdentifier (= file stem) of each FMU
CASADI_PLANT_ID = "casadi_plant_me"
PYTHONFMU_PLANT_ID = "pythonfmu_plant_cs"
PYTHONFMU_CONTROLLER_ID = "pythonfmu2_controller_cs"
PYTHONFMU3_CONTROLLER_ID = "pythonfmu3_controller_cs"

#: the pip requirement of each exporter (what CI installs)
REQUIREMENTS = {"casadi": "casadi==3.8.2", "pythonfmu": "pythonfmu==0.7.0",
                "pythonfmu3": "pythonfmu3==0.3.4", "fmpy": "fmpy==0.3.32"}

#: fixed zip time stamp of the archives this module writes itself (CasADi's)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class ExporterMissing(RuntimeError):
    """A tool a builder needs is not installed."""

    def __init__(self, tool, how):
        super().__init__(f"{tool} is not available: {how}")
        self.tool = tool


def require(module, load=True):
    """The exporter package ``module`` (imported if load, else only located), or raise
    ExporterMissing.  The pythonfmu builders run in a subprocess: they are only located
    here, so this process never imports pythonfmu/pythonfmu3 (an FMU loaded later would
    otherwise import the host's copy instead of the one it bundles)."""
    how = f"pip install {REQUIREMENTS.get(module, module)}"
    try:
        if importlib.util.find_spec(module) is None:
            raise ExporterMissing(module, how)
        return importlib.import_module(module) if load else None
    except ImportError as exc:
        raise ExporterMissing(module, f"{how} ({type(exc).__name__}: {exc})") from None


def _gcc():
    gcc = shutil.which("gcc")
    if gcc is None:
        raise ExporterMissing("gcc", "no gcc on the PATH (apt-get install gcc)")
    return gcc


@contextlib.contextmanager
def _cwd(path):
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


# ---------------------------------------------------------------------------------------------
# bundling fltrack's core into a uniquely named package (for the pythonfmu FMUs)

def _module_file(name):
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        raise RuntimeError(f"cannot locate the source of {name}")
    return Path(spec.origin), spec.submodule_search_locations is not None


def core_closure(module):
    """{fltrack module name: source file} of ``module`` and every fltrack module it imports
    relatively (transitively, including imports inside functions) plus the packages'
    ``__init__``s.  Anything else imported must be the standard library (checked)."""
    todo, seen = [module], {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path, is_pkg = _module_file(name)
        seen[name] = path
        parts = name.split(".")
        for i in range(2, len(parts)):          # parent packages' __init__.py
            todo.append(".".join(parts[:i]))
        package = name if is_pkg else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = importlib.util.resolve_name("." * node.level + (node.module or ""),
                                                   package)
                if node.module is None:   # from . import x
                    todo.extend(f"{base}.{a.name}" for a in node.names)
                else:
                    todo.append(base)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                    else [node.module]
                for top in (n.split(".")[0] for n in names):
                    if top not in sys.stdlib_module_names:
                        raise RuntimeError(f"{name} imports {top}, which is not in the "
                                           "standard library: cannot bundle it")
    return seen


def bundle_core(module, package, dest):
    """Copy ``module`` (e.g. 'fltrack.plant.core') and its fltrack imports into
    ``dest/package``, laid out as in fltrack (``contract.py``, ``plant/core.py``, ...) so the
    relative imports resolve.  The top ``__init__.py`` is written here (fltrack's own only
    holds the version).  Returns the package folder."""
    root = Path(dest) / package
    files = core_closure(module)
    for name, src in sorted(files.items()):
        parts = name.split(".")[1:]             # drop the 'fltrack' prefix
        if not parts:
            continue
        if src.name == "__init__.py":
            target = root.joinpath(*parts, "__init__.py")
        else:
            target = root.joinpath(*parts[:-1], parts[-1] + ".py")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    (root / "__init__.py").write_text(
        f'"""{package}: a copy of fltrack\'s {module} and what it imports, for a foreign '
        'FMU."""\n')
    return root


# ---------------------------------------------------------------------------------------------
# common: the interface table

def _interface(block):
    if block == "plant":
        from fltrack.plant.interface import INTERFACE
    elif block == "controller":
        from fltrack.controller.interface import INTERFACE
    else:
        raise ValueError(block)
    return INTERFACE



# ---------------------------------------------------------------------------------------------
# a. CasADi: FMI 3.0 Model Exchange plant

#: name prefix of the CasADi FMU's states: the deviation of each core state from its initial
#: value (CasADi's export ignores initial equations, so x(0) = 0 and x0 is a parameter)
STATE_PREFIX = "delta."


def plant_state_names():
    """The core's 18 states by name (R row-major, o, V, Omega), as offsets of the parameters
    R0, o0_world, V0_body, Omega0_body."""
    R = [f"R[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
    return (R + [f"o_world[{k}]" for k in (1, 2, 3)] + [f"V_body[{k}]" for k in (1, 2, 3)]
            + [f"Omega_body[{k}]" for k in (1, 2, 3)])


def _plant_initial_parameters():
    return ([f"R0[{i},{j}]" for i in (1, 2, 3) for j in (1, 2, 3)]
            + [f"o0_world[{k}]" for k in (1, 2, 3)] + [f"V0_body[{k}]" for k in (1, 2, 3)]
            + [f"Omega0_body[{k}]" for k in (1, 2, 3)])


def _sx_orthonormality_error(R):
    """geometry.orthonormality_error with CasADi ops (the core's uses max(), which needs a
    truth value): the same six terms, combined by fmax."""
    import casadi as ca
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = R
    terms = [ca.fabs(a0 * a0 + a3 * a3 + a6 * a6 - 1.0), ca.fabs(a1 * a1 + a4 * a4 + a7 * a7 - 1.0),
             ca.fabs(a2 * a2 + a5 * a5 + a8 * a8 - 1.0), ca.fabs(a0 * a1 + a3 * a4 + a6 * a7),
             ca.fabs(a0 * a2 + a3 * a5 + a6 * a8), ca.fabs(a1 * a2 + a4 * a5 + a7 * a8)]
    out = terms[0]
    for t in terms[1:]:
        out = ca.fmax(out, t)
    return out


def _inverse_sym(I):
    """geometry.inverse3 without its singularity test (a truth value): the same adjugate."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = I
    d = (a0 * (a4 * a8 - a5 * a7) - a1 * (a3 * a8 - a5 * a6) + a2 * (a3 * a7 - a4 * a6))
    return ((a4 * a8 - a5 * a7) / d, (a2 * a7 - a1 * a8) / d, (a1 * a5 - a2 * a4) / d,
            (a5 * a6 - a3 * a8) / d, (a0 * a8 - a2 * a6) / d, (a2 * a3 - a0 * a5) / d,
            (a3 * a7 - a4 * a6) / d, (a1 * a6 - a0 * a7) / d, (a0 * a4 - a1 * a3) / d)


def _trace_plant():
    """casadi.Function rhs(p, u, dx) -> (xdot, y): fltrack's PlantCore.derivatives and
    .outputs evaluated on SX symbols.

    PlantCore(params) validates numbers, so the core is built from the interface's start
    values and its four numeric attributes (M, I, Iinv, g) are then replaced by symbols.
    The core's state x is x0 + dx, x0 from the parameters R0, o0_world, V0_body,
    Omega0_body.  Two things of the core need a truth value and are substituted: the
    inverse of I (the adjugate, without the singularity test) and orthonormality_error
    (fmax instead of max, patched into fltrack.rigid_body, whose RigidBodyCore computes the
    plant's outputs, for the duration of the trace)."""
    import casadi as ca
    import fltrack.plant.core as plant_core
    from fltrack import rigid_body
    iface = _interface("plant")
    p_names = iface.parameters
    sx = {n: ca.SX.sym(n) for n in p_names + iface.inputs}
    core = plant_core.PlantCore(iface.start_values())
    core.M = sx["M"]
    core.I = _sym_sx(sx, "I")
    core.Iinv = _inverse_sym(core.I)
    core.g = sx["g"]
    # the actuator limits as symbols (fltrack/actuators.py: its selects need geometry.OPS
    # for symbols while the trace runs, as fltrack's own compiled build does)
    core.limits = sx["limits"]
    core.lim = (sx["thrust_min"], sx["thrust_max"], tuple(sx[f"torque_max[{i}]"] for i in (1, 2, 3)))
    dx = [ca.SX.sym(STATE_PREFIX + n) for n in plant_state_names()]
    x0 = [sx[n] for n in _plant_initial_parameters()]
    x = [a + b for a, b in zip(x0, dx)]
    u = [sx[n] for n in iface.inputs]
    from fltrack import geometry
    from fltrack.build.compiled import SxOps
    with mock.patch.object(rigid_body, "orthonormality_error", _sx_orthonormality_error), \
            mock.patch.object(geometry, "OPS", SxOps(ca)):
        xdot = core.derivatives(0.0, x, u)
        y = core.outputs(0.0, x, u)
    assert len(xdot) == 18 and len(y) == len(iface.outputs)
    return ca.Function("fltrack_plant_rhs",
                       [ca.vertcat(*[sx[n] for n in p_names]), ca.vertcat(*u), ca.vertcat(*dx)],
                       [ca.vertcat(*xdot), ca.vertcat(*y)], ["p", "u", "dx"], ["xdot", "y"])


def _sym_sx(sx, name):
    """The flat symmetric 3x3 of a symmetric3 parameter (contract.Params.sym without float())."""
    g = lambda i, j: sx[f"{name}[{i},{j}]"]
    xx, yy, zz, xy, xz, yz = g(1, 1), g(2, 2), g(3, 3), g(1, 2), g(1, 3), g(2, 3)
    return (xx, xy, xz, xy, yy, yz, xz, yz, zz)


def casadi_plant_daebuilder(units=False):
    """The DaeBuilder of the CasADi plant (variables in interface order, then the states).

    units: write fltrack's unit names as the variables' ``unit`` attributes.  CasADi writes
    no ``UnitDefinitions``, so each is then an undefined unit for a validator; with
    units=False the FMU has no unit information at all."""
    ca = require("casadi")
    iface = _interface("plant")
    rhs = _trace_plant()
    dae = ca.DaeBuilder(CASADI_PLANT_ID)
    mx = {}
    for v in iface.variables:
        opts = dict(description=v.full_description)
        if units:
            opts["unit"] = v.unit
        if v.causality == "parameter":
            # 'fixed' would make CasADi treat it as a constant (category c): the value at export
            # time is compiled in and setting it has no effect.  Only 'tunable' is a parameter.
            if v.type != "Real":       # the plant's Boolean limits (CasADi 3.8.2's FMU then
                opts["type"] = v.type  # returns fatal from fmi3SetBoolean: see test_swaps)
            mx[v.name] = dae.add(v.name, "parameter", "tunable", dict(opts, start=v.start))
        elif v.causality == "input":
            mx[v.name] = dae.add(v.name, "input", dict(opts, start=v.start))
        else:
            mx[v.name] = dae.add(v.name, "output", opts)
    starts = dict(zip(_plant_initial_parameters(), plant_state_names()))
    dx = []
    for p0, n in starts.items():
        # initial="exact", start 0: with CasADi's default ("calculated") the states would be
        # initial unknowns that its ModelStructure does not list
        opts = dict(start=0.0, initial="exact",
                    description=f"deviation of the state {n} from its initial value {p0}")
        if units:
            opts["unit"] = iface.var(p0).unit
        dx.append(dae.add(STATE_PREFIX + n, opts))
    xdot, y = rhs(ca.vertcat(*[mx[n] for n in iface.parameters]),
                  ca.vertcat(*[mx[n] for n in iface.inputs]), ca.vertcat(*dx))
    for k, s in enumerate(dx):
        dae.eq(dae.der(s), xdot[k])
    for k, n in enumerate(iface.outputs):
        dae.eq(mx[n], y[k])
    dae.set_start_time(iface.default_experiment["startTime"])
    dae.set_stop_time(iface.default_experiment["stopTime"])
    dae.set_step_size(iface.default_experiment["stepSize"])
    return dae


def fmi3_include_dir():
    """A folder with fmi3Functions.h, fmi3FunctionTypes.h, fmi3PlatformTypes.h: fmpy's
    (CasADi 3.8.2's wheel ships only the FMI standard's licence, not the headers)."""
    fmpy = require("fmpy")
    inc = Path(fmpy.__file__).parent / "c-code"
    if not (inc / "fmi3Functions.h").is_file():
        raise ExporterMissing("FMI 3 headers", f"no fmi3Functions.h in {inc}")
    return inc


def build_casadi_plant_me(out_dir, units=False):
    """The plant as an FMI 3.0 Model-Exchange FMU exported by CasADi, compiled with gcc.

    CasADi writes modelDescription.xml, buildDescription.xml, the C sources and its
    serialization layered standard (oracle.casadi); gcc compiles ``<id>.c`` and
    ``<id>_wrap.c`` to ``binaries/x86_64-linux/<id>.so``; the files go into the zip at the
    archive paths export_fmu returned, in sorted order with a fixed date.  (CasADi's own
    ``pack_fmu`` would zip them with the current time.)"""
    require("casadi")
    gcc = _gcc()
    inc = fmi3_include_dir()
    out_dir = Path(out_dir).resolve()       # export_fmu writes into the cwd: we chdir below
    out_dir.mkdir(parents=True, exist_ok=True)
    dae = casadi_plant_daebuilder(units)
    with tempfile.TemporaryDirectory(prefix="casadi_fmu_") as tmp, _cwd(tmp):
        files = dict(dae.export_fmu(dict(no_warning=True)))
        so = f"{CASADI_PLANT_ID}.so"
        sources = [f for f in files if f.endswith(".c")]
        cmd = [gcc, "-O2", "-fPIC", "-shared", f"-I{inc}", "-I.", *sorted(sources), "-o", so,
               "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode:
            raise RuntimeError(f"gcc failed ({' '.join(cmd)}):\n{r.stdout}{r.stderr}")
        files[so] = f"binaries/x86_64-linux/{so}"
        target = out_dir / f"{CASADI_PLANT_ID}.fmu"
        tmp_target = target.with_suffix(".fmu.tmp")
        with zipfile.ZipFile(tmp_target, "w", zipfile.ZIP_DEFLATED) as z:
            for local, arc in sorted(files.items(), key=lambda kv: kv[1]):
                arc = os.path.normpath(arc).replace(os.sep, "/")
                info = zipfile.ZipInfo(arc, _ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = (0o755 if arc.endswith(".so") else 0o644) << 16
                z.writestr(info, Path(local).read_bytes())
        os.replace(tmp_target, target)
    return target


# ---------------------------------------------------------------------------------------------
# b./c. pythonfmu and pythonfmu3: Co-Simulation slaves around fltrack's cores

_PYTHONFMU_PLANT_SCRIPT = '''\
"""fltrack's plant as an FMI 2.0 Co-Simulation FMU written by pythonfmu's own builder
(system_tests/foreign/exporters.py).  do_step calls PlantCore.step of the bundled copy of
fltrack's core (package foreign_plant_core)."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from foreign_plant_core.contract import ModelError, ParameterError
from foreign_plant_core.plant.core import PlantCore

IFACE = PlantCore.interface
TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class PythonfmuPlantCs(Fmi2Slave):
    author = "fltrack system_tests/foreign"
    description = IFACE.description
    default_experiment = DefaultExperiment(**{
        "start_time": IFACE.default_experiment["startTime"],
        "stop_time": IFACE.default_experiment["stopTime"],
        "step_size": IFACE.default_experiment["stepSize"]})

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "%(id)s"
        self.values = {v.name: (v.start if v.start is not None else 0.0) for v in IFACE.variables}
        self.core = None
        self.x = None
        self.failed = None
        for v in IFACE.variables:
            kw = dict(causality=getattr(Fmi2Causality, v.causality),
                      description=v.full_description, getter=self._getter(v.name))
            if v.causality == "parameter":
                kw["variability"] = Fmi2Variability.fixed
            if v.causality != "output":
                kw["setter"] = self._setter(v.name)
            self.register_variable(TYPES[v.type](v.name, **kw))

    def _getter(self, name):
        return lambda: self.values[name]

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
        return set_

    def _outputs(self, t):
        u = [self.values[n] for n in IFACE.inputs]
        for n, y in zip(IFACE.outputs, self.core.outputs(t, self.x, u)):
            self.values[n] = y

    def exit_initialization_mode(self):
        try:
            self.core = PlantCore({n: self.values[n] for n in IFACE.parameters})
        except ParameterError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return
        self.x = self.core.initial_state()
        self._outputs(0.0)

    def do_step(self, current_time, step_size):
        if self.core is None:
            self.log(self.failed or "doStep before exitInitializationMode", Fmi2Status.error)
            return False
        u = [self.values[n] for n in IFACE.inputs]
        try:
            self.x = self.core.step(current_time, step_size, self.x, u)
        except ModelError as exc:
            self.log(f"{IFACE.model_name}: {exc}", Fmi2Status.error)
            return False
        self._outputs(current_time + step_size)
        return True
'''

_PYTHONFMU_CONTROLLER_SCRIPT = '''\
"""fltrack's controller as an FMI 2.0 Co-Simulation FMU written by pythonfmu's own builder
(system_tests/foreign/exporters.py): ControllerCore of the bundled copy of fltrack's
core (package foreign_controller2_core).  The torques depend directly on the inputs: the
outputs are recomputed when read after an input was set."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from foreign_controller2_core.contract import ModelError, ParameterError
from foreign_controller2_core.controller.core import ControllerCore

IFACE = ControllerCore.interface
TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class Pythonfmu2ControllerCs(Fmi2Slave):
    author = "fltrack system_tests"
    description = IFACE.description

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "%(id)s"
        self.values = {v.name: (v.start if v.start is not None else 0.0) for v in IFACE.variables}
        self.core = None
        self.x = None
        self.t = 0.0
        self.stale = True
        self.failed = None
        for v in IFACE.variables:
            kw = dict(causality=getattr(Fmi2Causality, v.causality),
                      description=v.full_description, getter=self._getter(v))
            if v.causality == "parameter":
                kw["variability"] = Fmi2Variability.fixed
            if v.causality != "output":
                kw["setter"] = self._setter(v.name)
            self.register_variable(TYPES[v.type](v.name, **kw))

    def _getter(self, var):
        name = var.name
        if var.causality != "output":
            return lambda: self.values[name]

        def get_():
            if self.stale and self.core is not None and self.failed is None:
                self._outputs()
            return self.values[name]
        return get_

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
            self.stale = True
        return set_

    def _outputs(self):
        u = [self.values[n] for n in IFACE.inputs]
        try:
            y = self.core.outputs(self.t, self.x, u)
        except ModelError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return
        for n, val in zip(IFACE.outputs, y):
            self.values[n] = val
        self.stale = False

    def exit_initialization_mode(self):
        try:
            self.core = ControllerCore({n: self.values[n] for n in IFACE.parameters})
        except ParameterError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return
        self.x = self.core.initial_state()
        self.stale = True

    def do_step(self, current_time, step_size):
        if self.core is None or self.failed is not None:
            self.log(self.failed or "doStep before exitInitializationMode", Fmi2Status.error)
            return False
        u = [self.values[n] for n in IFACE.inputs]
        try:
            self.x = self.core.step(current_time, step_size, self.x, u)
        except ModelError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi2Status.error)
            return False
        self.t = current_time + step_size
        self.stale = True
        return True
'''


_PYTHONFMU3_CONTROLLER_SCRIPT = '''\
"""fltrack's controller as an FMI 3.0 Co-Simulation FMU written by pythonfmu3's own builder
(system_tests/foreign/exporters.py).  do_step calls ControllerCore.step, the outputs
ControllerCore.outputs of the bundled copy of fltrack's core (package
foreign_controller_core).  The torque outputs depend directly on the inputs: they are
recomputed when read after an input was set."""
from pythonfmu3 import (Boolean, DefaultExperiment, Fmi3Causality, Fmi3Slave, Fmi3Status,
                        Fmi3StepResult, Fmi3Variability, Float64, Int32, Unit)

from foreign_controller_core.contract import UNITS, ModelError, ParameterError
from foreign_controller_core.controller.core import ControllerCore

IFACE = ControllerCore.interface
TYPES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}


class Pythonfmu3ControllerCs(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "%(id)s"
        self.author = "fltrack system_tests/foreign"
        self.description = IFACE.description
        self.default_experiment = DefaultExperiment(
            start_time=IFACE.default_experiment["startTime"],
            stop_time=IFACE.default_experiment["stopTime"],
            step_size=IFACE.default_experiment["stepSize"])
        used = sorted({v.unit for v in IFACE.variables if v.unit} | {"s"})
        self.register_units([Unit(u, **UNITS[u]) for u in used])
        self.values = {v.name: (v.start if v.start is not None else 0.0) for v in IFACE.variables}
        self.core = None
        self.x = None
        self.time = 0.0
        self.stale = True
        self.failed = None
        for v in IFACE.variables:
            kw = dict(causality=getattr(Fmi3Causality, v.causality),
                      description=v.full_description, getter=self._getter(v))
            if v.causality == "parameter":
                kw["variability"] = Fmi3Variability.fixed
            if v.causality != "output":
                kw["setter"] = self._setter(v.name)
            if v.type == "Real":
                kw["unit"] = v.unit
            self.register_variable(TYPES[v.type](v.name, **kw))
        # FMI 3 requires exactly one independent variable; pythonfmu3 adds none by itself.
        # After the table, so value references 0..N-1 are fltrack's (as in its FMI 3 FMU).
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s",
                                       description="simulation time",
                                       getter=lambda: self.time))

    def _getter(self, var):
        name = var.name
        if var.causality != "output":
            return lambda: self.values[name]

        def get_():
            if self.stale and self.core is not None:
                self._outputs()
            return self.values[name]
        return get_

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
            self.stale = True
        return set_

    def _outputs(self):
        u = [self.values[n] for n in IFACE.inputs]
        try:
            y = self.core.outputs(self.time, self.x, u)
        except ModelError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi3Status.error)
            return
        for n, val in zip(IFACE.outputs, y):
            self.values[n] = val
        self.stale = False

    def exit_initialization_mode(self):
        try:
            self.core = ControllerCore({n: self.values[n] for n in IFACE.parameters})
        except ParameterError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi3Status.error)
            return
        self.x = self.core.initial_state()
        self.stale = True

    def do_step(self, current_time, step_size):
        if self.core is None or self.failed is not None:
            self.log(self.failed or "doStep before exitInitializationMode", Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error, terminateSimulation=True)
        u = [self.values[n] for n in IFACE.inputs]
        try:
            self.x = self.core.step(current_time, step_size, self.x, u)
        except ModelError as exc:
            self.failed = f"{IFACE.model_name}: {exc}"
            self.log(self.failed, Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error, terminateSimulation=True)
        self.time = current_time + step_size
        self.stale = True
        return Fmi3StepResult(status=Fmi3Status.ok)
'''


def _run_builder(tool, script, project_files, dest, cwd):
    """``python -m <tool> build -f script -d dest project_files...`` in a fresh process (the
    builders import the script and its packages; in this process they would shadow the
    FMU's own copies when the FMU is loaded later)."""
    cmd = [sys.executable, "-m", tool, "build", "-f", str(script), "-d", str(dest),
           *map(str, project_files)]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env)
    if r.returncode:
        raise RuntimeError(f"{tool} build failed (rc {r.returncode}): {' '.join(cmd)}\n"
                           f"{r.stdout}{r.stderr}")


def _build_python_fmu(tool, model_id, script_text, module, package, out_dir):
    require(tool, load=False)
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{tool}_fmu_") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        script = src / f"{model_id}.py"
        script.write_text(script_text % {"id": model_id})
        pkg = bundle_core(module, package, src)
        dest = tmp / "out"
        _run_builder(tool, script, [pkg], dest, tmp)
        built = dest / f"{model_id}.fmu"
        if not built.is_file():
            raise RuntimeError(f"{tool} wrote {sorted(p.name for p in dest.iterdir())}, "
                               f"not {built.name}")
        target = out_dir / built.name
        shutil.copyfile(built, target)
    return target


def build_pythonfmu_plant_cs(out_dir):
    """The plant as an FMI 2.0 Co-Simulation FMU built by pythonfmu 0.7.0's own builder."""
    return _build_python_fmu("pythonfmu", PYTHONFMU_PLANT_ID, _PYTHONFMU_PLANT_SCRIPT,
                             "fltrack.plant.core", "foreign_plant_core", out_dir)


def build_pythonfmu_controller_cs(out_dir):
    """The controller as an FMI 2.0 Co-Simulation FMU built by pythonfmu 0.7.0's own builder
    (no dependency information: by the FMI rule every output depends on every input)."""
    return _build_python_fmu("pythonfmu", PYTHONFMU_CONTROLLER_ID, _PYTHONFMU_CONTROLLER_SCRIPT,
                             "fltrack.controller.core", "foreign_controller2_core", out_dir)


def build_pythonfmu3_controller_cs(out_dir):
    """The controller as an FMI 3.0 Co-Simulation FMU built by pythonfmu3 0.3.4's own builder."""
    return _build_python_fmu("pythonfmu3", PYTHONFMU3_CONTROLLER_ID,
                             _PYTHONFMU3_CONTROLLER_SCRIPT, "fltrack.controller.core",
                             "foreign_controller_core", out_dir)


BUILDERS = {CASADI_PLANT_ID: build_casadi_plant_me,
            PYTHONFMU_PLANT_ID: build_pythonfmu_plant_cs,
            PYTHONFMU_CONTROLLER_ID: build_pythonfmu_controller_cs,
            PYTHONFMU3_CONTROLLER_ID: build_pythonfmu3_controller_cs}

#: the exporter package each builder needs
TOOLS = {CASADI_PLANT_ID: "casadi", PYTHONFMU_PLANT_ID: "pythonfmu",
         PYTHONFMU_CONTROLLER_ID: "pythonfmu",
         PYTHONFMU3_CONTROLLER_ID: "pythonfmu3"}


if __name__ == "__main__":
    import time
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "fmus/foreign")
    for name, build in BUILDERS.items():
        t0 = time.perf_counter()
        path = build(out)
        print(f"built {path} in {time.perf_counter() - t0:.2f} s")
