"""Issue 10: the policies shipped with the package still meet the rows they were published with.

Each shipped bundle records the protocol figures of its training run in
MODEL.json. A shorter evaluation (the first starts of the same protocol:
the same start states, kicks and noise seeds) must reproduce them: every run
balances where the record says the policy balanced them all, and rms theta
stays close to the recorded figure.
"""

from __future__ import annotations

import json

import pytest

from cartpend import evaluate as ev
from cartpend import policies as policy_mod

SHIPPED = policy_mod.pretrained_paths()
#: starts of the short check (plus the report's start): the first of the published protocol's
SHORT_STARTS = 5


def test_policies_are_shipped_for_both_drives_and_every_task():
    metas = [policy_mod.read_meta(p) for p in SHIPPED]
    for task in ("balance", "track", "swingup"):
        assert {m["actuation"] for m in metas if m["task"] == task} == {"current", "voltage"}, [p.name for p in SHIPPED]
    assert {m["task"] for m in metas} == {"balance", "track", "swingup"}, [p.name for p in SHIPPED]


#: Each shipped model, and its exported file (what the rig loop runs, evaluated with no torch).
BOTH = [(p, kind) for p in SHIPPED for kind in ("zip", "exported")]


@pytest.mark.parametrize("path,kind", BOTH, ids=[f"{p.stem}-{k}" for p, k in BOTH])
def test_shipped_policy_meets_its_recorded_row(path, kind):
    meta = json.loads(path.with_suffix(".json").read_text())
    rec = meta["metrics"]["protocol"]
    assert meta["command"] and meta["seed"] is not None and rec["runs"] >= 20  # the protocol's 20 random starts (+ the report's start but for SwingUp)
    assert path.stat().st_size < 400_000  # small enough to ship
    pol = policy_mod.load(path if kind == "zip" else policy_mod.default_out_path(path))
    assert isinstance(pol, policy_mod.Policy if kind == "zip" else policy_mod.ExportedPolicy)
    proto = dict(rec["protocol"])
    proto["starts"] = SHORT_STARTS
    protocol = ev.Protocol.for_task(**{"task": proto.pop("task"), **proto})
    row, _runs = ev.evaluate_actor(policy_mod.PolicyActor(pol), protocol)
    if rec["success_rate"] == 1.0:
        assert row.successes == row.runs, row
    else:
        assert row.success_rate >= rec["success_rate"] - 0.35, row
    assert row.rms_theta_rad == pytest.approx(rec["rms_theta_rad"], rel=0.35)
    if rec["track_rms_m"] is not None:  # Track: the figure its row is about
        assert row.track_rms_m == pytest.approx(rec["track_rms_m"], rel=0.35)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_policy_exported_to_rust_commands_what_it_commands_in_simulation(path, tmp_path):
    """The deploy chain: the Rust MLP, fed only the measured readings (as on the rig), runs its own
    observer and commands what the SB3 model commands on the simulated env's observations."""
    import gymnasium as gym
    import numpy as np

    from cartpend import _core
    from cartpend.policies import export_policy

    from cartpend._config import load_profile

    pol = policy_mod.load(path)
    rig = load_profile("report-rig")
    rig.actuation = pol.actuation  # the rig's amplifier runs in the policy's mode
    (tmp_path / "rig.toml").write_text(rig.to_toml())
    rust = _core.MlpPolicy(str(export_policy(path, tmp_path / "p.json")), str(tmp_path / "rig.toml"))
    env = gym.make(pol.env_id, **pol.env_kwargs(), initial_state="report", kicks=[(0.5, 0.6)]).unwrapped
    obs, _ = env.reset(seed=3)
    rust.reset()
    scale = env.task.spec.action_scale
    worst = 0.0
    for _ in range(400):
        want = float(np.clip(pol.predict(obs)[0], -1, 1)) * scale
        got = rust.act(list(env.reading))
        worst = max(worst, abs(got - want))
        obs, _r, term, trunc, _ = env.step(np.array([want / scale], np.float32))
        assert not (term or trunc)
    assert worst < 1e-3 * scale, worst


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_each_shipped_model_ships_its_exported_file_as_exported_now(path, tmp_path):
    """MODEL.policy.json beside each shipped MODEL.zip is its export, every weight and field (a
    retrained model must be exported again), and as a policy it acts as the model does."""
    import numpy as np

    from cartpend.policies import export_policy

    shipped = json.loads(policy_mod.default_out_path(path).read_text())
    fresh = json.loads(export_policy(path, tmp_path / "p.json").read_text())
    shipped["source"].pop("sb3_version"), fresh["source"].pop("sb3_version")
    assert shipped == fresh
    assert shipped["source"]["model"] == path.name  # no path of the machine that exported it
    exp, pol = policy_mod.load(policy_mod.default_out_path(path)), policy_mod.load(path)
    assert (exp.name, exp.actuation, exp.env_id, exp.env_kwargs()) == (pol.name, pol.actuation, pol.env_id, pol.env_kwargs())
    assert exp.training_profile() == pol.training_profile()
    obs = np.random.default_rng(0).uniform(-1, 1, (64, exp.observation_shape[0])).astype(np.float32)
    assert np.max(np.abs(exp.predict(obs) - pol.predict(obs))) < 1e-5
    assert exp.predict(obs[0]).shape == pol.predict(obs[0]).shape == (1,)


def test_an_exported_file_is_told_from_a_models_metadata(tmp_path):
    meta = SHIPPED[0].with_suffix(".json")
    with pytest.raises(ValueError, match=r"is the metadata of .*\.zip; pass that model or its exported file"):
        policy_mod.load(meta)
    bad = tmp_path / "x.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="format must be 'cartpend-mlp-policy'"):
        policy_mod.load(bad)
    bad.write_text("[1,")
    with pytest.raises(ValueError, match="not valid JSON"):
        policy_mod.load(bad)
    with pytest.raises(ValueError, match="no such file"):
        policy_mod.load(tmp_path / "missing.policy.json")


def test_a_policy_of_the_other_drive_is_refused_by_the_rust_loop_policy(tmp_path):
    from cartpend import _core
    from cartpend.policies import export_policy

    volt = next(p for p in SHIPPED if policy_mod.read_meta(p)["actuation"] == "voltage")
    with pytest.raises(ValueError, match="trained for the voltage drive"):
        _core.MlpPolicy(str(export_policy(volt, tmp_path / "v.json")), "report-rig")


def test_on_another_rig_a_policy_is_evaluated_with_its_deployed_observer(monkeypatch):
    """`evaluate(..., profile=RIG)` simulates RIG, but the policy's observer is built on its training
    profile, as `cartpend deploy` builds it (tests/test_rig_observations.py shows the two agree)."""
    import gymnasium

    seen, real = [], gymnasium.make

    def spy(*args, **kwargs):
        seen.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(gymnasium, "make", spy)
    path = next(p for p in SHIPPED if policy_mod.read_meta(p)["task"] == "balance")
    pol = policy_mod.load(path)
    rig = {"base": "report-rig", "effects": {"coulomb": {"coulomb_n": 4.0}}}
    ev.evaluate(pol, ev.Protocol.for_task("balance", starts=1, seconds=0.5), profile=rig, lqr=False)
    assert seen and all(kw["observer_profile"] == pol.training_profile() for kw in seen)
    from cartpend._config import load_profile

    assert all(load_profile(kw["profile"]) == load_profile(rig) for kw in seen)


RANDOMIZED = [p for p in SHIPPED if policy_mod.read_meta(p)["hyperparams"].get("randomize")]


def test_a_randomized_balance_policy_is_shipped():
    assert [policy_mod.read_meta(p)["task"] for p in RANDOMIZED] == ["balance"], [p.name for p in SHIPPED]


@pytest.mark.parametrize("path", RANDOMIZED, ids=[p.stem for p in RANDOMIZED])
def test_the_randomized_policy_holds_the_rig_with_half_again_the_rail_friction(path):
    """docs/baselines.md, the transfer check: on a rig with +70 % rail friction (inside the training
    draws, never the rig itself) the randomized policy balances the protocol's first starts, kicks
    included, but at most one, where the shipped nominal policy loses all but at most one. (The
    nominal policy of the fast recipe holds +50 %, 20/21, where the classic one fell 0/21.)"""
    from cartpend._config import load_profile

    rig = load_profile("report-rig")
    for p in ("effects.stiction.breakaway_n", "effects.coulomb.coulomb_n", "effects.viscous.rail_viscous_n_s_per_m"):
        rig.set(p, 1.7 * rig.get(p))
    protocol = ev.Protocol(starts=SHORT_STARTS)
    rand = ev.evaluate(path, protocol, profile=rig, lqr=False)[0]
    assert rand.successes >= rand.runs - 1, rand
    nominal = next(p for p in SHIPPED if p.stem == "ppo-balance-current")
    fell = ev.evaluate(nominal, protocol, profile=rig, lqr=False)[0]
    assert fell.successes <= 1, fell
