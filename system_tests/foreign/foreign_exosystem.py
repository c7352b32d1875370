"""A foreign exosystem: the paper's virtual structure (particle case) as an FMI 2.0
Co-Simulation FMU written by pythonfmu's own builder (``python -m pythonfmu build``), with
the builder's defaults (no dependency information, no units), built at test time.

Nothing of fltrack goes into it or is imported here: its interface is the frozen literal
table of exosystem_interface.py (shipped into the FMU under the name
``foreign_exo_table.py``), its equations are written below from the paper (Maithripala &
Berg, Section III Remarks 1-2 and the filter (26); Section IV, the reference (27)) with the
conventions of docs/math.md:

* reference (27): ``o_r = c + r [sin th, cos th, cos(th + pi/4)]``, ``th = w t + phi``;
  its k-th derivative is ``r w^k cos(th + psi + k pi/2)`` per axis (psi = -pi/2, 0, pi/4);
* the particle (11)-(12): ``o_V' = V_V``, ``V_V' = chi_V``;
* (16): ``chi_Vd = r'' - kv (V_V - r') - kp (o_V - r)``, passed through the dynamic
  extension (26): ``chi_V'' = Phi_V = chi_Vd'' - k1 (chi_V' - chi_Vd') - k2 (chi_V - chi_Vd)``
  with ``chi_Vd'`` and ``chi_Vd''`` differentiated along the motion;
* state (o_V, V_V, chi_V, chi_V') per axis from the parameters oV0_world, VV0_world,
  chiV0_world, chiV0_rate_world; outputs the target o_V and its derivatives 1-4
  (V_V, chi_V, chi_V', Phi_V).

Integration: classical RK4 in substeps of at most MAX_SUBSTEP over each communication step
(fltrack's exosystem steps exactly through exp(A h): the two differ by RK4's error only).

    build_pythonfmu_exosystem_cs(out_dir) -> out_dir/pythonfmu_exosystem_cs.fmu

Requires pythonfmu==0.7.0 (a missing one raises ExporterMissing, naming the package).
"""
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: modelIdentifier (= file stem) of the FMU
EXOSYSTEM_ID = "pythonfmu_exosystem_cs"
REQUIREMENT = "pythonfmu==0.7.0"
#: the largest RK4 substep inside the FMU (s); 2 ms: 5 substeps per 10 ms step
MAX_SUBSTEP = 0.002


class ExporterMissing(RuntimeError):
    """pythonfmu is not installed."""


_SCRIPT = '''\
"""The paper's exosystem (Maithripala & Berg, particle case, filter (26), reference (27))
as an FMI 2.0 Co-Simulation FMU (system_tests/foreign/foreign_exosystem.py).  Interface:
the frozen table foreign_exo_table.py.  Standard library only."""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

import foreign_exo_table as TABLE

MAX_SUBSTEP = %(max_substep)r
#: phase psi of each axis of (27): [sin th, cos th, cos(th + pi/4)] = cos(th + psi)
PSI = (-0.5 * math.pi, 0.0, 0.25 * math.pi)
GROUPS = ("target_pos", "target_vel", "target_acc", "target_jerk", "target_snap")


class PythonfmuExosystemCs(Fmi2Slave):
    author = "fltrack system_tests/foreign (a foreign exosystem)"
    description = TABLE.MODEL_DESCRIPTION
    default_experiment = DefaultExperiment(**TABLE.DEFAULT_EXPERIMENT)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "%(id)s"
        self.values = {}
        self.x = None          # [o_V, V_V, chi_V, chi_V'] per axis: x[4 * i + k]
        self.failed = None
        self.t0 = 0.0
        for name, causality, variability, _type, _unit, start, text in TABLE.VARIABLES:
            self.values[name] = 0.0 if start is None else start
            kw = dict(causality=getattr(Fmi2Causality, causality),
                      variability=getattr(Fmi2Variability, variability),
                      description=text, getter=self._getter(name, causality))
            if causality == "parameter":
                kw["setter"] = self._setter(name)
            self.register_variable(Real(name, **kw))

    def _getter(self, name, causality):
        if causality == "parameter":
            return lambda: self.values[name]

        def get_():
            # in initialization mode (libcosim reads outputs there) the outputs are those
            # of the initial state the parameters set so far give
            if self.x is None and self.failed is None:
                self.publish(self.t0, self.initial_state())
            return self.values[name]
        return get_

    def _setter(self, name):
        def set_(value):
            self.values[name] = value
        return set_

    # ------------------------------------------------------------- the equations
    def reference(self, t):
        """[axis][k]: the k-th time derivative (k = 0..4) of (27) at t."""
        p = self.values
        w, r, th = p["ref_rate"], p["ref_radius"], p["ref_rate"] * t + p["ref_phase"]
        out = []
        for i in range(3):
            row = [r * w ** k * math.cos(th + PSI[i] + 0.5 * k * math.pi) for k in range(5)]
            row[0] += p["ref_center[%%d]" %% (i + 1)]
            out.append(row)
        return out

    def snap(self, x, ref):
        """Phi_V of (26) per axis for the state x and the reference derivatives ref."""
        p = self.values
        kv, kp, k1, k2 = p["kv"], p["kp"], p["k1"], p["k2"]
        out = []
        for i in range(3):
            o, v, a, j = x[4 * i:4 * i + 4]
            r0, r1, r2, r3, r4 = ref[i]
            chid = r2 - kv * (v - r1) - kp * (o - r0)                 # (16)
            chid_1 = r3 - kv * (a - r2) - kp * (v - r1)              # its first derivative
            chid_2 = r4 - kv * (j - r3) - kp * (a - r2)              # and its second
            out.append(chid_2 - k1 * (j - chid_1) - k2 * (a - chid))  # (26)
        return out

    def rate(self, t, x):
        phi = self.snap(x, self.reference(t))
        dx = []
        for i in range(3):
            dx += [x[4 * i + 1], x[4 * i + 2], x[4 * i + 3], phi[i]]
        return dx

    def rk4(self, t, h, x):
        k1 = self.rate(t, x)
        k2 = self.rate(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k1)])
        k3 = self.rate(t + 0.5 * h, [a + 0.5 * h * b for a, b in zip(x, k2)])
        k4 = self.rate(t + h, [a + h * b for a, b in zip(x, k3)])
        return [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                for a, b, c, d, e in zip(x, k1, k2, k3, k4)]

    def initial_state(self):
        x = []
        for i in range(3):
            x += [self.values["%%s[%%d]" %% (g, i + 1)] for g in
                  ("oV0_world", "VV0_world", "chiV0_world", "chiV0_rate_world")]
        return x

    def publish(self, t, x):
        phi = self.snap(x, self.reference(t))
        for i in range(3):
            for k, group in enumerate(GROUPS):
                value = phi[i] if k == 4 else x[4 * i + k]
                self.values["%%s[%%d]" %% (group, i + 1)] = value

    # ------------------------------------------------------------- FMI
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t0 = start_time

    def exit_initialization_mode(self):
        bad = [n for n in TABLE.PARAMETERS if not math.isfinite(self.values[n])]
        if bad:
            self.failed = "%(id)s: parameter %%s = %%r is not finite" %% (bad[0],
                                                                       self.values[bad[0]])
            self.log(self.failed, Fmi2Status.error)
            return
        self.x = self.initial_state()
        self.publish(self.t0, self.x)

    def do_step(self, current_time, step_size):
        if self.x is None:
            self.log(self.failed or "doStep before exitInitializationMode", Fmi2Status.error)
            return False
        n = max(1, math.ceil(step_size / MAX_SUBSTEP - 1e-9))
        h = step_size / n
        for k in range(n):
            self.x = self.rk4(current_time + k * h, h, self.x)
        self.publish(current_time + step_size, self.x)
        return True
'''


def script_text():
    """The slave script the builder exports (the FMU's entry module)."""
    return _SCRIPT % {"id": EXOSYSTEM_ID, "max_substep": MAX_SUBSTEP}


def build_pythonfmu_exosystem_cs(out_dir):
    """The exosystem as an FMI 2.0 Co-Simulation FMU built by pythonfmu's own builder, in a
    fresh process (this one never imports pythonfmu: an FMU loaded later must import the
    copy it bundles).  Returns the path of out_dir/pythonfmu_exosystem_cs.fmu."""
    if importlib.util.find_spec("pythonfmu") is None:
        raise ExporterMissing(f"pythonfmu is not available: pip install {REQUIREMENT}")
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pythonfmu_exo_") as tmp:
        tmp = Path(tmp)
        src, dest = tmp / "src", tmp / "out"
        src.mkdir()
        script = src / f"{EXOSYSTEM_ID}.py"
        script.write_text(script_text())
        table = src / "foreign_exo_table.py"
        shutil.copyfile(HERE / "exosystem_interface.py", table)
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(dest),
               str(table)]
        env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
        env.pop("PYTHONPATH", None)
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, env=env)
        built = dest / f"{EXOSYSTEM_ID}.fmu"
        if r.returncode or not built.is_file():
            raise RuntimeError(f"pythonfmu build failed (rc {r.returncode}): {' '.join(cmd)}\n"
                               f"{r.stdout}{r.stderr}")
        target = out_dir / built.name
        shutil.copyfile(built, target)
    return target


if __name__ == "__main__":
    print(build_pythonfmu_exosystem_cs(sys.argv[1] if len(sys.argv) > 1 else "fmus/foreign"))
