"""`cartpend train`: train a stable-baselines3 policy on the vector env, then compare it with LQR."""

from __future__ import annotations

import json
from pathlib import Path

NAME = "train"
HELP = "train PPO or SAC on a cartpend task (vector env), save it, evaluate it against LQR"
DESCRIPTION = (
    "Train a stable-baselines3 policy on the Rust-batched vector environment with a progress bar, "
    "save MODEL.zip and MODEL.json (what `cartpend bench --policy` needs), then run it and the "
    "report's LQR from 0.2 rad on the full default profile and print both rows."
)

TASKS = {"balance": "cartpend/Balance-v0", "track": "cartpend/Track-v0", "swingup": "cartpend/SwingUp-v0"}


def add_arguments(p) -> None:
    p.add_argument("--algo", choices=["ppo", "sac"], default="ppo", help="algorithm (default: ppo)")
    p.add_argument("--task", choices=sorted(TASKS), default="balance", help="task (default: balance)")
    p.add_argument("--actuation", choices=["current", "voltage"], default="current", help="drive mode (default: current)")
    p.add_argument("--steps", type=int, default=100_000, help="training env-steps (default: 100000)")
    p.add_argument("--n-envs", type=int, default=16, help="parallel environments (default: 16)")
    p.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    p.add_argument("--out", default="out/policy.zip", help="model path (default: out/policy.zip)")
    p.add_argument("--eval-seeds", type=int, default=3, help="seeds of the evaluation against LQR (default: 3)")
    p.add_argument("--eval-seconds", type=float, default=30.0, help="length of each evaluation run, s (default: 30)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    if args.steps < 1:
        raise ValueError(f"--steps: must be >= 1, got {args.steps}")
    if args.n_envs < 1:
        raise ValueError(f"--n-envs: must be >= 1, got {args.n_envs}")
    import stable_baselines3 as sb3

    from cartpend import benchmark
    from cartpend.sb3 import make_vec_env

    env_id = TASKS[args.task]
    env_kwargs = {"actuation": args.actuation}
    venv = make_vec_env(env_id, n_envs=args.n_envs, seed=args.seed, **env_kwargs)
    algo = {"ppo": sb3.PPO, "sac": sb3.SAC}[args.algo]
    extra = {"n_steps": max(16, 2048 // args.n_envs)} if args.algo == "ppo" else {}
    model = algo("MlpPolicy", venv, seed=args.seed, device="cpu", verbose=0, **extra)
    model.learn(total_timesteps=args.steps, progress_bar=not args.quiet)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    meta = {"algo": args.algo, "env_id": env_id, "task": args.task, "actuation": args.actuation,
            "env_kwargs": env_kwargs, "steps": args.steps, "seed": args.seed}
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2))
    venv.close()
    print(f"saved {out} and {out.with_suffix('.json')}")
    lqr = "lqr-current-deadzone" if args.actuation == "current" else "lqr-voltage-filtered"
    spec = benchmark.Spec(actuations=[args.actuation], controllers=[lqr], policies=[str(out)], variants=["full"],
                          seeds=list(range(args.eval_seeds)), seconds=args.eval_seconds)
    results = benchmark.run(spec, progress=not args.quiet)
    print(benchmark.markdown_table(benchmark.aggregate([r.row for r in results])), end="")
    return 0
