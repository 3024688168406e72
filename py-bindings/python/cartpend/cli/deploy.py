"""`cartpend deploy`: run a policy on a rig (or the virtual rig) at 200 Hz, with safety stops and a log."""

from __future__ import annotations

import argparse
import contextlib
import signal
import tempfile
from pathlib import Path

import numpy as np

from cartpend import _core
from cartpend._config import load_profile
from cartpend.cli._forward import forward
from cartpend.policies import PythonPolicy, export_policy, load
from cartpend.rig_env import ENCODER_COUNTS, MAX_MISSES, SENSOR_TIMEOUT_PERIODS

NAME = "deploy"
HELP = "run a policy (lqr, a model.zip from `cartpend train`, a policy.json from `cartpend export`) on a rig at 200 Hz; write the log"
DESCRIPTION = (
    "Run a policy on the rig behind --rig (udp://HOST:PORT or serial:///dev/ttyACM0) for --seconds, "
    "printing live status and writing an append-only, crash-safe log (`cartpend log export LOG --csv OUT`); "
    "exit status 0 when the run completed, 2 when a safety stop ended it. "
    "Rust policies (lqr, Table 7 case names, POLICY.json) run in `cartpend-rig`. A stable-baselines3 MLP "
    "model (PPO or SAC MlpPolicy) is exported on the fly (`cartpend export`) and runs there too, with no "
    "Python in the 200 Hz loop; --python-policy calls the model's `predict` from the loop instead (for "
    "models that cannot be exported), with its VecNormalize statistics applied. "
    "Try it on `cartpend virtual-rig --udp 127.0.0.1:9000`."
)


def add_arguments(p) -> None:
    p.add_argument("--policy", default="lqr",
                   help="lqr, a Table 7 case name, MODEL.zip saved by `cartpend train`, or POLICY.json from `cartpend export` (default: lqr)")
    p.add_argument("--python-policy", action="store_true",
                   help="MODEL.zip only: call the SB3 model from the loop through Python instead of exporting it to Rust")
    p.add_argument("--rig", required=True, help="udp://127.0.0.1:PORT or serial:///dev/ttyACM0")
    p.add_argument("--seconds", type=float, default=60.0, help="run length, s (default: 60)")
    p.add_argument("--log", default="run.log", help="log file (default: run.log)")
    p.add_argument("--profile", default="report-rig", help="profile the raw scales and limits come from (default: report-rig)")
    p.add_argument("--angle-range", type=float, default=0.5, help="stop when |theta| passes this, rad (default: 0.5)")
    p.add_argument("--track-sine", metavar="AMPLITUDE_M,PERIOD_S",
                   help="lqr and Table 7 cases: balance about a cart set-point moving as AMPLITUDE_M sin(2 pi t / PERIOD_S), "
                        "ramped in over the first period (e.g. 0.15,1.5: the pendulum swings fast enough for "
                        "`cartpend sysid` to see pivot damping)")
    p.add_argument("--status-every", type=float, default=0.5, help="live status interval, s; 0 = quiet (default: 0.5)")
    p.add_argument("--startup", action="store_true", help="run the start-up sequence first")
    p.add_argument("--homing", choices=("switches", "configured"), default="switches",
                   help="start-up: find the encoder zero midway between the soft-limit switches, or take --encoder-zero (default: switches)")
    p.add_argument("--encoder-zero", type=int, default=0, metavar="COUNTS",
                   help="encoder count at the track centre, used without homing (default: 0)")
    p.add_argument("--sensor-timeout-periods", type=int, default=3, help="stop when no sensor frame came for this many periods (default: 3)")
    p.add_argument("--max-misses", type=int, default=5, help="stop when more deadlines than this are missed in a row (default: 5)")
    p.add_argument("--live", metavar="ADDR:PORT",
                   help="stream the run live to Foxglove from a WebSocket server at ADDR:PORT (127.0.0.1:8765: this machine "
                        "only; 0.0.0.0:8765: every interface), on the channels of `cartpend log export --mcap`; "
                        "the 200 Hz loop never waits on it")
    keys = p.add_mutually_exclusive_group()
    keys.add_argument("--key", metavar="PATH",
                      help="the session key's file, from `cartpend-rig keygen` (mode 0600; default: $CARTPEND_RIG_KEY, "
                           "else ~/.config/cartpend/rig.key)")
    keys.add_argument("--unsigned", action="store_true",
                      help="no signing: a rig on a private cable, started with --unsigned too")


def loop_ready_model(path: str):
    """The policy bundle at `path` (`cartpend.policies.load`: model and its
    normalisation), made ready to be called from the 200 Hz loop.

    One torch thread: a small MLP gains nothing from intra-op threads, and
    on a small host they compete for cores with the loop's spin-wait and
    stretch the command latency (one 20 s run each on a 2-core VM: max
    latency 17 ms with the default thread count, 7 ms with one). And the
    first inference of a torch model is many times slower than the rest:
    it is paid here, before the loop starts, not in its first cycle.
    """
    import torch  # the optional [sb3] extra: only --python-policy needs it

    pol = load(path)
    torch.set_num_threads(1)
    pol.predict(np.zeros(pol.model.observation_space.shape, dtype=np.float32))
    return pol


def _python_policy(path: str, profile: str):
    """The SB3 model at `path` as a loop callable, behind its training pipeline
    (bounds, layout, VecNormalize statistics, action scaling)."""
    pol = loop_ready_model(path)
    rig_drive = load_profile(profile).actuation
    if rig_drive != pol.actuation:
        raise ValueError(f"actuation: the model was trained for the {pol.actuation} drive, "
                         f"profile {profile} drives the amplifier in {rig_drive} mode")
    return PythonPolicy(pol)


def _rig_argv(args, policy: str) -> list[str]:
    argv = ["deploy", "--policy", policy, "--rig", args.rig, "--seconds", str(args.seconds), "--log", args.log,
            "--profile", args.profile, "--angle-range", str(args.angle_range), "--status-every", str(args.status_every),
            "--sensor-timeout-periods", str(args.sensor_timeout_periods), "--max-misses", str(args.max_misses),
            "--homing", args.homing, f"--encoder-zero={args.encoder_zero}"]
    argv += ["--startup"] if args.startup else []
    argv += [f"--key={args.key}"] if args.key else []
    argv += ["--unsigned"] if args.unsigned else []
    argv += [f"--live={args.live}"] if args.live else []
    return argv + ([f"--track-sine={args.track_sine}"] if args.track_sine else [])


def _exported(path: str, tmp: str) -> str:
    """The MLP model at `path` exported to a file in `tmp`; a model that is not one says how to run it anyway."""
    try:
        return str(export_policy(path, Path(tmp) / (Path(path).stem + ".policy.json")))
    except ValueError as e:
        raise ValueError(f"{e}\n(to run a model that cannot be exported, add --python-policy)") from None


#: Signals that stop a `--python-policy` run safely (the STOP record, command zero), as Ctrl-C does:
#: their default would end Python with the motor's last command latched (issue 34: SIGTERM, SIGHUP,
#: `timeout 8`). SIGINT is Python's KeyboardInterrupt already.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGALRM, signal.SIGUSR1)


def _raise_interrupt(signum, _frame):
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def stopping_on_signals():
    """While the Rust loop runs a Python policy, each of `STOP_SIGNALS` is raised as
    KeyboardInterrupt where the loop's watcher checks Python's signals (every few ms), which
    stops the loop safely. A signal ignored here (a shell's nohup) stays ignored."""
    old = {s: signal.signal(s, _raise_interrupt) for s in STOP_SIGNALS if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


#: The loop's integer options and their ranges (`cartpend-rig deploy`'s and RigEnv's), checked here
#: for every route: with --python-policy they went to the binding unchecked, where --max-misses
#: 5000000000 was pyo3's bare OverflowError naming no option.
INTEGER_OPTIONS = (("--max-misses", "max_misses", MAX_MISSES, "deadlines in a row"),
                   ("--sensor-timeout-periods", "sensor_timeout_periods", SENSOR_TIMEOUT_PERIODS, "periods"),
                   ("--encoder-zero", "encoder_zero", ENCODER_COUNTS, "counts (the wire's i32)"))


def check_integer_options(args) -> None:
    """Each of `INTEGER_OPTIONS` in its range, or a ValueError naming the option (main() prints it
    and returns 2, as for the other bad values; argparse has already made each an int)."""
    for option, attr, (low, high), unit in INTEGER_OPTIONS:
        value = getattr(args, attr)
        if not low <= value <= high:
            raise ValueError(f"{option}: must be in [{low}, {high}] {unit}, got {value}")


def run(args) -> int:
    check_integer_options(args)
    if args.python_policy and not args.policy.endswith(".zip"):
        raise ValueError(f"--python-policy: only for a MODEL.zip, got --policy {args.policy}")
    if args.track_sine and args.policy.endswith(".zip"):
        raise ValueError("--track-sine: is for lqr and the Table 7 cases; a trained model tracks its own task's reference")
    if not args.policy.endswith(".zip"):
        return forward("cartpend-rig", _rig_argv(args, args.policy))
    if not args.python_policy:
        with tempfile.TemporaryDirectory(prefix="cartpend-deploy-") as tmp:
            return forward("cartpend-rig", _rig_argv(args, _exported(args.policy, tmp)))
    pol = _python_policy(args.policy, args.profile)
    with stopping_on_signals():
        rep = _core.deploy_policy(args.rig, args.seconds, args.log, pol,
                                  name=args.policy, range_rad=args.angle_range, profile=args.profile,
                                  status_every_s=args.status_every, startup=args.startup,
                                  homing=args.homing, encoder_zero_counts=args.encoder_zero,
                                  sensor_timeout_periods=args.sensor_timeout_periods, max_misses=args.max_misses,
                                  key=args.key, unsigned=args.unsigned, live=args.live)
    for line in rep["summary"]:
        print(line)
    return 2 if rep["safety_stop"] else 0  # as cartpend-rig deploy: 2 = a safety stop ended the run
