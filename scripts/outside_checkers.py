#!/usr/bin/env python3
"""Run FMUs through FMI tools that nobody on fltrack wrote and print a markdown table.

    python scripts/outside_checkers.py [--fmusim PATH] [--fmuchk PATH] [--fmi-sim PATH]
                                       FOLDER_OR_FMU ...

Every *.fmu under each FOLDER (recursively, sorted) is run by each given tool, once per
interface its modelDescription.xml declares (Model Exchange, Co-Simulation), over its
default experiment with every parameter and input at its start value:

* fmusim (Modelica Reference-FMUs, v0.0.39 the last tag that has it):
  ``fmusim --interface-type me|cs --logging-on --log-level warning --output-file CSV FMU``;
  pass: exit status 0 and a CSV with rows; its warnings: every line it printed (at this log
  level it prints the FMU's and its own messages of status warning and worse).
* the FMU Compliance Checker (modelica-tools/FMUComplianceChecker built against FMIL 2.0.3;
  FMI 1.0 and 2.0 only): ``fmuCheck.linux64 -l 3 -k me|cs -o CSV -t TMP -e LOG FMU``; pass:
  exit status 0 and no [ERROR] or [FATAL] line; warnings: its [WARNING] lines; an FMI 3.0
  FMU is reported "not supported" (the checker says so and stops).
* fmi-sim (crates.io, 0.7.0): ``fmi-sim --model FMU -o CSV model-exchange|co-simulation``;
  pass: exit status 0 and a CSV with rows; warnings: what it printed on stderr.

The table (tool, version, date, FMU, FMI version, interface, result, every warning) goes to
standard output.  Exit status: 0 when every run passed (or the tool does not support the
FMU's standard), 1 when one failed, 2 for a bad argument.  Standard library only.
"""
import argparse
import datetime
import re
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

TIMEOUT = 900
INTERFACES = {"ModelExchange": "me", "CoSimulation": "cs"}


class ArgumentError(Exception):
    pass


def fmu_info(path):
    """(FMI version, [interfaces]) from the FMU's modelDescription.xml."""
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    return root.get("fmiVersion", "?"), [i for tag, i in INTERFACES.items()
                                         if root.find(tag) is not None]


def _run(cmd):
    """(exit status, stdout + stderr text); a timeout or a missing program is status None."""
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return None, f"timed out after {TIMEOUT} s"
    except OSError as exc:
        return None, f"cannot run {cmd[0]}: {exc}"
    return p.returncode, p.stdout + p.stderr


def _rows(csv_path):
    try:
        return max(0, len(Path(csv_path).read_text().splitlines()) - 1)
    except OSError:
        return 0


def _lines(text):
    return [line.strip() for line in text.splitlines() if line.strip()]


# ------------------------------------------------------------------ the tools
def fmusim_version(exe):
    _, out = _run([str(exe), "--version"])
    return out.strip().splitlines()[0] if out.strip() else "?"


def run_fmusim(exe, fmu, interface, work):
    csv = work / "fmusim.csv"
    status, out = _run([str(exe), "--interface-type", interface, "--logging-on",
                        "--log-level", "warning", "--output-file", str(csv), str(fmu)])
    ok = status == 0 and _rows(csv) > 0
    why = "" if ok else (f"exit status {status}" if status else "no output rows")
    return ("pass" if ok else f"fail ({why})"), _lines(out)


def fmuchk_version(exe):
    _, out = _run([str(exe), "-v"])
    m = re.search(r"FMI compliance checker.*?build date", out)
    return m.group(0).removesuffix(" build date") if m else (out.strip().splitlines() or ["?"])[0]


def run_fmuchk(exe, fmu, interface, work, fmi_version):
    log, csv = work / "fmuchk.log", work / "fmuchk.csv"
    status, out = _run([str(exe), "-l", "3", "-k", interface, "-o", str(csv), "-t", str(work),
                        "-e", str(log), str(fmu)])
    text = (log.read_text(errors="replace") if log.is_file() else "") + out
    lines = _lines(text)
    errors = [line for line in lines if line.startswith(("[ERROR]", "[FATAL]"))]
    warnings = [line for line in lines if line.startswith("[WARNING]")]
    if fmi_version.startswith("3") and any("not supported" in line for line in errors):
        return "not supported (the checker reads FMI 1.0 and 2.0)", errors
    ok = status == 0 and not errors
    return ("pass" if ok else f"fail (exit status {status})"), warnings + errors


def fmi_sim_version(exe):
    _, out = _run([str(exe), "--version"])
    m = re.search(r"fmi-sim \S+", out)
    return m.group(0) if m else "?"


def run_fmi_sim(exe, fmu, interface, work):
    csv = work / "fmi_sim.csv"
    status, out = _run([str(exe), "--model", str(fmu), "-o", str(csv),
                        "model-exchange" if interface == "me" else "co-simulation"])
    lines = [line for line in _lines(out) if not line.startswith("Recorded outputs at time")]
    ok = status == 0 and _rows(csv) > 0
    if ok:
        return "pass", lines
    return f"fail (exit status {status})", [line for line in lines if line.startswith("Error")] or lines[:5]


# ------------------------------------------------------------------ the table
def _cell(messages):
    """Every message, repeated ones counted, as one markdown cell."""
    if not messages:
        return "none"
    seen = {}
    for m in messages:
        seen[m] = seen.get(m, 0) + 1
    text = "<br>".join(m if n == 1 else f"{m} (x{n})" for m, n in seen.items())
    return text.replace("|", "\\|")


def find_fmus(paths):
    found = []
    for p in map(Path, paths):
        if p.is_dir():
            found += [(f, f.relative_to(p)) for f in sorted(p.rglob("*.fmu"))]
        elif p.is_file():
            found.append((p, Path(p.name)))
        else:
            raise ArgumentError(f"{p}: no such file or folder")
    if not found:
        raise ArgumentError(f"no .fmu file in {', '.join(map(str, paths))}")
    return found


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmusim", type=Path, help="the fmusim executable")
    ap.add_argument("--fmuchk", type=Path, help="the Compliance Checker (fmuCheck.linux64)")
    ap.add_argument("--fmi-sim", type=Path, help="the fmi-sim executable")
    ap.add_argument("paths", nargs="+", help="folders of FMUs (searched recursively) or FMUs")
    args = ap.parse_args(argv)
    try:
        tools = []
        for name, exe, version, run in (("fmusim", args.fmusim, fmusim_version, run_fmusim),
                                        ("FMU Compliance Checker", args.fmuchk, fmuchk_version,
                                         run_fmuchk),
                                        ("fmi-sim", args.fmi_sim, fmi_sim_version, run_fmi_sim)):
            if exe is None:
                continue
            if not exe.is_file():
                raise ArgumentError(f"{name}: {exe}: no such file")
            tools.append((name, exe, version(exe), run))
        if not tools:
            raise ArgumentError("name at least one tool (--fmusim, --fmuchk, --fmi-sim)")
        fmus = find_fmus(args.paths)
    except ArgumentError as exc:
        print(f"outside_checkers: {exc}", file=sys.stderr)
        return 2
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    print("| tool | version | date | FMU | FMI | interface | result | warnings |")
    print("|---|---|---|---|---|---|---|---|")
    failed = 0
    for path, label in fmus:
        try:
            fmi_version, interfaces = fmu_info(path)
        except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError) as exc:
            print(f"| - | - | {date} | {label} | ? | - | fail (not an FMU: {exc}) | - |")
            failed += 1
            continue
        for name, exe, version, run in tools:
            for interface in interfaces:
                with tempfile.TemporaryDirectory(prefix="outside_checkers_") as tmp:
                    extra = (fmi_version,) if run is run_fmuchk else ()
                    result, messages = run(exe, path, interface, Path(tmp), *extra)
                failed += result.startswith("fail")
                print(f"| {name} | {version} | {date} | {label} | {fmi_version} | "
                      f"{interface.upper()} | {result} | {_cell(messages)} |", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
