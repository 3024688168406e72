"""`cartpend.RigEnv`: a gymnasium env over a real rig (or the virtual rig),
with the same spaces, reward and task as the simulated environments, so a
policy trained in simulation steps it unchanged.

The 200 Hz loop, its safety stops and its log are the Rust rig adapter's
(`_core.RigSession`); this module only scales actions and shapes
observations, with the same task code as the simulated env.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpend import _core
from cartpend._config import NotCopyable, task_spec
from cartpend.render import EnvView
from cartpend.tasks import BalanceTask, SwingUpTask, Task, TrackTask

#: Tasks by name (and by the simulated env's id).
TASKS: dict[str, type[Task]] = {"balance": BalanceTask, "track": TrackTask, "swingup": SwingUpTask}
_IDS = {"cartpend/Balance-v0": "balance", "cartpend/Track-v0": "track", "cartpend/SwingUp-v0": "swingup"}

#: Keywords of the simulated env that describe the simulation, not the task:
#: a rig has its own physics, sensors and start.
SIM_ONLY = ("effects", "randomize", "kicks", "initial_state")

STARTUP_MODES = ("full", "quick", "none")
#: Observation options a rig can give (it has no true state).
RIG_OBSERVATIONS = ("measured", "history", "estimate")
HOMING_MODES = ("switches", "configured")

#: Allowed ranges of the loop's integer options (`cartpend-rig deploy`'s): a stop that can be set
#: beyond what a run could reach is no stop (issue 34: `max_misses=4e9`).
SENSOR_TIMEOUT_PERIODS = (1, 100_000)
MAX_MISSES = (0, 100_000)
ENCODER_COUNTS = (-(2**31), 2**31 - 1)


def _int_in(field: str, value: Any, low: int, high: int, unit: str) -> int:
    """`value` as an int in [low, high], or a clear error naming `field` (not a bare OverflowError)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{field}: must be an integer, got {value!r}")
    if not low <= int(value) <= high:
        raise ValueError(f"{field}: must be in [{low}, {high}] {unit}, got {value}")
    return int(value)


class RigEnv(NotCopyable, gym.Env):
    """
    ## Description

    The physical cart-pendulum rig of the report "Inverted Pendulum
    Demonstrator" (or `cartpend virtual-rig`, the simulator behind the same
    wire protocol), as a gymnasium env. Spaces, reward and episode end are
    those of the simulated task (`task="balance"` is `cartpend/Balance-v0`,
    `"track"` is `Track-v0`, `"swingup"` is `SwingUp-v0`): a policy trained
    in simulation runs on it unchanged.

    The 200 Hz loop runs in Rust on its own thread: each `step(action)`
    hands the command to the loop and returns the next cycle's
    observation. The loop waits at most `action_timeout_s` for a command;
    a late one is dropped, the previous command is held, `info["late"]` is
    set on the next step and the cycle counts as a missed deadline (more
    than `max_misses` in a row stop the run). Stepping the env is thus
    real time: call `step` again as soon as the policy has answered.

    ## Observation space

    As the simulated task (`help(cartpend.envs.BalanceEnv)`), for
    `observation="measured"` (default), `"history"` (with `history_length`)
    or `"estimate"`: the rig's measured readings (encoder, potentiometer
    through the ADC, velocities by difference and the filtered derivative,
    exactly as the simulator's sensor model computes them) and the commands
    sent go through the same Rust observer as in the simulated env, so the
    rows are computed exactly as there; clipped to the same bounds, float32.
    `info["reading"]` holds the measured reading `(x, x_dot, theta,
    theta_dot)` behind each row.

    ## Action space

    As the simulated task: `Box(-1, 1, (1,))` as a fraction of the
    amplifier range, or physical units with `action_units="physical"`.
    Actions outside the box are clipped; NaN or infinite actions raise
    `ValueError`. The host also clamps the command to the amplifier limit.

    ## Reward

    The task's formula, on the measured x and theta (the rig has no true
    state) and the command sent.

    ## Starting state

    `reset()` brings the rig to a start. The first reset runs the start-up
    sequence (`startup="full"`: sensor and sign checks, homing to the
    soft-limit switches for the encoder zero, centring, rest, re-zero of
    the angle); later resets are quick (centre the cart, keep the
    calibration). Where the switch cuts the motor (the report's rig), a
    person pushes the cart back inside after each switch; `--assist` does
    that on the virtual rig. Balancing tasks then wait until the pendulum is
    within `in_range_rad` (a person lifts it; `cartpend virtual-rig
    --assist S` does that on the virtual rig) and held there; swing-up
    waits until it hangs at rest. Stages are printed (`verbose`) or passed
    to `on_stage(name)`, with what a person at the rig should do. Each stage has a timeout; a failure raises
    `RuntimeError` with the reason.

    ## Episode end

    * Termination: the loop stopped at the soft limit (|x| >= `soft_limit_m`
      or the rig's switch) or at |theta| > `max_angle_rad` (balancing).
    * Truncation: after `episode_length_s` of rig time (the loop's
      schedule; with lost frames fewer steps than periods), or at a safety
      stop that is no task event (sensor timeout, sensor spike, deadline
      misses, rig fault, link error); `info["rig_stop"]` then says which.
    * At every end the loop has zeroed the command and disabled the motor.
      `info["rig_stop"]` (dict) holds the reason, the loop's timing figures
      (period error, command latency, deadline misses) and the episode's
      log (`log_path`; `cartpend log export LOG --csv OUT` writes the CSV
      the sim-vs-real workflow reads). `info["termination"]` is `"angle"`
      or `"soft_limit"` (terminated), `"time_limit"` (completed) or
      `"rig_stop"` (a safety stop).

    Ctrl-C during `reset` or `step` stops the loop safely (command zero,
    motor disabled), then raises `KeyboardInterrupt`.

    ## Arguments

    | keyword | default | meaning |
    |---|---|---|
    | `rig` | (required) | `udp://HOST:PORT` or `serial:///dev/ttyACM0[?baud=N]` |
    | `task` | `"balance"` | `"balance"`, `"track"`, `"swingup"` or a simulated env id |
    | `log_dir` | `"rig-logs"` | episode logs `episode-NNNN.log` go here |
    | `startup` | `"full"` | `"full"`, `"quick"` (rig already calibrated) or `"none"` (first episode starts at once) |
    | `homing` | `"switches"` | full start-up: the encoder zero midway between the soft-limit switches, or `"configured"` (take `encoder_zero_counts`) |
    | `encoder_zero_counts` | 0 | the encoder count at the track centre without homing (`homing="configured"`, `startup="quick"` or `"none"`) |
    | `in_range_rad` | min(0.2, max_angle_rad) | balancing: the reset waits until |theta| is within this |
    | `action_timeout_s` | 0.002 | longest wait for each command, s (less than a period) |
    | `sensor_timeout_periods` | 3 | stop when no sensor frame came for this many periods (1 to 100000) |
    | `max_misses` | 5 | stop when more deadlines than this are missed in a row (0 to 100000) |
    | `realtime_priority` | 80 | SCHED_FIFO priority of the loop thread (0: normal, up to 99) |
    | `key` | None | the session key's file (`cartpend-rig keygen`; None: `$CARTPEND_RIG_KEY`, else `~/.config/cartpend/rig.key`) |
    | `unsigned` | False | no signing: a rig on a private cable, started `--unsigned` (`sim://` rigs have their own key) |
    | `verbose` | True | print start-up stages |
    | `on_stage` | None | called with each start-up stage's name |
    | `actuation`, `profile`, `params`, `action_units`, `command_range`, `observation`, `history_length`, `episode_length_s`, `max_episode_steps`, `max_angle_rad`, `reference_amplitude_m`, `reference_period_s`, `render_mode` | | as the simulated env; the profile gives the rig's raw scales (encoder, ADC, amplifier coding), period and limits, and the estimator's model |

    The simulation keywords (`effects`, `randomize`, `kicks`,
    `initial_state`, `observation="state"`) raise `TypeError`.

    ## Version history

    * v0: initial release.
    * v0, later: `observation="history"` and `"estimate"`, `info["reading"]`,
      `info["termination"]`.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        rig: str,
        task: str = "balance",
        *,
        log_dir: str = "rig-logs",
        startup: str = "full",
        homing: str = "switches",
        encoder_zero_counts: int = 0,
        in_range_rad: float | None = None,
        action_timeout_s: float = 0.002,
        sensor_timeout_periods: int = 3,
        max_misses: int = 5,
        realtime_priority: int = 80,
        key: str | None = None,
        unsigned: bool = False,
        verbose: bool = True,
        on_stage: Callable[[str], Any] | None = None,
        **env_kwargs: Any,
    ):
        task_name = _IDS.get(task, task)
        if task_name not in TASKS:
            raise ValueError(f"task: must be one of {', '.join(map(repr, TASKS))} (or a cartpend env id), got {task!r}")
        for k in SIM_ONLY:
            if k in env_kwargs:
                raise TypeError(f"RigEnv: {k!r} describes the simulation; the rig has its own physics and start")
        if env_kwargs.get("observation", "measured") not in RIG_OBSERVATIONS:
            raise TypeError(
                'RigEnv: observation must be "measured", "history" or "estimate", got '
                f"{env_kwargs.get('observation')!r}: the rig has no true state"
            )
        if startup not in STARTUP_MODES:
            raise ValueError(f"startup: must be one of {', '.join(map(repr, STARTUP_MODES))}, got {startup!r}")
        if homing not in HOMING_MODES:
            raise ValueError(f"homing: must be one of {', '.join(map(repr, HOMING_MODES))}, got {homing!r}")
        encoder_zero_counts = _int_in("encoder_zero_counts", encoder_zero_counts, *ENCODER_COUNTS, "counts (the wire's i32)")
        sensor_timeout_periods = _int_in("sensor_timeout_periods", sensor_timeout_periods, *SENSOR_TIMEOUT_PERIODS, "periods")
        max_misses = _int_in("max_misses", max_misses, *MAX_MISSES, "deadlines in a row")
        realtime_priority = _int_in("realtime_priority", realtime_priority, 0, 99, "(SCHED_FIFO; 0: normal)")
        task_class = TASKS[task_name]
        cfg, self.render_mode = task_spec("RigEnv", task_class.kind, dict(env_kwargs, kicks=()))
        self.task = task_class(cfg)
        # The spec's observer (the simulated batch's), fed the rig's readings and the commands sent.
        self._spec = self.task.spec
        self._observer = self._spec.observer()
        self.action_space = spaces.Box(cfg.action_low, cfg.action_high, shape=(1,), dtype=np.float32)
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        balancing = cfg.max_angle_rad < math.inf
        if in_range_rad is None:
            in_range_rad = min(0.2, cfg.max_angle_rad) if balancing else None
        elif not balancing:
            raise ValueError("in_range_rad: only balancing tasks wait in range (swing-up waits at rest)")
        profile = cfg.profile
        self._verbose = verbose
        self._on_stage = on_stage
        self._session = _core.RigSession(
            rig,
            str(log_dir),
            self._spec.max_steps * self._spec.period_s,
            self._spec.max_angle_rad,
            in_range_rad,
            profile=profile,
            profile_name=profile.name,
            policy_name=f"cartpend.RigEnv({task_name})",
            startup=startup,
            homing=homing,
            encoder_zero_counts=encoder_zero_counts,
            action_timeout_s=float(action_timeout_s),
            soft_limit_m=self._spec.x_limit_m,
            sensor_timeout_periods=sensor_timeout_periods,
            max_misses=max_misses,
            rt_priority=realtime_priority,
            key=None if key is None else str(key),
            unsigned=bool(unsigned),
        )
        if verbose:
            print(self._session.security)
        self._view = EnvView(cfg, self.metadata["render_fps"])
        self._x = self._theta = self._theta_dot = self._applied = self._t = 0.0
        self._ended = True

    # -- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options: none are supported, got {sorted(options)}")
        raw, t = self._session.reset(self._stage)
        self._ended = False
        self._applied = 0.0
        self._observer.reset(list(raw))
        return self._observe(raw, t), {"t_s": t, "reading": tuple(raw)}

    def step(self, action):
        if self._ended:
            raise RuntimeError("RigEnv.step: the episode has ended; call reset()")
        command = self._command(action)
        raw, t, late, ended = self._session.step(command)
        self._applied = command
        self._observer.update(list(raw), command)
        info: dict[str, Any] = {"late": late, "reading": tuple(raw)}
        terminated = truncated = False
        if ended is None:
            info["t_s"] = t
        else:
            self._ended = True
            t = self._t + self._spec.period_s
            info["rig_stop"] = ended
            terminated = ended["kind"] == "terminated"
            truncated = not terminated
            if terminated:
                # the spec's thresholds on the measured values; the switch alone means the soft limit
                info["termination"] = self._spec.terminated_by(raw[0], raw[2]) or "soft_limit"
            else:
                info["termination"] = "time_limit" if ended["kind"] == "completed" else "rig_stop"
            if ended["kind"] == "fault":
                gym.logger.warn(f"RigEnv: {ended['reason']}")
        obs = self._observe(raw, t)
        reward = self._spec.reward(self._x, self._theta, self._theta_dot, command, t)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self):
        return self._view.draw(self.render_mode, self._x, self._theta, self._applied, self.task.x_ref(self._t))

    def close(self):
        """Stops a running episode safely (command zero, motor disabled)."""
        self._session.close()
        self._ended = True
        self._view.close()

    # -- extras
    @property
    def calibration(self) -> tuple[int, float] | None:
        """`(encoder_zero_counts, angle_offset_rad)` found by the start-up."""
        return self._session.calibration

    # -- helpers
    def _stage(self, name: str, description: str) -> None:
        if self._on_stage is not None:
            self._on_stage(name)
        if self._verbose:
            print(f"rig start-up: {name}: {description}", flush=True)

    def _command(self, action) -> float:
        """The action as a physical command (A or V), by the spec, as the simulated env converts it."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"action: must be a number or a (1,) array, got {type(action).__name__}") from None
        if a.size != 1:
            raise ValueError(f"action: must hold 1 value, got shape {a.shape}")
        return self._spec.command(float(a.reshape(-1)[0]))

    def _observe(self, raw, t: float) -> np.ndarray:
        """The observer's row (the same Rust code as the simulated env's), then the task's entries."""
        self._x, self._theta, self._theta_dot, self._t = raw[0], raw[2], raw[3], t
        obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        obs[: self.task.rig_width] = self._observer.observation()
        obs[self.task.rig_width :] = self._spec.extra(t)
        return obs
