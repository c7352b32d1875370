"""Sweep files (fltrack/studies/sweep/spec.py): parsing, the runs' order and values,
sampling, validation.  No FMU: the scenario's variables (which load_sweep reads from the
FMUs' model descriptions) are replaced by a fixed table of the quadrotor's."""
import math

import pytest

from fltrack.geometry import det, mat_mul, transpose
from fltrack.studies.sweep import spec
from fltrack.studies.sweep.spec import SweepError, load_sweep

R0 = (1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)


def _variables(path, scenario):
    known = {"plant.M": None, "plant.g": None, "controller.pole": None, "controller.f0": None,
             "controller.use_coefficients": None,
             "plant.dist_accel_world[1]": None,
             "plant.thrust": "plant.thrust is an input the system connects (driven by "
                             "controller.thrust)"}
    base = {"plant.M": 2.0, "plant.g": 9.81, "controller.pole": 5.0, "controller.f0": 3.0,
            "controller.use_coefficients": False, "plant.dist_accel_world[1]": 2.0,
            "plant.thrust": 1.0}
    for k in ("I[1,1]", "I[2,2]", "I[3,3]"):
        known[f"plant.{k}"] = None
        base[f"plant.{k}"] = 2.0
    for n, (i, j) in enumerate((i, j) for i in (1, 2, 3) for j in (1, 2, 3)):
        known[f"plant.R0[{i},{j}]"] = None
        base[f"plant.R0[{i},{j}]"] = R0[n]
    for i in (1, 2, 3):
        known[f"plant.o0_world[{i}]"] = None
        base[f"plant.o0_world[{i}]"] = float(i)
    types = {k: "Boolean" if k.endswith("use_coefficients") else "Real" for k in known}
    return known, types, base


@pytest.fixture(autouse=True)
def no_fmus(monkeypatch):
    monkeypatch.setattr(spec, "_scenario_variables", _variables)


def sweep_file(tmp_path, body, head='scenario = "case_iii"\n'):
    p = tmp_path / "s.toml"
    p.write_text(head + body)
    return p


GRID = """
[experiment]
stop = 4.0
[[axis]]
name = "controller.pole"
range = { start = 1.0, stop = 8.0, num = 4, spacing = "log" }
[[axis]]
name = "mass_ratio"
scale = ["plant.M", "plant.I[1,1]", "plant.I[2,2]", "plant.I[3,3]"]
values = [0.5, 2.0]
[[axis]]
name = "angle"
attitude = { axis = [0.0, 0.0, 2.0] }
values = [0.0, 1.0]
[[axis]]
name = "d"
offset = { direction = [0.0, 3.0, 4.0] }
values = [10.0]
"""


def test_grid_order_values_and_derived_axes(tmp_path):
    s = load_sweep(sweep_file(tmp_path, GRID))
    assert s.scenario.experiment.stop == 4.0 and s.fmu_set == "python"
    assert s.columns == ["controller.pole", "mass_ratio", "angle", "d"]
    assert len(s.runs) == 4 * 2 * 2 * 1
    assert [r.index for r in s.runs] == list(range(16))
    poles = [r.values["controller.pole"] for r in s.runs[::4]]
    assert all(math.isclose(p, q, rel_tol=1e-14) for p, q in zip(poles, (1, 2, 4, 8)))
    assert poles[0] == 1.0 and poles[-1] == 8.0            # the ends exactly
    # the first axis varies slowest, the last fastest
    assert [r.values["angle"] for r in s.runs[:4]] == [0.0, 1.0, 0.0, 1.0]
    r = s.runs[1]          # pole 1, mass ratio 0.5, angle 1 rad about e3, offset 10 m
    assert r.params["plant.M"] == 1.0 and r.params["plant.I[3,3]"] == 1.0
    assert r.params["controller.pole"] == 1.0
    rot = tuple(r.params[f"plant.R0[{i},{j}]"] for i in (1, 2, 3) for j in (1, 2, 3))
    # R0 = R0_base exp(angle e3^): orthonormal, det 1, R0_base^T R0 a rotation by 1 rad about e3
    rtr = mat_mul(transpose(rot), rot)
    assert max(abs(a - b) for a, b in zip(rtr, (1, 0, 0, 0, 1, 0, 0, 0, 1))) < 1e-15
    assert abs(det(rot) - 1.0) < 1e-15
    rel = mat_mul(transpose(R0), rot)
    assert math.isclose(rel[0], math.cos(1.0)) and math.isclose(rel[3], math.sin(1.0))
    assert [r.params[f"plant.o0_world[{i}]"] for i in (1, 2, 3)] == [1.0, 2.0 + 6.0, 3.0 + 8.0]
    zero = s.runs[0]
    assert all(zero.params[f"plant.R0[{i},{j}]"] == R0[3 * (i - 1) + (j - 1)]
               for i in (1, 2, 3) for j in (1, 2, 3))


def test_keys_follow_the_assignment(tmp_path):
    s = load_sweep(sweep_file(tmp_path, GRID))
    keys = [r.key for r in s.runs]
    assert len(set(keys)) == len(keys)
    assert [r.key for r in load_sweep(sweep_file(tmp_path, GRID)).runs] == keys
    other = load_sweep(sweep_file(tmp_path, GRID.replace("stop = 4.0", "stop = 6.0")))
    assert not set(r.key for r in other.runs) & set(keys)   # another experiment: other runs


MC = """
[sweep]
samples = 5
seed = 7
[[axis]]
name = "controller.pole"
values = [2.0, 4.0]
[[axis]]
name = "dx"
set = ["plant.dist_accel_world[1]"]
distribution = "normal"
mean = 1.0
std = 0.5
[[axis]]
name = "gain"
set = "controller.f0"
distribution = "loguniform"
low = 1.0
high = 10.0
"""


def test_monte_carlo_is_seeded_and_shared_across_grid_points(tmp_path):
    import numpy as np
    s = load_sweep(sweep_file(tmp_path, MC))
    assert len(s.runs) == 10
    a = [r.values["dx"] for r in s.runs]
    assert a[:5] == a[5:]                       # sample s: same draw at every grid point
    rng = np.random.default_rng(7)              # the documented draw: axis order
    assert a[:5] == list(rng.normal(1.0, 0.5, 5))
    assert [r.values["gain"] for r in s.runs[:5]] == list(np.exp(rng.uniform(0, math.log(10), 5)))
    assert all(1.0 <= r.values["gain"] <= 10.0 for r in s.runs)
    assert [r.values for r in load_sweep(sweep_file(tmp_path, MC)).runs] == \
        [r.values for r in s.runs]
    s2 = load_sweep(sweep_file(tmp_path, MC.replace("seed = 7", "seed = 8")))
    assert [r.values["dx"] for r in s2.runs] != a


def test_experiment_axes(tmp_path):
    s = load_sweep(sweep_file(tmp_path, """
[experiment]
stop = 2.0
[[axis]]
name = "experiment.step"
values = [0.01, 0.02]
[[axis]]
name = "experiment.algorithm"
values = ["gs", "jacobi"]
"""))
    assert [r.experiment for r in s.runs[:2]] == [{"step": 0.01, "algorithm": "gauss-seidel"},
                                                 {"step": 0.01, "algorithm": "jacobi"}]
    sc = spec.run_scenario_of(s.scenario, s.runs[3])
    assert sc.experiment.step == 0.02 and sc.experiment.algorithm == "jacobi"


def test_boolean_axis_takes_true_false_as_one_and_zero(tmp_path):
    """A Boolean variable's axis: true/false (or 1/0) only, its column the ints 1 and 0
    (as results.csv records Booleans); before, TOML booleans were refused and any whole
    number was taken (2 and 3: two runs of the same True, one key)."""
    s = load_sweep(sweep_file(tmp_path, '[[axis]]\nname = "controller.use_coefficients"\n'
                                        'values = [false, true]\n'))
    assert [r.values["controller.use_coefficients"] for r in s.runs] == [0, 1]
    assert [r.params["controller.use_coefficients"] for r in s.runs] == [False, True]
    assert len({r.key for r in s.runs}) == 2


AXIS = '[[axis]]\nname = "controller.pole"\nvalues = [1.0]\n'

BAD = [
    ("[[axis]]\nname = \"plant.Mass\"\nvalues = [1.0]\n",
     "scenario case_iii has no parameter plant.Mass (did you mean 'plant.M'?)"),
    ("[[axis]]\nname = \"plant.thrust\"\nvalues = [1.0]\n",
     "plant.thrust is an input the system connects"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nrange = { start = 1.0, stop = 2.0, "
     "num = 0 }\n", "empty range (num = 0"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nvalues = []\n",
     "values must be a non-empty list"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nrange = { start = 0.0, stop = 2.0, "
     "num = 3, spacing = \"log\" }\n", "log spacing needs start and stop > 0"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nrange = { start = 1.0, stop = 2.0, "
     "num = 3, spacing = \"cubic\" }\n", "spacing must be 'linear' or 'log'"),
    ("[sweep]\nsamples = 3\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"gauss\"\nmean = 1.0\nstd = 1.0\n", "distribution must be one of"),
    ("[sweep]\nsamples = 3\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"normal\"\nmean = 1.0\nstd = -1.0\n", "normal std must be >= 0"),
    ("[sweep]\nsamples = 3\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"uniform\"\nlow = 2.0\nhigh = 2.0\n", "needs low < high"),
    ("[sweep]\nsamples = 3\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"loguniform\"\nlow = -1.0\nhigh = 2.0\n", "loguniform needs low > 0"),
    ("[sweep]\nsamples = 3\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"uniform\"\nlow = 1.0\n", "a uniform distribution needs high"),
    ("[sweep]\nsamples = 0\n[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\n"
     "distribution = \"uniform\"\nlow = 1.0\nhigh = 2.0\n", "samples must be >= 1"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\ndistribution = \"uniform\"\n"
     "low = 1.0\nhigh = 2.0\n", "needs [sweep] samples = N"),
    ("[sweep]\nsamples = \"3\"\n" + AXIS, "samples must be a whole number"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nrange = { start = 1.0, stop = 2.0, "
     "num = 2.5 }\n", "num must be a whole number"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nvalues = [\"fast\"]\n",
     "values must be finite numbers"),
    ("[[axis]]\nname = \"p\"\nset = [\"controller.pole\"]\nvalues = [1.0]\nsteps = 3\n",
     "unknown key(s) ['steps']"),
    ("colour = \"red\"\n" + AXIS, "unknown key(s) ['colour']"),
    ("[metrics]\nwindow = -1.0\n" + AXIS, "window must be a number > 0"),
    ("[metrics]\nconverged = 2.0\nbounded = 1.0\n" + AXIS, "bounded (1 m) must be >= converged"),
    ("", "no [[axis]]"),
    (AXIS + AXIS, "two axes named 'controller.pole'"),
    ("[[axis]]\nname = \"status\"\nset = [\"controller.pole\"]\nvalues = [1.0]\n",
     "is a column of the result table"),
    (AXIS + "[[axis]]\nname = \"x\"\nset = [\"controller.pole\"]\nvalues = [2.0]\n",
     "controller.pole is set by two axes"),
    ("[[axis]]\nname = \"experiment.tolerance\"\nvalues = [1.0]\n",
     "experiment.tolerance is not an experiment setting an axis can set"),
    ("[experiment]\nstop = 1.0\n[[axis]]\nname = \"experiment.step\"\nvalues = [0.3]\n",
     "run 0 (experiment.step = 0.3)"),
    ("[[axis]]\nname = \"experiment.algorithm\"\nvalues = [\"euler\"]\n", "is not an algorithm"),
    ("[[axis]]\nname = \"controller.use_coefficients\"\nvalues = [0.5]\n", "whole numbers only"),
    ("[[axis]]\nname = \"a\"\nattitude = { axis = [0.0, 0.0, 0.0] }\nvalues = [1.0]\n",
     "attitude.axis must not be zero"),
    ("[[axis]]\nname = \"a\"\nscale = [\"plant.M\"]\nset = [\"plant.g\"]\nvalues = [1.0]\n",
     "give one of set, scale, attitude, offset"),
    ("[[axis]]\nname = \"a\"\nscale = [\"controller.use_coefficients\"]\nvalues = [1.0]\n",
     "scale multiplies Real parameters"),
    ("[[axis]]\nname = \"controller.use_coefficients\"\nvalues = [0, 2]\n",
     "controller.use_coefficients is Boolean: 0 or 1 (false or true) only, not 2"),
    ("[sweep]\nsamples = 2\n[[axis]]\nname = \"controller.use_coefficients\"\n"
     "distribution = \"uniform\"\nlow = 0.0\nhigh = 1.0\n", "a random axis draws real numbers"),
    ("set = \"gpu\"\n" + AXIS, "set must be one of python, compiled"),
]


@pytest.mark.parametrize("body,message", BAD, ids=[m[:40] for _, m in BAD])
def test_bad_files_are_named_errors(tmp_path, body, message):
    with pytest.raises(SweepError) as exc:
        load_sweep(sweep_file(tmp_path, body))
    text = str(exc.value)
    assert text.startswith("sweep file s.toml: "), text
    assert message in text, text


def test_not_toml_and_unknown_scenario(tmp_path):
    with pytest.raises(SweepError, match="not valid TOML"):
        load_sweep(sweep_file(tmp_path, "[[axis]\n", head=""))
    with pytest.raises(SweepError, match="scenario 'case_iv' not found"):
        load_sweep(sweep_file(tmp_path, AXIS, head='scenario = "case_iv"\n'))
    with pytest.raises(SweepError, match="'scenario' must name the scenario"):
        load_sweep(sweep_file(tmp_path, AXIS, head=""))
    with pytest.raises(SweepError, match="cannot read it"):
        load_sweep(tmp_path / "missing.toml")


def test_the_set_key_picks_the_twin(tmp_path):
    assert load_sweep(sweep_file(tmp_path, 'set = "compiled"\n' + AXIS)).scenario.name == \
        "case_iii_compiled"
    s = load_sweep(sweep_file(tmp_path, 'set = "python"\n' + AXIS,
                              head='scenario = "case_iii_compiled"\n'))
    assert s.scenario.name == "case_iii" and s.fmu_set == "python"
    assert load_sweep(sweep_file(tmp_path, AXIS, head='scenario = "case_iii_compiled"\n')
                      ).fmu_set == "compiled"
