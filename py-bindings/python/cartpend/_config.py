"""Keyword arguments of the cartpend environments, checked and turned into a
`_core.Profile` plus the numbers a `_core.Batch` needs.

Single and vector environments share this, so both accept exactly the same
keywords and reject the same mistakes with the same messages.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

from cartpend import _core

#: Keywords every task accepts, with a one-line meaning (used in error messages).
COMMON_KWARGS = {
    "actuation": '"current" (A) or "voltage" (V); default: the profile\'s',
    "profile": "built-in name, path to a TOML file, dict shaped like one (or {'base': NAME, ...overrides}), or cartpend.Profile",
    "effects": "dict of catalog effect name -> bool, e.g. {'coulomb': False}",
    "params": "dict of dotted parameter path -> value, e.g. {'rig.cart_mass_kg': 1.4}",
    "randomize": "dict of dotted parameter path -> (low, high), drawn at every reset; key 'scale': {name: {'factor': (low, high), 'paths': [...]}}, one factor on several parameters",
    "observer_profile": "profile the observer's model comes from (as 'profile'; the one a deployed policy's observer is built on), default: the env's profile",
    "observation": '"measured" (sensors, default), "state" (true state), "history" (last readings and commands) or "estimate" (Kalman filter)',
    "history_length": 'readings and commands kept by observation="history": an int in [1, 1000] (default 4)',
    "action_units": '"normalized" ([-1, 1], default) or "physical" (A or V)',
    "command_range": "the command (A or V) a full action (+-1 normalized) gives: (0, the amplifier range], default the amplifier range",
    "episode_length_s": "episode length in seconds (truncation)",
    "max_episode_steps": "episode length in control periods (overrides episode_length_s)",
    "kicks": "sequence of (time_s, delta_theta_dot_rad_s) taps on the pendulum",
    "initial_state": '"report" (theta = 0.2 rad) or (low, high), each [x, x_dot, theta, theta_dot]',
    "render_mode": '"rgb_array", "human" or None',
}

ACTUATIONS = ("current", "voltage")
OBSERVATIONS = ("measured", "state", "history", "estimate")
MAX_HISTORY_LENGTH = 1000
#: The longest episode, s (the rig's longest run: a week), and in steps.
MAX_EPISODE_LENGTH_S = 7 * 24 * 3600.0
MAX_EPISODE_STEPS = 10**9
#: Where a start may lie, per state entry [x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]: x inside the
#: soft limit (checked against the profile's), the velocities inside the observation bounds (a start
#: the sensors cannot show is no start the rig can have), theta within a turn either way (SwingUp's
#: starts straddle pi). Kicks are bounded in Rust (env-core's scenario).
STATE_BOUNDS = (None, 10.0, 2 * math.pi, 50.0)
DEFAULT_HISTORY_LENGTH = 4


@dataclass
class TaskDefaults:
    """What differs between tasks: defaults and shape."""

    name: str
    episode_length_s: float
    initial_low: tuple
    initial_high: tuple
    kicks: tuple = ()
    max_angle_rad: float | None = 0.5
    layout: str = "raw"
    extra_kwargs: dict = field(default_factory=dict)


@dataclass
class EnvConfig:
    """Everything an environment needs, checked."""

    profile: Any
    actuation: str
    unit: str
    command_limit: float
    action_units: str
    action_low: float
    action_high: float
    action_scale: float
    observation: str
    layout: str
    initial_low: list
    initial_high: list
    kicks: list
    max_steps: int
    period_s: float
    x_limit_m: float
    rail_half_length_m: float
    max_angle_rad: float
    render_mode: str | None
    extra: dict
    history_length: int = DEFAULT_HISTORY_LENGTH
    #: the observer's model's profile (None: `profile`), in the env's drive
    observer_profile: Any = None
    #: the command a full action gives (A or V; the amplifier range unless narrowed)
    command_range: float | None = None


def _check_mapping(name: str, value: Any) -> Mapping:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{name}: must be a dict, got {type(value).__name__}")
    return value


def _number(field_name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        raise TypeError(f"{field_name}: must be a number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{field_name}: must be finite, got {v}")
    return v


def _history_length(value: Any) -> int:
    rng = f"an int in [1, {MAX_HISTORY_LENGTH}]"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"history_length: must be {rng}, got {value!r} ({type(value).__name__})")
    k = int(value)
    if not 1 <= k <= MAX_HISTORY_LENGTH:
        raise ValueError(f"history_length: must be {rng}, got {k}")
    return k


def load_profile(profile: Any) -> "_core.Profile":
    """A `_core.Profile` from a built-in name, a path, a dict or a Profile."""
    if isinstance(profile, _core.Profile):
        return profile.copy()
    if profile is None:
        return _core.Profile.builtin("report-rig")
    if isinstance(profile, Mapping):
        if "base" in profile:
            return _overlay(profile)
        return _core.Profile.from_dict(dict(profile))
    if isinstance(profile, (str, os.PathLike)):
        text = os.fspath(profile)
        if text in _core.Profile.builtin_names():
            return _core.Profile.builtin(text)
        if os.path.exists(text):
            return _core.Profile.from_path(text)
        raise ValueError(
            f"profile: {text!r} is neither a built-in profile "
            f"({', '.join(_core.Profile.builtin_names())}) nor an existing file"
        )
    raise TypeError(
        "profile: must be a built-in name, a path, a dict or a cartpend.Profile, "
        f"got {type(profile).__name__}"
    )


_OVERLAY_KEYS = ("base", "actuation", "rig", "effects", "randomize")


def _overlay(d: Mapping) -> "_core.Profile":
    """`{"base": NAME_OR_PATH, ...}`: the base profile with the dict's values set on top.

    Without `base`, a dict is read like a profile file: what it does not list
    is the report's value, and effects it does not list are off.
    """
    unknown = sorted(set(d) - set(_OVERLAY_KEYS))
    if unknown:
        raise ValueError(f"profile.{unknown[0]}: unknown key; allowed with base: {', '.join(_OVERLAY_KEYS)}")
    base = d["base"]
    if isinstance(base, Mapping):
        raise TypeError("profile.base: must be a built-in name, a path or a cartpend.Profile, not a dict")
    p = load_profile(base)
    if "actuation" in d:
        p.actuation = d["actuation"]
    for key, value in _check_mapping("profile.rig", d.get("rig")).items():
        p.set(f"rig.{key}", _number(f"profile.rig.{key}", value))
    for name, table in _check_mapping("profile.effects", d.get("effects")).items():
        for key, value in _check_mapping(f"profile.effects.{name}", table).items():
            if key == "on":
                if not isinstance(value, bool):
                    raise TypeError(f"profile.effects.{name}.on: must be True or False, got {value!r}")
                p.set_on(name, value)
            elif key != "reason":
                p.set(f"effects.{name}.{key}", _number(f"profile.effects.{name}.{key}", value))
    p.validate()  # across fields, after every change
    _set_randomize(p, "profile.randomize", d.get("randomize"))
    return p


def _set_randomize(profile, field: str, ranges: Any) -> None:
    """Sets `{path: (low, high)}` domain-randomization ranges on `profile`,
    and scale groups under the key `"scale"`: `{name: {"factor": (low, high),
    "paths": [path, ...]}}` (one factor per reset on every path, as
    `[randomize.scale.NAME]` in a profile); errors name `field[path]`."""
    for path, rng in _check_mapping(field, ranges).items():
        if path == "scale":
            _set_scales(profile, f"{field}['scale']", rng)
            continue
        try:
            low, high = rng
        except (TypeError, ValueError):
            raise TypeError(f"{field}[{path!r}]: must be a (low, high) pair, got {rng!r}") from None
        profile.set_randomize(path, _number(f"{field}[{path!r}][0]", low), _number(f"{field}[{path!r}][1]", high))


def _set_scales(profile, field: str, groups: Any) -> None:
    for name, g in _check_mapping(field, groups).items():
        gfield = f"{field}[{name!r}]"
        g = _check_mapping(gfield, g)
        unknown = sorted(set(g) - {"factor", "paths"})
        if unknown:
            raise ValueError(f"{gfield}[{unknown[0]!r}]: unknown key; allowed: 'factor', 'paths'")
        try:
            low, high = g["factor"]
        except (KeyError, TypeError, ValueError):
            raise TypeError(f"{gfield}['factor']: must be a (low, high) pair, got {g.get('factor')!r}") from None
        paths = g.get("paths")
        if not isinstance(paths, (list, tuple)) or not all(isinstance(p, str) for p in paths):
            raise TypeError(f"{gfield}['paths']: must be a list of dotted parameter paths, got {paths!r}")
        profile.set_randomize_scale(
            str(name), _number(f"{gfield}['factor'][0]", low), _number(f"{gfield}['factor'][1]", high), list(paths)
        )


def _observer_profile(value: Any, actuation: str) -> "_core.Profile | None":
    """The observer's profile, in the env's drive (the deployed rig's amplifier runs in the policy's mode)."""
    if value is None:
        return None
    try:
        p = load_profile(value)
    except (TypeError, ValueError) as e:
        msg = str(e)
        raise type(e)("observer_profile: " + (msg[len("profile: "):] if msg.startswith("profile: ") else msg)) from None
    p.actuation = actuation
    return p


def _initial_state(value: Any, defaults: TaskDefaults) -> tuple[list, list]:
    if value is None:
        return list(defaults.initial_low), list(defaults.initial_high)
    if isinstance(value, str):
        if value == "report":
            s = [0.0, 0.0, 0.2, 0.0]
            return s, list(s)
        raise ValueError(f'initial_state: must be "report" or (low, high), got {value!r}')
    try:
        low, high = value
        low, high = list(low), list(high)
    except (TypeError, ValueError):
        raise TypeError(
            "initial_state: must be \"report\" or (low, high), each [x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]"
        ) from None
    low = [_number(f"initial_state low[{i}]", v) for i, v in enumerate(low)]
    high = [_number(f"initial_state high[{i}]", v) for i, v in enumerate(high)]
    if len(low) != 4 or len(high) != 4:
        raise ValueError("initial_state: low and high must each have 4 entries [x, x_dot, theta, theta_dot]")
    for i in range(4):
        if low[i] > high[i]:
            raise ValueError(f"initial_state[{i}]: low {low[i]} must not exceed high {high[i]}")
    return low, high


def _check_initial_bounds(low: list, high: list, x_limit_m: float) -> None:
    """Issue 34: x = 100 m and x_dot = 50 m/s were accepted. x must lie inside the soft limit (a
    start beyond it ends at once), the rest within the observation bounds (`STATE_BOUNDS`)."""
    names = ("x_m", "x_dot_m_s", "theta_rad", "theta_dot_rad_s")
    for i, (name, bound) in enumerate(zip(names, STATE_BOUNDS)):
        inside = (lambda v: abs(v) < x_limit_m) if bound is None else (lambda v, b=bound: abs(v) <= b)
        for side, v in (("low", low[i]), ("high", high[i])):
            if not inside(v):
                rng = f"(-{x_limit_m}, {x_limit_m}) m (inside the soft limit)" if bound is None else f"[-{bound:.6g}, {bound:.6g}]"
                raise ValueError(f"initial_state {side}[{i}] ({name}): must be in {rng}, got {v}")


def _kicks(value: Any) -> list:
    if value is None:
        return []
    out = []
    try:
        items = list(value)
    except TypeError:
        raise TypeError("kicks: must be a sequence of (time_s, delta_theta_dot_rad_s) pairs") from None
    for i, k in enumerate(items):
        if isinstance(k, Mapping):
            t, d = k.get("time_s"), k.get("delta_theta_dot_rad_s")
        else:
            try:
                t, d = k
            except (TypeError, ValueError):
                raise TypeError(f"kicks[{i}]: must be a (time_s, delta_theta_dot_rad_s) pair, got {k!r}") from None
        t = _number(f"kicks[{i}].time_s", t)
        d = _number(f"kicks[{i}].delta_theta_dot_rad_s", d)
        if t < 0:
            raise ValueError(f"kicks[{i}].time_s: must be >= 0 s, got {t}")
        out.append((t, d))
    return out


def _command_range(value: Any, limit: float, unit: str) -> float:
    """The policy's command range: a narrower box than the amplifier's, for learners whose
    exploration noise is a fraction of the box (SAC on the voltage drive: +-36 V against the
    LQR's 4 V rms). The amplifier, the reward and the observer keep the amplifier range."""
    if value is None:
        return limit
    r = _number("command_range", value)
    if not 0 < r <= limit:
        raise ValueError(f"command_range: must be in (0, {limit}] {unit} (the amplifier range), got {r}")
    return r


def build_config(env_name: str, defaults: TaskDefaults, kwargs: dict) -> EnvConfig:
    """Checks every keyword and builds the configuration (TypeError on unknown ones)."""
    allowed = dict(COMMON_KWARGS)
    allowed.update(defaults.extra_kwargs)
    if defaults.max_angle_rad is not None:
        allowed["max_angle_rad"] = "termination angle |theta|, rad"
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise TypeError(
            f"{env_name}: unknown keyword argument(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )

    profile = load_profile(kwargs.get("profile"))
    actuation = kwargs.get("actuation")
    if actuation is not None:
        if actuation not in ACTUATIONS:
            raise ValueError(f"actuation: must be one of {', '.join(map(repr, ACTUATIONS))}, got {actuation!r}")
        profile.actuation = actuation
    actuation = profile.actuation
    if actuation not in ACTUATIONS:
        raise ValueError(
            f"actuation: the environments drive the amplifier, so it must be one of "
            f"{', '.join(map(repr, ACTUATIONS))}; the profile says {actuation!r}"
        )

    for name, on in _check_mapping("effects", kwargs.get("effects")).items():
        if not isinstance(on, bool):
            raise TypeError(f"effects[{name!r}]: must be True or False, got {on!r}")
        profile.set_on(name, on)
    for path, value in _check_mapping("params", kwargs.get("params")).items():
        profile.set(path, _number(f"params[{path!r}]", value))
    # After every change, so that their order does not matter.
    profile.validate()
    _set_randomize(profile, "randomize", kwargs.get("randomize"))

    if actuation == "current":
        limit, unit = profile.get("effects.saturation.max_current_a"), "A"
    else:
        limit, unit = profile.get("effects.saturation.max_voltage_v"), "V"

    command_range = _command_range(kwargs.get("command_range"), limit, unit)
    action_units = kwargs.get("action_units", "normalized")
    if action_units == "normalized":
        low, high, scale = -1.0, 1.0, command_range
    elif action_units == "physical":
        low, high, scale = -command_range, command_range, 1.0
    else:
        raise ValueError(f'action_units: must be "normalized" or "physical", got {action_units!r}')

    observation = kwargs.get("observation", "measured")
    if not isinstance(observation, str) or observation not in OBSERVATIONS:
        raise ValueError(f'observation: must be "measured" or "state" or "history" or "estimate", got {observation!r}')
    history_length = _history_length(kwargs.get("history_length", DEFAULT_HISTORY_LENGTH))

    render_mode = kwargs.get("render_mode")
    if render_mode not in (None, "rgb_array", "human"):
        raise ValueError(f'render_mode: must be None, "rgb_array" or "human", got {render_mode!r}')

    period_s = profile.get("rig.control_period_s")
    if kwargs.get("max_episode_steps") is not None:
        m = kwargs["max_episode_steps"]
        if isinstance(m, bool) or not isinstance(m, int) and not hasattr(m, "__index__"):
            raise TypeError(f"max_episode_steps: must be an int, got {type(m).__name__}")
        max_steps = int(m)
        if not 1 <= max_steps <= MAX_EPISODE_STEPS:
            raise ValueError(f"max_episode_steps: must be in [1, {MAX_EPISODE_STEPS}], got {max_steps}")
    else:
        length = _number("episode_length_s", kwargs.get("episode_length_s", defaults.episode_length_s))
        if not 0 < length <= MAX_EPISODE_LENGTH_S:
            raise ValueError(f"episode_length_s: must be in (0, {MAX_EPISODE_LENGTH_S:.0f}] s (a week, the rig's longest run), got {length}")
        max_steps = max(1, int(round(length / period_s)))

    max_angle = math.inf
    if defaults.max_angle_rad is not None:
        max_angle = _number("max_angle_rad", kwargs.get("max_angle_rad", defaults.max_angle_rad))
        if not 0 < max_angle <= math.pi:
            raise ValueError(f"max_angle_rad: must be in (0, pi] rad, got {max_angle}")

    initial_low, initial_high = _initial_state(kwargs.get("initial_state"), defaults)
    _check_initial_bounds(initial_low, initial_high, profile.get("effects.soft_limit.soft_limit_m"))
    kicks = _kicks(kwargs["kicks"] if "kicks" in kwargs else defaults.kicks)

    extra = {k: kwargs[k] for k in defaults.extra_kwargs if k in kwargs}
    observer_profile = _observer_profile(kwargs.get("observer_profile"), actuation)

    return EnvConfig(
        profile=profile,
        actuation=actuation,
        unit=unit,
        command_limit=limit,
        action_units=action_units,
        action_low=low,
        action_high=high,
        action_scale=scale,
        command_range=command_range,
        observation=observation,
        layout=defaults.layout,
        initial_low=initial_low,
        initial_high=initial_high,
        kicks=kicks,
        max_steps=max_steps,
        period_s=period_s,
        x_limit_m=profile.get("effects.soft_limit.soft_limit_m"),
        rail_half_length_m=profile.get("rig.rail_half_length_m"),
        max_angle_rad=max_angle,
        render_mode=render_mode,
        observer_profile=observer_profile,
        extra=extra,
        history_length=history_length,
    )


def make_batch(spec: "_core.TaskSpec", num_envs: int, seed: int, autoreset: str = "off") -> "_core.Batch":
    """`num_envs` envs of `spec` in Rust, env i seeded `seed + i`."""
    return _core.Batch(spec, num_envs, seed, autoreset)


class NotCopyable:
    """Mixin of the envs: pickling or copying one is refused with a clear error (issue 34: a
    bare "cannot pickle 'builtins.Batch' object"). Their state (the Rust batch, its random
    streams and filters, a rig session) lives outside Python and cannot be copied faithfully;
    a copy that silently restarted would be worse than none."""

    def __reduce_ex__(self, protocol):
        raise TypeError(
            f"{type(self).__name__}: cartpend environments cannot be pickled or copied (their state lives in Rust); "
            f"make a new one instead, e.g. gym.make(env.spec.id, **env.spec.kwargs), or pickle the function that "
            f"makes it (as SubprocVecEnv and Ray do)"
        )

    def __copy__(self):
        self.__reduce_ex__(2)

    def __deepcopy__(self, memo):
        self.__reduce_ex__(2)
