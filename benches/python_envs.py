"""Steps per second of cartpend's Python environments against their peers.

    .venv/bin/python benches/python_envs.py [--seconds 2] [--json out.json]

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
N), with episodes reset as they end (the vector envs autoreset). Ratios are
ours / peer. Targets: vector N=4096 >= 3x EnvPool's; single >= 1.5x CartPole.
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
    """Calls `step` for about `seconds` (after a warm-up); env-steps per second."""
    for _ in range(20):
        step()
    calls, start = 0, time.perf_counter()
    batch = max(1, int(2000 / per_call))
    while True:
        for _ in range(batch):
            step()
        calls += batch
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return calls * per_call / elapsed


def single(env_id: str, actions: list, seconds: float) -> float:
    env = gym.make(env_id)
    env.reset(seed=0)
    n = len(actions)
    state = {"k": 0}

    def step():
        k = state["k"]
        _, _, term, trunc, _ = env.step(actions[k % n])
        state["k"] = k + 1
        if term or trunc:
            env.reset()

    rate = timed(step, seconds, 1)
    env.close()
    return rate


def vector(env_id: str, num_envs: int, actions: list, seconds: float) -> float:
    env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    env.reset(seed=0)
    n = len(actions)
    state = {"k": 0}

    def step():
        k = state["k"]
        env.step(actions[k % n])
        state["k"] = k + 1

    rate = timed(step, seconds, num_envs)
    env.close()
    return rate


def envpool_rate(num_envs: int, seconds: float) -> float:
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

    rate = timed(step, seconds, num_envs)
    env.close()
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="time per figure, s")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    res: dict = {"cpu_count": os.cpu_count()}
    print(f"# steps/s, {args.seconds:g} s per figure, {os.cpu_count()} CPUs")

    a1 = [rng.uniform(-1, 1, 1).astype(np.float32) for _ in range(256)]
    res["balance_make"] = single("cartpend/Balance-v0", a1, args.seconds)
    print(f"cartpend/Balance-v0   gymnasium.make          {res['balance_make']:>12,.0f}")
    res["cartpole_make"] = single("CartPole-v1", [int(a) for a in rng.integers(0, 2, 256)], args.seconds)
    print(f"CartPole-v1           gymnasium.make          {res['cartpole_make']:>12,.0f}")

    try:
        import envpool  # noqa: F401

        have_envpool = True
    except Exception as e:  # ImportError, or a broken binary
        have_envpool = False
        print(f"# envpool: not available ({type(e).__name__}: {e}); its figures are skipped")

    for n in args.sizes:
        acts = [rng.uniform(-1, 1, (n, 1)).astype(np.float32) for _ in range(8)]
        res[f"balance_vec_{n}"] = vector("cartpend/Balance-v0", n, acts, args.seconds)
        print(f"cartpend/Balance-v0   make_vec N={n:<5}        {res[f'balance_vec_{n}']:>12,.0f}")
        cacts = [rng.integers(0, 2, n) for _ in range(8)]
        res[f"cartpole_vec_{n}"] = vector("CartPole-v1", n, cacts, args.seconds)
        print(f"CartPoleVectorEnv     make_vec N={n:<5}        {res[f'cartpole_vec_{n}']:>12,.0f}")
        if have_envpool:
            res[f"envpool_{n}"] = envpool_rate(n, args.seconds)
            print(f"EnvPool CartPole-v1   2 threads N={n:<5}       {res[f'envpool_{n}']:>12,.0f}")

    print("\n# ratios (ours / peer)")
    r = res["balance_make"] / res["cartpole_make"]
    res["ratio_single_vs_cartpole"] = r
    print(f"single: Balance-v0 / CartPole-v1 (gymnasium.make)        {r:6.2f}x   target >= 1.5x  {'ok' if r >= 1.5 else 'MISSED'}")
    for n in args.sizes:
        r = res[f"balance_vec_{n}"] / res[f"cartpole_vec_{n}"]
        res[f"ratio_vec_{n}_vs_gym_vector"] = r
        print(f"N={n:<5} Balance-v0 / gymnasium CartPoleVectorEnv        {r:6.2f}x")
        if have_envpool:
            r = res[f"balance_vec_{n}"] / res[f"envpool_{n}"]
            res[f"ratio_vec_{n}_vs_envpool"] = r
            target = f"  target >= 3x  {'ok' if r >= 3 else 'MISSED'}" if n == 4096 else ""
            print(f"N={n:<5} Balance-v0 / EnvPool CartPole-v1 (2 threads)   {r:6.2f}x{target}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
