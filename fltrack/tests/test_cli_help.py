"""The command line's help and its refusal to overwrite: no FMU needed."""
import argparse

import pytest

from fltrack import cli


def _parsers():
    """(name, parser) of fltrack and every subcommand, from the parser main() builds."""
    captured = {}
    real = argparse.ArgumentParser.parse_args

    def grab(self, *a, **k):
        captured["p"] = self
        raise SystemExit(0)

    argparse.ArgumentParser.parse_args = grab
    try:
        with pytest.raises(SystemExit):
            cli.main(["--help"])
    finally:
        argparse.ArgumentParser.parse_args = real
    top = captured["p"]
    sub = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    return [("fltrack", top)] + sorted(sub.choices.items())


def test_every_option_has_help_and_no_rst_markup():
    for name, parser in _parsers():
        text = parser.format_help()
        assert "``" not in text, name
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help, f"fltrack {name}: {action.option_strings or action.dest} has no help"


def test_defaults_are_shown():
    helps = {name: p.format_help() for name, p in _parsers()}
    assert "(default: wheel)" in helps["formation"]
    assert "(default: 0.0)" in helps["formation"]            # a zero default is still shown
    assert "(default: None)" not in "".join(helps.values())
    assert "(default: False)" not in "".join(helps.values())
    assert "fmus" in helps["build"].split("--out")[1]


def test_formation_never_rewrites_committed_scenarios_without_force(tmp_path, capsys):
    """--n 4 --graph line into scenarios/ would change tracked files: refused, nothing
    written; into a new folder it writes, and the same command again is a no-op."""
    from fltrack.blocks import SCENARIO_DIR
    before = {p: p.read_bytes() for p in SCENARIO_DIR.rglob("*") if p.is_file()}
    assert cli.main(["formation", "--n", "4", "--graph", "line"]) == 2
    err = capsys.readouterr().err
    assert "would overwrite" in err and "--force" in err and "SystemStructure.ssd" in err
    assert {p: p.read_bytes() for p in SCENARIO_DIR.rglob("*") if p.is_file()} == before
    args = ["formation", "--n", "4", "--graph", "line", "--out", str(tmp_path / "sys"),
            "--scenarios", str(tmp_path), "--prefix", "line"]
    assert cli.main(args) == 0 and cli.main(args) == 0
    assert cli.main(args[:4] + ["ring"] + args[5:]) == 2     # other content: refused ...
    assert cli.main(args[:4] + ["ring"] + args[5:] + ["--force"]) == 0   # ... unless forced
    assert "ring graph" in (tmp_path / "line_nominal.toml").read_text()


def test_run_refuses_an_earlier_runs_folder_without_force(tmp_path, capsys):
    (tmp_path / "results.csv").write_text("time\n")
    (tmp_path / "inputs.png").write_text("old")
    (tmp_path / "notes.txt").write_text("mine")
    assert cli.main(["run", "case_iii", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds the results of an earlier run (results.csv, inputs.png)" in err
    assert (tmp_path / "results.csv").exists()
    # with --force the earlier outputs are replaced only by a run that starts: one refused
    # for a bad scenario setting leaves them (and everything else) as they were (issue 23)
    assert cli.main(["run", "case_iii", "--out", str(tmp_path), "--force", "--step", "0",
                     "--quiet"]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inputs.png", "notes.txt",
                                                          "results.csv"]
    assert (tmp_path / "results.csv").read_text() == "time\n"
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("command", ["pack", "container"])
def test_pack_and_container_refuse_an_existing_file(tmp_path, capsys, command):
    out = tmp_path / "x"
    out.write_text("earlier")
    assert cli.main([command, "case_iii", "--out", str(out)]) == 2
    assert "exists: pass --force" in capsys.readouterr().err
    assert out.read_text() == "earlier"
