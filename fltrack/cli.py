"""Command line: ``fltrack init | build | list | run | report | sweep | maps | convergence | verify |
linearize | formation | pack | container | refs | check | systems | docs | validate``
(``fltrack --version``; ``python -m fltrack`` is the same)."""
import argparse
import signal
import sys
from contextlib import nullcontext

from .blocks import FMU_DIR, GENERATED_DIR, ROOT, SCENARIO_OUT
from .master import ALGORITHMS, MasterError
from .ssp import SspError
from .commands.common import stdout_gone
from .studies.console import end_line
from .commands.files import (cmd_build, cmd_check, cmd_container, cmd_docs, cmd_formation,
                             cmd_init, cmd_pack, cmd_refs, cmd_report, cmd_swap, cmd_systems,
                             cmd_validate)
from .commands.listing import cmd_list
from .commands.simulate import (cmd_convergence, cmd_linearize, cmd_maps, cmd_run, cmd_sweep,
                                cmd_verify)


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Each option's default in its help, where it has one and the help does not say it."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if (d is None or d is False or d == [] or d is argparse.SUPPRESS or "default" in text
                or not action.option_strings):
            return text
        return super()._get_help_string(action)


def _trust_options(p, isolation=True):
    p.add_argument("--allow-external", action="store_true",
                   help="load component sources from outside the system file's folder (and "
                        "fltrack's fmus/); for a packed .ssp, from outside the archive")
    if isolation:
        p.add_argument("--isolate", action="store_true",
                       help="co-simulation: each FMU in a worker process of its own (a crash or "
                            "hang of an FMU becomes an error naming it; costs time per step)")
        p.add_argument("--call-timeout", type=float, metavar="SECONDS",
                       help="--isolate: how long an FMU may take to answer before it counts as "
                            "hung (default 60 s)")


def _richardson_options(p):
    p.add_argument("--richardson-h0", type=float,
                   help="Richardson reference: first step [s] of the halving (default: the "
                        "scenario's step)")
    p.add_argument("--richardson-levels", type=int, default=4,
                   help="Richardson reference: stable runs h0, h0/2, ... (default 4: three "
                        "fit the order, the fourth checks the asymptotic range)")


def _jacobian_option(p, prefix="", default=None):
    from .master.solvers import JACOBIANS
    p.add_argument("--jacobian", choices=JACOBIANS, default=default,
                   help=prefix + "where the solver's Jacobian comes from: fmu (the FMUs' "
                        "directional derivatives through the connections, differences of a "
                        "component that provides none), component-fd (every component by its "
                        "own differences), fd (scipy's finite differences of the whole "
                        "right-hand side); auto (default) is fmu for Radau, BDF and LSODA")


def _version() -> str:
    import platform
    from . import __version__
    return (f"fltrack {__version__} (Python {platform.python_version()}, "
            f"{'checkout' if (ROOT / 'pyproject.toml').is_file() else 'installed'} at {ROOT})")


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser (every subcommand; main runs the one chosen)."""
    parser = argparse.ArgumentParser(prog="fltrack", description=__doc__.replace("``", ""),
                                     formatter_class=_HelpFormatter)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", required=True)
    force = {"action": "store_true",
             "help": "replace the outputs of an earlier run (without it an existing output "
                     "is an error)"}
    real_sub_add = sub.add_parser

    def add_parser(name, **kw):   # every subcommand: defaults in the help, its docstring
        return real_sub_add(name, formatter_class=_HelpFormatter,
                            description=kw.get("description", kw.get("help")), **kw)
    sub.add_parser = add_parser

    p = sub.add_parser("build", help="build the FMUs into fltrack's FMU folder (fmus/ of a "
                                     "clone; $FLTRACK_HOME/fmus, default "
                                     "~/.local/share/fltrack/fmus, when installed)")
    p.add_argument("--out", default=str(FMU_DIR),
                   help="folder for the FMUs (FMI 3.0 variants in <out>/fmi3/, compiled "
                        "blocks in <out>/compiled/); the scenarios look in the default one")
    p.add_argument("--fmi2-only", action="store_true",
                   help="only the FMI 2.0 FMUs (no FMI 3.0 variants, no C plant, no compiled "
                        "blocks): all that fltrack run needs for the paper's cases")
    p.add_argument("--no-compiled", action="store_true",
                   help="no compiled blocks (fmus/compiled/, minutes of gcc for the "
                        "exosystem): the FMI 2.0 and 3.0 FMUs and the C plant, all that "
                        "fltrack verify needs")
    p.add_argument("--platforms",
                   help="comma-separated platforms of the compiled blocks' binaries, from "
                        "x86_64-linux, x86_64-windows, aarch64-linux (each needs its cross "
                        "compiler); default: every one whose compiler is on PATH, the others "
                        "skipped with the reason (docs/compiled.md, Platforms)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("init", help="copy the scenarios into a folder to edit (run them "
                                    "with fltrack run DIR/case_iii.toml)")
    p.add_argument("dir", help="the folder to write the scenarios into (created if missing)")
    p.add_argument("--force", action="store_true",
                   help="replace scenario files already in the folder (without it they are "
                        "an error)")
    p.set_defaults(func=cmd_init)

    p = sub.add_parser("run", help="run a scenario through the FMUs; writes results.csv and plots")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--step", type=float, help="communication step h [s] (default: the "
                                              "scenario's)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the scenario's)")
    p.add_argument("--output-interval", type=float,
                   help="time between recorded rows [s] (default: the scenario's)")
    p.add_argument("--max-values", type=float,
                   help="the most values (rows x columns) results.csv may hold (default: what "
                        "the output folder's free disk holds, ~19 B a value; inf: no bound)")
    p.add_argument("--adaptive", action="store_true",
                   help="adaptive communication step (step doubling, rollback via FMU state); "
                        "--step is then the first step")
    p.add_argument("--tolerance", type=float,
                   help="adaptive step: local error tolerance (default: the scenario's, 1e-3 "
                        "if it gives none)")
    p.add_argument("--algorithm", choices=sorted(ALGORITHMS),
                   help="gs (Gauss-Seidel) or jacobi (default: the scenario's)")
    p.add_argument("--out", help="output folder (default results/<scenario>, "
                                 "results/<scenario>-adaptive with --adaptive, "
                                 "results/<scenario>-me with --model-exchange, and a part "
                                 "per option given: -h0.005 for --step 0.005, -set-<hash> "
                                 "for --set, ...: different runs never share a folder)")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--instances", choices=("fmu", "core"), default="fmu",
                   help="fmu: through the FMUs (default); core: the model cores in-process")
    p.add_argument("--model-exchange", action="store_true",
                   help="integrate the ME FMUs together with one scipy solver (coupled model "
                        "exchange; CS-only components replaced by fmus/fmi3/ variants); "
                        "default output folder results/<scenario>-me")
    p.add_argument("--method", help="--model-exchange: scipy solver, DOP853 (default), Radau, "
                                    "RK45, BDF or LSODA")
    p.add_argument("--rtol", type=float, help="--model-exchange: relative tolerance (default 1e-10)")
    p.add_argument("--atol", type=float, help="--model-exchange: absolute tolerance (default 1e-10)")
    p.add_argument("--max-step", type=float,
                   help="--model-exchange: largest solver step [s] (default: unbounded)")
    _jacobian_option(p, "--model-exchange, implicit methods: ")
    p.add_argument("--feedthrough", choices=("declared", "measured"),
                   help="where the master takes the outputs' direct dependencies on inputs "
                        "from: the model descriptions (declared, default) or a measurement at "
                        "initialization (measured)")
    p.add_argument("--no-feedthrough", action="append", default=[], metavar="COMPONENT.OUTPUT",
                   help="declare outputs free of direct feedthrough (fnmatch pattern, e.g. "
                        "'plant.*'; repeatable): for FMUs that cannot declare dependencies")
    p.add_argument("--loop-method", choices=("auto", "fixed-point", "newton"),
                   help="how algebraic loops are solved (default auto)")
    p.add_argument("--loop-tolerance", type=float,
                   help="algebraic loops: convergence tolerance (default 1e-10)")
    p.add_argument("--terminate-is-error", action="store_true",
                   help="an FMU's request to end the simulation is an error (status error, "
                        "exit 1); default: the run ends there normally (status terminated, "
                        "exit 0; the scenario's [experiment] terminate = \"error\" does the same)")
    p.add_argument("--no-plots", action="store_true",
                   help="write results.csv and summary.json only (no PNG, no GIF)")
    p.add_argument("--no-gif", action="store_true", help="formations: skip the animation")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    _trust_options(p)
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="run a sweep file (grids and Monte-Carlo samples of a "
                                     "scenario's parameters) on Dask; writes runs.csv, resumes")
    p.add_argument("sweepfile", help="the sweep file (.toml; docs/robustness.md, 'Sweep files')")
    p.add_argument("--out", required=True,
                   help="output folder: runs.csv, sweep.json (runs.parquet); the same command "
                        "on it again resumes")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786) instead of a "
                        "LocalCluster on this machine")
    p.add_argument("--workers", type=int,
                   help="LocalCluster: number of process workers (default: the CPU count)")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv",
                   help="parquet: also runs.parquet (pyarrow), written at the end and on any "
                        "stop")
    p.add_argument("--force", action="store_true",
                   help="replace the results of another sweep in --out (without it they are "
                        "an error; the same sweep resumes)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("formation", help="generate the SSP system of an N-agent formation")
    p.add_argument("--n", type=int, default=7, help="number of agents (the first is the leader)")
    p.add_argument("--radius", type=float, default=10.0, help="polygon radius [m]")
    p.add_argument("--graph", default="wheel", help="wheel, ring, line, star or complete")
    p.add_argument("--edges", help="explicit graph: 'a0>a1,a1-a2' (> one way, - both ways)")
    p.add_argument("--names", help="comma-separated agent names (default a0..a<n-1>)")
    p.add_argument("--kappa", type=float, default=5.0, help="consensus gain [1/s]")
    p.add_argument("--vehicle", default="quadrotor",
                   help="the agents' vehicle class (fltrack/ssp/vehicles.py: quadrotor, ...)")
    p.add_argument("--phase-error", type=float, default=0.0,
                   help="followers' first estimate of the reference: the plan, this many rad late")
    p.add_argument("--out", default=str(SCENARIO_OUT / "formation"),
                   help="folder for the system file (SystemStructure.ssd) and the cases' .ssv")
    p.add_argument("--scenarios", default=str(SCENARIO_OUT),
                   help="where to write the nominal/disturbed/mismatch scenario files")
    p.add_argument("--prefix", default="formation", help="scenario file name prefix")
    p.add_argument("--cases", default="nominal,disturbed,mismatch",
                   help="which of nominal, disturbed, mismatch to write")
    p.add_argument("--force", action="store_true",
                   help="overwrite existing files with other content (by default the "
                        "committed formation in scenarios/ is never changed)")
    p.set_defaults(func=cmd_formation)

    p = sub.add_parser("convergence", help="co-simulation deviation from the monolithic reference vs h")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--steps", type=float, nargs="+",
                   help="communication steps [s] (default: DEFAULT_STEPS of "
                        "fltrack/studies/convergence.py, 1 ms to 0.1 s)")
    p.add_argument("--out", help="output folder (default results/<scenario>-convergence, and "
                                 "a part per option given: -richardson, -steps-...)")
    p.add_argument("--instances", choices=("fmu", "core"), default="fmu",
                   help="fmu: the co-simulation through the FMUs; core: the model cores "
                        "in-process")
    p.add_argument("--no-bisect", action="store_true", help="skip the search for the largest stable h")
    p.add_argument("--force", **force)
    p.add_argument("--reference", choices=("auto", "monolithic", "richardson"), default="auto",
                   help="auto (default): the monolithic solution of the cores where every "
                        "component has one, else the Richardson extrapolation of the "
                        "co-simulation under step halving")
    _richardson_options(p)
    p.set_defaults(func=cmd_convergence)

    p = sub.add_parser("verify", help="co-simulation against coupled model exchange (FMI 3 ME FMUs) "
                                      "or a Richardson reference")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--steps", type=float, nargs="+",
                   help="communication steps [s] (default: VERIFY_STEPS of "
                        "fltrack/studies/verify.py, 1 ms to 20 ms)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the scenario's)")
    p.add_argument("--force", **force)
    p.add_argument("--method", default="DOP853", help="scipy solver: DOP853 (default), Radau, ...")
    p.add_argument("--rtol", type=float, default=1e-10, help="relative tolerance")
    p.add_argument("--atol", type=float, default=1e-10, help="absolute tolerance")
    _jacobian_option(p, "coupled ME, implicit methods: ", "auto")
    p.add_argument("--out", help="output folder (default results/<scenario>-verify, and a "
                                 "part per option given: -richardson, -radau, -t5, ...)")
    p.add_argument("--reference", choices=("auto", "me", "richardson"), default="auto",
                   help="auto (default): coupled model exchange where every component has ME "
                        "(or an fltrack FMI 3 twin), else the Richardson extrapolation of the "
                        "co-simulation under step halving; richardson forces the latter (and "
                        "compares it with coupled ME where that can be built)")
    _richardson_options(p)
    _trust_options(p)
    p.set_defaults(func=cmd_verify)

    p = sub.add_parser("linearize", help="the closed loop linearized around its tracking "
                                         "solution at a time: A, eigenvalues, pole placement")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_i_hover) or a .toml path")
    p.add_argument("--at", type=float, required=True, help="time T [s] of the linearization")
    p.add_argument("--jacobian", choices=("fmu", "component-fd"), default="fmu",
                   help="fmu (default): the FMUs' directional derivatives where provided, "
                        "central differences of a component elsewhere; component-fd: every "
                        "component by central differences")
    p.add_argument("--rtol", type=float, default=1e-10, help="the run to T: relative tolerance")
    p.add_argument("--atol", type=float, default=1e-10, help="the run to T: absolute tolerance")
    p.add_argument("--set", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter (repeatable)")
    p.add_argument("--embedded", action="store_true",
                   help="keep the nine entries of each rotation matrix (no tangent space)")
    p.add_argument("--full", action="store_true", help="print all of A (default: the vehicle loop)")
    p.add_argument("--out", help="write A (and more) to a .npz or a .csv file")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("maps", help="redraw a sweep's maps (bound against p and mass ratio, "
                                    "divergence boundaries, region of attraction) from its "
                                    "result table")
    p.add_argument("dir", help="the sweep's folder (its runs.csv, else runs.parquet) or a "
                               "result table file")
    p.add_argument("--out", help="the folder for the PNGs and maps.json (default: the table's "
                                 "folder)")
    p.set_defaults(func=cmd_maps)

    p = sub.add_parser("pack", help="write a scenario as a self-contained .ssp (FMUs inside)")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--out", help="the .ssp file (default results/<scenario>.ssp)")
    _trust_options(p, isolation=False)
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_pack)

    p = sub.add_parser("swap", help="a new scenario with components' FMUs replaced (bring "
                       "your own block), checked against the block contracts first")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("pairs", nargs="+", metavar="COMPONENT=PATH.fmu",
                   help="the component and the FMU that replaces it (several allowed)")
    p.add_argument("--out", help="the new scenario's folder (default results/<scenario>_swapped)")
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_swap)

    p = sub.add_parser("container", help="write a scenario's whole loop as one container FMU")
    p.add_argument("scenario", help="scenario name under scenarios/ (case_iii) or a .toml path")
    p.add_argument("--step", type=float,
                   help="communication step of the container [s] (default: the scenario's)")
    p.add_argument("--out", help="the .fmu file (default results/<scenario>_container.fmu)")
    p.add_argument("--force", **force)
    p.set_defaults(func=cmd_container)

    p = sub.add_parser("refs", help="regenerate the cross-check reference folders")
    p.add_argument("--fmus", default=str(FMU_DIR), help="folder of the built FMUs")
    p.add_argument("--out", default=str(GENERATED_DIR / "crosscheck"),
                   help="the cross-check folder to (re)write (<out>/<model name>/)")
    p.set_defaults(func=cmd_refs)

    p = sub.add_parser("systems", help="regenerate the SSP system files of every vehicle (fltrack/ssp/vehicles.py)")
    p.add_argument("--out", default=str(SCENARIO_OUT),
                   help="the scenarios folder (writes <vehicle>/ for every vehicle, its FMU sets' folders "
                        "(quadrotor_compiled/), quadrotor_c/, the sets' and the C-plant TOMLs)")
    p.set_defaults(func=cmd_systems)

    p = sub.add_parser("docs", help="regenerate docs/interfaces.md (from the interface tables) "
                                    "and docs/wiring.md (from the SSP files and scenarios)")
    p.add_argument("--out", default=str(GENERATED_DIR / "docs" / "interfaces.md"),
                   help="the interface document to (re)write")
    p.add_argument("--wiring", default=str(GENERATED_DIR / "docs" / "wiring.md"),
                   help="the wiring document to (re)write")
    p.set_defaults(func=cmd_docs)

    p = sub.add_parser("check", help="compliance gates for every FMU in a folder (or one FMU), "
                                     "findings graded error / warning; exit status 1 on errors")
    p.add_argument("dir", nargs="?", default=str(FMU_DIR),
                   help="a folder (searched recursively) or one .fmu (default: fmus/)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("report", help="write a run's report.md and report.html again (the "
                                      "scenario, parameters, FMUs, figures with units, notes, "
                                      "plots) from its folder")
    p.add_argument("dir", help="the run's output folder (with its summary.json)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("list", help="the scenarios, the sweep files and the FMUs (built or "
                                    "missing), one line each")
    p.add_argument("what", nargs="?", choices=("all", "scenarios", "sweeps", "fmus"),
                   default="all", help="what to list")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("validate", help="fmpy validate every FMU in a folder (or one FMU)")
    p.add_argument("dir", nargs="?", default=str(FMU_DIR),
                   help="a folder (searched recursively) or one .fmu (default: fmus/)")
    p.set_defaults(func=cmd_validate)

    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    from .master.interrupts import Interrupted, deferred, pending
    # the commands that run simulations defer SIGINT/SIGTERM to their next communication
    # point (fltrack.master.interrupts); the others keep Python's default
    simulating = args.command in ("run", "sweep", "verify", "convergence")
    scope = deferred(exit_late=True) if simulating else nullcontext()
    try:
        with scope:
            out = getattr(args, "out", None)
            if isinstance(out, str) and not out.strip():   # "" is no folder or file name
                raise MasterError(f"--out {out!r}: an empty name; name a folder or file, or "
                                  "leave --out out for the default")
            rc = args.func(args)
            # after the last simulation (a signal left from an earlier deferred scope in this
            # process, e.g. a test's, is no interruption of a command that defers none)
            if simulating and pending() is not None and rc != 128 + pending():
                end_line()
                print(f"interrupted ({signal.Signals(pending()).name})", file=sys.stderr)
                return 128 + pending()
            return rc
    except Interrupted as exc:
        end_line()
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except (MasterError, SspError) as exc:
        end_line()     # a run's progress line, if one is open
        print(f"error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)
    except BrokenPipeError:
        stdout_gone()
        return 1
    except OSError as exc:   # a file that cannot be written outside the run's own guards
        name = f" {exc.filename}" if exc.filename else ""
        print(f"error: cannot write{name}: {exc.strerror or exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
