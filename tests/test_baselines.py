"""Issue 4: the report's LQR, the benchmark, training (Python face of `baselines`)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cartpend
from cartpend import _core, benchmark
from cartpend.policies import RustPolicy, lqr_design
from cartpend.cli import main as cli_main

TABLE7 = {
    ("current", (1000, 1, 1000, 1)): [-30.5919, -31.5916, -123.7538, -28.6351],
    ("current", (400, 1, 700, 1)): [-19.4070, -24.2971, -101.9407, -23.4733],
    ("current", (55, 1, 580, 1)): [-7.2231, -15.9656, -77.7324, -17.5079],
    ("voltage", (400, 1, 700, 1)): [-19.3516, -22.2838, -79.3598, -18.0547],
}


@pytest.mark.parametrize("case", list(TABLE7))
def test_cli_lqr_reproduces_table7(case, capsys):
    act, q = case
    assert cli_main(["lqr", "--actuation", act, "--q", ",".join(map(str, q)), "--r", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # Table 7 prints -19.4070 where the design gives -19.40726 (see baselines/tests/table7.rs).
    tol = [3e-4, 5e-5, 5e-5, 5e-5] if q == (400, 1, 700, 1) and act == "current" else [5e-5] * 4
    assert np.all(np.abs(np.array(d["k"]) - TABLE7[case]) < tol), d["k"]
    assert all(abs(complex(e["re"], e["im"])) < 1 for e in d["closed_loop_discrete"])
    assert max(e["re"] for e in d["open_loop_continuous"]) > 4.0  # the unstable upright pole


def test_lqr_design_agrees_with_python_control_dlqr():
    import control
    d = lqr_design("current", (55, 1, 580, 1), 1.0)
    # Rebuild the report's eq. 26 and discretize independently (python-control + scipy).
    M, m, l, g, b = 1.3032, 0.277, 0.434, 9.80655, 5.13
    Ip = m * l * l / 3
    p = 1 - (m * l) ** 2 / ((M + m) * (Ip + m * l * l))
    A = np.array([[0, 1, 0, 0], [0, -b / ((M + m) * p), -(m * l) ** 2 * g / ((M + m) * (Ip + m * l * l) * p), 0],
                  [0, 0, 0, 1], [0, b * m * l / ((M + m) * (Ip + m * l * l) * p), m * l * g / ((Ip + m * l * l) * p), 0]])
    B = np.array([[0], [1 / ((M + m) * p)], [0], [-m * l / ((M + m) * (Ip + m * l * l) * p)]])
    sysd = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 1))), 0.005, method="zoh")
    K, _, _ = control.dlqr(sysd.A, sysd.B, np.diag([55, 1, 580, 1]), 1)
    np.testing.assert_allclose(d["k"], np.asarray(K).ravel(), rtol=1e-8)


def test_cli_lqr_bad_q_is_a_clear_error(capsys):
    assert cli_main(["lqr", "--q", "1,2,3"]) == 2
    assert "--q" in capsys.readouterr().err


def test_rust_policy_balances_on_the_python_env():
    import gymnasium as gym

    env = gym.make("cartpend/Balance-v0", episode_length_s=20.0)
    pol = RustPolicy("lqr-current-deadzone")
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        action, _ = pol.predict(obs)
        obs, _, term, trunc, _ = env.step(action)
        steps += 1
        if term or trunc:
            break
    assert not term and steps == 4000


def _tiny_spec(**kw) -> benchmark.Spec:
    return benchmark.Spec(actuations=["current"], controllers=["lqr-current-deadzone", "lqr-current-filtered"],
                          variants=["full", "no-coulomb", "ideal"], seeds=[0, 1], seconds=12.0, **kw)


def test_bench_writes_tables_and_plots_and_figures_match_trajectories(tmp_path):
    results = benchmark.run(_tiny_spec(), progress=False)
    assert len(results) == 2 * 3 * 2
    paths = benchmark.write_tables(results, tmp_path)
    benchmark.plot_responses(results, tmp_path)
    benchmark.plot_ablation(results, tmp_path)
    rows = list(csv.DictReader(open(paths["csv"])))
    js = json.loads(paths["json"].read_text())
    md = paths["md"].read_text()
    assert len(rows) == len(js) == 12
    assert md.count("\n") == 2 + 6 and "lqr-current-deadzone" in md
    for png in ("responses_full.png", "ablation.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    # Recompute some figures directly from the trajectories.
    for r in results:
        th, x, u = r.states[:, 2], r.states[:, 0], r.commands
        assert r.row["rms_theta_rad"] == pytest.approx(np.sqrt(np.mean(th**2)), rel=1e-12)
        assert r.row["max_abs_x_m"] == pytest.approx(np.max(np.abs(x)), rel=1e-12)
        assert r.row["peak_command"] == pytest.approx(np.max(np.abs(u)), rel=1e-12)
        ok = bool(np.all(np.abs(th) < 0.8) and np.all(np.abs(x) < 0.5))
        assert r.row["success"] == ok
    # The ideal model is balanced by both controllers.
    assert all(r.row["success"] for r in results if r.row["variant"] == "ideal")


def test_a_run_that_fell_has_its_figures_up_to_the_fall_and_the_table_says_fell(tmp_path):
    """Issue 35: report-identified's LQR run fell at 0.7 s and went on spinning for the rest of the
    run, so the table showed rms theta 6.8 rad and a 280 A peak on a 12 A amplifier."""
    spec = benchmark.Spec(actuations=["current"], controllers=["lqr-current-deadzone"],
                          variants=["full", "report-identified"], seeds=[0, 1], seconds=5.0)
    results = benchmark.run(spec, progress=False)
    fell = [r for r in results if r.row["variant"] == "report-identified"]
    assert fell and not any(r.row["success"] for r in fell)
    for r in fell:
        # cut at the sample it fell at (|theta| reaches 0.8 rad or the cart the 0.5 m soft limit) and not before
        out = (np.abs(r.states[:, 2]) >= 0.8) | (np.abs(r.states[:, 0]) >= 0.5)
        assert out[-1] and not out[:-1].any()
        assert r.t_s[-1] == pytest.approx(r.row["time_upright_s"]) and r.t_s[-1] < 2.0
        assert r.row["rms_theta_rad"] == pytest.approx(np.sqrt(np.mean(r.states[:, 2] ** 2)), rel=1e-12)
        assert r.row["rms_theta_rad"] < 0.8
        assert r.row["peak_command"] == pytest.approx(np.max(np.abs(r.commands)), rel=1e-12)
    md = benchmark.write_tables(results, tmp_path)["md"].read_text()
    row = next(line for line in md.splitlines() if "report-identified" in line).split("|")[1:-1]
    head = next(line for line in md.splitlines() if "rms theta" in line).split("|")[1:-1]
    cells = dict(zip((h.strip() for h in head), (c.strip() for c in row)))
    assert cells["success"] == "0.00" and float(cells["upright s"]) < 2.0
    for col in ("settle s", "rms theta rad", "max abs x m", "max abs x >10s m", "rms cmd", "peak cmd"):
        assert cells[col] == "fell", (col, cells)
    full = dict(zip((h.strip() for h in head), (c.strip() for c in next(
        line for line in md.splitlines() if "| full |" in line).split("|")[1:-1])))
    assert float(full["rms theta rad"]) < 0.1 and full["max abs x >10s m"] == "n/a"  # 5 s runs


def test_the_ablation_figure_is_one_readable_heatmap(tmp_path):
    """Controllers x variants in one image a screen shows at full size (it was 3278 x 783 px of
    nine bar-chart panels), each cell coloured by the share of seeds balanced."""
    import matplotlib.image as mpimg

    spec = benchmark.Spec(controllers=["lqr-current-deadzone", "lqr-voltage-filtered"], seeds=[0], seconds=2.0)
    results = benchmark.run(spec, progress=False)
    img = mpimg.imread(benchmark.plot_ablation(results, tmp_path))
    height, width = img.shape[:2]
    assert width <= 2000 and height <= 1200, (width, height)
    variants = {r.row["variant"] for r in results}
    assert len(variants) >= 15  # every ablation is a column of the one figure
    # red and green cells both appear: report-identified loses the current-drive LQR, full does not
    rgb = img[..., :3]
    assert np.any((rgb[..., 0] > 0.6) & (rgb[..., 1] < 0.3)) and np.any((rgb[..., 1] > 0.5) & (rgb[..., 0] < 0.3))


def test_bench_on_a_local_ray_instance_gives_the_local_rows():
    import ray  # noqa: F401  (a test dependency: a missing one fails here)
    spec = benchmark.Spec(actuations=["current"], controllers=["lqr-current-deadzone"], variants=["full", "ideal"], seeds=[0], seconds=5.0)
    local = sorted((json.dumps(r.row, sort_keys=True) for r in benchmark.run(spec, progress=False)))
    remote = sorted((json.dumps(r.row, sort_keys=True) for r in benchmark.run(spec, backend="ray", workers=2, progress=False)))
    assert local == remote


def test_cli_bench_rejects_unknown_variant(capsys, tmp_path):
    assert cli_main(["bench", "--variants", "no-gravity", "--out", str(tmp_path), "--quiet"]) == 2
    assert "no-gravity" in capsys.readouterr().err


def test_short_train_produces_a_model_that_bench_evaluates(tmp_path):
    model = tmp_path / "ppo.zip"
    code = cli_main(["train", "--algo", "ppo", "--task", "balance", "--steps", "1024", "--n-envs", "4",
                     "--out", str(model), "--eval-seeds", "1", "--eval-seconds", "3", "--quiet"])
    assert code == 0 and model.exists() and model.with_suffix(".json").exists()
    out = tmp_path / "bench"
    assert cli_main(["bench", "--actuation", "current", "--controllers", "lqr-current-deadzone", "--policy", str(model),
                     "--variants", "full", "--seeds", "1", "--seconds", "3", "--out", str(out), "--quiet", "--no-plots"]) == 0
    rows = json.loads((out / "runs.json").read_text())
    assert {r["controller"] for r in rows} == {"lqr-current-deadzone", "policy:ppo"}


def test_the_default_sweep_leaves_out_ablations_that_change_nothing():
    """Issue 11: report-rig's dead zone is 0 A in current mode, so its
    no-dead_zone row repeated the full one; in voltage mode (0.87 V) it stays."""
    jobs = benchmark.jobs(benchmark.Spec(controllers=["lqr-current-deadzone", "lqr-voltage-filtered"]))
    by_mode = {a: {j.variant for j in jobs if j.actuation == a} for a in ("current", "voltage")}
    assert "no-dead_zone" not in by_mode["current"] and "no-back_emf" not in by_mode["current"]
    assert {"no-dead_zone", "no-back_emf", "no-coulomb"} <= by_mode["voltage"] and "no-coulomb" in by_mode["current"]
    # Asked for by name, it runs.
    named = benchmark.jobs(benchmark.Spec(actuations=["current"], controllers=["lqr-current-deadzone"], variants=["no-dead_zone"]))
    assert [j.variant for j in named] == ["no-dead_zone"]


def test_the_balance_benchmark_refuses_a_policy_of_another_task_and_bench_pretrained_takes_balance_ones(tmp_path):
    """A Track or SwingUp policy run from the benchmark's near-upright starts and scored on balance
    figures would be a row that means nothing: it is refused, with the command that evaluates it."""
    from cartpend.policies import pretrained_paths, read_meta

    bare = tmp_path / "swing.zip"
    bare.write_bytes(b"")
    bare.with_suffix(".json").write_text(json.dumps({"algo": "ppo", "env_id": "cartpend/SwingUp-v0", "task": "swingup",
                                                     "actuation": "current", "env_kwargs": {}, "vecnormalize": None}))
    with pytest.raises(ValueError, match=r"trained for task 'swingup'.*cartpend eval"):
        benchmark.jobs(benchmark.Spec(actuations=["current"], policies=[str(bare)]))
    shipped = pretrained_paths("balance")
    assert shipped and {read_meta(p)["task"] for p in shipped} == {"balance"}
    assert len(shipped) < len(pretrained_paths())


class _StandStill:
    """A policy that commands nothing: it falls, and tracks nothing."""

    name = "zero"

    def env_kwargs(self):
        return {"actuation": "current", "observation": "state"}

    def start(self, n):
        pass

    def predict(self, obs):
        return np.zeros((len(obs), 1), np.float32)


def test_track_is_judged_beside_the_tracking_lqi_in_the_same_runs():
    from cartpend import evaluate as ev

    protocol = ev.Protocol.for_task("track", starts=2, seconds=10.0)
    zero, lqi = ev.evaluate(_StandStill(), protocol)
    assert lqi.controller == "lqi-track-current" and zero.runs == lqi.runs == 3
    assert zero.successes == 0 and zero.track_rms_m is None  # fell: no figure, never 0
    assert lqi.successes == 3 and 0.0 < lqi.track_rms_m < 0.06, lqi
    table = ev.markdown([zero, lqi], protocol)
    assert "rms x - x_ref m" in table and "| fell |" in table


def test_the_tracking_lqi_is_a_controller_for_either_drive_but_not_in_the_balance_sweep():
    assert "lqi-track-voltage" in cartpend.policies.controller_names("voltage", track=True)
    assert "lqi-track-current" not in cartpend.policies.controller_names("current")
    RustPolicy("lqi-track-current")
    with pytest.raises(ValueError, match="not for voltage drive; allowed: .*lqi-track-voltage"):
        RustPolicy("lqi-track-current", actuation="voltage")


def test_the_energy_swingup_swings_up_in_the_protocol_and_is_swingups_peer():
    """SwingUp's designed controller (issue 10's swing-up peer) through the Python protocol: it
    reads SwingUp's [x, x_dot, cos, sin, theta_dot], swings up well inside 10 s and balances; a
    learned SwingUp policy's evaluation puts it in the same runs; so does the voltage drive's."""
    from cartpend import evaluate as ev

    p = ev.Protocol.for_task("swingup", starts=4, seconds=12.0, seed=3)
    for drive in ("current", "voltage"):
        name = f"swingup-energy-{drive}"
        row, runs = ev.evaluate_actor(cartpend.policies.ControllerActor(name, drive, None), p)
        assert row.successes == row.runs == 4, (drive, [(r.figures["time_upright_s"], r.terminated) for r in runs])
        assert all(2.0 < r.figures["time_upright_s"] < 8.0 for r in runs), drive
        assert row.rms_theta_rad < 0.1 and row.max_abs_x_after_10s_m < 0.25, (drive, row)
        assert cartpend.policies.task_of(name) == "swingup" and cartpend.policies.is_controller_name(name)
        assert cartpend.policies.peer_name("swingup", drive) == name
    assert cartpend.policies.peer_name("balance", "voltage") == "lqr-voltage-filtered"
    assert "swingup-energy-current" not in cartpend.policies.controller_names("current", track=True)
    with pytest.raises(ValueError, match="not for voltage drive"):
        RustPolicy("swingup-energy-current", actuation="voltage")
    with pytest.raises(ValueError, match="reads SwingUp's 5 entries, got 4"):
        RustPolicy("swingup-energy-current").predict(np.zeros(4))


def test_a_learned_swingup_policy_is_evaluated_beside_the_energy_swingup():
    from cartpend import evaluate as ev
    from cartpend import policies as policy_mod

    shipped = next(p for p in policy_mod.pretrained_paths() if policy_mod.read_meta(p)["task"] == "swingup")
    rows = ev.evaluate(shipped, ev.Protocol.for_task("swingup", starts=2, seconds=6.0))
    assert [r.controller for r in rows][1:] == ["swingup-energy-current"] and all(r.runs == 2 for r in rows)


def test_a_swingup_run_is_judged_on_the_wrapped_angle_from_the_catch_on():
    """A pendulum swung a full turn and balanced at theta = 2 pi is upright: its rms theta is that
    of the balancing phase (wrapped), not of the unwrapped angle or of the swing."""
    from cartpend import evaluate as ev

    t = np.arange(0, 15.0, 0.005)
    th = np.where(t < 2.0, np.pi + (np.pi - 0.01) * t / 2.0, 2 * np.pi + 0.01 * np.sin(7 * t))
    states = np.stack([np.zeros_like(t), np.zeros_like(t), th, np.zeros_like(t)], axis=1)
    run = ev.Run(np.zeros(4), 0, t, states, np.zeros_like(t), terminated=False)
    ev._judge(run, ev.Protocol.for_task("swingup"), soft_limit_m=0.35)
    assert run.success
    caught = t >= run.figures["time_upright_s"]
    wrapped = np.angle(np.exp(1j * th[caught]))
    assert abs(run.figures["rms_theta_rad"] - np.sqrt(np.mean(wrapped**2))) < 1e-12
    assert run.figures["rms_theta_rad"] < 0.05  # the unwrapped angle's rms would be about 6 rad
    never = ev.Run(np.zeros(4), 0, t, np.stack([np.zeros_like(t)] * 2 + [np.full_like(t, np.pi)] + [np.zeros_like(t)], axis=1),
                   np.zeros_like(t), terminated=False)
    ev._judge(never, ev.Protocol.for_task("swingup"), soft_limit_m=0.35)
    assert not never.success and np.isnan(never.figures["rms_theta_rad"])
