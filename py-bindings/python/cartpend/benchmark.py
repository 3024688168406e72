"""The benchmark: controllers x actuation modes x model variants x seeds.

Rust controllers run entirely in Rust (`_core.run_job`, GIL released, one job
per core); saved stable-baselines3 policies run on the Python environment.
Both go through the same figures-of-merit code (`_core.figures`). Variants
come from the effect catalog: the full default profile, the default with
each effect removed in turn (`no-EFFECT`), the ideal rigid body, and the
report's published values (`report-identified`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from cartpend import _core
from cartpend._config import load_profile
from cartpend._files import write_atomically
from cartpend.evaluate import Protocol, lockstep, table_cell
from cartpend.policies import PolicyActor, read_meta
from cartpend.policies import load as load_policy

#: Figures of merit, in table order (keys of `_core.figures`).
FIGURES = [
    "success", "time_upright_s", "settling_time_s", "overshoot_rad", "steady_x_m", "steady_theta_rad",
    "rms_theta_rad", "peak_command", "rms_command", "max_abs_x_m", "max_abs_x_after_10s_m",
]
#: Figures a table averages over the runs that balanced to the end only: a row where every run fell
#: shows "fell" for them. A run that fell has its figures up to the fall (`up_to_the_fall`), but a
#: mean over runs that balanced and runs that fell would compare a controller with itself falling.
BALANCED_ONLY = {"settling_time_s", "overshoot_rad", "steady_x_m", "steady_theta_rad", "rms_theta_rad", "peak_command",
                 "rms_command", "max_abs_x_m", "max_abs_x_after_10s_m"}
#: The report's initial condition, eq. 49.
REPORT_START = [0.0, 0.0, 0.2, 0.0]
#: Variants `random-K`: the base profile with every range and scale group of hyperparams/randomize.yml drawn anew.
RANDOM_PREFIX = "random-"
#: Seed of those draws; training draws come from the envs' own generators, so these are held out.
HELD_OUT_SEED = 70_000


def start_state(seed: int) -> list[float]:
    """Seed 0 starts at the report's 0.2 rad; seed k >= 1 at start k of the evaluation protocol's box,
    so seeds differ in more than their sensor noise."""
    if seed == 0:
        return list(REPORT_START)
    return [float(v) for v in Protocol.for_task("balance", starts=seed, include_report_start=False).draw_starts()[seed - 1]]


def variant_profile(variant: str, base: "_core.Profile | None") -> "_core.Profile":
    """The profile of a variant of `base` (None: `report-rig`): a catalog
    variant, or `random-K`, the held-out rig an env seeded `HELD_OUT_SEED + K`
    would draw from hyperparams/randomize.yml's ranges (env-core's draw)."""
    if not variant.startswith(RANDOM_PREFIX):
        return _core.variant_profile(variant, base)
    # Inside: cartpend.recipes reads YAML (pyyaml, of the [sb3] extra), and only random-K needs it.
    from cartpend.recipes import randomize_ranges

    k = int(variant[len(RANDOM_PREFIX):])
    ranged = _core.load_profile({"base": base or "report-rig", "randomize": randomize_ranges()})
    return ranged.draw(HELD_OUT_SEED + k)


@dataclass
class Job:
    controller: str
    actuation: str
    variant: str
    seed: int
    policy_path: str | None = None


@dataclass
class Result:
    row: dict
    t_s: np.ndarray
    states: np.ndarray
    commands: np.ndarray


@dataclass
class Spec:
    #: the base profile of the variants (None: `report-rig`)
    profile: "_core.Profile | None" = None
    actuations: list[str] = field(default_factory=lambda: ["current", "voltage"])
    controllers: list[str] = field(default_factory=list)
    policies: list[str] = field(default_factory=list)
    variants: list[str] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: [0])
    seconds: float = 30.0
    #: held-out randomized profiles (`random-K` variants), drawn from hyperparams/randomize.yml
    robustness: int = 0


def jobs(spec: Spec) -> list[Job]:
    """Every (controller or policy) x actuation x variant x seed of the spec."""
    all_variants = list(_core.variant_names(spec.profile))
    unknown = [v for v in spec.variants if v not in all_variants]
    if unknown:
        raise ValueError(f"variants: unknown {unknown}; allowed: {', '.join(all_variants)}")
    randoms = [f"{RANDOM_PREFIX}{k}" for k in range(spec.robustness)]
    out: list[Job] = []
    for act in spec.actuations:
        # By default, no ablation that changes nothing in this mode (it would
        # repeat the full row: report-rig's 0 A dead zone in current mode).
        variants = (spec.variants or list(_core.variant_names(spec.profile, act))) + randoms
        names = list(_core.controller_names(act))
        chosen = [c for c in (spec.controllers or names) if c in names]
        for c in chosen:
            out += [Job(c, act, v, s) for v in variants for s in spec.seeds]
        for path in spec.policies:
            meta = policy_meta(path)
            if meta.get("task", "balance") != "balance":
                raise ValueError(f"policy {path}: trained for task {meta.get('task')!r}; the benchmark is Balance's "
                                 f"(starts near upright, balance figures): evaluate it with `cartpend eval {path}`")
            if meta["actuation"] == act:
                out += [Job(f"policy:{policy_label(path)}", act, v, s, path) for v in variants for s in spec.seeds]
    bad = [c for c in spec.controllers if not any(c in _core.controller_names(a) for a in spec.actuations)]
    if bad:
        raise ValueError(f"controllers: unknown for the chosen actuation(s): {bad}")
    return out


def policy_label(path: str) -> str:
    """A policy's name in the tables: MODEL of MODEL.zip and of its exported MODEL.policy.json alike."""
    name = Path(path).name
    for suffix in (".policy.json", ".json", ".zip"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def policy_meta(path: str) -> dict:
    """What the policy was trained on (MODEL.json, the defaults for a bare SB3 zip, or an exported file's)."""
    return read_meta(path)


def run_rust_job(job: Job, spec: Spec) -> Result:
    variant, base = job.variant, spec.profile
    if variant.startswith(RANDOM_PREFIX):
        variant, base = "full", variant_profile(job.variant, spec.profile)
    row, t, s, _obs, u = _core.run_job(
        job.controller, job.actuation, variant, job.seed, spec.seconds, start_state(job.seed), [], base
    )
    row["variant"] = job.variant
    return up_to_the_fall(Result(row, t, s.reshape(-1, 4), u), job, spec)


def up_to_the_fall(r: Result, job: Job, spec: Spec) -> Result:
    """A run that fell, cut after the sample it fell at, its figures computed on that: the Rust run goes
    on after the fall (a pendulum spinning at 280 A), the env's episode of a policy ends there."""
    if r.row["success"]:
        return r
    k = int(np.searchsorted(r.t_s, r.row["time_upright_s"])) + 1
    soft = variant_profile(job.variant, spec.profile).get("effects.soft_limit.soft_limit_m")
    t, s, u = r.t_s[:k], r.states[:k], r.commands[:k]
    r.row.update(_core.figures(t, s, u, soft))
    return Result(r.row, t, s, u)


_POLICIES: dict[str, Any] = {}


def _load_policy(path: str):
    """The policy (a bundle with its normalization statistics, or an exported file; loaded once per benchmark)."""
    if path not in _POLICIES:
        _POLICIES[path] = load_policy(path)
    return _POLICIES[path]


def run_policy_jobs(path: str, jobs_: list[Job], spec: Spec) -> list[Result]:
    """All runs of one saved policy (MODEL.zip or POLICY.json), stepped in lockstep (one batched predict a period)."""
    pol = _load_policy(path)
    observer_profile = pol.training_profile()  # the variant is the simulated rig; the observer is the deployed one
    envs, profiles = [], []
    for job in jobs_:
        prof = variant_profile(job.variant, spec.profile)
        kwargs = pol.env_kwargs()
        start = start_state(job.seed)
        kwargs.update(profile=prof, actuation=job.actuation, episode_length_s=spec.seconds,
                      initial_state=(start, start), kicks=[], observer_profile=observer_profile)
        envs.append(gym.make(pol.env_id, **kwargs).unwrapped)
        profiles.append(prof)
    out = []
    steps = int(round(spec.seconds / profiles[0].get("rig.control_period_s"))) if jobs_ else 0
    for job, prof, (tt, ss, uu, _term) in zip(jobs_, profiles, lockstep(PolicyActor(pol), envs, [j.seed for j in jobs_])):
        fig = _core.figures(tt, ss, uu, prof.get("effects.soft_limit.soft_limit_m"))
        if len(tt) < steps:
            fig["success"] = False
        row = {"controller": job.controller, "actuation": job.actuation, "variant": job.variant,
               "removed_effect": job.variant[3:] if job.variant.startswith("no-") else None, "seed": job.seed, **fig}
        out.append(Result(row, tt, ss, uu))
    return out


def run(spec: Spec, *, backend: str = "local", workers: int | None = None, progress: bool = True) -> list[Result]:
    """Runs every job; Rust jobs in parallel (threads, or Ray tasks), policies in this process."""
    all_jobs = jobs(spec)
    workers = workers or os.cpu_count() or 1
    bar = tqdm(total=len(all_jobs), desc="benchmark", unit="run", disable=not progress)
    rust = [j for j in all_jobs if j.policy_path is None]
    policy = [j for j in all_jobs if j.policy_path is not None]
    for path in dict.fromkeys(j.policy_path for j in policy):
        _load_policy(path)  # a policy that cannot load fails before the Rust runs, not after
    results: list[Result] = []
    if backend == "ray":
        results += _run_ray(rust, spec, workers, bar)
    elif backend == "local":
        with ThreadPoolExecutor(max_workers=workers) as pool:
            for r in pool.map(lambda j: run_rust_job(j, spec), rust):
                results.append(r)
                bar.update()
    else:
        raise ValueError(f'backend: must be "local" or "ray", got {backend!r}')
    by_path: dict[str, list[Job]] = {}
    for j in policy:
        by_path.setdefault(j.policy_path, []).append(j)
    for path, js in by_path.items():
        results += run_policy_jobs(path, js, spec)
        bar.update(len(js))
    bar.close()
    return results


def _ray_task(job: Job, spec: Spec) -> Result:
    return run_rust_job(job, spec)


def _run_ray(rust: list[Job], spec: Spec, workers: int, bar) -> list[Result]:
    import ray  # the optional [ray] extra

    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(_ray_task)
        pending = [task.remote(j, spec) for j in rust]
        by_ref = {ref: i for i, ref in enumerate(pending)}
        out: list[Result | None] = [None] * len(pending)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                out[by_ref[ref]] = ray.get(ref)
                bar.update()
        return [r for r in out if r is not None]
    finally:
        if started:
            ray.shutdown()


def aggregate(rows: list[dict]) -> list[dict]:
    """Mean figures over seeds per (controller, actuation, variant); success as a rate."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["controller"], r["actuation"], r["variant"]), []).append(r)
    out = []
    for (c, a, v), rs in groups.items():
        agg = {"controller": c, "actuation": a, "variant": v, "seeds": len(rs)}
        ok = [r for r in rs if r["success"]]
        for f in FIGURES:
            if f in BALANCED_ONLY:
                # a fallen run has no steady state: average over the runs that balanced, None if none did
                agg[f] = float(np.mean([float(r[f]) for r in ok])) if ok else None
            else:
                agg[f] = float(np.mean([float(r[f]) for r in rs]))
        if ok and all(float(r["time_upright_s"]) <= 10.0 + 1e-6 for r in ok):
            agg["max_abs_x_after_10s_m"] = math.nan  # runs of 10 s or less have no "after 10 s"
        out.append(agg)
    return out


def write_tables(results: list[Result], out: Path) -> dict[str, Path]:
    """Writes runs.csv / runs.json (every run) and table.md (means over seeds)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.row for r in results]
    cols = ["controller", "actuation", "variant", "removed_effect", "seed", *FIGURES]
    paths = {"csv": out / "runs.csv", "json": out / "runs.json", "md": out / "table.md"}
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_atomically(paths["csv"], text.getvalue())
    write_atomically(paths["json"], json.dumps(rows, indent=1))
    write_atomically(paths["md"], markdown_table(aggregate(rows)))
    return paths


#: What a table's "fell" and "n/a" mean (printed under it by `cartpend bench`).
TABLE_LEGEND = ("success: the share of seeds balanced to the end; the other figures are means over those seeds, "
                "\"fell\" where none did; n/a: runs of 10 s or less have no \"after 10 s\"")


def markdown_table(agg: list[dict]) -> str:
    """One row per controller, drive and variant (`aggregate`): "fell" where no seed balanced."""
    head = ["controller", "drive", "variant", "seeds", "success", "upright s", "settle s", "rms theta rad", "max abs x m", "max abs x >10s m", "rms cmd", "peak cmd"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for a in agg:
        lines.append(
            f"| {a['controller']} | {a['actuation']} | {a['variant']} | {a['seeds']} | {a['success']:.2f} | "
            f"{a['time_upright_s']:.2f} | {table_cell(a['settling_time_s'], '.2f')} | {table_cell(a['rms_theta_rad'], '.4f')} | "
            f"{table_cell(a['max_abs_x_m'], '.3f')} | {table_cell(a['max_abs_x_after_10s_m'], '.3f')} | "
            f"{table_cell(a['rms_command'], '.2f')} | {table_cell(a['peak_command'], '.2f')} |"
        )
    return "\n".join(lines) + "\n"


def plot_responses(results: list[Result], out: Path, variant: str = "full") -> Path:
    """x(t) and theta(t) from 0.2 rad for each controller on one variant (first seed)."""
    import matplotlib  # the optional [bench] extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_th, ax_x, ax_u) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    seen = set()
    for r in results:
        key = (r.row["controller"], r.row["actuation"])
        if r.row["variant"] != variant or key in seen:
            continue
        seen.add(key)
        label = f"{key[0]} ({key[1]})"
        ax_th.plot(r.t_s, r.states[:, 2], label=label, lw=1)
        ax_x.plot(r.t_s, r.states[:, 0], lw=1)
        ax_u.plot(r.t_s, r.commands, lw=0.8)
    ax_th.set_ylabel("theta (rad)")
    ax_x.set_ylabel("x (m)")
    ax_x.axhline(0.5, color="k", ls=":", lw=0.8)
    ax_x.axhline(-0.5, color="k", ls=":", lw=0.8)
    ax_u.set_ylabel("command (A or V)")
    ax_u.set_xlabel("t (s)")
    ax_th.legend(fontsize=7, loc="upper right")
    ax_th.set_title(f"responses from theta0 = 0.2 rad, variant {variant}")
    fig.tight_layout()
    path = out / f"responses_{variant}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_ablation(results: list[Result], out: Path) -> Path:
    """One heatmap, controllers x variants: colour = the share of seeds that balanced, the number in
    a cell = rms theta in mrad over those seeds ("fell" where none did; "not run" where the variant
    changes nothing on that drive)."""
    import matplotlib  # the optional [bench] extra

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agg = aggregate([r.row for r in results])
    rows = sorted({(a["actuation"], a["controller"]) for a in agg})
    seen = list(dict.fromkeys(a["variant"] for a in agg))
    # the full rig, each effect removed, then the rest (ideal, report-identified, random-K)
    variants = [v for v in seen if v == "full"] + [v for v in seen if v.startswith("no-")] + \
               [v for v in seen if v != "full" and not v.startswith("no-")]
    cell = {(a["actuation"], a["controller"], a["variant"]): a for a in agg}
    success = np.full((len(rows), len(variants)), np.nan)
    for i, (act, c) in enumerate(rows):
        for j, v in enumerate(variants):
            if (act, c, v) in cell:
                success[i, j] = cell[(act, c, v)]["success"]
    fig, ax = plt.subplots(figsize=(1.2 + 0.62 * len(variants), 1.6 + 0.42 * len(rows)))
    im = ax.imshow(np.ma.masked_invalid(success), cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    for i, (act, c) in enumerate(rows):
        for j, v in enumerate(variants):
            a = cell.get((act, c, v))
            if a is not None:
                text = "fell" if a["rms_theta_rad"] is None else f"{1000 * a['rms_theta_rad']:.0f}"
                dark = not 0.15 < a["success"] < 0.85  # the colour map's ends are dark
                ax.text(j, i, text, ha="center", va="center", fontsize=8, color="white" if dark else "black")
            else:
                ax.text(j, i, "not run", ha="center", va="center", fontsize=6, color="0.5")
    ax.set_xticks(range(len(variants)), variants, rotation=45, ha="right", fontsize=9)
    ax.set_yticks(range(len(rows)), [f"{c} ({act})" for act, c in rows], fontsize=9)
    ax.set_xticks(np.arange(-0.5, len(variants)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(rows)), minor=True)
    ax.grid(which="minor", color="white", lw=1.5)
    ax.tick_params(which="minor", length=0)
    bar = fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01)
    bar.set_label("share of seeds balanced", fontsize=9)
    ax.set_title("ablations: colour = seeds balanced; number = rms theta, mrad, over those (\"fell\": none)", fontsize=10)
    fig.tight_layout()
    path = out / "ablation.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
