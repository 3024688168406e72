"""The learning table over training seeds: every row trained with several seeds, reported as statistics.

One training seed says little about an RL recipe (Henderson et al. 2018;
Agarwal et al. 2021): the same recipe with another seed can learn nothing.
So a row of the learning table is a recipe trained with `seeds` training
seeds, each model evaluated under its task's published protocol (21 runs,
protocol seed 0) beside the task's designed controller in the same runs, and
reported as

* success over seeds x starts, with its 95 % Wilson interval;
* the interquartile mean (IQM) of the per-seed success rate, and of the
  per-seed rms theta (Track: rms x - x_ref), each with a stratified
  bootstrap 95 % interval across seeds (`rliable`, not a hand-written
  bootstrap);
* the worst seed;
* performance profiles (`rliable`), as a plot.

Each training is one `cartpend train` command (printed, and recorded in its
MODEL.json with the code's commit): `backend="local"` runs them one after
another on this machine, `backend="ray"` as Ray tasks, on a local Ray or on
the cluster at `ray_address`, the bundles sent back to this machine and
gathered into the same table.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cartpend import evaluate as ev
from cartpend import provenance, sweep_report
from cartpend.policies import ControllerActor


@dataclass(frozen=True)
class SweepRow:
    """One row of the learning table: a task, a drive, an algorithm and its recipe."""

    task: str
    actuation: str
    algo: str
    randomize: bool = False
    recipe: str = "default"

    def train_args(self) -> list[str]:
        args = ["--task", self.task, "--actuation", self.actuation, "--algo", self.algo]
        if self.recipe != "default":
            args += ["--recipe", self.recipe]
        return args + (["--randomize"] if self.randomize else [])


#: The learning table of docs/baselines.md.
ROWS = {
    "balance-current-ppo": SweepRow("balance", "current", "ppo"),
    "balance-voltage-ppo": SweepRow("balance", "voltage", "ppo"),
    "balance-current-sac": SweepRow("balance", "current", "sac"),
    "balance-voltage-sac": SweepRow("balance", "voltage", "sac"),
    "balance-current-ppo-randomized": SweepRow("balance", "current", "ppo", randomize=True),
    "track-current-ppo": SweepRow("track", "current", "ppo"),
    "track-voltage-ppo": SweepRow("track", "voltage", "ppo"),
    "track-current-ppo-classic": SweepRow("track", "current", "ppo", recipe="classic"),
    "track-voltage-ppo-classic": SweepRow("track", "voltage", "ppo", recipe="classic"),
    "swingup-current-ppo": SweepRow("swingup", "current", "ppo"),
    "swingup-voltage-ppo": SweepRow("swingup", "voltage", "ppo"),
}
BACKENDS = ("local", "ray")
#: Bootstrap resamples of the intervals over seeds.
BOOTSTRAP_REPS = 2000


@dataclass(frozen=True)
class Job:
    row: str
    seed: int

    @property
    def tag(self) -> str:
        return f"{self.row}/seed-{self.seed}"


@dataclass
class SweepSpec:
    rows: list[str]
    seeds: int = 5
    first_seed: int = 0
    out: Path = Path("out/sweep")
    backend: str = "local"
    ray_address: str | None = None
    #: local Ray workers (ignored when joining a cluster)
    workers: int = 2
    #: `--set KEY=VALUE` overrides passed to every training
    overrides: list[str] = field(default_factory=list)
    #: more overrides for one row's trainings (after `overrides`), e.g. its steps scaled
    row_overrides: dict[str, list[str]] = field(default_factory=dict)
    #: extra `cartpend train` arguments for every training (e.g. ["--eval-starts", "4"])
    train_extra: list[str] = field(default_factory=list)
    progress: bool = True
    #: the command that reproduces the sweep, when it is not `cartpend sweep` (e.g. a benchmark script)
    command: str | None = None
    #: False: train nothing, rebuild the table from the bundles already in `out` (after a fix to the
    #: report, or of a sweep cut short); a seed without its bundle is reported failed
    train: bool = True

    def check(self) -> None:
        bad = [r for r in self.rows if r not in ROWS]
        if not self.rows or bad:
            raise ValueError(f"rows: unknown row {bad[0]!r}; rows: {', '.join(ROWS)}" if bad
                             else f"rows: name at least one; rows: {', '.join(ROWS)}")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or not 1 <= self.seeds <= 1000:
            raise ValueError(f"seeds: the number of training seeds must be an int in [1, 1000], got {self.seeds!r}")
        if not isinstance(self.first_seed, int) or self.first_seed < 0:
            raise ValueError(f"first_seed: must be an int >= 0, got {self.first_seed!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if not isinstance(self.workers, int) or not 1 <= self.workers <= 1024:
            raise ValueError(f"workers: must be an int in [1, 1024], got {self.workers!r}")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError("ray_address: only with backend 'ray'")
        stray = sorted(set(self.row_overrides) - set(self.rows))
        if stray:
            raise ValueError(f"row_overrides: {stray[0]!r} is not one of the sweep's rows ({', '.join(self.rows)})")

    def jobs(self) -> list[Job]:
        return [Job(r, s) for r in self.rows for s in range(self.first_seed, self.first_seed + self.seeds)]


def train_argv(spec: SweepSpec, job: Job, out_zip: Path, threads: int) -> list[str]:
    """The `cartpend train` arguments of one job (after `cartpend`)."""
    argv = ["train", *ROWS[job.row].train_args(), "--seed", str(job.seed), "--out", str(out_zip), "--quiet",
            "--threads", str(threads)]
    for o in [*spec.overrides, *spec.row_overrides.get(job.row, [])]:
        argv += ["--set", o]
    return argv + list(spec.train_extra)


def _bundle_files(zip_path: Path) -> list[Path]:
    """The files `cartpend train` wrote beside MODEL.zip (model, statistics, metadata, best checkpoint)."""
    stem = zip_path.stem
    return sorted(p for p in zip_path.parent.iterdir() if p.name.startswith(stem + "."))


def run_training(argv: list[str], threads: int) -> dict:
    """One `cartpend train` in a scratch folder: its exit status, output and the bundle's bytes.

    The bundle travels as bytes so that a Ray worker on another machine can
    send it back; the thread counts are pinned so the model is reproducible."""
    env = {**os.environ, "RAYON_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    with tempfile.TemporaryDirectory(prefix="cartpend-sweep-") as d:
        out = Path(d) / "policy.zip"
        argv = [a if a != "@OUT@" else str(out) for a in argv]
        t0 = time.time()
        run = subprocess.run([sys.executable, "-m", "cartpend", *argv], capture_output=True, text=True, env=env)
        wall = time.time() - t0
        files = {p.name: p.read_bytes() for p in _bundle_files(out)} if out.exists() else {}
    return {"returncode": run.returncode, "stdout": run.stdout, "stderr": run.stderr[-4000:], "wall_s": wall,
            "files": files, "host": socket.gethostname()}


def _job_dir(spec: SweepSpec, job: Job) -> Path:
    return spec.out / job.row / f"seed-{job.seed}"


def _with_command(name: str, data: bytes, command: str) -> bytes:
    """A bundle's MODEL.json with the command that writes it where it now lies (the training ran in a
    scratch folder)."""
    if not name.endswith(".json"):
        return data
    meta = json.loads(data)
    meta["command"] = command
    return json.dumps(meta, indent=2).encode()


def _store(spec: SweepSpec, job: Job, argv: list[str], result: dict) -> dict:
    """Writes a job's bundle and log into the sweep folder (each file written aside, then renamed over
    an earlier sweep's); returns its record."""
    d = _job_dir(spec, job)
    d.mkdir(parents=True, exist_ok=True)
    command = "cartpend " + " ".join(shlex.quote(a if a != "@OUT@" else str(d / "policy.zip")) for a in argv)
    for name, data in result["files"].items():
        tmp = d / (name + ".part")
        tmp.write_bytes(_with_command(name, data, command))
        tmp.replace(d / name)
    write_atomically(d / "train.log", result["stdout"] + result["stderr"])
    return {"row": job.row, "seed": job.seed, "command": command, "returncode": result["returncode"],
            "wall_s": round(result["wall_s"], 1), "host": result["host"],
            "error": result["stderr"][-1500:] if result["returncode"] else None}


def _gathered(spec: SweepSpec, job: Job) -> dict:
    """A job's record from the bundle an earlier sweep left in its folder (no training)."""
    meta_path = _job_dir(spec, job) / "policy.json"
    if not meta_path.exists():
        return {"row": job.row, "seed": job.seed, "command": None, "returncode": None, "wall_s": None,
                "host": None, "error": f"no bundle at {meta_path} (run the sweep without --report-only to train it)"}
    meta = json.loads(meta_path.read_text())
    return {"row": job.row, "seed": job.seed, "command": meta.get("command"), "returncode": 0,
            "wall_s": meta.get("wall_time_s"), "host": None, "error": None}


def write_atomically(path: Path, text: str) -> None:
    """`text` into `path` through a file beside it, renamed over it: an earlier sweep's file stays
    whole until the new one is complete."""
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(text)
    tmp.replace(path)


def _run_local(spec: SweepSpec, jobs: list[Job]) -> list[dict]:
    threads = os.cpu_count() or 1
    records = []
    bar = tqdm(jobs, unit="training", desc="sweep", disable=not spec.progress, file=sys.stderr)
    for job in bar:
        bar.set_postfix_str(job.tag)
        argv = train_argv(spec, job, Path("@OUT@"), threads)
        records.append(_store(spec, job, argv, run_training(argv, threads)))
    return records


def check_ray_address(address: str, timeout_s: float = 5.0) -> None:
    """A clear error when nothing answers at a Ray address ("auto" and "ray://" URLs are left to Ray)."""
    if address == "auto" or address.startswith("ray://"):
        return
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ValueError(f"ray_address: expected HOST:PORT (the head's GCS address, e.g. 10.0.0.5:6379), "
                         f"'auto' or ray://HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except OSError as e:
        raise ValueError(f"ray_address: nothing answers at {address} ({e}); start the head with "
                         "`ray start --head` there, or leave --ray-address out for a local Ray") from None


def _run_ray(spec: SweepSpec, jobs: list[Job]) -> list[dict]:
    try:
        import ray
    except ImportError:
        raise ValueError('backend ray: needs Ray; pip install "cartpend[ray]"') from None
    if spec.ray_address is not None:
        check_ray_address(spec.ray_address)
        ray.init(address=spec.ray_address, log_to_driver=False)
        threads = 1
    else:
        # Ray starts its workers at niceness 15 by default: a training is the work here, not a
        # background chore, and at 15 it got a tenth of a core beside a build
        os.environ.setdefault("RAY_worker_niceness", "0")
        ray.init(num_cpus=spec.workers, log_to_driver=False, include_dashboard=False)
        threads = max(1, (os.cpu_count() or 1) // spec.workers)
    try:
        task = ray.remote(num_cpus=threads)(run_training)
        argvs = {job: train_argv(spec, job, Path("@OUT@"), threads) for job in jobs}
        pending = {task.remote(argvs[job], threads): job for job in jobs}
        records = []
        bar = tqdm(total=len(jobs), unit="training", desc="sweep (ray)", disable=not spec.progress, file=sys.stderr)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(done[0])
            try:
                result = ray.get(done[0])
            except ray.exceptions.RayError as e:  # a lost worker or node: the job failed, the sweep goes on
                result = {"returncode": -1, "stdout": "", "stderr": f"ray: {e}", "wall_s": 0.0, "files": {},
                          "host": "?"}
            records.append(_store(spec, job, argvs[job], result))
            bar.update(1)
        bar.close()
        return records
    finally:
        ray.shutdown()


@dataclass
class SeedResult:
    """One trained model's protocol row (the final model), read from its MODEL.json."""

    seed: int
    row: dict
    wall_s: float
    steps: int
    steps_per_s: float | None
    command: str

    @property
    def success_rate(self) -> float:
        return self.row["successes"] / self.row["runs"]

    def figure(self, task: str) -> float | None:
        """The task's figure (`evaluate.figure_key`; None: no run succeeded)."""
        return ev.figure_of(task, self.row)


def read_seed(spec: SweepSpec, record: dict) -> SeedResult | None:
    meta_path = _job_dir(spec, Job(record["row"], record["seed"])) / "policy.json"
    if record["returncode"] != 0 or not meta_path.exists():
        return None
    meta = json.loads(meta_path.read_text())
    metrics = meta.get("metrics", {})
    return SeedResult(record["seed"], metrics["protocol"], float(meta.get("wall_time_s", record["wall_s"])),
                      int(meta.get("steps", 0)), metrics.get("steps_per_s"), record["command"])


def interval_over_seeds(values: list[float], higher_is_better: bool = True) -> dict:
    """IQM over seeds with rliable's stratified bootstrap 95 % interval (one task: a plain bootstrap
    over the seeds); NaN figures (seeds that balanced no run) are left out and counted."""
    # imported here: rliable is the [sb3] extra's, and `cartpend --help` builds the sweep's options
    # from this module on a core install too
    from rliable import library as rly
    from rliable import metrics

    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) == 0:
        return {"iqm": None, "ci95": None, "n": 0}
    iqm = lambda scores: np.array([metrics.aggregate_iqm(scores)])  # noqa: E731
    point, ci = rly.get_interval_estimates({"r": x[:, None]}, iqm, reps=BOOTSTRAP_REPS)
    return {"iqm": float(point["r"][0]), "ci95": [float(ci["r"][0, 0]), float(ci["r"][1, 0])], "n": int(len(x))}


def peer_row(task: str, actuation: str, protocol: dict | None = None) -> dict | None:
    """The task's designed controller under the protocol the seeds' final models met (`protocol`, as
    their MODEL.json records it: `--eval-starts` and `--eval-seconds` change it), so it runs the same
    starts and noise seeds; the task's published protocol when no seed came back."""
    name = ev.peer_name(task, actuation)
    if name is None:
        return None
    fields = {k: v for k, v in (protocol or {}).items() if k != "task"}
    protocol = ev.Protocol.for_task(task, **fields)
    row = ev.evaluate_actor(ControllerActor(name, actuation, None), protocol)[0]
    return row.to_dict()


def summarize_row(name: str, seeds: list[SeedResult], failed: list[dict]) -> dict:
    row = ROWS[name]
    k = sum(s.row["successes"] for s in seeds)
    n = sum(s.row["runs"] for s in seeds)
    worst = min(seeds, key=lambda s: (s.success_rate, -(s.figure(row.task) or math.inf)), default=None)
    return {
        "row": name, "task": row.task, "actuation": row.actuation, "algo": row.algo, "randomize": row.randomize,
        "seeds": [s.seed for s in seeds], "failed_seeds": [f["seed"] for f in failed],
        "successes": k, "runs": n, "ci95": list(ev.wilson_interval(k, n)),
        "success_iqm": interval_over_seeds([s.success_rate for s in seeds]),
        "figure_iqm": interval_over_seeds([s.figure(row.task) for s in seeds]),
        "worst_seed": None if worst is None else {"seed": worst.seed, "successes": worst.row["successes"],
                                                  "runs": worst.row["runs"], "figure": worst.figure(row.task)},
        "per_seed": [{"seed": s.seed, "successes": s.row["successes"], "runs": s.row["runs"],
                      "figure": s.figure(row.task), "rms_command": s.row.get("rms_command"), "wall_s": s.wall_s,
                      "steps": s.steps, "steps_per_s": s.steps_per_s, "command": s.command} for s in seeds],
        "wall_s": [s.wall_s for s in seeds],
    }


def run(spec: SweepSpec) -> dict:
    """Trains every job, gathers the table's statistics, writes results.json, table.md and profiles.png."""
    spec.check()
    spec.out.mkdir(parents=True, exist_ok=True)
    jobs = spec.jobs()
    if not spec.train:
        records = [_gathered(spec, job) for job in jobs]
    else:
        records = _run_local(spec, jobs) if spec.backend == "local" else _run_ray(spec, jobs)
    # Ray hands results back as they finish: the table is in seed order whatever the backend
    records.sort(key=lambda r: (spec.rows.index(r["row"]), r["seed"]))
    rows, peers = {}, {}
    for name in spec.rows:
        mine = [r for r in records if r["row"] == name]
        read = [(r, read_seed(spec, r)) for r in mine]
        seeds = [s for _, s in read if s is not None]
        failed = [r for r, s in read if s is None]
        rows[name] = summarize_row(name, seeds, failed)
        protocol = seeds[0].row.get("protocol") if seeds else None
        key = (ROWS[name].task, ROWS[name].actuation, json.dumps(protocol, sort_keys=True))
        if key not in peers:
            peers[key] = peer_row(ROWS[name].task, ROWS[name].actuation, protocol)
        rows[name]["peer"] = peers[key]
        rows[name]["errors"] = [f["error"] for f in failed]
    results = {"command": spec_command(spec), "provenance": provenance.record(), "rows": rows}
    write_atomically(spec.out / "results.json", json.dumps(results, indent=2, default=float))
    write_atomically(spec.out / "table.md", sweep_report.markdown(results))
    sweep_report.plot_profiles(results, spec.out / "profiles.png")
    return results


def spec_command(spec: SweepSpec) -> str:
    """The command that reproduces this sweep (`cartpend sweep ...` unless the spec names another)."""
    if spec.command is not None:
        return spec.command
    args = ["cartpend", "sweep", "--rows", ",".join(spec.rows), "--seeds", str(spec.seeds)]
    if spec.first_seed:
        args += ["--first-seed", str(spec.first_seed)]
    args += ["--backend", spec.backend, "--out", str(spec.out)]
    for o in spec.overrides:
        args += ["--set", o]
    if spec.train_extra:
        args += ["--train-args", " ".join(spec.train_extra)]
    return " ".join(shlex.quote(a) for a in args)
