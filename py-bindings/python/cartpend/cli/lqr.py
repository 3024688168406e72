"""`cartpend lqr`: the report's discrete LQR design."""

from __future__ import annotations

import json

from cartpend.policies import lqr_design

NAME = "lqr"
HELP = "design a discrete LQR on the report's ZOH model; print K and eigenvalues"
DESCRIPTION = (
    "Discretize the report's linear model (eq. 26 for current drive, force input; eq. 28 for "
    "voltage) with a zero-order hold at the profile's Ts, solve the discrete Riccati equation, "
    "print the gain K (u = -K x) and the open- and closed-loop eigenvalues. "
    "`--q 55,1,580,1 --r 1` gives the report's best controller (Table 7)."
)


def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--q: expected 4 comma-separated numbers, got {text!r}") from None
    if len(vals) != 4:
        raise ValueError(f"--q: expected 4 weights (x, x_dot, theta, theta_dot), got {len(vals)}")
    return vals


def add_arguments(p) -> None:
    p.add_argument("--actuation", choices=["current", "voltage"], default="current", help="drive mode (default: current)")
    p.add_argument("--q", default="55,1,580,1", help="state weights q_x,q_xdot,q_theta,q_thetadot (default: 55,1,580,1)")
    p.add_argument("--r", type=float, default=1.0, help="input weight R (default: 1)")
    p.add_argument("--profile", default=None, help="rig profile: built-in name or TOML path (default: report-rig)")
    p.add_argument("--json", action="store_true", help="print the design as JSON")


def _fmt(eigs: list[dict]) -> str:
    return ", ".join(f"{e['re']:.4f}" + (f"{e['im']:+.4f}j" if abs(e["im"]) > 1e-12 else "") for e in eigs)


def run(args) -> int:
    d = lqr_design(args.actuation, _floats(args.q), args.r, args.profile)
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"actuation {d['actuation']} (input in {d['input_unit']}), Ts = {d['sample_time_s']} s, Q = diag{tuple(d['q_diag'])}, R = {d['r']}")
    print("K = [" + " ".join(f"{k:.4f}" for k in d["k"]) + "]")
    print("open loop, continuous: " + _fmt(d["open_loop_continuous"]))
    print("open loop, discrete:   " + _fmt(d["open_loop_discrete"]))
    print("closed loop, discrete: " + _fmt(d["closed_loop_discrete"]))
    return 0
