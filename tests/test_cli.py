"""The `cartpend` console script."""

import subprocess
import sys
from pathlib import Path

import pytest

import cartpend
from cartpend.cli import SUBCOMMANDS, main

SCRIPT = Path(sys.executable).with_name("cartpend")


def test_console_script_installed():
    out = subprocess.run([str(SCRIPT), "--help"], capture_output=True, text=True, check=True).stdout
    for name in SUBCOMMANDS:
        assert name in out


@pytest.mark.parametrize("argv", [["effects", "--help"], ["profile", "--help"], ["profile", "show", "--help"],
                                  ["profile", "list", "--help"], ["profile", "check", "--help"]])
def test_help_on_every_subcommand(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    assert "usage: cartpend" in capsys.readouterr().out


def test_effects_lists_catalog_with_units_and_ranges(capsys):
    assert main(["effects"]) == 0
    out = capsys.readouterr().out
    for e in cartpend.effect_names():
        assert e in out
    assert "coulomb_n" in out and "in [0, 1000]" in out and " N " in out


def test_effects_json_and_profile_column(capsys):
    import json

    assert main(["effects", "--json", "--profile", "report-rig", "stribeck", "coulomb"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [e["name"] for e in data] == ["coulomb", "stribeck"]
    assert data[0]["on"] is True and data[1]["on"] is False
    assert main(["effects", "nope"]) == 2
    assert "unknown effect 'nope'" in capsys.readouterr().err


def test_profile_show_round_trips(capsys, tmp_path):
    assert main(["profile", "show", "report-rig"]) == 0
    text = capsys.readouterr().out
    assert cartpend.Profile.from_toml(text) == cartpend.Profile.builtin("report-rig")
    path = tmp_path / "p.toml"
    path.write_text(text)
    assert main(["profile", "check", str(path)]) == 0
    assert main(["profile", "show", "--effects-on", "report-rig"]) == 0
    assert "coulomb" in capsys.readouterr().out.split()
    assert main(["profile", "list"]) == 0
    assert "report-identified" in capsys.readouterr().out
    assert main(["profile", "show", "nope"]) == 2
    assert "is not a built-in profile" in capsys.readouterr().err
