"""Run the FMUs in a plain C host: compile ``fltrack/toolchains/c/fmi2_host.c``, write its plan file from
fltrack's own checked wiring, run it and get a CSV like the Python master's.

The C host (see the comment at the top of ``fltrack/toolchains/c/fmi2_host.c`` for the plan format) makes
the same FMI calls in the same order as :class:`fltrack.master.CoSimulation` with the
Gauss-Seidel algorithm, so both masters give the same results for the same scenario.
FMI 3.0 Co-Simulation FMUs get "fmu3" plan lines: ``fltrack/toolchains/c/fmi3_shim.c``,
compiled with the host, puts their functions behind its FMI 2 calls.

What a non-Python host needs for these FMUs.  pythonfmu's FMI binary embeds the host
process's Python but does not link libpython (it leaves ~45 ``Py*`` symbols undefined), so
libpython must be in the process's global symbol scope before the FMU binary is loaded:
``LD_PRELOAD=<libpython3.X.so.1.0>`` (:func:`run_host` ``setup="ld_preload"``, what the
default ``"auto"`` chooses for them), or the host dlopens it with ``RTLD_NOW | RTLD_GLOBAL`` itself (``setup="dlopen"``: option
``-p`` of the host).  A shared libpython finds its standard library from its compiled-in
prefix, so no PYTHONHOME or PYTHONPATH is needed; the FMUs need nothing but the standard
library.  The compiled FMUs (fmus/compiled/, docs/compiled.md) need only libc and libm:
:func:`run_host`'s default ``setup="auto"`` reads the plan's FMU binaries and preloads
libpython only when one of them leaves Python symbols undefined (:func:`needs_libpython`),
so a plan of compiled FMUs alone runs with nothing added to the environment.

Standard library only, except fmpy (to unzip FMUs and find the FMI 2 headers).
"""
import os
import shutil
import subprocess
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path

from ..blocks import data_dir

HOST_SOURCE = data_dir("c_host") / "fmi2_host.c"
#: compiled with the host: FMI 3.0 Co-Simulation FMUs behind its FMI 2 calls ("fmu3" plan lines)
FMI3_SHIM_SOURCE = data_dir("c_host") / "fmi3_shim.c"
#: the binaries/ folder of each plan directive's FMUs
PLATFORM_DIRS = {"fmu": "linux64", "fmu3": "x86_64-linux"}
SETUPS = ("auto", "ld_preload", "dlopen", "none")


@dataclass(frozen=True)
class Target:
    """A platform the host is built for (fltrack/build/platforms.py names the FMUs' binary
    folders): its compiler, the executable's name, the link flags and how it runs here."""
    name: str
    cc: str
    exe: str
    libs: tuple
    runner: tuple = ()   # the command prefix that runs it on this machine
    package: str = ""


#: the host's platforms: this machine's, Windows (under wine) and 64-bit ARM Linux (qemu)
TARGETS = {t.name: t for t in (
    Target("x86_64-linux", "gcc", "fmi2_host", ("-ldl",)),
    Target("x86_64-windows", "x86_64-w64-mingw32-gcc", "fmi2_host.exe", ("-static-libgcc",),
           ("wine",), "gcc-mingw-w64-x86-64 wine"),
    Target("aarch64-linux", "aarch64-linux-gnu-gcc", "fmi2_host_aarch64", ("-ldl",),
           ("qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"),
           "gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user"),
)}


class CHostError(RuntimeError):
    """The C host could not be built or a run failed (the message carries its stderr)."""


# ------------------------------------------------------------------ building
def fmi2_headers():
    """The folder with fmi2FunctionTypes.h, fmi3FunctionTypes.h etc. (shipped with fmpy)."""
    import fmpy
    path = Path(fmpy.__file__).parent / "c-code"
    if not all((path / h).is_file() for h in ("fmi2FunctionTypes.h", "fmi3FunctionTypes.h")):
        raise CHostError(f"FMI 2 headers not found in {path}")
    return path


def libpython_path():
    """The shared libpython of this interpreter (the one the FMUs' Python code was tested
    with), e.g. /root/.pyenv/versions/3.11.7/lib/libpython3.11.so.1.0."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    name = sysconfig.get_config_var("INSTSONAME") or f"libpython{sysconfig.get_config_var('VERSION')}.so.1.0"
    multiarch = sysconfig.get_config_var("MULTIARCH") or ""
    for cand in (Path(libdir) / name, Path(libdir) / multiarch / name):
        if cand.is_file():
            return cand
    raise CHostError(f"no shared libpython ({name}) found in {libdir}: this Python was built "
                     "without --enable-shared; point the host at another libpython3.X.so.1.0")


def compile_host(out_dir, cc="gcc", link_python=None, extra_flags=(), target="x86_64-linux"):
    """Compile the host into out_dir/fmi2_host; returns its path.

    link_python: optional path of a libpython3.X.so.1.0 to link the host against (with an
    rpath to its folder) - one of the ways to give the FMUs their Python symbols.
    target: a platform of TARGETS, built with its cross compiler (cc: the x86_64-linux one),
    e.g. "x86_64-windows" -> out_dir/fmi2_host.exe (mingw-w64; run it with run_target).
    """
    if target not in TARGETS:
        raise CHostError(f"unknown host target {target!r}: choose from {', '.join(TARGETS)}")
    tg = TARGETS[target]
    cc = cc if target == "x86_64-linux" else tg.cc
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    exe = out_dir / tg.exe
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", f"-I{fmi2_headers()}",
           str(HOST_SOURCE), str(FMI3_SHIM_SOURCE), "-o", str(exe), *extra_flags]
    if link_python is not None:
        lib = Path(link_python)
        # link exactly this file (-l: with the full soname) and find it again at run time;
        # --no-as-needed: the host calls nothing in it, only the FMUs do
        cmd += [f"-L{lib.parent}", "-Wl,--no-as-needed", f"-l:{lib.name}", "-Wl,--as-needed",
                f"-Wl,-rpath,{lib.parent}"]
    cmd += tg.libs
    if shutil.which(cc) is None:
        raise CHostError(f"C compiler {cc!r} not found" + (
            f" (Debian: apt-get install {tg.package}; scripts/install-system-deps)"
            if tg.package else ""))
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise CHostError(f"{' '.join(cmd)}\nfailed or warned:\n{proc.stderr}")
    return exe


# ------------------------------------------------------------------ plan files
def _check_token(text, what):
    if not text or any(c.isspace() for c in text):
        raise CHostError(f"{what} {text!r} cannot be written to a plan (empty or has blanks)")
    return text


def _param_line(comp, var, info, p):
    v = info.variables[var]
    if v.type == "Real" and (info.fmi_version.startswith("2") or v.fmi_type == "Float64"):
        return f"param {comp} real {v.vr} {float(p.value)!r}"
    if info.fmi_version.startswith("3") and v.fmi_type not in ("Float64", "Int32", "Boolean"):
        raise CHostError(f"parameter '{comp}.{var}': FMI 3 type {v.fmi_type} is not supported by "
                         "the C host (Float64, Int32 and Boolean are)")
    if v.type in ("Integer", "Enumeration"):
        return f"param {comp} integer {v.vr} {int(p.value)}"
    if v.type == "Boolean":
        return f"param {comp} boolean {v.vr} {'true' if p.value else 'false'}"
    raise CHostError(f"parameter '{comp}.{var}': type {v.type} is not supported by the C host")


#: the plan line of a parameter (fltrack.toolchains.sweep_native reads a run's parameters off it)
param_line = _param_line


def _unzip(fmu_path, work_dir, cache):
    from fmpy import extract
    fmu_path = Path(fmu_path).resolve()
    if fmu_path not in cache:
        dest = Path(work_dir) / f"{fmu_path.stem}-{len(cache)}"
        if dest.exists():
            shutil.rmtree(dest)
        cache[fmu_path] = Path(extract(str(fmu_path), unzipdir=str(dest))).resolve()
    return cache[fmu_path]


def _feedthrough(info, links):
    """True if the driven inputs feed through to outputs (the master's "early" inputs)."""
    feeding = set()
    for out, v in info.variables.items():
        if v.causality == "output":
            feeding |= info.depends(out)
    early = [l for l in links if l.dst_var in feeding]
    if early and len(early) < len(links):
        raise CHostError(f"component '{links[0].dst}': some inputs feed through and some do not; "
                         "not supported (nor by the Python master)")
    return bool(early)


KIND_NAMES = {"cs2": "FMI 2.0 Co-Simulation", "cs3": "FMI 3.0 Co-Simulation"}


def refuse_unsupported(sim, who, error, kinds=("cs2",)):
    """Refuse what the Python master does that a plain host does not: algebraic loops,
    unit conversions, components of other kinds than `kinds` (FMI 2.0 Co-Simulation; the C
    host also takes FMI 3.0 Co-Simulation, "cs3")."""
    cp = sim.coupling
    if cp.loops:
        raise error(f"{who} cannot solve algebraic loops ("
                    + "; ".join("{" + ", ".join(loop) + "}" for loop in cp.loops) + ")")
    other = {n: k for n, k in sim.kinds.items() if k not in kinds}
    if other:
        raise error(f"{who} runs {' and '.join(KIND_NAMES[k] for k in kinds)} FMUs only; not "
                    + ", ".join(f"'{n}' ({k})" for n, k in other.items()))
    converted = [f"{l.src}.{l.src_var} -> {l.dst}.{l.dst_var}" for links in cp.links.values()
                 for l in links if l.conversion is not None]
    if converted:
        raise error(f"{who} does not convert units: {', '.join(converted)}")


def _fmu_directive(info):
    """The plan directive of an FMU: "fmu" (FMI 2.0) or "fmu3" (FMI 3.0)."""
    return "fmu3" if info.fmi_version.startswith("3") else "fmu"


def plan_lines(sim, experiment, work_dir):
    """The plan for a checked CoSimulation ``sim`` and an Experiment (FMUs unzipped into
    work_dir).  Only the Gauss-Seidel algorithm exists in the C host."""
    from ..master import ALGORITHMS
    if ALGORITHMS.get(experiment.algorithm) != "gauss-seidel":
        raise CHostError(f"the C host implements Gauss-Seidel only, not {experiment.algorithm}")
    if getattr(experiment, "adaptive", False):
        raise CHostError("the C host steps with a fixed communication step; the experiment "
                         "asks for an adaptive one")
    n_steps, every = experiment.check()
    cp = sim.coupling
    refuse_unsupported(sim, "the C host", CHostError, kinds=("cs2", "cs3"))
    paths = {c.name: c.path for c in sim.system.components}
    lines = ["# fltrack C host plan (format: fltrack/toolchains/c/fmi2_host.c)",
             f"experiment {float(experiment.start)!r} {float(experiment.stop)!r} "
             f"{float(experiment.step)!r} {every}"]
    # the optional extensions some FMU lacks, assumed inert (fltrack.master.optional)
    lines += [f"# {note}" for note in cp.extension_notes]
    cache = {}
    for name in cp.order:
        info = sim.infos[name]
        folder = _unzip(paths[name], work_dir, cache)
        lines.append(f"{_fmu_directive(info)} {_check_token(name, 'component name')} "
                     f"{_check_token(info.model_identifier, 'model identifier')} "
                     f"{_check_token(info.guid, 'GUID')} "
                     f"{int(_feedthrough(info, cp.links[name]))} {folder}")
    for name in cp.order:
        for var, p in cp.parameters.get(name, {}).items():
            lines.append(_param_line(name, var, sim.infos[name], p))
    # links grouped by destination in system order: the outputs each component fetches come
    # in the same order as in the master (link sources first, then recorded variables)
    for dst, links in cp.links.items():
        for l in links:
            lines.append(f"link {dst} {sim.infos[dst].variables[l.dst_var].vr} "
                         f"{l.src} {sim.infos[l.src].variables[l.src_var].vr}")
    for comp, var in cp.record:
        lines.append(f"record {comp} {sim.infos[comp].variables[var].vr} "
                     f"{_check_token(var, 'variable name')}")
    return lines


def write_plan(scenario, plan_path, work_dir=None, step=None, stop=None, record=()):
    """Write the plan for a scenario (name or path, as for ``fltrack run``); output at every
    step when step is given (as the system tests run the Python master).  Returns
    (plan path, the Experiment used)."""
    from ..master import CoSimulation
    from ..studies.scenario import load_scenario, with_options
    sc = load_scenario(scenario) if not hasattr(scenario, "experiment") else scenario
    sc = with_options(sc, step=step, output_interval=step, stop=stop)
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record + list(record),
                       allow_external=sc.allow_external)
    plan_path = Path(plan_path)
    work_dir = Path(work_dir) if work_dir is not None else plan_path.parent / "unzipped"
    work_dir.mkdir(parents=True, exist_ok=True)
    plan_path.write_text("\n".join(plan_lines(sim, sc.experiment, work_dir)) + "\n")
    return plan_path, sc.experiment


def write_single_plan(fmu_path, plan_path, work_dir=None, start=0.0, stop=0.1, step=0.01,
                      parameters=()):
    """A plan for one FMU alone: default parameters (or the given
    [(variable, Parameter)]), unconnected inputs at their start values, every Real output
    recorded."""
    from ..master.model_info import model_info_from_fmu
    info = model_info_from_fmu(fmu_path)
    plan_path = Path(plan_path)
    work_dir = Path(work_dir) if work_dir is not None else plan_path.parent / "unzipped"
    work_dir.mkdir(parents=True, exist_ok=True)
    folder = _unzip(fmu_path, work_dir, {})
    name = Path(fmu_path).stem
    lines = ["# fltrack C host plan: one FMU alone",
             f"experiment {float(start)!r} {float(stop)!r} {float(step)!r} 1",
             f"{_fmu_directive(info)} {name} {info.model_identifier} "
             f"{_check_token(info.guid, 'GUID')} 0 {folder}"]
    lines += [_param_line(name, var, info, p) for var, p in parameters]
    lines += [f"record {name} {v.vr} {_check_token(v.name, 'variable name')}"
              for v in info.variables.values() if v.causality == "output" and v.type == "Real"]
    plan_path.write_text("\n".join(lines) + "\n")
    return plan_path


# ------------------------------------------------------------------ running
def needs_libpython(binary):
    """True if the shared library `binary` leaves Python C-API symbols (Py*, _Py*) undefined,
    as pythonfmu's FMI binary does: it runs only with libpython in the process's global
    symbol scope.  Read with ``nm -D --undefined-only`` (binutils, which come with gcc)."""
    if shutil.which("nm") is None:
        raise CHostError("'nm' (binutils) not found: cannot tell whether the FMU binaries need "
                         "libpython; install binutils or choose the setup (ld_preload, none)")
    proc = subprocess.run(["nm", "-D", "--undefined-only", str(binary)], capture_output=True,
                          text=True)
    if proc.returncode != 0:
        raise CHostError(f"nm -D {binary} failed: {proc.stderr.strip()}")
    return any(line.split()[-1].startswith(("Py", "_Py"))
               for line in proc.stdout.splitlines() if line.strip())


def plan_binaries(plan):
    """{component: its FMU binary} of the fmu lines of a plan file."""
    out = {}
    for line in Path(plan).read_text().splitlines():
        fields = line.split(None, 5)
        if len(fields) == 6 and fields[0] in PLATFORM_DIRS:
            kind, name, identifier, _, _, folder = fields
            out[name] = Path(folder) / "binaries" / PLATFORM_DIRS[kind] / f"{identifier}.so"
    return out


def auto_setup(plan):
    """The setup a plan's FMUs need: "ld_preload" if any binary needs libpython, else
    "none" (the host decides from the FMUs: nobody has to know which set they are)."""
    missing = [f"'{n}' ({b})" for n, b in plan_binaries(plan).items() if not b.is_file()]
    if missing:
        raise CHostError(f"plan {plan}: no FMU binary for component {', '.join(missing)}")
    return "ld_preload" if any(map(needs_libpython, plan_binaries(plan).values())) else "none"


@dataclass
class HostRun:
    returncode: int
    stderr: str
    csv_path: Path
    command: list
    env: dict  # the variables added to the environment
    setup: str = ""  # the setup used ("auto" resolved)


def host_environment(setup="ld_preload", libpython=None):
    """The environment variables the setup adds (LD_PRELOAD for "ld_preload", none else)."""
    if setup not in SETUPS or setup == "auto":
        raise CHostError(f"setup {setup!r}: choose one of {', '.join(SETUPS)}")
    if setup == "ld_preload":
        return {"LD_PRELOAD": str(libpython or libpython_path())}
    return {}


def run_host(host, plan, csv_path, setup="auto", libpython=None, env=None, timeout=600,
             wrapper=()):
    """Run the host on a plan; returns a HostRun (never raises for a failed run).

    setup: how the FMUs get libpython - "auto" (the default: "ld_preload" if an FMU binary
    of the plan needs it, else "none", :func:`auto_setup`), "ld_preload"
    (LD_PRELOAD=libpython), "dlopen" (the host loads it with RTLD_GLOBAL: option -p), or
    "none" (no FMU needs it, the host was linked with it, or the FMU binaries were made to
    need it).  env: the base environment (default os.environ).
    wrapper: a command prefix, e.g. ["valgrind", "--error-exitcode=99"].
    """
    if setup == "auto":
        setup = auto_setup(plan)
    added = host_environment(setup, libpython)
    cmd = [*wrapper, str(host)]
    if setup == "dlopen":
        cmd += ["-p", str(libpython or libpython_path())]
    cmd += [str(plan), str(csv_path)]
    full_env = dict(os.environ if env is None else env)
    full_env.update(added)
    proc = subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=timeout)
    return HostRun(proc.returncode, proc.stderr, Path(csv_path), cmd, added, setup)


def run_plan(host, plan, csv_path, **kwargs):
    """Run the host; returns the CSV path, raises CHostError if the exit status is not 0."""
    run = run_host(host, plan, csv_path, **kwargs)
    if run.returncode != 0:
        raise CHostError(f"{' '.join(run.command)} exited with status {run.returncode}:\n"
                         f"{run.stderr}")
    return run.csv_path


def target_missing(target):
    """Why the host cannot be built and run here for `target` (its cross compiler or
    runner missing), or None."""
    tg = TARGETS[target]
    tools = (tg.cc, *tg.runner[:1]) + (("winepath",) if tg.runner[:1] == ("wine",) else ())
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        return (f"{' and '.join(missing)} not found on PATH (Debian: apt-get install "
                f"{tg.package}; scripts/install-system-deps)")
    if target == "aarch64-linux" and not Path(tg.runner[2], "lib", "ld-linux-aarch64.so.1").exists():
        return f"no aarch64 C library in {tg.runner[2]} (apt-get install libc6-dev-arm64-cross)"
    return None


def wine_environment(env=None):
    """The environment of a wine run: no wine debug output, no Mono/Gecko install prompt
    when wine makes its prefix (at the first run; WINEPREFIX, default ~/.wine, is kept and
    shared by the later runs)."""
    out = dict(os.environ if env is None else env)
    out.setdefault("WINEDEBUG", "-all")
    out.setdefault("WINEDLLOVERRIDES", "mscoree,mshtml=")
    return out


def windows_plan(plan, out_path, env=None):
    """A copy of a plan for the Windows host under wine: each fmu (or fmu3) line's folder as
    the Windows path wine maps it to (``winepath -w``: /tmp/x -> Z:\\tmp\\x)."""
    lines = Path(plan).read_text().splitlines()

    def is_fmu(line):
        return line.split(None, 1)[:1] in (["fmu"], ["fmu3"])
    folders = [line.split(None, 5)[5] for line in lines if is_fmu(line)]
    proc = subprocess.run(["winepath", "-w", *folders], capture_output=True, text=True,
                          env=wine_environment(env), timeout=300)
    mapped = proc.stdout.splitlines()
    if proc.returncode != 0 or len(mapped) != len(folders):
        raise CHostError(f"winepath -w failed (status {proc.returncode}): {proc.stderr.strip()}")
    it = iter(mapped)
    out = [(" ".join(line.split(None, 5)[:5]) + " " + next(it)) if is_fmu(line)
           else line for line in lines]
    Path(out_path).write_text("\n".join(out) + "\n")
    return Path(out_path)


def run_target(target, host, plan, csv_path, env=None, timeout=900):
    """Run a host built for `target` (compile_host) on a plan of FMUs without Python, through
    the target's runner (wine, qemu-aarch64 -L /usr/aarch64-linux-gnu); returns a HostRun.
    The Windows host gets the plan with Windows paths (windows_plan, next to the plan)."""
    tg = TARGETS[target]
    if target == "x86_64-windows":
        plan = windows_plan(plan, Path(plan).with_suffix(".win.plan"), env)
        env = wine_environment(env)
    return run_host(host, plan, csv_path, setup="none", env=env, timeout=timeout,
                    wrapper=tg.runner)


def run_scenario(scenario, out_dir, step=None, stop=None, setup="auto"):
    """Write the plan (the scenario and its wiring checked first) and compile the host and
    run a scenario; returns the CSV path."""
    out_dir = Path(out_dir)
    plan, _ = write_plan(scenario, out_dir / "plan.txt", out_dir / "unzipped", step, stop)
    host = compile_host(out_dir)
    return run_plan(host, plan, out_dir / "c_host.csv", setup=setup)


USAGE = "usage: python -m fltrack.toolchains.c_host SCENARIO OUT_DIR [STEP [STOP]]"


def main(argv=None) -> int:
    """The command line (USAGE): prints the CSV path; a bad scenario, a missing FMU or a bad
    number is one line on stderr and exit status 2, a failed host build or run 1."""
    from ..master import MasterError
    from ..ssp import SspError
    args = sys.argv[1:] if argv is None else list(argv)
    if not 2 <= len(args) <= 4:
        print(USAGE, file=sys.stderr)
        return 2
    try:
        numbers = [float(a) for a in args[2:4]]
    except ValueError:
        print(f"error: STEP and STOP are numbers of seconds, not {' '.join(args[2:4])!r}\n"
              f"{USAGE}", file=sys.stderr)
        return 2
    try:
        print(run_scenario(args[0], args[1], *numbers))
    except (MasterError, SspError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except CHostError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
