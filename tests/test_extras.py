"""A command that needs an optional extra names it (issue 35). The wheel's own smoke
(tests/wheel/smoke.py) runs these in a virtualenv without the extras; here the extras are
hidden from a full install, so the messages are checked on every `make test` too."""

from __future__ import annotations

import sys

import pytest

from cartpend import extras, policies
from cartpend.cli import main as cli_main

ZIP = policies.pretrained_paths("balance")[0]


@pytest.fixture
def without(monkeypatch):
    """Hides the named top-level modules: importing them raises ImportError, `find_spec` finds none."""

    def hide(*names: str) -> None:
        real = extras.importlib.util.find_spec
        for n in names:
            for m in [m for m in sys.modules if m == n or m.startswith(n + ".")]:
                monkeypatch.delitem(sys.modules, m)
            monkeypatch.setitem(sys.modules, n, None)
        monkeypatch.setattr(extras.importlib.util, "find_spec",
                            lambda name, *a: None if name.split(".")[0] in names else real(name, *a))

    return hide


def test_train_without_sb3_names_the_extra(without, capsys):
    without("stable_baselines3", "sb3_contrib", "torch")
    assert cli_main(["train", "--steps", "10"]) == 2
    assert 'cartpend train needs torch and stable-baselines3: pip install "cartpend[sb3]"' in capsys.readouterr().err


def test_a_model_zip_without_sb3_names_the_extra_and_its_exported_file_runs(without, capsys):
    without("stable_baselines3", "sb3_contrib", "torch")
    assert cli_main(["eval", str(ZIP), "--starts", "1", "--seconds", "0.5"]) == 2
    err = capsys.readouterr().err
    assert 'pip install "cartpend[sb3]"' in err and f"{ZIP.stem}.policy.json" in err
    assert cli_main(["eval", str(policies.default_out_path(ZIP)), "--starts", "1", "--seconds", "0.5", "--no-lqr"]) == 0
    assert f"ppo:{ZIP.stem}" in capsys.readouterr().out
    assert cli_main(["export", str(ZIP), "--out", "never.json"]) == 2
    assert 'pip install "cartpend[sb3]"' in capsys.readouterr().err


def test_bench_figures_without_matplotlib_and_ray_backend_without_ray_name_their_extras(without, capsys, tmp_path):
    without("matplotlib", "ray")
    assert cli_main(["bench", "--variants", "full", "--seeds", "1", "--out", str(tmp_path)]) == 2
    assert "the benchmark's figures (or --no-plots) needs matplotlib: pip install \"cartpend[bench]\"" in capsys.readouterr().err
    assert not (tmp_path / "runs.csv").exists()  # refused before any run
    assert cli_main(["bench", "--no-plots", "--backend", "ray", "--out", str(tmp_path)]) == 2
    assert 'pip install "cartpend[ray]"' in capsys.readouterr().err


def test_every_command_line_builds_on_the_core_install_alone():
    """A fresh interpreter with every extra hidden (the wheel's core install): `cartpend --help`
    and each subcommand's --help build (a module-level import of an extra's package, such as the
    sweep's rliable, ended every command there)."""
    import subprocess

    hidden = ("torch", "stable_baselines3", "sb3_contrib", "rliable", "ray", "matplotlib", "pandas", "mcap", "rl_zoo3")
    code = (f"import sys\nfor m in {hidden!r}: sys.modules[m] = None\n"
            "from cartpend.cli import main\n"
            "for argv in (['--help'], ['sweep', '--help'], ['train', '--help'], ['eval', '--help']):\n"
            "    try:\n        main(argv)\n    except SystemExit as e:\n        assert e.code == 0, (argv, e.code)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "sweep" in done.stdout
