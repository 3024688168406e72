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


def test_a_lossy_rig_runs_csv_goes_into_sysid_with_fill_gaps(tmp_path, capfd):
    """Issue 13: a lossy run's exported CSV had gaps that sysid refused
    ("rows must be at a fixed rate"), and no repair existed."""
    import csv as _csv

    log, out_csv = tmp_path / "run.log", tmp_path / "run.csv"
    rig = "sim://?initial=0,0,0.05,0&loss=0.03&seed=5"
    assert cli_main(["deploy", "--rig", rig, "--seconds", "4", "--log", str(log), "--status-every", "0",
                     "--sensor-timeout-periods", "100", "--max-misses", "100000"]) == 0
    assert cli_main(["log", "export", str(log), "--csv", str(out_csv)]) == 0
    rows = list(_csv.DictReader(open(out_csv)))
    assert rows[-1]["stop"] == "1" and float(rows[-1]["u"]) == 0.0
    assert any(r["u_known"] == "0" for r in rows[:-1]), "a lost sample leaves the command before it unknown"
    capfd.readouterr()
    assert cli_main(["sysid", "fit", "--data", str(out_csv), "--out", str(tmp_path / "a")]) != 0
    assert "--repair fill-gaps" in capfd.readouterr().err
    assert cli_main(["sysid", "fit", "--data", str(out_csv), "--repair", "fill-gaps", "--out", str(tmp_path / "b")]) == 0
    summary = json.load(open(tmp_path / "b" / "summary.json"))
    assert any("lost sample" in r for r in summary["repairs"]), summary["repairs"]


def test_cartpend_sysid_design_names_the_coast_down_and_writes_its_log(tmp_path, capfd):
    """`cartpend sysid design` is forwarded as a subcommand (not taken for `fit`'s options)."""
    assert cli_main(["sysid", "design", "--for", "coulomb,dead_zone", "--seconds", "5", "--out", str(tmp_path)]) == 0
    assert "coast-down" in capfd.readouterr().out
    assert (tmp_path / "design-1-coulomb+dead_zone.csv").read_text().startswith("t,u,x,theta")
