"""`cartpend eval`: the evaluation protocol on a policy (or an LQR), beside the report's LQR."""

from __future__ import annotations

import json
import math
from pathlib import Path

from cartpend import evaluate as ev
from cartpend._files import refuse_inputs, write_atomically
from cartpend import policies

NAME = "eval"
HELP = "evaluate a trained policy or an LQR under the protocol: random starts, kicks, success rate with its 95%% interval"
DESCRIPTION = (
    "Run the evaluation protocol (cartpend.evaluate): random starts from a stated box plus the report's "
    "0.2 rad start, kicks, 30 s on the full default profile; success k/n with its 95 % Wilson interval, "
    "rms theta, max |x| after 10 s and rms command over the runs that balanced (Track: also rms x - x_ref). "
    "The task's designed controller (Balance: the drive's report LQR; Track: the tracking LQI, "
    "lqi-track-current / lqi-track-voltage; SwingUp: the energy swing-up, swingup-energy-current / swingup-energy-voltage) runs in the same runs (same starts, kicks and noise seeds) "
    "unless --no-lqr. POLICY is a MODEL.zip written by `cartpend train` (or any SB3 zip; needs the [sb3] extra), "
    "its exported POLICY.json (`cartpend export`: run by the Rust MLP, as on the rig; no torch needed), or a "
    "controller name (lqr, lqr-current-deadzone, lqi-track-current, swingup-energy-current, ...)."
)


def add_arguments(p) -> None:
    p.add_argument("policy", metavar="POLICY", help="MODEL.zip, POLICY.json, or lqr / a controller name (cartpend bench lists them; lqi-track-current, lqi-track-voltage, swingup-energy-current, swingup-energy-voltage with --actuation voltage)")
    p.add_argument("--task", choices=["balance", "track", "swingup"], default=None, help="task (default: the model's, or balance)")
    p.add_argument("--actuation", choices=["current", "voltage"], default=None, help="drive, for an LQR name (default: current)")
    p.add_argument("--profile", default=None, help="rig profile: built-in name or TOML path (default: report-rig)")
    p.add_argument("--starts", type=int, default=None, help="random starts (default: 20 for balance)")
    p.add_argument("--seconds", type=float, default=None, help="length of each run, s (default: 30 for balance)")
    p.add_argument("--seed", type=int, default=0, help="protocol seed: starts and noise (default: 0, the published one)")
    p.add_argument("--no-kicks", action="store_true", help="no kicks")
    p.add_argument("--no-lqr", action="store_true", help="leave out the designed controller's row")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the rows and the protocol as JSON")


def _protocol(args, task: str):
    over = {"seed": args.seed}
    if args.starts is not None:
        if args.starts < 1:
            raise ValueError(f"--starts: must be >= 1, got {args.starts}")
        over["starts"] = args.starts
    if args.seconds is not None:
        if not (math.isfinite(args.seconds) and 0 < args.seconds <= 3600):
            raise ValueError(f"--seconds: must be in (0, 3600] s, got {args.seconds}")
        over["seconds"] = args.seconds
    if args.seed < 0:
        raise ValueError(f"--seed: must be >= 0, got {args.seed}")
    if args.no_kicks:
        over["kicks"] = ()
    return ev.Protocol.for_task(task, **over)


def _refuse_inputs(args) -> None:
    """--json must not name the policy file, its meta or the profile (it would be overwritten)."""
    if not args.json:
        return
    inputs = {"the --profile file": args.profile if args.profile and Path(args.profile).exists() else None}
    if not policies.is_controller_name(args.policy):
        inputs["the policy"] = args.policy
        inputs["the policy's meta file"] = policies.meta_path(args.policy) if args.policy.endswith(".zip") else None
    refuse_inputs(args.json, inputs, "--json")


def run(args) -> int:
    _refuse_inputs(args)
    target = args.policy
    if not policies.is_controller_name(target):
        target = policies.load(target)
        if args.actuation and args.actuation != target.actuation:
            raise ValueError(f"--actuation: the model was trained for {target.actuation} drive, not {args.actuation}")
    task = args.task or policies.task_of(target)
    protocol = _protocol(args, task)
    rows = ev.evaluate(target, protocol, profile=args.profile, lqr=not args.no_lqr, actuation=args.actuation)
    print(ev.markdown(rows, protocol), end="")
    if args.json:
        write_atomically(args.json, json.dumps({"protocol": protocol.to_dict(), "rows": [r.to_dict() for r in rows]},
                                               indent=2, default=float))
        print(f"wrote {args.json}")
    return 0
