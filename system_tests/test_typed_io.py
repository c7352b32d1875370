"""Recording of every FMI type and FMI 3 arrays in every master, with the hand-written C
fixture `typed` (system_tests/fixtures/typed: FMI 3.0, ME and CS from one library):
y = K u with u, y Float64 arrays of length m (a structural parameter, 2) and K a 2x2
parameter array (row-major), x' = u[1], an Int32 tick counter n (ticks at T, 2T, ...) and
a Boolean odd = n is odd.  Every get and set of the fixture checks nValues against the
arrays' sizes, so an array set or read element by element is an error, not a silent
mistake.  And the refusals: a Scheduled-Execution-only FMU, Clock variables, a structural
parameter changed, a whole array given as a parameter.

Bounds: with u held constant, y is a product of small integers (exact in doubles: compared
with ==), x = u[1] t is integrated exactly by every Runge-Kutta method and by the fixture's
own CS step (1e-12 relative: rounding of the time grid), n = floor(t / T) at the recorded
times (T = 0.25 s lies on the 0.05 s grid: exact).
"""
import csv
import zipfile

import numpy as np
import pytest

from fltrack.master import CoSimulation, Experiment, MasterError, MeExperiment, ModelExchange
from fltrack.ssp import ComponentDef, Connection, Parameter, SystemDef
from fltrack.testing import build_fixture

from .test_me_events import FIXTURES


@pytest.fixture(scope="module")
def typed3(tmp_path_factory):
    return build_fixture(FIXTURES / "typed", tmp_path_factory.mktemp("typed"), fmi3=True)


def pair(fmu, whole=True):
    """a.y -> b.u: the whole array, or element by element (u[2] <- y[1], u[1] <- y[2])."""
    comps = [ComponentDef(n, str(fmu), fmu) for n in ("a", "b")]
    cons = ([Connection("a", "y", "b", "u")] if whole else
            [Connection("a", "y[1]", "b", "u[2]"), Connection("a", "y[2]", "b", "u[1]")])
    return SystemDef("typed", comps, cons)


#: a.u = (1, 2) (unconnected inputs given values), b's K = [[1, 0], [3, 4]]
VALUES = {"a.u[1]": Parameter("Real", 1.0, origin="test"),
          "a.u[2]": Parameter("Real", 2.0, origin="test"),
          "b.K[1,2]": Parameter("Real", 0.0, origin="test")}
RECORD = ["a.n", "a.odd", "b.y", "b.x", "b.K", "b.n"]


def table(path):
    """results.csv as rows of text fields (csv quotes the names with a comma: A[1,2])."""
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def run(kind, fmu, tmp_path, whole=True, stop=1.0):
    """Run the pair in one master: "cs" (fmi3DoStep), "me-in-cs" (the co-simulation
    master integrating the ME interface), "me" (the coupled ME master)."""
    system = pair(fmu, whole)
    path = tmp_path / f"{kind}.csv"
    if kind == "me":
        me = ModelExchange(system, [VALUES], RECORD)
        result = me.run(MeExperiment(0.0, stop, 0.05, max_step=0.05), path)
    else:
        opts = {n: {"interface": "me"} for n in "ab"} if kind == "me-in-cs" else None
        sim = CoSimulation(system, [VALUES], RECORD, component_options=opts)
        result = sim.run(Experiment(0.0, stop, 0.05), path)
    assert result.completed, result.error
    return path


@pytest.mark.parametrize("kind", ["cs", "me-in-cs", "me"])
def test_arrays_and_typed_outputs_in_every_master(typed3, tmp_path, kind):
    """Columns: the default-recorded Real array a.y (y is a default name), then what was
    asked, arrays element-wise in row-major order; values: a.y = K_a (1, 2) = (5, 11),
    b.y = K_b a.y = (5, 59), b.x = 5 t, n = floor(t / T) written as integers, odd as 0/1
    (in the coupled ME master the ticks before t: its row at an event is the left limit)."""
    header, *lines = table(run(kind, typed3, tmp_path))
    assert header == ["time", "a.y[1]", "a.y[2]", "b.y[1]", "b.y[2]", "a.n", "a.odd",
                      "b.x", "b.K[1,1]", "b.K[1,2]", "b.K[2,1]", "b.K[2,2]", "b.n"]
    rows = [dict(zip(header, line)) for line in lines]
    assert len(rows) == 21
    for r in rows:
        t = float(r["time"])
        # the coupled ME master writes the row at an event time before the event (the left
        # limit: see test_me_events), the co-simulation master after the step that ends there
        n = int(np.floor(t / 0.25 + (-1e-9 if kind == "me" else 1e-9))) if t else 0
        assert (float(r["a.y[1]"]), float(r["a.y[2]"])) == (5.0, 11.0), r
        assert (float(r["b.y[1]"]), float(r["b.y[2]"])) == (5.0, 59.0), r
        assert [float(r[f"b.K[{i}]"]) for i in ("1,1", "1,2", "2,1", "2,2")] == [1, 0, 3, 4]
        assert r["a.n"] == r["b.n"] == str(n), (t, r)          # integers, not 4.0
        assert r["a.odd"] == str(n % 2), (t, r)                 # Booleans as 0 / 1
        assert abs(float(r["b.x"]) - 5.0 * t) <= 1e-12 * max(1.0, 5.0 * t), (t, r)


def test_element_connections_cross_the_elements(typed3, tmp_path):
    """u[2] <- y[1], u[1] <- y[2]: b.u = (11, 5), so b.y = K_b (11, 5) = (11, 53) and
    b.x = 11 t -- the element order of a set array is the declared one."""
    header, *lines = table(run("cs", typed3, tmp_path, whole=False))
    last = dict(zip(header, lines[-1]))
    assert (float(last["b.y[1]"]), float(last["b.y[2]"])) == (11.0, 53.0)
    assert abs(float(last["b.x"]) - 11.0) <= 1e-12 * 11


def test_record_nothing_with_an_integer_y(typed3, tmp_path):
    """An FMU whose default-named output is not Real (here: a scenario asking for nothing
    of an FMU with an Int32 'n' and the Real array 'y') runs with record = []: the
    automatic names are recorded only where they exist and are Real."""
    comp = ComponentDef("a", str(typed3), typed3)
    sim = CoSimulation(SystemDef("one", [comp], []), [], [])
    result = sim.run(Experiment(0.0, 0.1, 0.05), tmp_path / "r.csv")
    assert result.completed and result.columns == ["time", "a.y[1]", "a.y[2]"]


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_a_partly_connected_array_keeps_the_value_given_to_its_other_element(typed3, tmp_path,
                                                                             kind):
    """Only b.u[1] <- a.y[1] (= 5) is connected, b.u[2] = 3 is given: the array is set whole
    at every exchange, so its unconnected element must keep 3 (not fall back to its start
    0): b.y = K_b (5, 3) = (5, 27)."""
    comps = [ComponentDef(n, str(typed3), typed3) for n in ("a", "b")]
    system = SystemDef("typed", comps, [Connection("a", "y[1]", "b", "u[1]")])
    values = {**VALUES, "b.u[2]": Parameter("Real", 3.0, origin="test")}
    path = tmp_path / "r.csv"
    if kind == "me":
        result = ModelExchange(system, [values], ["b.y"]).run(
            MeExperiment(0.0, 0.2, 0.1, max_step=0.05), path)
    else:
        result = CoSimulation(system, [values], ["b.y"]).run(Experiment(0.0, 0.2, 0.1), path)
    assert result.completed, result.error
    header, *lines = table(path)
    for line in lines:
        row = dict(zip(header, line))
        assert (float(row["b.y[1]"]), float(row["b.y[2]"])) == (5.0, 27.0), row


@pytest.mark.parametrize("record, words", [
    (["a.yy"], r"has no variable 'yy'.*did you mean 'y'"),
    (["a.u[3]"], r"has no variable 'u\[3\]'"),
])
def test_a_record_name_that_does_not_exist_is_refused(typed3, record, words):
    comp = ComponentDef("a", str(typed3), typed3)
    with pytest.raises(MasterError, match=words):
        CoSimulation(SystemDef("one", [comp], []), [], record)


@pytest.mark.parametrize("name, value, words", [
    ("m", 3, r"'m' is a structural parameter \(it fixes the dimensions of u, y\)"),
    ("K", 1.0, r"'K' is an array of shape \(2, 2\); give its elements \(K\[1,1\], K\[1,2\]"),
])
def test_structural_parameters_and_whole_arrays_are_refused_by_name(typed3, name, value, words):
    comp = ComponentDef("a", str(typed3), typed3)
    kind = "Integer" if isinstance(value, int) else "Real"
    with pytest.raises(MasterError, match=words):
        CoSimulation(SystemDef("one", [comp], []), [{f"a.{name}": Parameter(kind, value)}])


def test_an_array_connected_to_a_scalar_is_refused(typed3):
    comps = [ComponentDef(n, str(typed3), typed3) for n in ("a", "b")]
    system = SystemDef("typed", comps, [Connection("a", "y", "b", "u[1]")])
    with pytest.raises(MasterError, match=r"'a.y' is an array of shape \(2,\) but 'b.u\[1\]' "
                                          "is a scalar"):
        CoSimulation(system, [])


def _handmade(path, interfaces, variables=""):
    """An FMI 3 FMU of a model description only (no binary: it is refused before loading)."""
    md = f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="clocked" instantiationToken="{{1}}">
  {interfaces}
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    {variables}
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"""
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", md)
    return path


CLOCK = ('<Clock name="tick" valueReference="1" causality="input" variability="discrete" '
         'intervalVariability="constant" intervalDecimal="0.1"/>')


@pytest.mark.parametrize("interfaces, variables, words", [
    ('<ScheduledExecution modelIdentifier="clocked"/>', CLOCK,
     "has only the FMI 3 Scheduled Execution interface, which fltrack's masters do not run"),
    ('<CoSimulation modelIdentifier="clocked"/>', CLOCK,
     "declares Clock variable\\(s\\) 'tick', which fltrack's masters cannot tick"),
])
@pytest.mark.parametrize("master", ["cs", "me"])
def test_scheduled_execution_and_clocks_are_refused_by_name(tmp_path, interfaces, variables,
                                                             words, master):
    fmu = _handmade(tmp_path / "clocked.fmu", interfaces, variables)
    system = SystemDef("clocked", [ComponentDef("c", str(fmu), fmu)], [])
    with pytest.raises(MasterError, match=words):
        (ModelExchange if master == "me" else CoSimulation)(system, [])


SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="typed">
  <ssd:System name="typed">
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="typed3.fmu"/>
      <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="typed3.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>
"""
SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="u">
  <ssv:Parameters>
    <ssv:Parameter name="a.u[1]"><ssv:Real value="1.0"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def scenario(folder, fmu):
    """A scenario of the pair (a.y -> b.u, whole arrays) with a.u[1] from an .ssv file,
    a.u[2] from the TOML's [parameters], b.K[1,2] left to --set."""
    import shutil
    shutil.copyfile(fmu, folder / "typed3.fmu")
    (folder / "typed.ssd").write_text(SSD)
    (folder / "u.ssv").write_text(SSV)
    toml = folder / "typed.toml"
    toml.write_text('system = "typed.ssd"\nparameter_sets = ["u.ssv"]\n'
                    '[experiment]\nstop = 1.0\nstep = 0.05\n'
                    '[parameters]\n"a.u[2]" = 2.0\n'
                    '[record]\nvariables = ["a.n", "a.odd", "b.y"]\n')
    return toml


def test_the_command_line_sets_array_elements_from_ssv_toml_and_set(typed3, tmp_path):
    """fltrack run: a.u = (1 from the .ssv, 2 from the TOML), b.K[1,2] = 0 by --set, so
    b.y = (5, 59) as in the API test; exit 0."""
    from fltrack.cli import main
    toml = scenario(tmp_path, typed3)
    out = tmp_path / "out"
    assert main(["run", str(toml), "--set", "b.K[1,2]=0", "--out", str(out), "--quiet",
                 "--no-plots"]) == 0
    header, *lines = table(out / "results.csv")
    assert header == ["time", "a.y[1]", "a.y[2]", "b.y[1]", "b.y[2]", "a.n", "a.odd"]
    assert lines[-1] == ["1.0", "5.0", "11.0", "5.0", "59.0", "4", "0"]


@pytest.mark.parametrize("option, words", [
    ("a.m=3", "'m' is a structural parameter"),
    ("b.K[3,1]=1", r"component 'b' has no variable 'K\[3,1\]'"),
])
def test_the_command_line_refuses_bad_array_values_in_one_line(typed3, tmp_path, capsys,
                                                                 option, words):
    import re
    from fltrack.cli import main
    toml = scenario(tmp_path, typed3)
    code = main(["run", str(toml), "--set", option, "--out", str(tmp_path / "out"), "--quiet",
                 "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and re.search(words, err[0]), err
    assert "Traceback" not in err[0]
