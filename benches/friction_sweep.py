"""Balance policies and the report's LQR on rigs whose rail friction is scaled: the protocol, not one start.

    .venv/bin/python benches/friction_sweep.py POLICY.zip [POLICY.zip ...] [--factors 1.0 1.3 1.5 1.6]
        [--starts 20] [--out out/friction_sweep]

For each factor f the rig is `report-rig` with its breakaway, Coulomb and
viscous rail friction multiplied by f (the three together, as the default
randomization's scale group draws them). Every policy and the drive's LQR
run the Balance protocol there (`cartpend.evaluate`: the report's start and
`--starts` random ones, the protocol's kicks, 30 s, seed 0: the same runs
for every controller). A policy's observer is built on its training
profile, as deployed. The transfer check (`benches/transfer.py`) runs one
start without kicks; this asks the harder question, how the success rate
falls with the friction.

It prints and writes `friction_sweep.md` and `friction_sweep.json`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: the rail's friction parameters one factor scales (breakaway first: a profile keeps breakaway >= Coulomb)
RAIL_FRICTION = ("effects.stiction.breakaway_n", "effects.coulomb.coulomb_n", "effects.viscous.rail_viscous_n_s_per_m")


def rig_with_friction(factor: float, actuation: str):
    """report-rig in `actuation` mode with the rail friction scaled by `factor`."""
    from cartpend._config import load_profile

    rig = load_profile("report-rig")
    rig.actuation = actuation
    values = {p: rig.get(p) for p in RAIL_FRICTION}
    order = RAIL_FRICTION if factor >= 1.0 else tuple(reversed(RAIL_FRICTION))
    for p in order:
        rig.set(p, factor * values[p])
    return rig


def _cell(row) -> str:
    if row.successes == 0:
        return f"0/{row.runs}"
    return f"{row.successes}/{row.runs}, {row.rms_theta_rad:.4f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policies", nargs="+", help="Balance policy bundles (MODEL.zip), all of one drive")
    ap.add_argument("--factors", type=float, nargs="+", default=[1.0, 1.3, 1.5, 1.6], help="rail friction factors (default: 1.0 1.3 1.5 1.6)")
    ap.add_argument("--starts", type=int, default=20, help="random starts per factor, plus the report's (default: 20)")
    ap.add_argument("--out", default="out/friction_sweep", help="output folder (default: out/friction_sweep)")
    args = ap.parse_args(argv)
    for f in args.factors:
        if not 0.0 < f <= 10.0:
            ap.error(f"--factors: each must be in (0, 10], got {f}")
    if args.starts < 1:
        ap.error(f"--starts: must be >= 1, got {args.starts}")

    from cartpend import evaluate as ev
    from cartpend import policies as policy_mod

    policies = [policy_mod.load(p) for p in args.policies]
    drives = {p.actuation for p in policies}
    if len(drives) != 1:
        ap.error(f"policies: all must be of one drive, got {sorted(drives)}")
    actuation = drives.pop()
    protocol = ev.Protocol(starts=args.starts)
    names = [p.name for p in policies] + [policy_mod.LQR_BY_ACTUATION[actuation]]
    table: dict[str, dict] = {}  # factor -> controller name -> Row
    for f in args.factors:
        rig = rig_with_friction(f, actuation)
        rows = {}
        for i, pol in enumerate(policies):
            got = ev.evaluate(pol, protocol, profile=rig, lqr=(i == len(policies) - 1))
            rows[pol.name] = got[0]
            if len(got) > 1:
                rows[names[-1]] = got[1]
        table[f"{f:g}"] = rows
        print(f"friction x {f:g}: " + "; ".join(f"{n} {_cell(rows[n])}" for n in names), flush=True)

    head = "| rail friction x | " + " | ".join(names) + " |\n|---|" + "---|" * len(names) + "\n"
    body = "".join(f"| {f} | " + " | ".join(_cell(rows[n]) for n in names) + " |\n" for f, rows in table.items())
    md = (f"Balance protocol ({args.starts} random starts + the report's, kicks, 30 s, seed 0) on {actuation}-drive "
          f"report-rig with its rail friction scaled; cells: success, rms theta rad of the runs that balanced.\n\n"
          + head + body)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "friction_sweep.md").write_text(md)
    rows_json = {f: {n: r.to_dict() for n, r in rows.items()} for f, rows in table.items()}
    (out / "friction_sweep.json").write_text(json.dumps({"protocol": protocol.__dict__, "actuation": actuation, "rows": rows_json},
                                                        indent=1, default=list))
    print("\n" + md + f"\nwrote {out / 'friction_sweep.md'}, {out / 'friction_sweep.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
