"""Steps per second of cartpend's Python environments against their peers.

    .venv/bin/python benches/python_envs.py [--seconds 1] [--rounds 3] [--json out.json]

Measures, in one run on this machine:

* `cartpend/Balance-v0` (default profile `report-rig`: every effect it has
  on stays on) through `gymnasium.make`, and through `gymnasium.make_vec`
  (vector_entry_point: the Rust batch) at N = 64, 1024, 4096;
* gymnasium's `CartPole-v1` through `gymnasium.make`;
* gymnasium's numpy `CartPoleVectorEnv` at the same N;
* EnvPool's `CartPole-v1` with 2 threads at the same N, if `import envpool`
  works (it is not a dependency of cartpend; `make bench-py` tries to
  install it).

Each figure is environment steps per second (a vector step of N envs counts
N), episodes reset as they end (the vector envs autoreset). Every figure is
measured `--rounds` times, the rounds interleaved across all candidates so
that a burst of load on a shared machine hits ours and the peers alike; the
best round is reported. Ratios are ours / peer. Targets (issue 14): single
>= 5x gymnasium's CartPole-v1; vector N=4096 >= 5x EnvPool's CartPole and
>= 5 M steps/s; vector N=64 >= 2 M steps/s.

Our environments truncate by themselves (no TimeLimit wrapper); the
`+ TimeLimit` line gives ours the exact wrapper stack of CartPole-v1.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import numpy as np

import cartpend  # noqa: F401  (registers the environments)

SIZES = (64, 1024, 4096)


def timed(step, seconds: float, per_call: int) -> float:
    """Calls `step` for about `seconds`; env-steps per second."""
    calls, start = 0, time.perf_counter()
    batch = max(1, int(2000 / per_call))
    while True:
        for _ in range(batch):
            step()
        calls += batch
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * per_call / elapsed


def single_runner(env_id: str, actions: list, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    n = len(actions)
    state = {"k": 0}

    def step():
        k = state["k"]
        _, _, term, trunc, _ = env.step(actions[k % n])
        state["k"] = k + 1
        if term or trunc:
            env.reset()

    return step, 1


def vector_runner(env_id: str, num_envs: int, actions: list):
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    n = len(actions)
    state = {"k": 0}

    def step():
        k = state["k"]
        env.step(actions[k % n])
        state["k"] = k + 1

    return step, num_envs


def envpool_runner(num_envs: int):
    import envpool

    env = envpool.make_gymnasium("CartPole-v1", num_envs=num_envs, batch_size=num_envs, num_threads=2, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, 2, num_envs).astype(np.int32) for _ in range(16)]
    state = {"k": 0}

    def step():
        k = state["k"]
        env.step(actions[k % 16])
        state["k"] = k + 1

    return step, num_envs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0, help="time per figure per round, s")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; the best is reported")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args()
    rng = np.random.default_rng(0)

    try:
        import envpool  # noqa: F401

        have_envpool = True
    except Exception as e:  # ImportError, or a broken binary
        have_envpool = False
        print(f"# envpool: not available ({type(e).__name__}: {e}); its figures are skipped")

    a1 = [rng.uniform(-1, 1, 1).astype(np.float32) for _ in range(256)]
    runners: dict = {
        "balance_make": ("cartpend/Balance-v0   gymnasium.make", single_runner("cartpend/Balance-v0", a1)),
        "balance_make_timelimit": (
            "cartpend/Balance-v0   gymnasium.make + TimeLimit",
            single_runner("cartpend/Balance-v0", a1, max_episode_steps=2000),
        ),
        "cartpole_make": (
            "CartPole-v1           gymnasium.make",
            single_runner("CartPole-v1", [int(a) for a in rng.integers(0, 2, 256)]),
        ),
    }
    for n in args.sizes:
        acts = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(8)]
        runners[f"balance_vec_{n}"] = (f"cartpend/Balance-v0   make_vec N={n}", vector_runner("cartpend/Balance-v0", n, acts))
        cacts = [rng.integers(0, 2, n) for _ in range(8)]
        runners[f"cartpole_vec_{n}"] = (f"CartPoleVectorEnv     make_vec N={n}", vector_runner("CartPole-v1", n, cacts))
        if have_envpool:
            runners[f"envpool_{n}"] = (f"EnvPool CartPole-v1   2 threads N={n}", envpool_runner(n))

    for _, (step, _) in runners.values():  # warm-up
        for _ in range(20):
            step()
    res: dict = {key: 0.0 for key in runners}
    rounds: dict = {key: [] for key in runners}
    for _ in range(args.rounds):
        for key, (_, (step, per_call)) in runners.items():
            rate = timed(step, args.seconds, per_call)
            rounds[key].append(rate)
            res[key] = max(res[key], rate)

    print(f"# env-steps/s, best of {args.rounds} interleaved rounds of {args.seconds:g} s, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")
    for key, (label, _) in runners.items():
        spread = ", ".join(f"{r:,.0f}" for r in rounds[key])
        print(f"{label:<48} {res[key]:>12,.0f}   (rounds: {spread})")

    print("\n# ratios (ours / peer)")
    r = res["balance_make"] / res["cartpole_make"]
    res["ratio_single_vs_cartpole"] = r
    print(f"single: Balance-v0 / CartPole-v1 (gymnasium.make)        {r:6.2f}x   target >= 5x  {'ok' if r >= 5 else 'MISSED'}")
    r = res["balance_make_timelimit"] / res["cartpole_make"]
    res["ratio_single_timelimit_vs_cartpole"] = r
    print(f"single: same, both with TimeLimit (identical wrappers)   {r:6.2f}x")
    for n in args.sizes:
        r = res[f"balance_vec_{n}"] / res[f"cartpole_vec_{n}"]
        res[f"ratio_vec_{n}_vs_gym_vector"] = r
        print(f"N={n:<5} Balance-v0 / gymnasium CartPoleVectorEnv        {r:6.2f}x")
        if have_envpool:
            r = res[f"balance_vec_{n}"] / res[f"envpool_{n}"]
            res[f"ratio_vec_{n}_vs_envpool"] = r
            target = f"  target >= 5x  {'ok' if r >= 5 else 'MISSED'}" if n == 4096 else ""
            print(f"N={n:<5} Balance-v0 / EnvPool CartPole-v1 (2 threads)   {r:6.2f}x{target}")
    for n, want in ((64, 2e6), (4096, 5e6)):
        if n in args.sizes:
            got = res[f"balance_vec_{n}"]
            print(f"N={n:<5} Balance-v0 {got / 1e6:5.2f} M steps/s                  target >= {want / 1e6:g} M  "
                  f"{'ok' if got >= want else 'MISSED'}")
    res["rounds"] = rounds
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
