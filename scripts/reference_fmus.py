"""Run the Modelica Reference-FMUs through fltrack's three modes and print a table.

    python scripts/reference_fmus.py /tmp/reffmus_build [--out /tmp/reffmus_runs] [--markdown]

The argument is a folder with ``2/`` and ``3/``, each holding the FMUs one build of the
Reference-FMUs installed (``cmake -DFMI_VERSION=2`` / ``3``, see docs/toolchains.md).  Each
model runs in a one-component system (Feedthrough also as two in series) written as an SSD
and a TOML scenario into a temporary folder, by the command line fltrack users run:

* ``cs``: ``fltrack run`` with the Co-Simulation interface;
* ``me-in-cs``: ``fltrack run`` with ``[components.X] interface = "me"`` (the master
  integrates the Model Exchange interface over each communication step);
* ``me``: ``fltrack run --model-exchange`` (the coupled Model Exchange master).

The Reference-FMUs check every call against the standard's state machine (an illegal call
is an error), so a run that completes followed the call sequence.  Results are compared
with the exact solutions where they exist (Dahlquist x = exp(-k t); BouncingBall's parabolas
between the impacts; Stair's counter steps at whole seconds and the terminate request at
9 s; Feedthrough's outputs equal to its inputs), VanDerPol with scipy's Radau at rtol 1e-12,
and every co-simulation (the FMU's own fixed-step solver) with fmpy's simulate_fmu.
This is run by hand, not in CI: the Reference-FMUs' sources are on GitHub, not on a
package registry.
"""
import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fltrack.ssp import ComponentDef, Connection, SystemDef  # noqa: E402
from fltrack.ssp.files import ssd_bytes  # noqa: E402

#: model -> (stop, step, recorded outputs, scenario parameters)
MODELS = {
    "Dahlquist": (10.0, 0.1, ["x"], {}),
    "VanDerPol": (20.0, 0.01, ["x0", "x1"], {}),
    "BouncingBall": (3.0, 0.01, ["h", "v"], {}),
    "Stair": (10.0, 0.2, ["counter"], {}),
    "Resource": (1.0, 0.1, ["y"], {}),
    "Feedthrough": (2.0, 0.1, ["Float64_continuous_output", "Float64_discrete_output"],
                    {"Float64_continuous_input": 2.5, "Float64_discrete_input": 3.5}),
    "StateSpace": (10.0, 0.1, ["y"], {}),
    "Clocks": (3.0, 0.1, [], {}),
}
MODES = ("cs", "me-in-cs", "me")


def scenario(folder, model, fmu, mode, series=False):
    """Write the SSD and the TOML of a one-component (or Feedthrough x2) system."""
    stop, step, outputs, params = MODELS[model]
    folder.mkdir(parents=True, exist_ok=True)
    local = folder / fmu.name
    shutil.copy(fmu, local)
    names = ["a", "b"] if series else ["m"]
    comps = [ComponentDef(n, local.name, local) for n in names]
    conns = ([Connection("a", v, "b", v.replace("output", "input"))
              for v in ("Float64_continuous_output", "Float64_discrete_output")] if series else [])
    (folder / "system.ssd").write_bytes(ssd_bytes(SystemDef(f"{model}_sys", comps, conns)))
    rec = [f"{n}.{v}" for n in names for v in outputs]
    lines = ['system = "system.ssd"', "", "[experiment]", f"stop = {stop!r}", f"step = {step!r}",
             f"output_interval = {step!r}", "", "[record]", f"variables = {json.dumps(rec)}", ""]
    if params:
        lines += ["[parameters]"] + [f'"{names[0]}.{k}" = {v!r}' for k, v in params.items()] + [""]
    if mode == "me-in-cs":
        for n in names:
            lines += [f"[components.{n}]", 'interface = "me"', "rtol = 1e-10", "atol = 1e-10", ""]
    (folder / "scenario.toml").write_text("\n".join(lines))
    return folder / "scenario.toml"


#: recorded outputs a master may refuse (Integer: issue 26 item 4); the run is repeated
#: without them, and the table says so
OPTIONAL = {"Stair": ["counter"]}


def run(toml, mode, out):
    cmd = [sys.executable, "-m", "fltrack.cli", "run", str(toml), "--out", str(out), "--no-plots"]
    if mode == "me":
        cmd.append("--model-exchange")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    summary = {}
    if (out / "summary.json").exists():
        summary = json.loads((out / "summary.json").read_text())
    rows = []
    if (out / "results.csv").exists():
        with open(out / "results.csv") as f:
            rd = csv.reader(f)
            head = next(rd, [])
            rows = [dict(zip(head, map(float, r))) for r in rd]
    err = (p.stderr.strip().splitlines() or [""])[0].replace(str(toml.parent) + "/", "")
    return p.returncode, summary, rows, err


def fmpy_cs(fmu, model):
    """fmpy's own co-simulation of the FMU: (time, {output: values})."""
    from fmpy import simulate_fmu
    stop, step, outputs, params = MODELS[model]
    r = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop, output_interval=step,
                     start_values=params, output=outputs)
    return r["time"], {o: r[o] for o in outputs}


def bouncing_ball(t, h0=1.0, g=9.81, e=0.7, v_min=0.1):
    """The exact height of the Reference-FMUs' BouncingBall at the times t, and its impacts."""
    impacts, h = [], np.zeros_like(t)
    ti = math.sqrt(2 * h0 / g)
    segments = [(0.0, ti, h0, 0.0)]
    impacts.append(ti)
    v = g * ti * e
    while v >= v_min and ti < t[-1]:
        dt = 2 * v / g
        segments.append((ti, ti + dt, 0.0, v))
        ti += dt
        impacts.append(ti)
        v *= e
    for a, b, hs, vs in segments:
        m = (t >= a) & (t <= b)
        h[m] = hs + vs * (t[m] - a) - 0.5 * g * (t[m] - a) ** 2
    h[t > segments[-1][1]] = 0.0
    return h, impacts


def vdp(t):
    from scipy.integrate import solve_ivp
    s = solve_ivp(lambda _, x: [x[1], (1 - x[0] ** 2) * x[1] - x[0]], (0, t[-1]), [2.0, 0.0],
                  method="Radau", rtol=1e-12, atol=1e-12, t_eval=t)
    return s.y


def compare(model, mode, rows, summary, fmu, series):
    """(error measure text) against the exact solution or fmpy."""
    if not rows:
        return ""
    t = np.array([r["time"] for r in rows])
    names = ["b"] if series else ["m"]
    n = names[0]
    col = lambda v: np.array([r[f"{n}.{v}"] for r in rows])  # noqa: E731
    if mode == "cs" and model in ("Dahlquist", "VanDerPol", "BouncingBall"):
        tf, ref = fmpy_cs(fmu, model)
        k = min(len(tf), len(t))
        e = max(float(np.abs(col(o)[:k] - ref[o][:k]).max()) for o in ref)
        return f"vs fmpy CS {e:.1e}"
    if model == "Dahlquist":
        return f"vs exp(-t) {np.abs(col('x') - np.exp(-t)).max():.1e}"
    if model == "VanDerPol":
        x = vdp(t)
        return f"vs Radau 1e-12 {max(np.abs(col('x0') - x[0]).max(), np.abs(col('x1') - x[1]).max()):.1e}"
    if model == "BouncingBall":
        h, impacts = bouncing_ball(t)
        return f"h vs exact {np.abs(col('h') - h).max():.1e} ({len(impacts)} impacts to 3 s)"
    if model == "Feedthrough":
        e = max(abs(col("Float64_continuous_output") - 2.5).max(),
                abs(col("Float64_discrete_output") - 3.5).max())
        return f"outputs vs inputs {e:.1e}"
    if model == "Stair":
        text = f"rows to {t[-1]:g} s"
        if "m.counter" in rows[0]:   # 1 + the whole seconds passed (off the event times,
            off = np.abs(t - np.round(t)) > 1e-9   # where CS shows the right and ME the left limit)
            err = np.abs(col("counter") - (1 + np.floor(t)))[off].max()
            text += f", counter vs 1 + floor(t) {err:g}"
        return text
    if mode == "cs" and model == "StateSpace" and "m.y[1]" in rows[0]:
        tf, ref = fmpy_cs(fmu, model)      # fmpy gives the array y as one (n, 3) column
        k = min(len(tf), len(t))
        e = max(float(np.abs(col(f"y[{i + 1}]")[:k] - ref["y"][:k, i]).max()) for i in range(3))
        return f"vs fmpy CS {e:.1e}"
    if model == "StateSpace" and "m.y[1]" in rows[0]:
        # A = B = C = D = I (3 x 3), x0 = 0, u = (1, 2, 3) held: x = u (e^t - 1), y = u e^t
        e = max(float(np.abs(col(f"y[{i}]") / (i * np.exp(t)) - 1.0).max()) for i in (1, 2, 3))
        return f"y vs u e^t, relative {e:.1e}"
    if model == "Resource" and "m.y" in rows[0]:
        return f"y = {col('y')[-1]:g} (97 = 'a', the first byte of resources/y.txt)"
    return ""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("build", type=Path, help="folder with 2/ and 3/ of built Reference-FMUs")
    ap.add_argument("--out", type=Path, help="keep the runs here (default: a temporary folder)")
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--models", nargs="*", default=list(MODELS) + ["Feedthrough x2"])
    a = ap.parse_args(argv)
    base = a.out or Path(tempfile.mkdtemp(prefix="reffmus_runs_"))
    table = []
    for label in a.models:
        series = label.endswith("x2")
        model = label.split()[0]
        for v in ("2", "3"):
            fmu = a.build / v / f"{model}.fmu"
            if not fmu.exists():
                table.append((label, f"FMI {v}", "-", "no FMU in this build", ""))
                continue
            for mode in MODES:
                where = base / f"{model}{'_x2' if series else ''}_fmi{v}_{mode}"
                toml = scenario(where / "scenario", model, fmu, mode, series)
                rc, summary, rows, err = run(toml, mode, where / "out")
                note = ""
                if rc == 2 and "only Real variables are recorded" in err and model in OPTIONAL:
                    note = f" ({', '.join(OPTIONAL[model])} not recordable: {err[7:]})"
                    toml.write_text(toml.read_text().replace(
                        json.dumps([f"m.{v}" for v in OPTIONAL[model]]), "[]"))
                    rc, summary, rows, err = run(toml, mode, where / "out2")
                # a refusal before stepping leaves no finished summary: say refused
                status = "refused" if rc == 2 else summary.get("status", "?")
                res = f"exit {rc}, {status}"
                if status == "terminated":
                    res += f" at {summary.get('terminated', {}).get('time', '?')} s"
                detail = (compare(model, mode, rows, summary, fmu, series) if rc == 0
                          else err[:150]) + note
                table.append((label, f"FMI {v}", mode, res, detail))
                print(" | ".join(table[-1]), flush=True, file=sys.stderr)
    if a.markdown:
        print("| model | FMI | mode | result | error / message |\n|---|---|---|---|---|")
        for r in table:
            print("| " + " | ".join(x.replace("|", "/") for x in r) + " |")
    else:
        for r in table:
            print("  ".join(f"{x:<14}" for x in r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
