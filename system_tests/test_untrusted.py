"""Untrusted system files: component sources confined to the system file's folder (fltrack's
own fmus/ folder too, for an .ssd; only the archive itself for a packed .ssp) unless the
scenario or --allow-external says otherwise; URL sources refused; limits on the model
description; the .ssp cache keyed by content in a private folder; no unpacked FMU left in
TMPDIR after a run."""
import os
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fltrack.blocks import FMU_DIR
from fltrack.master import CoSimulation, Experiment, MasterError
from fltrack.master.model_info import model_info_from_fmu
from fltrack.ssp import ComponentDef, SspError, SystemDef, read_system, ssd_bytes, write_ssp
from fltrack.testing import build_fixture

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="module")
def gain(tmp_path_factory):
    return build_fixture(FIXTURES / "gain", tmp_path_factory.mktemp("gain"))


def ssd_naming(folder, source, name="g"):
    """folder/SystemStructure.ssd with one component of that source."""
    folder.mkdir(parents=True, exist_ok=True)
    system = SystemDef("untrusted", [ComponentDef(name, source, Path(source))], [])
    path = folder / "SystemStructure.ssd"
    path.write_bytes(ssd_bytes(system))
    return path


@pytest.mark.parametrize("how", ["absolute", "relative", "file-uri"])
def test_a_source_outside_the_system_folder_is_refused(gain, tmp_path, how):
    source = {"absolute": str(gain), "relative": os.path.relpath(gain, tmp_path / "sys"),
              "file-uri": gain.as_uri()}[how]
    ssd = ssd_naming(tmp_path / "sys", source)
    with pytest.raises(SspError, match=r"SystemStructure.ssd:\d+: component 'g' has source "
                                       rf"'{source}', which resolves to {gain}, outside the "
                                       r"system file's folder .*--allow-external"):
        read_system(ssd)
    with pytest.raises(MasterError, match="outside the system file's folder"):
        CoSimulation(ssd)
    # allowed: anywhere, or that folder
    assert read_system(ssd, allow_external=True).components[0].path == gain
    assert read_system(ssd, allow_external=[gain.parent]).components[0].path == gain


@pytest.mark.parametrize("source", ["http://example.org/x.fmu", "https://example.org/x.fmu",
                                    "ftp://example.org/x.fmu", "file://otherhost/x.fmu"])
def test_url_sources_are_refused_even_when_external_sources_are_allowed(tmp_path, source):
    ssd = ssd_naming(tmp_path, source)
    with pytest.raises(SspError, match="component 'g' has source .*(URL|another host)"):
        read_system(ssd, allow_external=True)


def test_a_symlink_out_of_the_folder_is_outside(gain, tmp_path):
    (tmp_path / "sys").mkdir()
    (tmp_path / "sys" / "g.fmu").symlink_to(gain)
    with pytest.raises(SspError, match="outside the system file's folder"):
        read_system(ssd_naming(tmp_path / "sys", "g.fmu"))


def test_sources_inside_the_folder_and_fltracks_fmus_load(gain, tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "gain.fmu").write_bytes(gain.read_bytes())
    assert read_system(ssd_naming(tmp_path, "sub/gain.fmu")).components[0].path.is_file()
    assert read_system(ssd_naming(tmp_path / "x", str(FMU_DIR / "plant.fmu"))).components


def test_a_packed_ssp_reaches_nothing_outside_itself(gain, tmp_path):
    """Not even fltrack's fmus/ folder, nor a parameter file beside it."""
    for n, source in enumerate(["../gain.fmu", str(FMU_DIR / "plant.fmu"), gain.as_uri()]):
        system = SystemDef("packed", [ComponentDef("g", source, Path(source))], [])
        ssp = write_ssp(tmp_path / f"p{n}.ssp", ssd_bytes(system), {})
        with pytest.raises(SspError, match="outside the .ssp archive"):
            read_system(ssp)
    system = SystemDef("packed", [ComponentDef("g", "resources/gain.fmu", Path("x"))], [])
    ssd = ssd_bytes(system, system_bindings=[("../outside.ssv", None)])
    ssp = write_ssp(tmp_path / "ssv.ssp", ssd, {"resources/gain.fmu": gain})
    with pytest.raises(SspError, match="a parameter binding has source '../outside.ssv'.*outside "
                                       "the .ssp archive"):
        read_system(ssp)


def test_the_ssp_cache_is_keyed_by_content_in_a_private_folder(gain, tmp_path):
    system = SystemDef("packed", [ComponentDef("g", "resources/gain.fmu", Path("x"))], [])
    a = write_ssp(tmp_path / "a.ssp", ssd_bytes(system), {"resources/gain.fmu": gain})
    b = tmp_path / "elsewhere" / "b.ssp"
    b.parent.mkdir()
    b.write_bytes(a.read_bytes())
    folder = read_system(a).path.parent
    assert read_system(b).path.parent == folder           # same bytes, same entry
    code = ("import sys; from fltrack.ssp import read_system; "
            "print(read_system(sys.argv[1]).path.parent)")
    out = subprocess.run([sys.executable, "-c", code, str(b)], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert Path(out) == folder                              # and in another process
    root = folder.parent.parent
    assert root.name == f"fltrack-{os.getuid()}"
    assert stat.S_IMODE(root.stat().st_mode) == 0o700


def _fmu_with_variables(path, n, fmi3=False):
    """An FMU (model description only) declaring n Real variables."""
    if fmi3:
        body = "".join(f'<Float64 name="v{i}" valueReference="{i}"/>' for i in range(n))
        md = (f'<?xml version="1.0"?><fmiModelDescription fmiVersion="3.0" modelName="m" '
              f'instantiationToken="x"><CoSimulation modelIdentifier="m"/><ModelVariables>{body}'
              '</ModelVariables><ModelStructure/></fmiModelDescription>')
    else:
        body = "".join(f'<ScalarVariable name="v{i}" valueReference="{i}"><Real/></ScalarVariable>'
                       for i in range(n))
        md = (f'<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" guid="x">'
              f'<CoSimulation modelIdentifier="m"/><ModelVariables>{body}</ModelVariables>'
              '<ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", md)
    return path


@pytest.mark.parametrize("fmi3", [False, True], ids=["fmi2", "fmi3"])
def test_variable_count_limit(tmp_path, monkeypatch, fmi3):
    monkeypatch.setenv("FLTRACK_MAX_VARIABLES", "1000")
    ok = _fmu_with_variables(tmp_path / "ok.fmu", 1000, fmi3)
    assert len(model_info_from_fmu(ok).variables) == 1000
    big = _fmu_with_variables(tmp_path / "big.fmu", 1001, fmi3)
    with pytest.raises(MasterError, match=r"big.fmu: modelDescription.xml declares 1001 "
                                          r"variables, more than the limit of 1000 "
                                          r"\(FLTRACK_MAX_VARIABLES raises it\)"):
        model_info_from_fmu(big)


def test_model_description_size_limit(tmp_path, monkeypatch):
    monkeypatch.setenv("FLTRACK_MAX_MODEL_DESCRIPTION_MB", "1")
    big = _fmu_with_variables(tmp_path / "big.fmu", 20_000)   # about 1.5 MB of XML
    with pytest.raises(MasterError, match=r"big.fmu: modelDescription.xml has 1.\d MB, more than "
                                          r"the limit of 1 MB \(FLTRACK_MAX_MODEL_DESCRIPTION_MB"):
        model_info_from_fmu(big)
    monkeypatch.setenv("FLTRACK_MAX_MODEL_DESCRIPTION_MB", "lots")
    with pytest.raises(MasterError, match="FLTRACK_MAX_MODEL_DESCRIPTION_MB = 'lots' is not a "
                                          "whole number"):
        model_info_from_fmu(big)


def test_no_unpacked_fmu_is_left_after_runs(gain, tmp_path, monkeypatch):
    """In-process, isolated, and a run that fails at loading: TMPDIR holds only the private
    cache folder afterwards."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)   # re-read TMPDIR
    folder = tmp_path / "sys"
    folder.mkdir()
    (folder / "gain.fmu").write_bytes(gain.read_bytes())
    ssd = ssd_naming(folder, "gain.fmu")
    for isolate in (False, True):
        result = CoSimulation(ssd, record=["g.y"], isolate=isolate).run(
            Experiment(0.0, 0.2, 0.1), tmp_path / "r.csv")
        assert result.completed, result.error
        assert left(tmp) == [], left(tmp)
    # a library that cannot be loaded: the error, and nothing left either
    with zipfile.ZipFile(gain) as zf:
        md = zf.read("modelDescription.xml")
    with zipfile.ZipFile(folder / "gain.fmu", "w") as zf:
        zf.writestr("modelDescription.xml", md)
        zf.writestr("binaries/linux64/gain.so", b"not a library")
    cwd = os.getcwd()
    result = CoSimulation(ssd, record=["g.y"]).run(Experiment(0.0, 0.2, 0.1), tmp_path / "r.csv")
    assert not result.completed and "cannot load" in str(result.error)
    # fmpy changes into the FMU's binaries folder and, when loading fails, not back: the
    # master restores the working directory (else it would be a removed folder)
    assert os.getcwd() == cwd
    assert left(tmp) == []


def left(tmp):
    """What is in the folder besides the private cache folder."""
    return sorted(p.name for p in tmp.iterdir() if p.name != f"fltrack-{os.getuid()}")


def test_a_scenario_can_allow_a_folder(gain, tmp_path):
    from fltrack.studies.scenario import load_scenario
    ssd = ssd_naming(tmp_path / "sys", str(gain))
    toml = tmp_path / "s.toml"
    toml.write_text(f'system = "sys/SystemStructure.ssd"\nallow_external = '
                    f'["{os.path.relpath(gain.parent, tmp_path)}"]\n'
                    '[record]\nvariables = ["g.y"]\n')
    sc = load_scenario(toml)
    assert sc.system_def().components[0].path == gain
    sim = CoSimulation(sc.system, sc.parameter_sets(), sc.record, **sc.master_options())
    assert "g" in sim.infos
    toml.write_text('system = "sys/SystemStructure.ssd"\n')
    with pytest.raises(MasterError, match="outside the system file's folder"):
        load_scenario(toml).system_def()
    assert ssd.is_file()
