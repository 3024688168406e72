"""The single environments: `gymnasium.Env`s over a `_core.Batch` of one.

The physics and the contract (action scaling, observation row, reward,
termination) are the Rust task batch's, the same as the vector
environments'; a step is one call into Rust. This module holds the env cards,
checks the keywords and draws frames.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpend._config import NotCopyable, make_batch, task_spec
from cartpend.render import EnvView
from cartpend.tasks import BalanceTask, SwingUpTask, Task, TrackTask

_COMMON_ARGS = """
    ## Arguments

    All keyword-only; an unknown keyword raises `TypeError` naming it. A value
    of the wrong type raises `TypeError`, a bad value `ValueError`, each
    naming the keyword (checked once, in Rust: `env-core/src/options.rs`).

    | keyword | default | meaning |
    |---|---|---|
    | `actuation` | the profile's (`"current"`) | `"current"` (command in A) or `"voltage"` (V) |
    | `profile` | `"report-rig"` | built-in name (`report-rig`, `report-identified`), path to a TOML profile (a string ending in `.toml` or holding a `/`, or a `pathlib.Path`: `cartpend.Profile.load`'s rule), a dict shaped like one (unlisted effects off), `{"base": "report-rig", "rig": {...}, "effects": {...}}` (overrides on a base), or a `cartpend.Profile` |
    | `effects` | `None` | switches by catalog name, e.g. `{"coulomb": False, "sensor_noise": False}` (`cartpend effects` lists them) |
    | `params` | `None` | values by dotted path, e.g. `{"rig.cart_mass_kg": 1.4}` |
    | `randomize` | `None` | domain randomization, `{path: (low, high)}` drawn uniformly at every reset; `"scale": {name: {"factor": (low, high), "paths": [...]}}` draws one factor per reset for several parameters together |
    | `observation` | `"measured"` | `"measured"` (encoder, ADC, noise, filtered derivative), `"state"` (true state), `"history"` (the last readings and commands) or `"estimate"` (Kalman filter); see Observation options |
    | `observer_profile` | `None` (the env's `profile`) | the profile the observer's model comes from (as `profile`, in the env's drive): the one a deployed policy's observer is built on. Set it to the training profile when the env simulates another rig (a robustness variant, a transfer rig), so that `"estimate"` does not know that rig's values, which no deployed observer does |
    | `history_length` | 4 | readings and commands kept by `observation="history"`, an int in [1, 1000] (ignored by the other options) |
    | `action_units` | `"normalized"` | `"normalized"` ([-1, 1] x amplifier range) or `"physical"` (A or V) |
    | `command_range` | the amplifier range | the command a full action gives, A or V in (0, amplifier range]: a narrower box for the policy (normalized actions are scaled by it, physical ones clipped to it); the amplifier, the reward's command term and the observer keep the amplifier range |
    | `episode_length_s` | per task | truncation time, s; `max_episode_steps` (periods) overrides it |
    | `kicks` | per task | `[(time_s, delta_theta_dot_rad_s), ...]`: taps on the pendulum |
    | `initial_state` | per task | `"report"` (theta = 0.2 rad, at rest) or `(low, high)`, each `[x, x_dot, theta, theta_dot]` |
    | `render_mode` | `None` | `"rgb_array"` (480 x 600 x 3 uint8 frames: rail, soft limits, cart, pendulum, command bar) or `"human"` (matplotlib window) |

    `info` is empty while the episode runs. At its end
    `info["termination"]` says why: `"angle"` (|theta| > `max_angle_rad`),
    `"soft_limit"` (|x| >= the soft limit) when terminated, `"time_limit"`
    when truncated. Vector envs give an object array `infos["termination"]`
    (None for the envs still running) with the mask `infos["_termination"]`.
    `env.unwrapped.state` (true state), `.reading` (the measured reading), `.applied_command`, `.time_s`,
    `.profile` and `.kick(delta)` give the rest.
"""

_ACTION = """
    ## Action space

    `Box(-1, 1, (1,), float32)`: the amplifier command as a fraction of its
    range, +-12 A (current mode) or +-36 V (voltage mode), i.e. the profile's
    `effects.saturation.max_current_a` / `max_voltage_v`. With
    `action_units="physical"`, `Box(-12, 12)` in A or `Box(-36, 36)` in V.
    `command_range` narrows the policy's box below the amplifier's: a full
    action then commands +-`command_range` (A or V). The reward's command
    term and the observer still normalize by the amplifier range, so the
    reward of a command does not depend on it.
    Actions outside the box are clipped (the amplifier saturates); with the
    `saturation` effect off the box is the nominal range and an action
    beyond it is applied as sent (an ablation). NaN or infinite actions, wrong
    shapes and non-numeric dtypes raise `ValueError` / `TypeError`. The
    command reaches the motor through the profile's effects (one-period
    delay, dead zone, saturation, the soft-limit switch).
"""

_OBSERVATION_OPTIONS = """
    ## Observation options

    The `observation` keyword picks what the policy sees; every option is
    computed in Rust (`env-core/src/observation.rs`), the same in
    simulation and through `cartpend.RigEnv` on the rig. Below, a
    "reading" is the task's layout of `[x, x_dot, theta, theta_dot]`:
    raw (Balance, Track: 4 entries x m, x_dot m/s, theta rad, theta_dot
    rad/s, bounds +-1, +-10, +-pi, +-50) or trig (SwingUp: 5 entries x,
    x_dot, cos theta, sin theta, theta_dot, bounds +-1, +-10, +-1, +-1,
    +-50). Entries are clipped to their bounds; Track appends x_ref and
    its rate dx_ref/dt after them.

    | option | shape (raw / trig) | entries | units |
    |---|---|---|---|
    | `"measured"` (default) | (4,) / (5,) | the rig's sensor reading: encoder x, x_dot by count difference, potentiometer theta through the ADC, filtered theta_dot; noise, quantization, delays | as the reading |
    | `"state"` | (4,) / (5,) | the true state (simulation only) | as the reading |
    | `"history"` | (5k,) / (6k,), k = `history_length` | k measured readings, newest first (k x 4 or k x 5), then the k commands sent, newest first, as a fraction of the amplifier range (bound +-1); before k periods have passed, the reset reading and zero commands fill in | reading units; command - |
    | `"estimate"` | (4,) / (5,) | an extended Kalman filter's estimate of the state now, from the measured x and theta and the commands sent: the nonlinear rigid-body model with the profile's motor, amplifier, delays and smoothed friction, noise from the profile's sensor noise and quantization, relinearized every period (valid hanging, upright and spinning; theta wraps through the +-pi seam), with jump detection for taps | as the reading |

    Under the report's LQR with kicks on `report-rig`, the estimate's rms
    x_dot and theta_dot errors are about 5 times lower than the measured
    reading's (`env-core/tests/observation.rs`).
"""

_VERSIONS = """
    ## Version history

    * v0: initial release (rig of the report "Inverted Pendulum Demonstrator",
      profile `report-rig`, 200 Hz).
    * v0, later: observation options `"history"` (with `history_length`) and
      `"estimate"`; `info["termination"]` at the episode's end. The default
      `"measured"` and `"state"` observations are unchanged, bit for bit.
    * v0, fixes: `observation="state"` wraps the true angle to -pi..pi (it was
      clipped at pi); with `saturation` off an action beyond the box is
      applied (it was clipped); a gear ratio other than 1 reflects rotor
      inertia and bearing damping with k_g^2 (was k_g). Where the cart
      crosses the soft-limit switch or reaches a rail end, the event is now
      located inside the substep (it was taken at the substep's end): runs
      that touch them differ by up to ~1e-2 over 1 s at the default 5
      substeps, the old value's own error; `amp_lag` (off in `report-rig`)
      drives with its exact mean over each substep. Runs that stay inside
      the soft limits are unchanged, bit for bit.
    * v0, task spec: the contract (action scaling, observation row, reward,
      termination, autoreset) moved into Rust (`env-core/src/task.rs`), read
      by the single, vector and rig envs alike. Observations, rewards,
      terminations, causes and final observations are bit-identical to
      before for the same seeds (every task x observation option, single,
      next-step and same-step vector envs, checked). One fix: the applied
      command of a period that ends beyond the soft-limit switch is 0 (it
      was the amplifier's output when the cart crossed the switch inside the
      period's last substep); this changes the reward of that terminal step
      only.
    * v0, speed: the integrator's stage sines and cosines are rotated from
      the substep's start by division-free series (they were the same series
      with divisions, and a library call at every substep's start), and
      divisions by constants became multiplications by their reciprocals:
      values differ from before in the last bits. Checked against the
      reference path (the library's sine and cosine at every stage, true
      divisions) to 1e-9 over 10 s of closed loop with stick-slip and kicks
      (quantization off) and of a driven swing with every effect on
      (`env-core/tests/fast_path.rs`).
      With quantized sensors in closed loop, any rounding change grows at the
      upright pendulum's open-loop rate to the sensors' resolution within
      seconds: runs are statistically, not bitwise, those of before.
    * v0, later: `command_range`, a policy's box narrower than the
      amplifier's. Unset, every env is as before, bit for bit.
    * v0, Track: the observation ends with the reference's rate dx_ref/dt
      after x_ref (one entry more), so that it is Markov; the reward's
      tracking error scale is 0.05 m (was 0.25 m, under which PPO balanced
      but hardly followed the reference). Dynamics and the other entries are
      unchanged.
    * v0, Track, 2026-12-25: the reward's centre factor adds a wide error
      term, 0.5 min(((x - x_ref) / 0.25 m)^2, 1), to the 5 cm one, so that a
      policy lagging the reference by more than 5 cm is still pulled toward
      it (one of five fast-recipe seeds balanced and never followed, 0.20 m
      rms). Dynamics and observations are unchanged.
    * v0, SwingUp: the reward has a spin factor 1 - 0.5 min((theta_dot / 5
      rad/s)^2, 1) (PPO learned to spin the pendulum round without it).
    * v0, vector speed: vector envs step their rigs four at a time in vector
      arithmetic (`env-core/src/lanes.rs`), the scalar operations in the same
      order: every result is unchanged, bit for bit (checked against the
      scalar path in every branch of a substep, `env-core/tests/lanes.rs`).
    * v0, speed: each env's control period starts from the sine and cosine
      its last period ended on, rotated like every substep's (it called the
      library at each period's start): values differ from before in the
      last bits. Checked against the reference path to 1e-9 as above; over
      200 000 periods the remembered values stay within 1e-13 of the
      library's (`env-core/tests/fast_path.rs`). A reset starts from the
      library again, and vector envs still equal lone envs bit for bit.
"""


class CartPendEnv(NotCopyable, gym.Env):
    """Base of the cartpend environments (see the task classes for their cards)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    task_class: type[Task] = Task

    def __init__(self, **kwargs: Any):
        spec, self.render_mode = task_spec(type(self).__name__, self.task_class.kind, kwargs)
        self.task = self.task_class(spec)
        self._batch = make_batch(spec, 1, 0)
        self.action_space = spaces.Box(spec.action_low, spec.action_high, shape=(1,), dtype=np.float32)
        low, high = self.task.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._seeded = False
        self._view = EnvView(spec, self.metadata["render_fps"])
        self._step_one = self._batch.step_one
        if self.render_mode != "human" and type(self).step is CartPendEnv.step:
            # Without a window to draw, `step` is the Rust call itself: a
            # Python frame less per step, a tenth of a single env's step
            # time through gymnasium's wrappers. What it does is `step`'s
            # first line below.
            self.step = self._step_one

    # -- gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64):
            raise ValueError(f"seed: must be an int in [0, 2**64) or None, got {seed!r}")
        super().reset(seed=seed)
        if options:
            raise ValueError(f"options: none are supported, got {sorted(options)}")
        if seed is not None:
            self._batch.reset_env(0, int(seed))
        elif not self._seeded:
            self._batch.reset_env(0, int(self.np_random.integers(0, 2**63 - 1)))
        else:
            self._batch.reset_env(0, None)
        self._seeded = True
        if self.render_mode == "human":
            self.render()
        return self._batch.observation(0), {}

    def step(self, action):
        # (obs, reward, terminated, truncated, info), info naming the cause
        # at an episode's end: built in one call into Rust.
        out = self._step_one(action)
        if self.render_mode == "human":
            self.render()
        return out

    def render(self):
        b = self._batch
        x, _, theta, _ = b.state(0)
        return self._view.draw(self.render_mode, x, theta, b.applied(0), self.task.x_ref(b.time_s(0)))

    def close(self):
        self._view.close()

    # -- extras
    @property
    def profile(self):
        """The profile this environment runs (a copy; `cartpend.Profile`)."""
        return self._batch.profile

    @property
    def state(self) -> np.ndarray:
        """True state `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]` (float64)."""
        return np.array(self._batch.state(0))

    @property
    def reading(self) -> np.ndarray:
        """The measured reading `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]` (float64)
        behind the observation, whatever the observation option."""
        return np.array(self._batch.reading(0))

    @property
    def applied_command(self) -> float:
        """The command that reached the motor in the last period, A or V."""
        return self._batch.applied(0)

    @property
    def time_s(self) -> float:
        return self._batch.time_s(0)

    def kick(self, delta_theta_dot_rad_s: float) -> None:
        """Taps the pendulum now: its angular velocity jumps by the given amount."""
        self._batch.kick(0, float(delta_theta_dot_rad_s))


class BalanceEnv(CartPendEnv):
    __doc__ = (
        """
    ## Description

    The cart-pendulum rig of the report "Inverted Pendulum Demonstrator"
    (University of Groningen, 2019), simulated with its friction (viscous,
    Coulomb, stick-slip), motor and amplifier (current or voltage drive,
    saturation, dead zone, one-period delay), the +-0.5 m soft-limit switch
    and its sensors (encoder and ADC quantization, noise, filtered
    derivative), at 200 Hz. Every effect is switchable by name.

    The pendulum starts near upright (the report's case is theta = 0.2 rad,
    `initial_state="report"`). Keep it up and the cart near the centre, and
    recover from the kicks of the schedule.

    ## Observation space

    `Box((4,), float32)`, readings clipped to the bounds:

    | index | observation | unit | bounds |
    |---|---|---|---|
    | 0 | cart position x (0 = rail centre, + right) | m | +-1 (hard stops at +-0.77) |
    | 1 | cart velocity x_dot | m/s | +-10 |
    | 2 | pendulum angle theta (0 = upright) | rad | +-pi |
    | 3 | pendulum angular velocity theta_dot | rad/s | +-50 |

    With `observation="measured"` (default) these are the rig's sensor
    readings (encoder counts, ADC of the potentiometer, noise, angle offset,
    velocities by difference and the filtered derivative); with `"state"`
    the true state.
"""
        + _ACTION
        + """
    ## Reward

    Per step, in [0, 1] (1 = upright at the centre with no effort):

        r = (1 + cos theta) / 2
            * (1 - 0.5 * min((x / x_soft)^2, 1))
            * (1 - 0.1 * min((u / u_max)^2, 1))

    with x_soft = 0.5 m (the soft limit), u the command that reached the
    motor and u_max the amplifier range. It is computed on the true state.

    ## Starting state

    x, x_dot ~ U(-0.05, 0.05), theta ~ U(-0.2, 0.2) rad,
    theta_dot ~ U(-0.2, 0.2) rad/s (true state); `initial_state` changes it.

    ## Episode end

    * Termination: |theta| > `max_angle_rad` (default 0.5 rad), or the cart
      reaches the soft limit, |x| >= 0.5 m (true state).
    * Truncation: after `episode_length_s` (default 10 s = 2000 steps).

    Default kicks: +0.6 rad/s at 3 s and -0.6 rad/s at 6 s.

    ## Evaluation

    Results on this task are reported under one protocol (`cartpend.evaluate`,
    `cartpend eval`, docs/baselines.md): 20 starts drawn from |x0| <= 0.1 m,
    |x_dot0| <= 0.1 m/s, |theta0| <= 0.2 rad, |theta_dot0| <= 0.2 rad/s plus
    the report's 0.2 rad start, the default kicks, 30 s on the full default
    profile; success = never terminated, as k/n with its 95 % Wilson
    interval; rms theta, max |x| after 10 s and rms command over the runs
    that balanced; the report's LQR in the same runs.
"""
        + _OBSERVATION_OPTIONS
        + _COMMON_ARGS
        + """    | `max_angle_rad` | 0.5 | termination angle, rad |
"""
        + _VERSIONS
    )
    task_class = BalanceTask


class TrackEnv(CartPendEnv):
    __doc__ = (
        """
    ## Description

    The report's rig (see `BalanceEnv`), balancing while the cart follows a
    reference x_ref(t) = A sin(2 pi t / T) (report section 2.3: zero
    steady-state error in x), A = 0.2 m and T = 8 s by default.

    ## Observation space

    `Box((6,), float32)` with the default observation: x (m, +-1), x_dot
    (m/s, +-10), theta (rad, +-pi), theta_dot (rad/s, +-50) as in Balance
    (any observation option), then the reference x_ref(t) (m, in [-A, A])
    and its rate dx_ref/dt (m/s, in [-2 pi A / T, 2 pi A / T]): without
    the rate a rising and a falling reference look alike.
"""
        + _ACTION
        + """
    ## Reward

    Per step, in [0, 1]:

        r = (1 + cos theta) / 2
            * (1 - 0.5 * (min(((x - x_ref) / 0.05 m)^2, 1)
                          + 0.5 * min(((x - x_ref) / 0.25 m)^2, 1)))
            * (1 - 0.1 * min((u / u_max)^2, 1))

    on the true state, u the command that reached the motor.

    ## Starting state

    As Balance: x, x_dot ~ U(-0.05, 0.05), theta, theta_dot ~ U(-0.2, 0.2).

    ## Episode end

    * Termination: |theta| > `max_angle_rad` (0.5 rad) or |x| >= 0.5 m.
    * Truncation: after `episode_length_s` (default 20 s = 4000 steps).

    No kicks by default.
"""
        + _OBSERVATION_OPTIONS
        + _COMMON_ARGS
        + """    | `max_angle_rad` | 0.5 | termination angle, rad |
    | `reference_amplitude_m` | 0.2 | A, m (must be inside the soft limit) |
    | `reference_period_s` | 8.0 | T, s |
"""
        + _VERSIONS
    )
    task_class = TrackTask


class SwingUpEnv(CartPendEnv):
    __doc__ = (
        """
    ## Description

    The report's rig (see `BalanceEnv`), starting with the pendulum hanging
    down: swing it up within the +-0.5 m soft limits and balance it. The
    amplifier range limits the force, so it takes several swings.

    ## Observation space

    `Box((5,), float32)`:

    | index | observation | unit |
    |---|---|---|
    | 0 | cart position x | m (+-1) |
    | 1 | cart velocity x_dot | m/s (+-10) |
    | 2 | cos theta (1 = upright) | - |
    | 3 | sin theta | - |
    | 4 | theta_dot | rad/s (+-50) |

    measured (default) or true (`observation="state"`).
"""
        + _ACTION
        + """
    ## Reward

    Per step, in [0, 1]:

        r = (1 + cos theta) / 2
            * (1 - 0.5 * min((x / x_soft)^2, 1))
            * (1 - 0.1 * min((u / u_max)^2, 1))
            * (1 - 0.5 * min((theta_dot / 5 rad/s)^2, 1))

    on the true state; 0 hanging down, 1 upright at the centre and at rest.
    The last factor (DeepMind Control's "small velocity") makes spinning
    the pendulum round through the top pay half of holding it there.

    ## Starting state

    theta ~ U(pi - 0.05, pi + 0.05) rad (hanging), x, x_dot, theta_dot
    ~ U(-0.05, 0.05).

    ## Episode end

    * Termination: the cart reaches the soft limit, |x| >= 0.5 m. There is
      no angle limit.
    * Truncation: after `episode_length_s` (default 10 s = 2000 steps).

    No kicks by default.
"""
        + _OBSERVATION_OPTIONS
        + _COMMON_ARGS
        + _VERSIONS
    )
    task_class = SwingUpTask
