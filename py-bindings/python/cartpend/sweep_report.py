"""A seed sweep's results (`cartpend.sweep`) as the learning table and as performance profiles.

The table gives per row what a reader needs to trust it: success over
seeds x starts with its Wilson interval, the IQM of the per-seed success
rate and of the task's figure with rliable's bootstrap intervals over
seeds, the worst seed, the designed controller in the same runs, and the
training cost (wall time per seed, env-steps per second). The profiles plot
(rliable's `create_performance_profile`) shows, per row, the fraction of
seeds whose success rate is at least tau: one curve, where a table would
need one column per threshold. Beside it, the same for the task's figure
over the designed controller's in the same runs (the fraction of seeds
within tau times it): where every seed succeeds (Track), the success profile
is one flat line and the figure is what tells the seeds apart.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cartpend import evaluate as ev

#: What the figure column means, per task.
FIGURE = {"balance": "rms theta rad", "track": "rms x - x_ref m", "swingup": "rms theta rad (after the catch)"}


def _fmt(v, spec: str = ".4f") -> str:
    return "fell" if v is None else ("n/a" if isinstance(v, float) and math.isnan(v) else format(v, spec))


def _iqm(cell: dict, spec: str) -> str:
    if cell["iqm"] is None:
        return "fell"
    lo, hi = cell["ci95"]
    return f"{format(cell['iqm'], spec)} [{format(lo, spec)}, {format(hi, spec)}]"


def _peer(row: dict, figure_key: str) -> str:
    p = row.get("peer")
    if not p:
        return "none built"
    return f"{p['controller']}: {p['successes']}/{p['runs']}, {_fmt(p.get(figure_key))}"


def _row_line(r: dict) -> str:
    figure_key = ev.figure_key(r["task"])
    w = r["worst_seed"]
    worst = "-" if w is None else f"seed {w['seed']}: {w['successes']}/{w['runs']}, {_fmt(w['figure'])}"
    walls = r["wall_s"]
    wall = f"{np.mean(walls):.0f} ({min(walls):.0f}-{max(walls):.0f})" if walls else "-"
    sps = [s["steps_per_s"] for s in r["per_seed"] if s.get("steps_per_s")]
    rate = f"{np.mean(sps) / 1000:.0f} k" if sps else "-"
    failed = f" ({len(r['failed_seeds'])} failed)" if r["failed_seeds"] else ""
    name = r["row"] + (" (randomized)" if r["randomize"] and "randomized" not in r["row"] else "")
    return (f"| {name} | {len(r['seeds'])}{failed} | {r['successes']}/{r['runs']} | [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}] "
            f"| {_iqm(r['success_iqm'], '.2f')} | {_iqm(r['figure_iqm'], '.4f')} | {worst} | {_peer(r, figure_key)} "
            f"| {wall} | {rate} |")


def markdown(results: dict) -> str:
    """The learning table, one line per row, with the command and commit that reproduce it."""
    prov = results.get("provenance", {})
    commit = prov.get("commit") or "unknown"
    lines = [
        f"command: `{results['command']}`",
        f"code: cartpend {prov.get('cartpend')} at commit {commit}{' (uncommitted changes)' if prov.get('dirty') else ''}; "
        f"versions {', '.join(f'{k} {v}' for k, v in (prov.get('versions') or {}).items() if v)}",
        "",
        "Per row: the final model of each training seed under its task's protocol (protocol seed 0). "
        "Figure: Balance rms theta rad, Track rms x - x_ref m, SwingUp rms theta after the catch; "
        "IQM over seeds with rliable's stratified bootstrap 95 % interval.",
        "",
        "| row | seeds | success (seeds x starts) | 95 % CI | success IQM [95 % CI] | figure IQM [95 % CI] "
        "| worst seed | designed controller, same runs | wall time per seed s (range) | env-steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [_row_line(r) for r in results["rows"].values()]
    return "\n".join(lines) + "\n"


def figure_ratios(row: dict) -> np.ndarray | None:
    """Each seed's figure over the designed controller's in the same runs (lower is better; inf for a
    seed that balanced no run), or None when the row has no peer figure to compare with."""
    peer = ev.figure_of(row["task"], row.get("peer") or {})
    if not row["per_seed"] or peer is None or not math.isfinite(peer) or peer <= 0:
        return None
    return np.array([[s["figure"] / peer if s["figure"] is not None and math.isfinite(s["figure"]) else math.inf]
                     for s in row["per_seed"]])


def plot_profiles(results: dict, path: Path) -> Path | None:
    """Performance profiles over seeds, one curve per row (rliable), to `path`: the per-seed success
    rate (left) and the figure over the designed controller's (right). None when matplotlib is not
    installed: the table stands alone."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from rliable import library as rly
        from rliable import plot_utils
    except ImportError:
        return None
    scores = {name: np.array([[s["successes"] / s["runs"]] for s in r["per_seed"]])
              for name, r in results["rows"].items() if r["per_seed"]}
    if not scores:
        return None
    # from just below the worst seed's rate: where every row sits near 1, a profile from 0 is a flat
    # line with the differences squeezed into its last tenth
    lowest = min(float(v.min()) for v in scores.values())
    taus = np.linspace(max(0.0, np.floor(lowest * 10.0) / 10.0 - 0.1), 1.0, 81)
    profiles, cis = rly.create_performance_profile(scores, taus, reps=500)
    fig, (ax, ax_fig) = plt.subplots(1, 2, figsize=(13, 4.5), dpi=120)
    colors = dict(zip(scores, plt.get_cmap("tab10").colors))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, colors=colors,
                                         xlabel=r"success rate over the protocol's starts $\tau$",
                                         ylabel=r"fraction of seeds with success $\geq \tau$", ax=ax)
    ax.legend([plt.Line2D([0], [0], color=colors[n], lw=2) for n in scores], list(scores), fontsize=8,
              loc="lower left")
    ax.set_title(f"Success over training seeds ({max(len(v) for v in scores.values())} seeds a row)")
    _plot_figure_profiles(results, ax_fig, colors, rly, plot_utils)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)
    return path


def _plot_figure_profiles(results: dict, ax, colors: dict, rly, plot_utils) -> None:
    """The fraction of seeds whose figure is within tau times the designed controller's. rliable
    counts scores above tau, so the ratios go in negated (within tau <=> -ratio >= -tau)."""
    ratios = {n: v for n, r in results["rows"].items() if n in colors and (v := figure_ratios(r)) is not None}
    if not ratios:
        ax.set_axis_off()
        return
    finite = [float(x) for v in ratios.values() for x in v.ravel() if math.isfinite(x)]
    top = max([2.0, *finite]) * 1.05
    taus = np.linspace(0.0, top, 121)
    profiles, cis = rly.create_performance_profile({n: -v for n, v in ratios.items()}, -taus, reps=500)
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis,
                                         colors={n: colors[n] for n in ratios},
                                         xlabel=r"figure over the designed controller's, same runs $\tau$",
                                         ylabel=r"fraction of seeds within $\tau$", ax=ax)
    ax.axvline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_title("The task's figure (Track: rms x - x_ref; else rms theta)")
