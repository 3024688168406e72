"""`cartpend sysid` end to end: hide an effect in synthetic data, find it again."""

from __future__ import annotations

import json

import cartpend
from cartpend.cli import main as cli_main


def test_cartpend_sysid_names_a_hidden_coulomb_friction(tmp_path):
    nominal = cartpend.Profile.builtin("report-rig")
    nominal.set_on("coulomb", False)
    model = tmp_path / "nominal.toml"
    model.write_text(nominal.to_toml())
    log = tmp_path / "log.csv"
    assert cli_main(["sysid", "synth", "--model", str(model), "--hide", "coulomb=coulomb_n=4.0", "--seconds", "20", "--out", str(log)]) == 0
    header = log.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "u", "x", "theta"]
    out = tmp_path / "diag"
    # Without a subcommand, `cartpend sysid` is `fit`, as the issue writes it.
    assert cli_main(["sysid", "--data", str(log), "--model", str(model), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    names = [e["name"] for e in summary["named_effects"]]
    assert names == ["coulomb"], names
    got = summary["named_effects"][0]["params"]["coulomb_n"]
    assert abs(got - 4.0) / 4.0 < 0.15, got
    for ch, before in summary["gap_before"].items():
        if isinstance(before, (int, float)) and before > 0.05:
            assert summary["gap_after"][ch] <= 0.5 * before, (ch, before, summary["gap_after"][ch])
    updated = cartpend.Profile.from_path(out / "profile.toml")
    assert updated.is_on("coulomb")
    for f in ("report.md", "replay.svg", "residual_by_region.svg"):
        assert (out / f).stat().st_size > 0


def test_cartpend_sysid_help_is_the_tools_help(capfd):
    assert cli_main(["sysid", "--help"]) == 0
    assert "synth" in capfd.readouterr().out
