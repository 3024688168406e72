"""The wheel, installed alone: every `cartpend` command from a clean virtualenv without torch.

`make test` builds the wheel (`maturin build --release`), installs it into a fresh
virtualenv with nothing else (numpy, gymnasium and tqdm come with it) and runs this
script there with that virtualenv's Python. Each step runs the installed console
scripts as a user would and checks what they print or write; the first failure ends
the run with its command and output. (Not a pytest file: the virtualenv has no pytest.)
"""

from __future__ import annotations

import importlib.util
import json
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

BIN = Path(sys.executable).parent
CARTPEND = str(BIN / "cartpend")


def sh(*args: str, code: int | None = 0, cwd: Path | None = None) -> str:
    """Runs a command; its exit status must be `code` (None: 0 or 2, a safety stop). Returns stdout and stderr together."""
    p = subprocess.run([*args], capture_output=True, text=True, cwd=cwd, timeout=600)
    out = p.stdout + p.stderr
    if p.returncode not in ((0, 2) if code is None else (code,)):
        raise SystemExit(f"FAILED ({p.returncode}, wanted {code}): {' '.join(args)}\n{out}")
    return out


def check(cond: bool, what: str, out: str = "") -> None:
    if not cond:
        raise SystemExit(f"FAILED: {what}\n{out}")
    print(f"ok: {what}")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def no_extras() -> None:
    for mod in ("torch", "stable_baselines3", "matplotlib", "ray", "yaml"):
        check(importlib.util.find_spec(mod) is None, f"{mod} is not installed (the core install)")


def help_of_every_command() -> None:
    import cartpend.cli

    out = sh(CARTPEND, "--help")
    for name in cartpend.cli.SUBCOMMANDS:
        check(name in out, f"cartpend --help lists {name}")
        sub = sh(CARTPEND, name, "--help")
        check("usage" in sub.lower(), f"cartpend {name} --help", sub)
    for tool in ("cartpend-sysid", "cartpend-rig"):
        check("usage" in sh(str(BIN / tool), "--help").lower(), f"{tool} --help (console script of the wheel)")


def catalog_and_lqr() -> None:
    out = sh(CARTPEND, "effects")
    check("coulomb" in out and "stiction" in out, "cartpend effects lists the catalog", out)
    d = json.loads(sh(CARTPEND, "lqr", "--actuation", "current", "--q", "55,1,580,1", "--r", "1", "--json"))
    check(len(d["k"]) == 4 and all(abs(e["re"] ** 2 + e["im"] ** 2) < 1 for e in d["closed_loop_discrete"]),
          "cartpend lqr: 4 gains, a stable closed loop", json.dumps(d))


def exported(name: str) -> Path:
    from cartpend import policies

    path = policies.PRETRAINED / f"{name}.policy.json"
    check(path.exists(), f"the wheel ships {path.name}")
    return path


def eval_and_bench_without_torch(tmp: Path) -> None:
    pol = exported("ppo-balance-current")
    out = sh(CARTPEND, "eval", str(pol), "--starts", "1", "--seconds", "2")
    check("| ppo:ppo-balance-current | current | estimate | 2/2 |" in out and "lqr-current-deadzone" in out,
          "cartpend eval POLICY.json runs the exported policy beside the LQR", out)
    out = sh(CARTPEND, "eval", str(pol.with_name("ppo-balance-current.zip")), "--starts", "1", "--seconds", "2", code=2)
    check('pip install "cartpend[sb3]"' in out and "policy.json" in out, "eval of a MODEL.zip names the [sb3] extra", out)
    out = sh(CARTPEND, "bench", "--policy", str(pol), "--controllers", "lqr-current-deadzone", "--actuation", "current",
             "--variants", "full", "--seeds", "1", "--seconds", "2", "--no-plots", "--quiet", "--out", str(tmp / "bench"))
    rows = json.loads((tmp / "bench" / "runs.json").read_text())
    check({r["controller"] for r in rows} == {"lqr-current-deadzone", "policy:ppo-balance-current"},
          "cartpend bench --policy POLICY.json", out)
    out = sh(CARTPEND, "bench", "--variants", "full", "--seeds", "1", "--out", str(tmp / "b2"), code=2)
    check('pip install "cartpend[bench]"' in out and "--no-plots" in out, "bench's figures name the [bench] extra", out)
    out = sh(CARTPEND, "train", "--steps", "10", code=2)
    check('pip install "cartpend[sb3]"' in out, "cartpend train names the [sb3] extra", out)
    out = sh(CARTPEND, "export", str(pol.with_name("ppo-balance-current.zip")), "--out", str(tmp / "x.json"), code=2)
    check('pip install "cartpend[sb3]"' in out, "cartpend export names the [sb3] extra", out)


def virtual_rig(*extra: str) -> tuple[subprocess.Popen, str]:
    port = free_port()
    proc = subprocess.Popen([CARTPEND, "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1",
                             "--idle-timeout", "30", *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first = proc.stdout.readline()  # "virtual rig on udp://...": it listens
    check(f"udp://127.0.0.1:{port}" in first, "cartpend virtual-rig serves", first)
    return proc, f"udp://127.0.0.1:{port}"


def deploy_and_logs(tmp: Path) -> Path:
    # Over UDP the virtual rig runs in real time: on a machine that stalls the pendulum may
    # fall (a safety stop, exit 2), so this checks that the deploy ran and logged, either way.
    proc, url = virtual_rig()
    udp_log = tmp / "udp.log"
    out = sh(CARTPEND, "deploy", "--rig", url, "--policy", str(exported("ppo-balance-current")), "--seconds", "2",
             "--log", str(udp_log), "--status-every", "0", "--sensor-timeout-periods", "50", "--max-misses", "100000",
             code=None)
    proc.wait(timeout=60)
    check(udp_log.stat().st_size > 0 and ("completed" in out.lower() or "stop" in out.lower()),
          "cartpend deploy --policy POLICY.json over UDP to cartpend virtual-rig", out)
    # What depends on the run's length, on the in-process rig in virtual time (no clock to miss).
    log = tmp / "run.log"
    out = sh(CARTPEND, "deploy", "--rig", "sim://", "--policy", str(exported("ppo-balance-current")), "--seconds", "2",
             "--log", str(log), "--status-every", "0")
    check(log.stat().st_size > 0 and "completed" in out.lower(), "cartpend deploy --policy POLICY.json, 2 s on sim:// (virtual time)", out)
    out = sh(CARTPEND, "log", "export", str(log), "--csv", str(tmp / "run.csv"))
    lines = (tmp / "run.csv").read_text().splitlines()
    check(lines[0].startswith("t,u,x,theta") and len(lines) > 300, "cartpend log export --csv", out)
    # MCAP (the wheel has no mcap reader: tests/test_log_mcap.py reads it back record by record).
    mcap = tmp / "run.mcap"
    out = sh(CARTPEND, "log", "export", str(log), "--mcap", str(mcap))
    b = mcap.read_bytes()
    magic = b"\x89MCAP0\r\n"
    check(b.startswith(magic) and b.endswith(magic) and "/rig/reading" in out and "/host/command" in out,
          "cartpend log export --mcap", out)
    out = sh(CARTPEND, "log", "export", str(log), "--mcap", str(tmp / "missing" / "run.mcap"), code=1)
    check("--mcap" in out and "does not exist" in out, "an MCAP path in a missing directory is named", out)
    out = sh(CARTPEND, "log", "export", str(tmp / "run.csv"), "--mcap", str(tmp / "x.mcap"), code=1)
    check("not a cartpend rig log" in out, "a log that is not a log is named", out)
    return log


def rig_env_with_exported_policy(tmp: Path) -> None:
    import numpy as np

    import cartpend
    from cartpend import policies

    pol = policies.load(exported("ppo-balance-current"))
    # The in-process rig in virtual time: over UDP in real time a stall can drop the pendulum
    # (CI under load: 131 of 200 steps), and what this checks is the policy stepping RigEnv.
    env = cartpend.RigEnv("sim://", "balance", log_dir=str(tmp / "rigenv"), startup="none", episode_length_s=1.0,
                          verbose=False, **pol.env_kwargs())
    obs, _ = env.reset()
    steps, done = 0, False
    while not done:
        obs, _r, term, trunc, _info = env.step(pol.predict(obs))
        steps, done = steps + 1, term or trunc
    env.close()
    check(steps > 100 and not term and np.all(np.isfinite(obs)), f"RigEnv stepped by the exported policy ({steps} steps)")


def sysid_on_a_short_log(tmp: Path) -> None:
    import cartpend

    nominal = cartpend.Profile.builtin("report-rig")
    nominal.set_on("coulomb", False)
    model = tmp / "nominal.toml"
    model.write_text(nominal.to_toml())
    out = sh(CARTPEND, "sysid", "synth", "--model", str(model), "--hide", "coulomb=coulomb_n=4.0", "--seconds", "5",
             "--out", str(tmp / "synth.csv"))
    check((tmp / "synth.csv").stat().st_size > 0, "cartpend sysid synth, 5 s", out)
    out = sh(CARTPEND, "sysid", "fit", "--data", str(tmp / "synth.csv"), "--model", str(model), "--out", str(tmp / "fit"))
    summary = json.loads((tmp / "fit" / "summary.json").read_text())
    check("named_effects" in summary and (tmp / "fit" / "report.md").exists(), "cartpend sysid fit on the 5 s log", out)


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="cartpend-wheel-") as d:
        tmp = Path(d)
        no_extras()
        help_of_every_command()
        catalog_and_lqr()
        eval_and_bench_without_torch(tmp)
        deploy_and_logs(tmp)
        rig_env_with_exported_policy(tmp)
        sysid_on_a_short_log(tmp)
    print("wheel smoke: every command ran from the wheel alone")


if __name__ == "__main__":
    main()
