"""The evaluation protocol: random starts, kicks, a success rate with its interval.

One protocol for every controller, learned or designed, so their rows can
be compared:

* **Starts.** `starts` states drawn uniformly from a stated box (Balance:
  |x0| <= 0.1 m, |x_dot0| <= 0.1 m/s, |theta0| <= 0.2 rad,
  |theta_dot0| <= 0.2 rad/s), plus the report's start (theta0 = 0.2 rad at
  rest, eq. 49). Each run has its own noise seed; the same starts and seeds
  go to every controller of one evaluation.
* **Kicks.** Taps on the pendulum (Balance: +0.6 rad/s at 3 s, -0.6 rad/s
  at 6 s, the task's own schedule), early enough that "max |x| after 10 s"
  measures how well the controller re-centres the cart after them.
* **Length.** 30 s, on the full default profile unless told otherwise.
* **Success.** The task's termination never fires (Balance: |theta| <= 0.5
  rad and |x| < the soft limit, on the true state, for the whole run).
  SwingUp: upright (|theta| < 0.5 rad) within 10 s and balanced from then on
  inside the soft limits; its rms theta is from the catch on, on the angle
  wrapped to (-pi, pi].
* **Figures.** Success k/n with its 95 % Wilson interval; over the runs that
  succeeded: mean rms theta, the largest |x| after 10 s, mean rms command.
  Figures of runs that fell are not averaged in; a row where every run
  fell shows them as missing, never as 0.

`evaluate(...)` runs a policy and, in the same runs, the task's designed controller
(Balance: the report's LQR; Track: the LQI; SwingUp: the energy swing-up). What it
runs are actors (`cartpend.policies.actors`), learned and designed alike.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import gymnasium as gym
import numpy as np

from cartpend import _core
from cartpend._config import load_profile
from cartpend.policies.actors import ControllerActor, PolicyActor, actor_for, env_id, task_of
from cartpend.policies.controllers import is_controller_name, peer_name

#: SwingUp counts as up once |theta| is below this, and must stay below the task's balance angle after.
SWINGUP_UPRIGHT_RAD = 0.5
SWINGUP_WITHIN_S = 10.0

@dataclass(frozen=True)
class Protocol:
    """What an evaluation runs. Defaults are the published protocol for Balance."""

    task: str = "balance"
    seconds: float = 30.0
    starts: int = 20
    #: half-widths of the start box [x_m, x_dot_m_s, theta_rad, theta_dot_rad_s] (SwingUp: around hanging)
    box: tuple = (0.1, 0.1, 0.2, 0.2)
    kicks: tuple = ((3.0, 0.6), (6.0, -0.6))
    include_report_start: bool = True
    seed: int = 0

    @classmethod
    def for_task(cls, task: str, **overrides) -> "Protocol":
        if task == "balance":
            base = cls()
        elif task == "swingup":
            base = cls(task="swingup", seconds=15.0, starts=12, box=(0.05, 0.05, 0.05, 0.05), kicks=(),
                       include_report_start=False)
        elif task == "track":
            base = cls(task="track", seconds=30.0, kicks=())
        else:
            raise ValueError(f'task: must be "balance", "track" or "swingup", got {task!r}')
        fields = {**asdict(base), **overrides}
        fields["box"] = tuple(fields["box"])
        fields["kicks"] = tuple(tuple(k) for k in fields["kicks"])
        p = cls(**fields)
        p.check()
        return p

    def check(self) -> None:
        if not (isinstance(self.seconds, (int, float)) and math.isfinite(self.seconds) and 0 < self.seconds <= 3600):
            raise ValueError(f"seconds: must be in (0, 3600] s, got {self.seconds}")
        if isinstance(self.starts, bool) or not isinstance(self.starts, int) or not 0 <= self.starts <= 10_000:
            raise ValueError(f"starts: must be an int in [0, 10000], got {self.starts!r}")
        if self.starts == 0 and not self.include_report_start:
            raise ValueError("starts: must be >= 1 when the report start is not included")
        if len(self.box) != 4 or not all(math.isfinite(b) and b >= 0 for b in self.box):
            raise ValueError(f"box: must be 4 finite half-widths >= 0, got {self.box}")

    def centre(self) -> np.ndarray:
        return np.array([0.0, 0.0, math.pi if self.task == "swingup" else 0.0, 0.0])

    def draw_starts(self) -> list[np.ndarray]:
        """The start states, the report's first (when included)."""
        rng = np.random.default_rng(self.seed)
        box = np.array(self.box)
        out = [np.array([0.0, 0.0, 0.2, 0.0])] if self.include_report_start else []
        out += [self.centre() + rng.uniform(-box, box) for _ in range(self.starts)]
        return out

    def run_seeds(self) -> list[int]:
        n = self.starts + (1 if self.include_report_start else 0)
        return [self.seed * 100_003 + i for i in range(n)]

    def to_dict(self) -> dict:
        """The protocol as JSON-ready data (lists, not tuples), as MODEL.json and `cartpend eval --json` record it."""
        d = asdict(self)
        d["box"], d["kicks"] = list(d["box"]), [list(k) for k in d["kicks"]]
        return d


def protocol_dict(p: Protocol) -> dict:
    """`p.to_dict()`, as a function."""
    return p.to_dict()


@dataclass
class Run:
    start: np.ndarray
    seed: int
    t_s: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    terminated: bool
    success: bool = False
    figures: dict = field(default_factory=dict)


@dataclass
class Row:
    """One controller's result under a protocol."""

    controller: str
    actuation: str
    observation: str
    runs: int
    successes: int
    ci95: tuple
    rms_theta_rad: float | None
    max_abs_x_after_10s_m: float | None
    rms_command: float | None
    mean_time_upright_s: float
    track_rms_m: float | None = None

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else 0.0

    def figure(self, task: str) -> float | None:
        """The task's figure (`figure_key`); None when no run succeeded."""
        return getattr(self, figure_key(task))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["success_rate"] = self.success_rate
        d["ci95"] = list(self.ci95)
        return d


def figure_key(task: str) -> str:
    """The task's figure, the one number that ranks rows after success: Track's rms x - x_ref (m),
    every other task's rms theta (rad). Why one place: selection, early stopping, the sweep's
    worst seed and the table all rank by it, and must agree on which it is."""
    return "track_rms_m" if task == "track" else "rms_theta_rad"


def figure_of(task: str, row: dict) -> float | None:
    """The task's figure in a row's dict (`Row.to_dict`, a selection record, a sweep's peer)."""
    return row.get(figure_key(task))


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (sound at 0/n and n/n)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def lockstep(actor, envs: Sequence, seeds: Sequence[int]) -> list[tuple]:
    """Runs one episode in each (unwrapped) env, all stepped together: one batched `predict` a period.

    Returns per env `(t_s, true states, commands sent, terminated)`. The
    commands are the actions clipped to the box and scaled to A or V.
    """
    obs = np.stack([e.reset(seed=sd)[0] for e, sd in zip(envs, seeds)])
    check = getattr(actor, "check", None)  # an optional hook of the actor protocol
    if check is not None:
        check(envs[0])
    actor.start(len(envs))
    traces = [([], [], []) for _ in envs]
    alive = np.ones(len(envs), dtype=bool)
    terminated = np.zeros(len(envs), dtype=bool)
    while alive.any():
        actions = np.asarray(actor.predict(obs), dtype=np.float32).reshape(len(envs), -1)
        for i in np.flatnonzero(alive):
            e = envs[i]
            t, s, u = traces[i]
            t.append(e.time_s)
            s.append(e.state)
            u.append(float(np.clip(actions[i, 0], e.action_space.low[0], e.action_space.high[0])) * e.task.spec.action_scale)
            o, _r, term, trunc, _ = e.step(actions[i])
            obs[i] = o
            if term or trunc:
                alive[i] = False
                terminated[i] = term
    for e in envs:
        e.close()
    return [(np.array(t), np.array(s).reshape(-1, 4), np.array(u), bool(term))
            for (t, s, u), term in zip(traces, terminated)]


def run_episodes(actor, protocol: Protocol, profile=None, extra_kwargs: dict | None = None) -> list[Run]:
    """Every start of the protocol with one actor (`cartpend.policies.Actor`), in lockstep."""
    starts, seeds = protocol.draw_starts(), protocol.run_seeds()
    kw = dict(actor.env_kwargs())
    kw.update(extra_kwargs or {})
    if profile is not None:
        kw["profile"] = profile
        # On a rig other than the one it learned on, a policy's observer is still the one it is
        # deployed with, built on its training profile: an estimator that knew the rig under test
        # would predict a better transfer than the rig gives.
        if hasattr(actor, "observer_profile"):  # an optional hook of the actor protocol
            kw.setdefault("observer_profile", actor.observer_profile())
    envs = [
        gym.make(env_id(protocol.task), initial_state=(list(s), list(s)), kicks=list(protocol.kicks),
                 episode_length_s=protocol.seconds, **kw).unwrapped
        for s in starts
    ]
    return [Run(start, sd, *trace) for start, sd, trace in zip(starts, seeds, lockstep(actor, envs, seeds))]


def _judge(run: Run, protocol: Protocol, soft_limit_m: float, x_ref=None) -> None:
    run.figures = _core.figures(run.t_s, run.states, run.commands, soft_limit_m)
    # time upright: until the task terminated the run (the figure uses a looser 0.8 rad)
    dt = float(run.t_s[1] - run.t_s[0]) if len(run.t_s) > 1 else 0.0
    run.figures["time_upright_s"] = len(run.t_s) * dt if run.terminated else protocol.seconds
    if protocol.task == "swingup":
        th = np.abs(np.angle(np.exp(1j * run.states[:, 2])))
        up = np.flatnonzero(th < SWINGUP_UPRIGHT_RAD)
        ok = (not run.terminated and len(up) > 0 and run.t_s[up[0]] <= SWINGUP_WITHIN_S
              and bool(np.all(th[up[0]:] < SWINGUP_UPRIGHT_RAD)))
        run.success = ok
        run.figures["time_upright_s"] = float(run.t_s[up[0]]) if len(up) else math.inf
        # rms theta of a swing-up: from the catch on, on the angle wrapped to (-pi, pi]. The
        # unwrapped angle reads 2 pi for a pendulum balanced after a full turn, and the swing
        # itself says nothing about how well it balances.
        run.figures["rms_theta_rad"] = float(np.sqrt(np.mean(th[up[0]:] ** 2))) if len(up) else math.nan
    else:
        run.success = not run.terminated
    if x_ref is not None:
        run.figures["track_rms_m"] = float(np.sqrt(np.mean((run.states[:, 0] - x_ref(run.t_s)) ** 2)))


def _max_x_after_10s(ok: Sequence[Run]) -> float | None:
    """The largest |x| after 10 s over the runs that succeeded; NaN when the runs are no longer than 10 s."""
    if not ok:
        return None
    if all(len(r.t_s) == 0 or r.t_s[-1] < 10.0 for r in ok):
        return math.nan
    return float(max(r.figures["max_abs_x_after_10s_m"] for r in ok))


def summarize(name: str, actuation: str, observation: str, runs: Sequence[Run]) -> Row:
    ok = [r for r in runs if r.success]
    k, n = len(ok), len(runs)

    def mean(key):
        return float(np.mean([r.figures[key] for r in ok])) if ok else None

    return Row(
        controller=name,
        actuation=actuation,
        observation=observation,
        runs=n,
        successes=k,
        ci95=wilson_interval(k, n),
        rms_theta_rad=mean("rms_theta_rad"),
        max_abs_x_after_10s_m=_max_x_after_10s(ok),
        rms_command=mean("rms_command"),
        mean_time_upright_s=float(np.mean([r.figures["time_upright_s"] for r in runs])),
        track_rms_m=mean("track_rms_m") if ok and "track_rms_m" in ok[0].figures else None,
    )


def evaluate_actor(actor, protocol: Protocol, profile=None, extra_kwargs: dict | None = None) -> tuple[Row, list[Run]]:
    """One actor under the protocol: its row and its runs."""
    prof = load_profile(profile)
    runs = run_episodes(actor, protocol, prof, extra_kwargs)
    soft = prof.get("effects.soft_limit.soft_limit_m")
    x_ref = None
    if protocol.task == "track":
        amp = (extra_kwargs or {}).get("reference_amplitude_m", 0.2)
        per = (extra_kwargs or {}).get("reference_period_s", 8.0)
        x_ref = lambda t: amp * np.sin(2 * np.pi * t / per)  # noqa: E731
    for r in runs:
        _judge(r, protocol, soft, x_ref)
    kw = actor.env_kwargs()
    return summarize(actor.name, kw["actuation"], kw.get("observation", "measured"), runs), runs


def evaluate(policy: Any, protocol: Protocol | None = None, *, profile=None, lqr: bool = True,
             actuation: str | None = None) -> list[Row]:
    """Evaluates a policy (a `cartpend.policies.Policy`, a path to MODEL.zip, an actor, or a controller
    name such as "lqr-current-deadzone") under `protocol` and, with `lqr=True`, the task's designed
    controller for the drive in the same runs (same starts, kicks and noise seeds). Returns one `Row`
    each, the policy's first."""
    actor, act = actor_for(policy, actuation=actuation, profile=profile)
    protocol = protocol or Protocol.for_task(task_of(policy if is_controller_name(policy) else actor))
    rows = [evaluate_actor(actor, protocol, profile)[0]]
    peer = peer_name(protocol.task, act)
    if lqr and peer is not None and not isinstance(actor, ControllerActor):
        rows.append(evaluate_actor(ControllerActor(peer, act, profile), protocol, profile)[0])
    return rows


def table_cell(v, spec: str) -> str:
    """A figure for a table: "fell" when no run succeeded, "n/a" when the runs do not define it."""
    if v is None:
        return "fell"
    return "n/a" if isinstance(v, float) and math.isnan(v) else format(v, spec)


def markdown(rows: Sequence[Row], protocol: Protocol) -> str:
    """The rows as a table, with the protocol above it (Track adds its tracking error)."""
    track = protocol.task == "track"
    lines = [
        f"protocol: {protocol.task}, {protocol.starts} random starts in +-{list(protocol.box)}"
        + (" + the report's 0.2 rad start" if protocol.include_report_start else "")
        + f", kicks {list(protocol.kicks)}, {protocol.seconds:g} s, seed {protocol.seed}",
        "",
        "| controller | drive | observation | success | 95 % CI | rms theta rad | max abs x >10 s m | rms cmd | mean upright s |"
        + (" rms x - x_ref m |" if track else ""),
        "|---|---|---|---|---|---|---|---|---|" + ("---|" if track else ""),
    ]
    for r in rows:
        lines.append(
            f"| {r.controller} | {r.actuation} | {r.observation} | {r.successes}/{r.runs} | "
            f"[{r.ci95[0]:.2f}, {r.ci95[1]:.2f}] | {table_cell(r.rms_theta_rad, '.4f')} | "
            f"{table_cell(r.max_abs_x_after_10s_m, '.3f')} | {table_cell(r.rms_command, '.2f')} | {r.mean_time_upright_s:.1f} |"
            + (f" {table_cell(r.track_rms_m, '.4f')} |" if track else "")
        )
    return "\n".join(lines) + "\n"
