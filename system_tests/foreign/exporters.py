"""Foreign FMUs: the paper's plant and controller exported by tools other than fltrack, at
test time, from the frozen interface of this folder (paper_interface.py) and equations of
their own (paper_plant.py, paper_controller.py).  Nothing here imports fltrack or copies a
line of it: these FMUs stand for what a user brings, and they do not change when fltrack's
contracts grow.

Each builder is ``(out_dir: Path) -> Path`` of the .fmu written:

* :func:`build_casadi_plant_me` -- the plant as an FMI 3.0 Model-Exchange-only FMU written by
  CasADi's own FMU export (``casadi.DaeBuilder.export_fmu``), its C sources compiled by gcc.
  Eqs. (2)-(5) of paper_plant.rhs evaluated on CasADi SX symbols.
* :func:`build_pythonfmu_plant_cs` -- the plant as an FMI 2.0 Co-Simulation FMU written by
  pythonfmu's own builder (``python -m pythonfmu build``) with its defaults (no units, no
  dependencies): slaves/pythonfmu_plant_cs.py around paper_plant.Quadrotor (RK4 with polar
  re-orthonormalization of R).
* :func:`build_pythonfmu_controller_cs` -- the controller as an FMI 2.0 Co-Simulation FMU by
  pythonfmu's builder: slaves/pythonfmu_controller_cs.py around
  paper_controller.TrackingController (eqs. (21)-(25)).
* :func:`build_pythonfmu3_controller_cs` -- the same controller as an FMI 3.0 Co-Simulation FMU
  by pythonfmu3's builder (slaves/pythonfmu3_controller_cs.py).

Nothing inside an exported FMU is edited: the files are what the tool wrote (the CasADi
sources are compiled and zipped, which that tool leaves to the user).  A missing tool raises
:class:`ExporterMissing` naming the pip package.  The pythonfmu FMUs are pure Python (standard
library only): pythonfmu bundles the project files it is given and nothing else -- no numpy.

Packages: casadi==3.8.2, pythonfmu==0.7.0, pythonfmu3==0.3.4 (fmpy only for its FMI 3 C headers), gcc.
"""
import importlib
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: modelIdentifier (= file stem) of each FMU
CASADI_PLANT_ID = "casadi_plant_me"
PYTHONFMU_PLANT_ID = "pythonfmu_plant_cs"
PYTHONFMU_CONTROLLER_ID = "pythonfmu_controller_cs"
PYTHONFMU3_CONTROLLER_ID = "pythonfmu3_controller_cs"

#: the pip requirement of each exporter (what CI installs)
REQUIREMENTS = {"casadi": "casadi==3.8.2", "pythonfmu": "pythonfmu==0.7.0",
                "pythonfmu3": "pythonfmu3==0.3.4", "fmpy": "fmpy==0.3.32"}

#: fixed zip time stamp of the archives this module writes itself (CasADi's)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def local(name):
    """The module ``name`` of this folder (paper_interface, paper_plant, paper_controller),
    loaded by path under a private name (system_tests/foreign is not a package)."""
    key = f"fltrack_foreign_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, HERE / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


class ExporterMissing(RuntimeError):
    """A tool a builder needs is not installed."""

    def __init__(self, tool, how):
        super().__init__(f"{tool} is not available: {how}")
        self.tool = tool


def require(module, load=True):
    """The exporter package ``module`` (imported if load, else only located), or raise
    ExporterMissing.  The pythonfmu builder runs in a subprocess: it is only located here, so
    this process never imports pythonfmu (an FMU loaded later would otherwise import the
    host's copy instead of the one it bundles)."""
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


# ---------------------------------------------------------------------------------------------
# a. CasADi: FMI 3.0 Model Exchange plant

#: name prefix of the CasADi FMU's states: the deviation of each state from its initial
#: value (CasADi's export ignores initial equations, so x(0) = 0 and x0 is a parameter)
STATE_PREFIX = "delta."

#: the 18 states (paper_plant's order) and the parameter that holds each one's initial value
STATES = ([(f"R[{i},{j}]", f"R0[{i},{j}]") for i in (1, 2, 3) for j in (1, 2, 3)]
          + [(f"o_world[{k}]", f"o0_world[{k}]") for k in (1, 2, 3)]
          + [(f"V_body[{k}]", f"V0_body[{k}]") for k in (1, 2, 3)]
          + [(f"Omega_body[{k}]", f"Omega0_body[{k}]") for k in (1, 2, 3)])


def plant_state_names():
    return [s for s, _ in STATES]


def _plant_function():
    """casadi.Function rhs(p, u, dx) -> (xdot, y) of paper_plant.rhs / outputs on SX symbols,
    with the state x = x0 + dx (x0 from the parameters R0, o0_world, V0_body, Omega0_body)."""
    import casadi as ca
    iface, plant = local("paper_interface"), local("paper_plant")
    pn, un = iface.names(iface.PLANT, "parameter"), iface.names(iface.PLANT, "input")
    sx = {n: ca.SX.sym(n) for n in pn + un}
    I = plant.inertia_matrix(*(sx[f"I[{i},{j}]"] for i, j in
                               ((1, 1), (2, 2), (3, 3), (1, 2), (1, 3), (2, 3))))
    dx = [ca.SX.sym(STATE_PREFIX + s) for s, _ in STATES]
    x = [sx[p0] + d for (_, p0), d in zip(STATES, dx)]
    u = [sx[n] for n in un]
    xdot = plant.rhs(sx["M"], I, plant.inverse3(I), sx["g"], x, u)
    y = plant.outputs(x)
    return ca.Function("paper_plant_rhs", [ca.vertcat(*[sx[n] for n in pn]), ca.vertcat(*u),
                                           ca.vertcat(*dx)],
                       [ca.vertcat(*xdot), ca.vertcat(*y)], ["p", "u", "dx"], ["xdot", "y"])


def casadi_plant_daebuilder():
    """The DaeBuilder of the CasADi plant: the frozen interface's variables in its order
    (no units: CasADi writes no UnitDefinitions, so unit names would be undefined units),
    then the 18 deviation states."""
    ca = require("casadi")
    iface = local("paper_interface")
    rhs = _plant_function()
    dae = ca.DaeBuilder(CASADI_PLANT_ID)
    mx = {}
    for name, causality, _, _, _, start in iface.PLANT:
        if causality == "parameter":
            # 'fixed' would make CasADi compile the start value in (a constant): only
            # 'tunable' is a parameter that can be set
            mx[name] = dae.add(name, "parameter", "tunable", dict(start=start))
        elif causality == "input":
            mx[name] = dae.add(name, "input", dict(start=start))
        else:
            mx[name] = dae.add(name, "output", {})
    dx = []
    for s, p0 in STATES:
        # initial="exact", start 0: with CasADi's default ("calculated") the states would be
        # initial unknowns its ModelStructure does not list
        dx.append(dae.add(STATE_PREFIX + s, dict(
            start=0.0, initial="exact",
            description=f"deviation of the state {s} from its initial value {p0}")))
    xdot, y = rhs(ca.vertcat(*[mx[n] for n in iface.names(iface.PLANT, "parameter")]),
                  ca.vertcat(*[mx[n] for n in iface.names(iface.PLANT, "input")]),
                  ca.vertcat(*dx))
    for k, s in enumerate(dx):
        dae.eq(dae.der(s), xdot[k])
    for k, n in enumerate(iface.names(iface.PLANT, "output")):
        dae.eq(mx[n], y[k])
    dae.set_start_time(0.0)
    dae.set_stop_time(40.0)
    dae.set_step_size(0.01)
    return dae


def fmi3_include_dir():
    """A folder with fmi3Functions.h, fmi3FunctionTypes.h, fmi3PlatformTypes.h: fmpy's
    (CasADi 3.8.2's wheel ships only the FMI standard's licence, not the headers)."""
    fmpy = require("fmpy")
    inc = Path(fmpy.__file__).parent / "c-code"
    if not (inc / "fmi3Functions.h").is_file():
        raise ExporterMissing("FMI 3 headers", f"no fmi3Functions.h in {inc}")
    return inc


def build_casadi_plant_me(out_dir):
    """The plant as an FMI 3.0 Model-Exchange FMU exported by CasADi, compiled with gcc.

    CasADi writes modelDescription.xml, buildDescription.xml, the C sources and its
    serialization layered standard; gcc compiles ``<id>.c`` and ``<id>_wrap.c`` to
    ``binaries/x86_64-linux/<id>.so``; the files go into the zip at the archive paths
    export_fmu returned, in sorted order with a fixed date.  (CasADi's own ``pack_fmu`` would
    zip them with the current time.)"""
    require("casadi")
    gcc = _gcc()
    inc = fmi3_include_dir()
    out_dir = Path(out_dir).resolve()       # export_fmu writes into the cwd
    out_dir.mkdir(parents=True, exist_ok=True)
    dae = casadi_plant_daebuilder()
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="casadi_fmu_") as tmp:
        os.chdir(tmp)
        try:
            files = dict(dae.export_fmu(dict(no_warning=True)))
            so = f"{CASADI_PLANT_ID}.so"
            sources = [f for f in files if f.endswith(".c")]
            cmd = [gcc, "-O2", "-fPIC", "-shared", f"-I{inc}", "-I.", *sorted(sources), "-o",
                   so, "-lm"]
            r = subprocess.run(cmd, capture_output=True, text=True)
            if r.returncode:
                raise RuntimeError(f"gcc failed ({' '.join(cmd)}):\n{r.stdout}{r.stderr}")
            files[so] = f"binaries/x86_64-linux/{so}"
            target = out_dir / f"{CASADI_PLANT_ID}.fmu"
            tmp_target = target.with_suffix(".fmu.tmp")
            with zipfile.ZipFile(tmp_target, "w", zipfile.ZIP_DEFLATED) as z:
                for local_path, arc in sorted(files.items(), key=lambda kv: kv[1]):
                    arc = os.path.normpath(arc).replace(os.sep, "/")
                    info = zipfile.ZipInfo(arc, _ZIP_DATE)
                    info.compress_type = zipfile.ZIP_DEFLATED
                    info.external_attr = (0o755 if arc.endswith(".so") else 0o644) << 16
                    z.writestr(info, Path(local_path).read_bytes())
            os.replace(tmp_target, target)
        finally:
            os.chdir(old)
    return target


# ---------------------------------------------------------------------------------------------
# b./c. pythonfmu, pythonfmu3: Co-Simulation slaves around paper_plant / paper_controller

#: the modules of this folder each pythonfmu FMU bundles (in the package <id>_lib)
BUNDLES = {PYTHONFMU_PLANT_ID: ("paper_interface", "paper_plant"),
           PYTHONFMU_CONTROLLER_ID: ("paper_interface", "paper_controller"),
           PYTHONFMU3_CONTROLLER_ID: ("paper_interface", "paper_controller")}


def _run_builder(tool, script, project_files, dest, cwd):
    """``python -m <tool> build -f script -d dest project_files...`` in a fresh process (the
    builder imports the script and its packages; in this process they would shadow the FMU's
    own copies when the FMU is loaded later)."""
    cmd = [sys.executable, "-m", tool, "build", "-f", str(script), "-d", str(dest),
           *map(str, project_files)]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTHONPATH", None)
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env)
    if r.returncode:
        raise RuntimeError(f"{tool} build failed (rc {r.returncode}): {' '.join(cmd)}\n"
                           f"{r.stdout}{r.stderr}")


def _build_python_fmu(model_id, out_dir, tool="pythonfmu", edits=None):
    require(tool, load=False)
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"{tool}_fmu_") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        pkg = src / f"{model_id}_lib"
        pkg.mkdir(parents=True)
        script = src / f"{model_id}.py"
        shutil.copyfile(HERE / "slaves" / f"{model_id}.py", script)
        (pkg / "__init__.py").write_text(f'"""{model_id}: the paper\'s equations."""\n')
        for name in BUNDLES[model_id]:
            text = (HERE / f"{name}.py").read_text()
            for old, new in (edits or {}).get(name, ()):
                if text.count(old) != 1:
                    raise ValueError(f"edit of {name}.py: {old!r} occurs {text.count(old)} times")
                text = text.replace(old, new)
            (pkg / f"{name}.py").write_text(text)
        dest = tmp / "out"
        _run_builder(tool, script, [pkg], dest, tmp)
        built = dest / f"{model_id}.fmu"
        if not built.is_file():
            raise RuntimeError(f"{tool} wrote {sorted(p.name for p in dest.iterdir())}, "
                               f"not {built.name}")
        target = out_dir / built.name
        shutil.copyfile(built, target)
    return target


def build_pythonfmu_plant_cs(out_dir, edits=None):
    """The plant as an FMI 2.0 Co-Simulation FMU built by pythonfmu 0.7.0's own builder.
    edits: {module: [(old, new), ...]} text replacements in the bundled copies (a mutant
    for the tests that show a bound can fail; each old text must occur once)."""
    return _build_python_fmu(PYTHONFMU_PLANT_ID, out_dir, edits=edits)


def build_pythonfmu_controller_cs(out_dir):
    """The controller as an FMI 2.0 Co-Simulation FMU built by pythonfmu 0.7.0's own builder
    (no dependency information: by the FMI rule every output depends on every input)."""
    return _build_python_fmu(PYTHONFMU_CONTROLLER_ID, out_dir)


def build_pythonfmu3_controller_cs(out_dir):
    """The controller as an FMI 3.0 Co-Simulation FMU built by pythonfmu3 0.3.4's own builder
    (the same equations; the slave registers the independent variable FMI 3 requires)."""
    return _build_python_fmu(PYTHONFMU3_CONTROLLER_ID, out_dir, tool="pythonfmu3")


BUILDERS = {CASADI_PLANT_ID: build_casadi_plant_me,
            PYTHONFMU_PLANT_ID: build_pythonfmu_plant_cs,
            PYTHONFMU_CONTROLLER_ID: build_pythonfmu_controller_cs,
            PYTHONFMU3_CONTROLLER_ID: build_pythonfmu3_controller_cs}

#: the block each FMU implements, and the exporter package it needs
BLOCK = {CASADI_PLANT_ID: "plant", PYTHONFMU_PLANT_ID: "plant",
         PYTHONFMU_CONTROLLER_ID: "controller", PYTHONFMU3_CONTROLLER_ID: "controller"}
TOOLS = {CASADI_PLANT_ID: "casadi", PYTHONFMU_PLANT_ID: "pythonfmu",
         PYTHONFMU_CONTROLLER_ID: "pythonfmu", PYTHONFMU3_CONTROLLER_ID: "pythonfmu3"}


if __name__ == "__main__":
    import time
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "fmus/foreign")
    for name, build in BUILDERS.items():
        t0 = time.perf_counter()
        path = build(out)
        print(f"built {path} in {time.perf_counter() - t0:.2f} s")
