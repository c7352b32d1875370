"""Bad inputs a tester finds from outside (issue 23, items 1, 2, 3, 5 and 7), through
``fltrack`` in this process: each is one line on stderr naming the file, the component, the
variable or the value at fault, exit status 2, never a traceback -- and a run refused for
it leaves its output folder exactly as it was (absent, or with the earlier results).

Most need no stepping: the refusals happen while the run is checked, before any FMU is
instantiated.  The few runs that step stop at t = 0.05 s (five steps of case (i))."""
import os
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from fltrack import cli
from fltrack.master import CoSimulation, MasterError
from fltrack.master.model_info import ModelVar, model_info_from_fmu
from fltrack.studies.output import LOCK
from fltrack.toolchains import c_host

HUGE = "9" * 400            # a 400-digit integer: float() of it overflows
SHORT = ["--stop-time", "0.05", "--no-plots", "--quiet"]


def run(capsys, *args):
    """(exit status, stderr) of ``fltrack ARGS`` in this process."""
    rc = cli.main([str(a) for a in args])
    return rc, capsys.readouterr().err


def one_line_error(err, *words):
    """stderr is one 'error: ...' line holding every word (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, err)
    return lines[0]


def snapshot(folder):
    """{name: bytes} of every file in folder (hidden ones too), or None if it is absent."""
    folder = Path(folder)
    if not folder.exists():
        return None
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def scenario_file(tmp_path, root, extra="", name="s.toml", case="case_i", stop="0.05"):
    """A copy of a shipped scenario with absolute paths, its stop time `stop` and `extra`
    appended (tables of its own)."""
    src = root / "scenarios" / f"{case}.toml"
    text = src.read_text()
    for key in ('system = "', 'parameter_sets = ["'):
        text = text.replace(key, key + (root / "scenarios").as_posix() + "/")
    lines = [f"stop = {stop}" if line.startswith("stop =") else line
             for line in text.splitlines()]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


# --- 1: integers wrap at 32 bits; huge integers for Reals --------------------------------

@pytest.mark.parametrize("value", ["4294967296", "4294967297", "2147483648", "-2147483649"])
def test_an_integer_beyond_int32_is_refused_not_wrapped(fmus, tmp_path, capsys, value):
    """controller.anti_windup is an FMI 2 Integer (fmi2Integer, int32): 4294967296 reached
    the FMU as 0 (anti-windup off, run "completed"), 2147483648 as -2147483648.  Now the
    value is refused with the range, before the folder is made."""
    rc, err = run(capsys, "run", "case_iii_limited_aw", "--out", tmp_path / "o",
                  "--set", f"controller.anti_windup={value}", *SHORT)
    assert rc == 2
    one_line_error(err, "'controller.anti_windup'", f"value {value} ",
                   "-2147483648 .. 2147483647", "--set")
    assert not (tmp_path / "o").exists()


def test_an_integer_beyond_int32_in_an_ssv_is_refused(fmus, root, tmp_path, capsys):
    """The same value through a parameter set: the error names the .ssv file and line."""
    src = root / "scenarios" / "quadrotor_limited" / "case_iii_limited_aw.ssv"
    ssv = tmp_path / "wrapped.ssv"
    ssv.write_text(src.read_text().replace(
        '<ssv:Parameter name="controller.anti_windup">\n      <ssv:Integer value="1"/>',
        '<ssv:Parameter name="controller.anti_windup">\n      <ssv:Integer value="4294967297"/>'))
    assert "4294967297" in ssv.read_text()
    toml = scenario_file(tmp_path, root, case="case_iii_limited_aw")
    toml.write_text(toml.read_text().replace(str(src.as_posix()), str(ssv)))
    rc, err = run(capsys, "run", toml, "--out", tmp_path / "o", *SHORT)
    assert rc == 2
    line = one_line_error(err, "wrapped.ssv:", "'controller.anti_windup'", "4294967297",
                          "-2147483648 .. 2147483647")
    assert "wrapped.ssv:" in line.split("parameter")[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fmi_type, ok, refused", [
    ("Int8", [-128, 127], [-129, 128]), ("UInt8", [0, 255], [-1, 256]),
    ("Int16", [-32768, 32767], [32768]), ("UInt16", [65535], [65536]),
    ("Int32", [2 ** 31 - 1], [2 ** 31]), ("UInt32", [2 ** 32 - 1], [-1, 2 ** 32]),
    ("Int64", [-2 ** 63, 2 ** 63 - 1], [2 ** 63]), ("UInt64", [2 ** 64 - 1], [-1, 2 ** 64]),
])
def test_fmi3_integers_are_checked_against_their_own_type(fmi_type, ok, refused):
    """FMI 3 by type (Int8 .. UInt64): the type's ends pass, one beyond is refused naming
    the type and its range; a whole float is checked as the integer it is."""
    from fltrack.master.typed_io import value_refused
    var = ModelVar("n", 0, "parameter", "Integer", fmi_type=fmi_type)
    for v in ok:
        assert value_refused(v, var, "3.0") is None, (fmi_type, v)
    for v in refused + [float(refused[0])] * (abs(refused[0]) < 2 ** 53):
        assert fmi_type in value_refused(v, var, "3.0"), (fmi_type, v)


def test_an_fmi3_int32_parameter_is_checked_in_the_system(fmus, fmus3, root, tmp_path):
    """The FMI 3 controller declares anti_windup an Int32: in a system, 2^31 is refused
    naming that type (fmi3SetInt32 would wrap it), 2^31 - 1 passes the range check."""
    from fltrack.ssp import Parameter
    ssd = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    ssd = ssd.replace("../../fmus/controller.fmu", f"{root}/fmus/fmi3/controller.fmu")
    (tmp_path / "SystemStructure.ssd").write_text(ssd.replace("../../fmus/", f"{root}/fmus/"))
    with pytest.raises(MasterError, match=re.escape(
            "'controller.anti_windup': value 2147483648 is out of the range of Int32: "
            "-2147483648 .. 2147483647")):
        CoSimulation(tmp_path / "SystemStructure.ssd",
                     [{"controller.anti_windup": Parameter("Integer", 2 ** 31, origin="t")}])
    CoSimulation(tmp_path / "SystemStructure.ssd",
                 [{"controller.anti_windup": Parameter("Integer", 2 ** 31 - 1, origin="t")}])


@pytest.mark.parametrize("where", ["--set", "[parameters]", "experiment.stop"])
def test_a_400_digit_integer_is_one_line_not_an_overflow(fmus, root, tmp_path, capsys, where):
    """A Real given as a 400-digit integer (float() of it raised OverflowError): refused,
    naming where it came from."""
    args = []
    if where == "--set":
        toml, args = "case_i", ["--set", f"plant.M={HUGE}"]
    elif where == "[parameters]":
        toml = scenario_file(tmp_path, root, f'\n[parameters]\n"plant.M" = {HUGE}\n')
    else:
        toml = scenario_file(tmp_path, root, stop=HUGE)
    rc, err = run(capsys, "run", toml, "--out", tmp_path / "o", *args, "--no-plots",
                  "--quiet", *(["--stop-time", "0.05"] if where != "experiment.stop" else []))
    assert rc == 2
    words = {"--set": ["'plant.M'", "--set"], "[parameters]": ["s.toml:", "'plant.M'"],
             "experiment.stop": ["experiment: stop"]}[where]
    one_line_error(err, "(400 digits)", *words)
    assert not (tmp_path / "o").exists()


def test_a_sweep_axis_beyond_int32_is_refused_not_wrapped(fmus, tmp_path):
    """Sweep values enter as overrides: an Integer beyond int32 refuses the sweep file before
    the cluster starts, naming the run, the value and the range (it ran wrapped before; the
    master's checks of every grid value run first: fltrack.studies.sweep.preflight, issue
    24), nothing written; the in-range value alone runs; a 400-digit value refuses the sweep
    file (its check raised OverflowError)."""
    import csv
    from fltrack.studies.sweep import run_sweep
    from fltrack.studies.sweep.spec import SweepError
    sweep = tmp_path / "s.toml"
    text = ('scenario = "case_iii_limited_aw"\n[[axis]]\nname = "controller.anti_windup"\n'
            'values = [1VALUE]\n[[axis]]\nname = "experiment.stop"\nvalues = [0.1]\n'
            "[metrics]\nwindow = 0.05\n")
    sweep.write_text(text.replace("VALUE", ", 4294967297"))
    with pytest.raises(SweepError, match=r"run 1 \(controller.anti_windup = 4294967297, .*"
                                         r"value 4294967297 is out of the range of FMI 2 Integer "
                                         r"\(a 32-bit int\): -2147483648 \.\. 2147483647"):
        run_sweep(sweep, tmp_path / "o", workers=1, log=lambda line: None)
    assert not (tmp_path / "o").exists()
    sweep.write_text(text.replace("VALUE", ""))
    run_sweep(sweep, tmp_path / "o1", workers=1, log=lambda line: None)
    with open(tmp_path / "o1" / "runs.csv", newline="") as fh:
        rows = {r["controller.anti_windup"]: r for r in csv.DictReader(fh)}
    assert rows["1"]["status"] != "error", rows["1"]
    sweep.write_text(text.replace("VALUE", ", " + HUGE))
    with pytest.raises(SweepError, match="values must be finite numbers"):
        run_sweep(sweep, tmp_path / "o2", workers=1, log=lambda line: None)
    assert not (tmp_path / "o2").exists()


# --- 2 and 3: a refused run leaves its folder as it was -----------------------------------

#: what a completed --no-plots run writes: the CSV, its units, the summary, the report
RUN_FILES = {"results.csv", "results.columns.json", "summary.json", "report.md", "report.html"}


def test_a_refused_force_rerun_keeps_the_earlier_results(fmus, tmp_path, capsys):
    """A completed run, then ``--force --set plant.MM=3`` (a typo) into its folder: the
    earlier results.csv and summary.json were deleted before the typo was found.  Now the
    folder is byte for byte as it was; then an FMU that refuses its parameter at
    initialization (plant.M = 0: no row) keeps them too, and a run that steps replaces them."""
    out = tmp_path / "o"
    assert run(capsys, "run", "case_i", "--out", out, *SHORT)[0] == 0
    before = snapshot(out)
    assert set(before) == RUN_FILES
    rc, err = run(capsys, "run", "case_i", "--out", out, "--force", "--set", "plant.MM=3",
                  *SHORT)
    assert rc == 2
    one_line_error(err, "'MM'", "did you mean 'M'")
    assert snapshot(out) == before
    rc, err = run(capsys, "run", "case_i", "--out", out, "--force", "--set", "plant.M=0",
                  *SHORT)
    assert rc == 1 and "mass must be > 0" in err and f"earlier results in {out} are kept" in err
    assert snapshot(out) == before
    assert run(capsys, "run", "case_i", "--out", out, "--force", "--stop-time", "0.1",
               "--no-plots", "--quiet")[0] == 0
    after = snapshot(out)
    assert set(after) == RUN_FILES and after != before
    assert b'"stop": 0.1' in after["summary.json"]


def _refusal(kind, tmp_path, root):
    """(scenario, extra arguments, words of the error) of a refusal found while the run is
    checked (after the scenario file has been read)."""
    if kind == "unknown --set":
        return "case_i", ["--set", "plant.MM=3"], ["'MM'"]
    if kind == "bad SSD":
        ssd = tmp_path / "bad.ssd"
        ssd.write_text("<ssd:SystemStructureDescription")
        toml = tmp_path / "bad.toml"
        toml.write_text(f'system = "{ssd}"\n')
        return toml, [], ["not well-formed XML"]
    if kind == "missing system file":
        toml = tmp_path / "missing.toml"
        toml.write_text(f'system = "{tmp_path / "nothere.ssd"}"\n')
        return toml, [], ["nothere.ssd not found"]
    if kind == "unknown [record] variable":
        return scenario_file(tmp_path, root, '\n[record]\nvariables = ["plant.thrus"]\n'), [], \
            ["'thrus'"]
    if kind == "unknown [record] key":
        return scenario_file(tmp_path, root, '\n[record]\nvariabels = ["plant.thrust"]\n'), [], \
            ["'variabels'", "did you mean 'variables'"]
    if kind == "unknown [components] key":
        return scenario_file(tmp_path, root, '\n[components.plant]\nmetod = "Radau"\n'), [], \
            ["'metod'", "did you mean 'method'"]
    if kind == "--call-timeout -1":
        return "case_i", ["--isolate", "--call-timeout", "-1"], ["call_timeout", "-1"]
    if kind == "--no-feedthrough matching nothing":
        return "case_i", ["--no-feedthrough", "nothing.*"], ["'nothing.*' matches no output"]
    if kind == "--step 0":
        return "case_i", ["--step", "0"], ["step must be > 0"]
    raise AssertionError(kind)


REFUSALS = ["unknown --set", "bad SSD", "missing system file", "unknown [record] variable",
            "unknown [record] key", "unknown [components] key", "--call-timeout -1",
            "--no-feedthrough matching nothing", "--step 0"]


@pytest.mark.parametrize("kind", REFUSALS)
def test_a_late_refusal_leaves_no_folder_and_no_leftovers(fmus, root, tmp_path, capsys, kind):
    """Each refusal left summary.json "running", error.txt "did not finish ... (killed?)"
    and a folder that refused the corrected rerun without --force.  Now: no folder at all;
    with --force over an earlier run's folder, that folder byte for byte as it was."""
    scenario, extra, words = _refusal(kind, tmp_path, root)
    out = tmp_path / "o"
    rc, err = run(capsys, "run", scenario, "--out", out, *SHORT, *extra)
    assert rc == 2
    one_line_error(err, *words)
    assert not out.exists()
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "results.csv").write_text("time,plant.o_world[1]\n0.0,1.0\n")
    (earlier / "summary.json").write_text('{"status": "completed"}\n')
    (earlier / "notes.txt").write_text("mine")
    before = snapshot(earlier)
    rc, err = run(capsys, "run", scenario, "--out", earlier, "--force", *SHORT, *extra)
    assert rc == 2 and snapshot(earlier) == before, err


def test_the_corrected_rerun_is_not_refused(fmus, tmp_path, capsys):
    """After a refusal, the same folder takes the corrected run without --force."""
    out = tmp_path / "o"
    assert run(capsys, "run", "case_i", "--out", out, "--set", "plant.MM=3", *SHORT)[0] == 2
    rc, err = run(capsys, "run", "case_i", "--out", out, "--set", "plant.M=3", *SHORT)
    assert rc == 0, err
    assert set(snapshot(out)) == RUN_FILES


@pytest.mark.parametrize("command, extra, words", [
    ("convergence", ["--steps", "0"], ["--steps: 0.0 is not a communication step > 0 s"]),
    ("verify", ["--stop-time", "-1"], ["stop time -1.0 must be after start time"]),
    ("verify", ["--isolate", "--call-timeout", "-1"], ["call_timeout", "-1"]),
], ids=["convergence-steps-0", "verify-stop", "verify-call-timeout"])
def test_a_refused_study_leaves_its_folder_as_it_was(fmus, tmp_path, capsys, command, extra,
                                                     words):
    """verify and convergence with --force removed the earlier study's outputs (and wrote
    error.txt) before a bad option was found; --steps 0 was a ZeroDivisionError."""
    out = tmp_path / "o"
    out.mkdir()
    (out / f"{command}.json").write_text("{}\n")
    before = snapshot(out)
    rc, err = run(capsys, command, "case_i", "--out", out, "--force", *extra)
    assert rc == 2
    one_line_error(err, *words)
    assert snapshot(out) == before
    rc, err = run(capsys, command, "case_i", "--out", tmp_path / "new", *extra)
    assert rc == 2 and not (tmp_path / "new").exists()


def test_outputs_set_aside_by_a_killed_run_are_settled(tmp_path):
    """A run killed outright (SIGKILL) while it replaced earlier outputs leaves them in
    .fltrack-replaced/: the next run puts them back if the killed one wrote no row, and
    drops them if it did (its rows replaced them)."""
    from fltrack.studies.output import REPLACED, set_aside
    names = ("results.csv", "summary.json", "error.txt")
    for stepped, kept in ((False, b"earlier"), (True, b"time\n0.0\n")):
        out = tmp_path / str(stepped)
        (out / REPLACED).mkdir(parents=True)
        (out / REPLACED / "results.csv").write_bytes(b"earlier")
        (out / "results.csv").write_bytes(b"time\n0.0\n" if stepped else b"time\n")
        (out / "error.txt").write_bytes(b"killed?")
        notes = []
        assert set_aside(out, names, notes.append) == ["results.csv"] + ["error.txt"] * stepped
        assert (out / REPLACED / "results.csv").read_bytes() == kept
        assert ("dropped" if stepped else "put back") in notes[0]


# --- 5: tracebacks become one line ----------------------------------------------------------

def test_a_binary_file_or_an_ssp_as_the_scenario(tmp_path, capsys, monkeypatch):
    """``fltrack run case_iii.ssp`` (a zip) or a binary file raised UnicodeDecodeError."""
    monkeypatch.chdir(tmp_path)
    with zipfile.ZipFile(tmp_path / "case_x.ssp", "w") as zf:
        zf.writestr("SystemStructure.ssd", "<x/>")
    (tmp_path / "blob.toml").write_bytes(bytes(range(256)))
    rc, err = run(capsys, "run", "case_x.ssp", "--out", tmp_path / "o")
    assert rc == 2
    one_line_error(err, "case_x.ssp", "not a text file", "a system, not a scenario")
    rc, err = run(capsys, "run", tmp_path / "blob.toml", "--out", tmp_path / "o")
    assert rc == 2
    one_line_error(err, "blob.toml", "not a text file", "byte 128")
    assert not (tmp_path / "o").exists()


def _fmu_with(src, tmp_path, name, edit):
    """A copy of the FMU src whose modelDescription.xml is edit(text)."""
    out = tmp_path / name
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item.filename, data)
    return out


def test_validate_reports_every_fmu_of_a_folder_and_carries_on(fmus, tmp_path, capsys):
    """validate raised BadZipFile on a non-zip, random bytes or a fake .ssp, and in a
    folder stopped at the first bad FMU: the good ones after it were never checked."""
    d = tmp_path / "mixed"
    d.mkdir()
    shutil.copy(fmus["exosystem"], d / "a_good.fmu")
    (d / "b_text.fmu").write_text("this is not a zip archive")
    (d / "c_random.fmu").write_bytes(os.urandom(512))
    with zipfile.ZipFile(d / "d_fake_ssp.fmu", "w") as zf:
        zf.writestr("SystemStructure.ssd", "<ssd/>")
    shutil.copy(fmus["exosystem"], d / "e_good.fmu")
    rc = cli.main(["validate", str(d)])
    out = capsys.readouterr()
    assert rc == 1 and "Traceback" not in out.err
    lines = out.out.splitlines()
    assert f"{d / 'a_good.fmu'}: ok" in lines and f"{d / 'e_good.fmu'}: ok" in lines
    for name in ("b_text", "c_random"):
        i = lines.index(f"{d / (name + '.fmu')}: 1 problem(s)")
        assert "not a zip archive" in lines[i + 1]
    i = lines.index(f"{d / 'd_fake_ssp.fmu'}: 1 problem(s)")
    assert "no modelDescription.xml" in lines[i + 1]


def test_check_reports_every_fmu_of_a_folder_and_carries_on(fmus, tmp_path, capsys):
    d = tmp_path / "mixed"
    d.mkdir()
    (d / "a_bad.fmu").write_bytes(os.urandom(512))
    shutil.copy(fmus["exosystem"], d / "b_good.fmu")
    rc = cli.main(["check", str(d)])
    out = capsys.readouterr().out
    assert rc == 1 and f"{d / 'b_good.fmu'}: 0 errors" in out
    assert "2 FMUs, 1 with errors" in out


def test_the_c_host_command_line_says_what_is_wrong(fmus, root, tmp_path, capsys):
    """``python -m fltrack.toolchains.c_host`` with an unknown scenario, a missing FMU (as
    without the compiled FMUs) or a bad number: one line, exit 2, nothing compiled."""
    assert c_host.main(["nosuch", str(tmp_path / "a")]) == 2
    one_line_error(capsys.readouterr().err, "scenario 'nosuch' not found")
    ssd = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    (tmp_path / "sys").mkdir()
    (tmp_path / "sys" / "SystemStructure.ssd").write_text(
        ssd.replace("../../fmus/", "fmus/"))     # no fmus/ beside it
    toml = tmp_path / "nofmus.toml"
    toml.write_text('system = "sys/SystemStructure.ssd"\n')
    assert c_host.main([str(toml), str(tmp_path / "b")]) == 2
    one_line_error(capsys.readouterr().err, "plant.fmu not found")
    assert c_host.main(["case_i", str(tmp_path / "c"), "x"]) == 2
    assert "STEP and STOP are numbers" in capsys.readouterr().err
    assert not any((tmp_path / d / "fmi2_host").exists() for d in "abc")


def test_out_naming_a_file_or_nothing(tmp_path, capsys, monkeypatch):
    """--out naming an existing file was an OSError; --out "" ran into the default folder."""
    f = tmp_path / "afile"
    f.write_text("mine")
    for command in (["run", "case_i"], ["verify", "case_i"], ["convergence", "case_i"]):
        rc, err = run(capsys, *command, "--out", f)
        assert rc == 2
        one_line_error(err, str(f), "is a file, not a folder")
        rc, err = run(capsys, *command, "--out", "")
        assert rc == 2
        one_line_error(err, "--out ''", "an empty name")
    sweep = tmp_path / "tiny.toml"   # one short run, should the check be missing
    sweep.write_text('scenario = "case_i"\n[[axis]]\nname = "experiment.stop"\n'
                     "values = [0.05]\n[metrics]\nwindow = 0.05\n")
    monkeypatch.chdir(tmp_path)      # where --out "" would write
    for out in (f, ""):
        rc, err = run(capsys, "sweep", sweep, "--out", out)
        assert rc == 2
        one_line_error(err, "--out", "not a folder" if out else "an empty name")
    for command in (["pack", "case_i"], ["container", "case_i"], ["build"]):
        rc, err = run(capsys, *command, "--out", "")
        assert rc == 2
        one_line_error(err, "--out ''", "an empty name")
    assert f.read_text() == "mine"


# --- 7: messages that named the wrong thing ------------------------------------------------

@pytest.mark.parametrize("kind", ["folder", "fifo"])
def test_a_folder_or_a_fifo_as_an_fmu_is_called_what_it_is(fmus, root, tmp_path, capsys, kind):
    """A folder or a FIFO where an FMU belongs was "not found" (validate/check: "no .fmu
    files in"; a FIFO read would block)."""
    fake = tmp_path / "plant.fmu"
    fake.mkdir() if kind == "folder" else os.mkfifo(fake)
    what = "a folder" if kind == "folder" else "a FIFO (named pipe)"
    with pytest.raises(MasterError, match=re.escape(f"plant.fmu is {what}, not a file")):
        model_info_from_fmu(fake)
    ssd = (root / "scenarios" / "quadrotor" / "SystemStructure.ssd").read_text()
    (tmp_path / "SystemStructure.ssd").write_text(
        ssd.replace("../../fmus/plant.fmu", "plant.fmu").replace("../../fmus/", f"{root}/fmus/"))
    with pytest.raises(MasterError, match="component 'plant'.*" + re.escape(
            f"plant.fmu is {what}, not a file")):
        CoSimulation(tmp_path / "SystemStructure.ssd")
    if kind == "fifo":
        for command in ("validate", "check"):
            assert cli.main([command, str(fake)]) == 1
            assert f"{fake} is a FIFO (named pipe), not an FMU file" in capsys.readouterr().err


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace('fmiVersion="2.0"', 'fmiVersion="1.0"', 1), ["FMI 1.0: fltrack's masters run FMI 2.0 and 3.0 FMUs only"]),
    (lambda t: t.replace('fmiVersion="2.0"', "", 1), ["declares no fmiVersion"]),
    (lambda t: t.replace("<ScalarVariable", "<Float64").replace("</ScalarVariable", "</Float64"),
     ['declares fmiVersion="2.0" but its variables are FMI 3.0 elements']),
], ids=["1.0", "none", "3.0-content"])
def test_a_wrong_fmi_version_is_named(fmus, tmp_path, capsys, edit, words):
    """fmiVersion 1.0 gave "int() argument ... NoneType", no fmiVersion "'NoneType' ...
    startswith", FMI 3.0 elements under fmiVersion 2.0 "'ScalarVariable'"."""
    fmu = _fmu_with(fmus["plant"], tmp_path, "plant.fmu", edit)
    with pytest.raises(MasterError) as e:
        model_info_from_fmu(fmu)
    for w in words:
        assert w in str(e.value)
    assert "NoneType" not in str(e.value) and "startswith" not in str(e.value)
    for command in ("validate", "check"):
        assert cli.main([command, str(fmu)]) == 1
        out = capsys.readouterr().out
        assert all(w in out for w in words) and "NoneType" not in out, (command, out)


def test_a_garbage_lock_is_called_what_it_is(tmp_path, capsys):
    """A lock file that is no fltrack lock was "in use by pid None on host None"."""
    (tmp_path / LOCK).write_text("garbage{")
    rc, err = run(capsys, "run", "case_i", "--out", tmp_path, *SHORT)
    assert rc == 2
    line = one_line_error(err, f"{tmp_path / LOCK}", "names no run", "remove that file")
    assert "None" not in line
    assert (tmp_path / LOCK).read_text() == "garbage{"


def test_a_typo_in_a_component_table_is_no_me_only_option(fmus, root, tmp_path, capsys):
    """[components.plant] metod = "Radau" on a Co-Simulation FMU was "option(s) ['metod']
    apply to Model Exchange components only"."""
    toml = scenario_file(tmp_path, root, '\n[components.plant]\nmetod = "Radau"\n')
    rc, err = run(capsys, "run", toml, "--out", tmp_path / "o", *SHORT)
    assert rc == 2
    line = one_line_error(err, "component 'plant'", "unknown option(s) ['metod']",
                          "did you mean 'method'")
    assert "Model Exchange components only" not in line
