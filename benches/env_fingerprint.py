"""Fingerprints of the envs' behaviour: a fixed set of runs, one sha256 per run over every
observation, reward, flag, cause and info, and one over all. A refactor that must not change
behaviour (issue 37) runs it with the previous main's package and the new one and diffs:

    PYTHONPATH=OLD_CHECKOUT/py-bindings/python .venv/bin/python benches/env_fingerprint.py > old.txt
    .venv/bin/python benches/env_fingerprint.py > new.txt && diff old.txt new.txt

(OLD_CHECKOUT's extension built with `cargo build --release -p cartpend-py` and its
`target/release/lib_core.so` copied to `py-bindings/python/cartpend/_core.abi3.so`.)

The set: Balance, Track, SwingUp x current, voltage x observation measured, estimate, history,
state; plus Balance with randomize, with kicks, with a custom initial state, with effects off,
with physical actions; each a vector env of 8, seed 7, 600 steps of uniform random actions
(numpy seed 11), next-step autoreset; and single envs (gym.make) of each task, 400 steps."""
import hashlib
import numpy as np
import gymnasium as gym
import cartpend  # noqa: F401 (registers the envs)

def vec_run(env_id, steps=600, **kw):
    env = gym.make_vec(env_id, num_envs=8, **kw)
    h = hashlib.sha256()
    obs, info = env.reset(seed=7)
    h.update(np.asarray(obs, np.float64).tobytes())
    rng = np.random.default_rng(11)
    for _ in range(steps):
        a = rng.uniform(-1, 1, size=env.action_space.shape).astype(env.action_space.dtype)
        obs, r, te, tr, info = env.step(a)
        for x in (obs, r, te, tr):
            h.update(np.ascontiguousarray(np.asarray(x)).tobytes())
        for k in sorted(info):
            if not k.startswith("_"):
                v = info[k]
                h.update(k.encode())
                h.update(repr(np.asarray(v).tolist()).encode())
    env.close()
    return h.hexdigest()

def single_run(env_id, steps=400, **kw):
    env = gym.make(env_id, **kw)
    h = hashlib.sha256()
    obs, info = env.reset(seed=3)
    h.update(np.asarray(obs, np.float64).tobytes())
    rng = np.random.default_rng(5)
    for _ in range(steps):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, size=env.action_space.shape).astype(np.float32))
        h.update(np.asarray(obs, np.float64).tobytes()); h.update(repr((float(r), te, tr, sorted((k, repr(v)) for k, v in info.items()))).encode())
        if te or tr:
            obs, info = env.reset()
            h.update(np.asarray(obs, np.float64).tobytes())
    env.close()
    return h.hexdigest()

runs = {}
for task in ("Balance", "Track", "SwingUp"):
    for act in ("current", "voltage"):
        for obs in ("measured", "estimate", "history", "state"):
            runs[f"vec {task} {act} {obs}"] = lambda t=task, a=act, o=obs: vec_run(f"cartpend/{t}-v0", actuation=a, observation=o)
    runs[f"single {task}"] = lambda t=task: single_run(f"cartpend/{t}-v0")
runs["vec Balance randomize"] = lambda: vec_run("cartpend/Balance-v0", randomize={"rig.cart_mass_kg": (1.0, 1.6), "effects.coulomb.coulomb_n": (0.5, 2.0)})
runs["vec Balance kicks"] = lambda: vec_run("cartpend/Balance-v0", kicks=[(0.5, 1.0), (1.5, -2.0)], observation="state")
runs["vec Balance initial"] = lambda: vec_run("cartpend/Balance-v0", initial_state=([-0.1, -0.1, -0.2, -0.5], [0.1, 0.1, 0.2, 0.5]))
runs["vec Balance effects off"] = lambda: vec_run("cartpend/Balance-v0", effects={"coulomb": False, "sensor_noise": False})
runs["vec Balance physical"] = lambda: vec_run("cartpend/Balance-v0", action_units="physical", actuation="voltage")
runs["vec Balance history 8 identified"] = lambda: vec_run("cartpend/Balance-v0", observation="history", history_length=8, profile="report-identified")
total = hashlib.sha256()
for name, f in runs.items():
    try:
        d = f()
    except Exception as e:
        d = f"ERROR {type(e).__name__}: {e}"
    total.update(d.encode())
    print(f"{d[:16]}  {name}")
print("ALL", total.hexdigest())
