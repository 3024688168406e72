"""Training as a library call: a recipe in, a saved bundle and its evaluation out.

`cartpend train` is a thin command over `train(TrainSpec(...))`. What it
does, in order:

1. builds the SB3 vector env from the recipe's `env_kwargs` (observation
   option, episode length), the drive and the profile (with `randomize`,
   its `[randomize]` ranges or the package's default ranges);
2. wraps it in `VecNormalize` when the recipe says `normalize: true`;
3. learns, with a progress bar and an evaluation callback that runs the
   evaluation protocol (`cartpend.evaluate`, its own seed) every
   `eval.every_steps` and keeps the best model as MODEL.best.zip;
4. saves the final bundle (MODEL.zip, MODEL.json, MODEL.vecnormalize.pkl):
   the model at the end, or with `eval.final: best` the selection's best;
5. evaluates the final and the best model under the full protocol, beside
   the report's LQR in the same runs, and records the figures in MODEL.json.

MODEL.json also records what made the model (`cartpend.provenance`: the
library versions, the git commit, the thread counts) and where the wall
time went (`metrics.time_s`: the env's steps, the rest of the rollout, the
updates, the selection evaluations). Training is deterministic for a seed
on one machine with the same versions and thread counts.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize
from tqdm import tqdm

from cartpend import _core
from cartpend import evaluate as ev
from cartpend._config import load_profile
from cartpend.sb3 import make_vec_env
from cartpend import policies as policy_mod
from cartpend import provenance
from cartpend.adaptive_rate import AdaptiveRate, AdaptRate
from cartpend.policies import ControllerActor, PolicyActor
from cartpend.recipes import Recipe, randomize_ranges

#: Seed of the protocol the callback selects the best model on (the published figures use seed 0).
SELECTION_SEED = 1


@dataclass
class TrainSpec:
    recipe: Recipe
    actuation: str = "current"
    profile: str | None = None
    randomize: bool = False
    seed: int = 0
    out: Path = Path("out/policy.zip")
    #: torch threads for the updates (default: every core)
    threads: int = field(default_factory=lambda: os.cpu_count() or 1)
    progress: bool = True
    final_starts: int = 20
    final_seconds: float | None = None
    command: str | None = None
    #: what made the model (`cartpend.provenance`), read when the training starts: the code is the
    #: one the recipe was read from, even if the checkout moves on while it trains
    provenance: dict | None = None

    def __post_init__(self):
        # a recipe's by_actuation values are for one drive: training another on them is a mistake
        if self.recipe.actuation != self.actuation:
            raise ValueError(f"actuation: the recipe was loaded for the {self.recipe.actuation} drive, "
                             f"the training is on {self.actuation}; load it with actuation={self.actuation!r}")
        if self.recipe.randomized != self.randomize:
            raise ValueError(f"randomize: the recipe was loaded with randomized={self.recipe.randomized}, the training "
                             f"has randomize={self.randomize}; load it with randomized={self.randomize}")


@dataclass
class TrainResult:
    model_path: Path
    best_path: Path | None
    rows: dict = field(default_factory=dict)
    report: str = ""
    paths: list = field(default_factory=list)
    wall_time_s: float = 0.0
    #: training episode lengths (steps), in the order they ended
    episode_lengths: list = field(default_factory=list)
    #: where the training's wall time went, s (see `Stopwatch`)
    time_s: dict = field(default_factory=dict)


def pinned_profile(profile):
    """`profile` (a name, path or Profile) loaded with its own `[randomize]` draws pinned to its
    values: the rig it describes, without the spread around it."""
    prof = load_profile(profile)
    for path, _lo, _hi in prof.randomize():
        v = prof.get(path)
        prof.set_randomize(path, v, v)
    for name, _lo, _hi, paths in prof.randomize_scales():
        prof.set_randomize_scale(name, 1.0, 1.0, paths)
    return prof


def train_env_kwargs(spec: TrainSpec) -> dict:
    """The environment keywords training uses (randomization included)."""
    kw = dict(spec.recipe.env_kwargs)
    kw["actuation"] = spec.actuation
    prof = load_profile(spec.profile)
    if spec.randomize and not (prof.randomize() or prof.randomize_scales()):
        kw["randomize"] = randomize_ranges()
    elif not spec.randomize:
        # Without --randomize the profile's own draws are pinned to its values.
        prof = pinned_profile(prof)
    kw["profile"] = prof
    return kw


class Stopwatch:
    """Where a training's wall time goes, s: `env` (the Rust batch's steps and resets), `policy`
    (the policy's forward passes while collecting), `rollout` (the whole collection, both of those
    and SB3's buffers, normalization and callbacks included), `update` (the gradient steps) and
    `evaluation` (the selection evaluations, which run inside the rollout)."""

    KEYS = ("env", "policy", "rollout", "update", "evaluation")

    def __init__(self):
        self.time_s = dict.fromkeys(self.KEYS, 0.0)
        self.collecting = False

    def add(self, key: str, seconds: float) -> None:
        self.time_s[key] += seconds

    def breakdown(self, wall_s: float) -> dict:
        """The figures rounded, with the rest of the rollout (SB3's own work) and the wall time."""
        t = dict(self.time_s)
        t["rollout_other"] = t["rollout"] - t["env"] - t["policy"] - t["evaluation"]
        t["wall"] = wall_s
        return {k: round(v, 2) for k, v in t.items()}

    def watch_policy(self, module) -> None:
        """Times `module`'s forward passes made while collecting (not in updates, not in evaluations)."""
        start = []

        def before(_m, _inp):
            if self.collecting:
                start.append(time.perf_counter())

        def after(_m, _inp, _out):
            if start:
                self.add("policy", time.perf_counter() - start.pop())

        module.register_forward_pre_hook(before)
        module.register_forward_hook(after)


def _timed_vec_env(venv, watch: Stopwatch):
    """`venv` with its steps and resets timed into `watch.time_s["env"]`."""

    class TimedVecEnv(VecEnvWrapper):
        def reset(self):
            t = time.perf_counter()
            obs = self.venv.reset()
            watch.add("env", time.perf_counter() - t)
            return obs

        def step_wait(self):
            t = time.perf_counter()
            out = self.venv.step_wait()
            watch.add("env", time.perf_counter() - t)
            return out

    return TimedVecEnv(venv)


class StaggeredStarts(VecEnvWrapper):
    """Ends each env's first episode at a step drawn uniformly from the episode's length, as if it
    had been truncated there, so that the envs' episodes are spread over it from then on.

    Why: envs reset together run in lockstep. Every rollout of `n_steps` is
    then one slice of the episode, the same kick, the same phase of Track's
    reference, the same part of a swing-up, and the next update sees another
    one; a time limit keeps them in step for good, since they all reach it
    together. (legged_gym starts its envs at random points of the episode for
    the same reason.) Wraps a `cartpend.sb3.CartPendVecEnv` directly; the cuts
    are drawn from `seed`, so a training stays reproducible."""

    def __init__(self, venv, seed: int):
        super().__init__(venv)
        self._rng = np.random.default_rng(seed)
        self._cut = np.zeros(self.num_envs, dtype=np.int64)
        self._age = np.zeros(self.num_envs, dtype=np.int64)
        self._first = np.zeros(self.num_envs, dtype=bool)

    def reset(self):
        obs = self.venv.reset()
        self._cut = self._rng.integers(1, self.venv.episode_steps + 1, self.num_envs)
        self._age[:] = 0
        self._first[:] = True
        return obs

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._age += 1
        self._first &= ~dones
        cut = self._first & (self._age >= self._cut)
        if cut.any():
            for i in np.flatnonzero(cut):
                infos[i] = {**infos[i], "terminal_observation": obs[i].copy(), "TimeLimit.truncated": True}
            obs[cut] = self.venv.reset_where(cut)[cut]
            dones = dones | cut
            self._first[cut] = False
        return obs, rewards, dones, infos


def _make_venv(spec: TrainSpec, watch: Stopwatch):
    venv = make_vec_env(policy_mod.TASK_IDS[spec.recipe.task], n_envs=spec.recipe.n_envs, seed=spec.seed,
                        **train_env_kwargs(spec))
    if spec.recipe.stagger_starts:
        venv = StaggeredStarts(venv, spec.seed)
    venv = _timed_vec_env(venv, watch)
    if not spec.recipe.normalize:
        return venv, None
    gamma = float(spec.recipe.algo_kwargs.get("gamma", 0.99))
    vn = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=gamma)
    return vn, vn


def _profile_record(profile: str | None) -> str:
    """A built-in profile by name, any other by its full TOML text (so the bundle says what it learned on)."""
    if profile is None or profile in _core.Profile.builtin_names():
        return profile or "report-rig"
    return load_profile(profile).to_toml()


def _meta(spec: TrainSpec, steps: int) -> dict:
    contract = {k: v for k, v in spec.recipe.env_kwargs.items() if k in policy_mod.CONTRACT_KWARGS}
    return {
        "algo": spec.recipe.algo,
        "env_id": policy_mod.TASK_IDS[spec.recipe.task],
        "task": spec.recipe.task,
        "actuation": spec.actuation,
        "env_kwargs": {**spec.recipe.env_kwargs, **contract},
        "profile": _profile_record(spec.profile),
        "steps": steps,
        "seed": spec.seed,
        "command": spec.command,
        "hyperparams": {**spec.recipe.record, "randomize": spec.randomize, "recipe": spec.recipe.name},
        "provenance": spec.provenance if spec.provenance is not None else provenance.record(),
    }


def live_policy(model, vecnorm, spec: TrainSpec, path: Path) -> policy_mod.Policy:
    """The model being trained as a `Policy`, with a frozen copy of the current statistics."""
    norm = policy_mod.ObsNormalizer.from_vecnormalize(vecnorm) if vecnorm is not None else None
    return policy_mod.Policy(path, _meta(spec, model.num_timesteps), model, norm)


def _score(task: str, row: ev.Row) -> tuple:
    """Higher is better: success first, then the task's figure (`evaluate.figure_key`)."""
    figure = row.figure(task)
    return (row.success_rate, -(figure if figure is not None else math.inf), row.mean_time_upright_s)


def _meets(task: str, evaluation: dict, figure_max: float | None) -> bool:
    """Whether one selection evaluation counts toward early stopping: every start balanced and,
    when the recipe asks (`eval.stop_figure_max`), the task's figure within it. Why the figure:
    a Track policy balances every start long before it follows the reference (0.12 m rms at the
    first all-balanced evaluation, against the LQI's 0.03 m), so balancing alone would stop it there."""
    if evaluation["successes"] != evaluation["runs"]:
        return False
    if figure_max is None:
        return True
    figure = ev.figure_of(task, evaluation)
    return figure is not None and figure <= figure_max


def _callbacks(spec: TrainSpec, vecnorm, best_path: Path, watch: Stopwatch):
    recipe = spec.recipe
    protocol = ev.Protocol.for_task(recipe.task, starts=int(recipe.eval["starts"]),
                                    seconds=float(recipe.eval["seconds"]), seed=SELECTION_SEED)
    rig = pinned_profile(spec.profile)  # selection on the rig the final figures are measured on

    class ProtocolEval(BaseCallback):
        """Every `every_steps`: the protocol on the current model; the best is saved (and a bar shows it)."""

        def __init__(self):
            super().__init__()
            self.next_at = int(recipe.eval["every_steps"])
            self.best: tuple | None = None
            #: the index in `history` of the selection's best so far
            self.best_index: int | None = None
            self.history: list = []
            self.bar = None
            self.last = ""
            #: length (steps) of every training episode, in the order they ended
            self.episode_lengths: list[int] = []
            #: the steps at which early stopping ended the training (None: it ran its budget)
            self.stopped_at: int | None = None

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=recipe.n_timesteps, unit="step", unit_scale=True, desc=f"{recipe.algo} {recipe.task}",
                            disable=not spec.progress, file=sys.stderr, dynamic_ncols=True,
                            # a redirected log gets a line every 30 s, not a carriage-return stream
                            mininterval=2.0 if sys.stderr.isatty() else 30.0)

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", ()):
                if "episode" in info:
                    self.episode_lengths.append(int(info["episode"]["l"]))
            if self.bar is not None:
                self.bar.update(self.model.num_timesteps - self.bar.n)
            if self.model.num_timesteps >= self.next_at:
                self.next_at += int(recipe.eval["every_steps"])
                t0, watch.collecting = time.perf_counter(), False
                self._evaluate()
                watch.collecting = True
                watch.add("evaluation", time.perf_counter() - t0)
                return not self._should_stop()
            return True

        def _should_stop(self) -> bool:
            """Early stopping: once `stop_after` selection evaluations in a row balanced every start,
            training ends there and the model of that moment is the final one. Why: the fast
            recipes' models tighten their control as their action noise shrinks, and past a few
            million steps some lose the cart's slow drift again; stopping at a model the held-out
            starts have confirmed several times makes the final model the same at 1x, 2x or 4x
            the recipe's steps (the budget is then only an upper bound)."""
            k = int(recipe.eval.get("stop_after", 0))
            figure_max = recipe.eval.get("stop_figure_max")
            streak = 0
            for h in reversed(self.history):
                if not _meets(recipe.task, h, figure_max):
                    break
                streak += 1
            if k and streak >= k:
                self.stopped_at = int(self.model.num_timesteps)
                also = "" if figure_max is None else f" within {figure_max:g} (the task's figure)"
                print(f"[{self.stopped_at} steps] stopped early: {k} selection evaluations in a row balanced "
                      f"every start{also}", file=sys.stderr, flush=True)
                return True
            return self._out_of_patience()

        def _out_of_patience(self) -> bool:
            """`eval.stop_patience`: once that many selection evaluations in a row brought no new
            best, training ends; the final model is the best (the recipe must say `final: best`).
            Why: some Track trainings follow the reference by 1-1.5 M steps and then drift from it
            for the rest of any budget (0.029 m, then 0.10 m at 5 M and 0.07 m at 20 M), never
            meeting the streak; their best is already saved, and the rest of the budget only
            costs time."""
            patience = int(recipe.eval.get("stop_patience", 0))
            if not patience or self.best_index is None:
                return False
            since_best = len(self.history) - 1 - self.best_index
            if since_best < patience:
                return False
            self.stopped_at = int(self.model.num_timesteps)
            print(f"[{self.stopped_at} steps] stopped early: {patience} selection evaluations in a row "
                  f"brought no new best", file=sys.stderr, flush=True)
            return True

        def _evaluate(self) -> None:
            pol = live_policy(self.model, vecnorm, spec, best_path)
            row, _runs = ev.evaluate_actor(PolicyActor(pol), protocol, profile=rig)
            record = {"steps": int(self.model.num_timesteps), **row.to_dict(), **_learner_state(self.model)}
            self.history.append(record)
            score = _score(recipe.task, row)
            tag = ""
            if self.best is None or score > self.best:
                self.best, self.best_index = score, len(self.history) - 1
                policy_mod.save(self.model, best_path, pol.meta, vecnorm)
                tag = " (best)"
            rms = "fell" if row.rms_theta_rad is None else f"{row.rms_theta_rad:.4f}"
            track = "" if row.track_rms_m is None else f" track_rms {row.track_rms_m:.4f}"
            if protocol.task == "swingup":  # when the pendulum first came up (inf: never), the mean over the runs
                track = f" up at {row.mean_time_upright_s:.1f} s"
            self.last = f"eval {row.successes}/{row.runs} rms_th {rms}{track}{tag}"
            if self.bar is not None and not self.bar.disable:
                self.bar.set_postfix_str(self.last)
            print(f"[{self.model.num_timesteps} steps] {self.last}", file=sys.stderr, flush=True)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return ProtocolEval()


def _learner_state(model) -> dict:
    """What the learner looks like at an evaluation: the rate in force, the last update's KL, and
    PPO's action noise (a policy whose noise has collapsed no longer explores)."""
    out = {}
    if isinstance(model.learning_rate, AdaptiveRate):
        out["learning_rate"] = model.learning_rate.rate
    kl = model.logger.name_to_value.get("train/approx_kl")
    if kl is not None:
        out["approx_kl"] = float(kl)
    log_std = getattr(model.policy, "log_std", None)
    if log_std is not None:
        out["action_std"] = float(torch.exp(log_std.detach()).mean())
    return out


class _Phases(BaseCallback):
    """Splits a training's wall time into collecting and updating (`Stopwatch`): SB3 calls
    `on_rollout_start` / `on_rollout_end` around each collection, and updates between them."""

    def __init__(self, watch: Stopwatch):
        super().__init__()
        self.watch = watch
        self._mark = None
        self._updating = False

    def _switch(self, key: str) -> None:
        now = time.perf_counter()
        if self._mark is not None:
            self.watch.add(key, now - self._mark)
        self._mark = now

    def _on_rollout_start(self) -> None:
        if self._updating:
            self._switch("update")
        self._mark, self._updating, self.watch.collecting = time.perf_counter(), False, True

    def _on_rollout_end(self) -> None:
        self._switch("rollout")
        self._updating, self.watch.collecting = True, False

    def _on_training_end(self) -> None:
        # an early stop ends the training inside a rollout, and SB3 then skips on_rollout_end
        self._switch("update" if self._updating else "rollout")

    def _on_step(self) -> bool:
        return True


def _model(spec: TrainSpec, venv):
    """The algorithm on `venv`, with the recipe's keywords (an adaptive rate as a fresh copy: it is
    set during training, and the recipe stays as it was written)."""
    kwargs = dict(spec.recipe.algo_kwargs)
    policy_name = kwargs.pop("policy", "MlpPolicy")
    if isinstance(kwargs.get("learning_rate"), AdaptiveRate):
        kwargs["learning_rate"] = copy.copy(kwargs["learning_rate"])
    algo = policy_mod.algo_class(spec.recipe.algo)
    return algo(policy_name, venv, seed=spec.seed, device="cpu", verbose=0, **kwargs)


def train(spec: TrainSpec) -> TrainResult:
    torch.set_num_threads(spec.threads)
    if spec.provenance is None:  # after the threads are set: the record holds their counts
        spec = dataclasses.replace(spec, provenance=provenance.record())
    watch = Stopwatch()
    venv, vecnorm = _make_venv(spec, watch)
    model = _model(spec, venv)
    watch.watch_policy(model.policy.actor if hasattr(model.policy, "actor") else model.policy)
    out = spec.out if spec.out.suffix == ".zip" else spec.out.with_suffix(".zip")
    best_path = out.with_name(out.stem + ".best.zip")
    cb = _callbacks(spec, vecnorm, best_path, watch)
    extra = [AdaptRate(model.learning_rate)] if isinstance(model.learning_rate, AdaptiveRate) else []
    t0 = time.time()
    model.learn(total_timesteps=spec.recipe.n_timesteps, callback=[_Phases(watch), *extra, cb], progress_bar=False)
    wall = time.time() - t0
    meta = _meta(spec, int(model.num_timesteps))
    meta["wall_time_s"] = round(wall, 1)
    meta["metrics"] = {"eval_history": cb.history, "time_s": watch.breakdown(wall),
                       "steps_per_s": round(model.num_timesteps / wall, 1), "stopped_early_at": cb.stopped_at}
    best = best_path if best_path.exists() else None
    if spec.recipe.eval.get("final") == "best" and best is not None:
        _final_from_best(best, out, meta)
    else:
        policy_mod.save(model, out, meta, vecnorm)
    venv.close()
    result = _final_report(spec, out, best, wall, int(model.num_timesteps), cb.stopped_at)
    result.episode_lengths = cb.episode_lengths
    result.time_s = watch.breakdown(wall)
    return result


def _final_from_best(best: Path, out: Path, meta: dict) -> None:
    """`eval.final: best`: the final bundle is the selection's best checkpoint, its own model and
    statistics, with the training's metrics. Why: a Track policy reaches the LQI's error and then
    drifts from it while it trains on (0.022 m at 1.5 M steps, 0.046 m at 5 M), and never meets a
    stopping rule, so the model at the end is its worst. The selection's protocol (seed 1) is held
    out from the published one (seed 0), so picking on it does not flatter the figures.
    `steps` is the checkpoint's; `metrics.trained_steps` what the training ran."""
    best_meta = json.loads(policy_mod.meta_path(best).read_text())
    trained = meta["steps"]
    meta = {**meta, "steps": best_meta["steps"], "vecnormalize": None}
    meta["metrics"] = {**meta["metrics"], "final": "best", "trained_steps": trained}
    tmp = out.with_name(out.stem + ".partial.zip")
    shutil.copyfile(best, tmp)
    if best_meta.get("vecnormalize"):
        vname = out.stem + ".vecnormalize.pkl"
        shutil.copyfile(best.parent / best_meta["vecnormalize"], out.parent / (vname + ".partial"))
        os.replace(out.parent / (vname + ".partial"), out.parent / vname)
        meta["vecnormalize"] = vname
    os.replace(tmp, out)
    policy_mod.meta_path(out).write_text(json.dumps(meta, indent=2, default=float))


def _final_report(spec: TrainSpec, out: Path, best: Path | None, wall: float, steps: int,
                  stopped_at: int | None) -> TrainResult:
    """The full protocol on the final (and best) model, the task's LQR (Track: LQI) beside them, recorded in MODEL.json."""
    overrides = {"starts": spec.final_starts}
    if spec.final_seconds is not None:
        overrides["seconds"] = spec.final_seconds
    protocol = ev.Protocol.for_task(spec.recipe.task, **overrides)
    # The protocol runs on the training profile's own rig: a profile's [randomize] draws train,
    # they are not what the published figures (and the LQR beside them) are measured on.
    rig = pinned_profile(spec.profile)
    rows, paths = {}, [out, policy_mod.meta_path(out)]
    same = spec.recipe.eval.get("final") == "best"  # the final bundle is the best's: one evaluation
    for label, path in (("final", out), ("best", best)):
        if path is None or (label == "best" and same):
            continue
        pol = policy_mod.load(path)
        pol.name = f"{path.stem} ({label})"
        row, _ = ev.evaluate_actor(PolicyActor(pol), protocol, profile=rig)
        rows[label] = row
        meta = json.loads(policy_mod.meta_path(path).read_text())
        meta.setdefault("metrics", {})["protocol"] = {"protocol": ev.protocol_dict(protocol), **row.to_dict()}
        policy_mod.meta_path(path).write_text(json.dumps(meta, indent=2, default=float))
        if label == "best":
            paths.append(path)
    peer = ev.peer_name(spec.recipe.task, spec.actuation)
    if peer is not None:
        lqr = ControllerActor(peer, spec.actuation, rig)
        rows["lqr"] = ev.evaluate_actor(lqr, protocol, profile=rig)[0]
    report = ev.markdown(list(rows.values()), protocol)
    early = f" (stopped early; budget {spec.recipe.n_timesteps})" if stopped_at is not None else ""
    report += f"\ntraining: {steps} steps{early} in {wall:.0f} s wall time\n"
    if same and best is not None:
        report += f"final model: the selection's best, at {json.loads(policy_mod.meta_path(out).read_text())['steps']} steps\n"
    return TrainResult(out, best, rows, report, paths, wall)
