"""fltrack from Python: run a scenario with overrides, read its results as a numpy table,
plot them, and swap a block -- what ``fltrack run --set ...`` and ``fltrack swap`` do, as
calls.  examples/quickstart.ipynb is the same as a notebook.

    python examples/api.py [OUT_DIR]        # default: results/api_example (in a clone)

Needs the FMUs built (``fltrack build``: the compiled set, fmus/compiled/, and the Python
plant fmus/plant.fmu); 4 s runs, a few seconds in all."""
import sys
from pathlib import Path

import matplotlib
import numpy as np

from fltrack.blocks import FMU_DIR, RESULTS_DIR
from fltrack.studies.results import Results
from fltrack.studies.run import run_scenario
from fltrack.studies.scenario import load_scenario, with_options
from fltrack.studies.swap import swap

matplotlib.use("Agg")                 # files, no window
import matplotlib.pyplot as plt       # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else RESULTS_DIR / "api_example"

# 1. a scenario with overrides: case (iii) on the compiled FMUs, 4 s, two controller poles
#    (as: fltrack run case_iii_compiled --stop-time 4 --set controller.pole=P)
base = load_scenario("case_iii_compiled")
runs = {}
for pole in (4.0, 6.0):
    sc = with_options(base, stop=4.0, overrides={"controller.pole": pole})
    report = run_scenario(sc, out / f"pole{pole:g}", plots=False)
    runs[pole] = report
    print(f"pole {pole:g}: {report.summary['status']}, max |y| = "
          f"{report.summary['max_norm_y_last_10s']:.4g} m, peak thrust "
          f"{report.summary['peak_thrust']:.4g} N")

# 2. the results as a numpy table: columns by name, one row per output time
r = Results(out / "pole6" / "results.csv")
print(f"{len(r.time)} rows x {len(r.columns)} columns: {', '.join(r.columns[:4])}, ...")
position = np.column_stack([r[f"plant.o_world[{i}]"] for i in (1, 2, 3)])
target = np.column_stack([r[f"exosystem.target_pos[{i}]"] for i in (1, 2, 3)])
error = np.linalg.norm(position - target, axis=1)
print(f"tracking error |o - o_target|: {error[0]:.3g} m at t = 0, {error[-1]:.3g} m at "
      f"t = {r.time[-1]:g} s")

# 3. a plot of both runs' tracking errors
fig, ax = plt.subplots(figsize=(6, 3.5))
for pole, report in runs.items():
    rr = Results(out / f"pole{pole:g}" / "results.csv")
    e = np.linalg.norm(np.column_stack([rr[f"plant.o_world[{i}]"] - rr[f"exosystem.target_pos[{i}]"]
                                        for i in (1, 2, 3)]), axis=1)
    ax.semilogy(rr.time, e, label=f"pole {pole:g}")
ax.set_xlabel("time [s]")
ax.set_ylabel("|o - o_target| [m]")
ax.legend()
fig.tight_layout()
fig.savefig(out / "errors.png", dpi=100)
plt.close(fig)
print(f"wrote {out / 'errors.png'}")

# 4. swap a block: the compiled plant for the Python plant FMU (as: fltrack swap
#    case_iii_compiled plant=fmus/plant.fmu --out DIR), checked against the plant's
#    contract, then run; the compiled plant is generated from the same core, so the two
#    runs give the same rows
swapped = swap("case_iii_compiled", {"plant": FMU_DIR / "plant.fmu"}, out=out / "swapped",
               force=True)
print("\n".join(swapped.lines[:3]))
sc = with_options(load_scenario(swapped.scenario), stop=4.0, overrides={"controller.pole": 6.0})
again = run_scenario(sc, out / "swapped_run", plots=False)
same = Results(out / "swapped_run" / "results.csv").data.tobytes() == r.data.tobytes()
print(f"swapped plant: {again.summary['status']}; the same rows as the compiled plant's: {same}")
