"""Figure 8 and Figure 9 of the paper from an experiment's JSON, as PNG files (matplotlib, Agg).

matplotlib is imported only inside these functions, and only its object-oriented API with the
Agg canvas is used (no pyplot, no global state), so importing this module is cheap and nothing
here needs a display.

- `figure8`: one row per method; at each 100-demonstration evaluation a stacked bar of the
  lane preference (lanes 0-4), the number of demonstrations above it and the collision
  percentage under it; the teacher's bar on the right.
- `figure9`: over CBA's training, (a) requests (CE) and corrections (CD) per 100-timestep
  interval, (b) their cumulative counts and the total.
- `make_figures`: both, for every seed of a result, into a directory.

Example:
    >>> import os, tempfile
    >>> from experiments.section6 import Domain, ExperimentConfig, run_experiment
    >>> cfg = ExperimentConfig(initial_demos=40, eval_every=20, eval_steps=50, max_demos=70, max_steps=200)
    >>> result = run_experiment(["cba"], [0], cfg, domain=Domain("toy"), workers=1)
    >>> paths = make_figures(result, tempfile.mkdtemp())
    >>> sorted(os.path.basename(p) for p in paths)
    ['figure8_seed0.png', 'figure9_seed0.png']
"""

from __future__ import annotations

import os

import numpy as np

from .summary import runs_for

__all__ = ["figure8", "figure9", "make_figures", "LANE_LABELS", "LANE_COLOURS"]

#: Lane names, lane 0 (left shoulder) first.
LANE_LABELS = ("left shoulder", "left lane", "centre lane", "right lane", "right shoulder")
#: One colour per lane.
LANE_COLOURS = ("#8c6d31", "#3182bd", "#31a354", "#e6550d", "#bdbdbd")

_TITLES = {"tg": "TG", "ce_s": "CE_S", "ce_m": "CE_M", "cd": "CD", "cba": "CBA", "dagger": "DAgger",
           "hg-dagger": "HG-DAgger"}


def _figure(width, height):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _bar(ax, x, lanes, top_text, bottom_text, width=0.8):
    bottom = 0.0
    for frac, colour in zip(lanes, LANE_COLOURS):
        ax.bar(x, frac, width, bottom=bottom, color=colour, edgecolor="white", linewidth=0.3)
        bottom += frac
    ax.text(x, 1.02, top_text, ha="center", va="bottom", fontsize=6)
    ax.text(x, -0.04, bottom_text, ha="center", va="top", fontsize=6)


def figure8(result, path, *, seed=None):
    """Figure 8 for one seed (the first by default); returns ``path``.

    Args:
        result: the dict of `run_experiment` (or its JSON).
        path: where to write the PNG.
        seed: which seed's runs to draw.
    """
    seed = result["seeds"][0] if seed is None else seed
    rows = []
    for m in result["methods"]:
        runs = [r for r in runs_for(result, m) if r["seed"] == seed]
        if runs:
            title = _TITLES.get(m, m)
            if m == "ce_s":
                title += f" ({runs[0]['threshold']:g})"
            rows.append((title, runs[0]))
    if not rows:
        raise ValueError(f"figure8: no runs for seed {seed}")
    teacher = next(t for t in result["teacher"] if t["seed"] == seed)["evaluation"]
    n = max(len(r["evaluations"]) for _, r in rows)
    fig = _figure(max(6.0, 0.42 * (n + 2) + 1.5), 1.35 * len(rows) + 0.8)
    gs = fig.add_gridspec(len(rows), 2, width_ratios=[n, 1.3], wspace=0.05, hspace=0.65,
                          left=0.1, right=0.98, top=0.93, bottom=0.1)
    for i, (title, run) in enumerate(rows):
        ax = fig.add_subplot(gs[i, 0])
        for j, ev in enumerate(run["evaluations"]):
            _bar(ax, j, ev["lane_preference"], str(ev["demonstrations"]), f"{ev['collision_percent']:.1f}")
        ax.set_xlim(-0.6, n - 0.4)
        ax.set_ylim(0, 1)
        ax.set_xticks([])
        ax.set_yticks([0, 0.5, 1])
        ax.tick_params(labelsize=6)
        stop = run["stopped"] + (" (cap)" if run["cap_hit"] else "")
        ax.set_ylabel(title, fontsize=8)
        ax.set_title(f"stopped: {stop}; training collisions: {run['training']['collisions']}", fontsize=6,
                     loc="left", pad=8)
        tax = fig.add_subplot(gs[i, 1])
        _bar(tax, 0, teacher["lane_preference"], "teacher", f"{teacher['collision_percent']:.1f}", width=0.8)
        tax.set_xlim(-0.6, 0.6)
        tax.set_ylim(0, 1)
        tax.set_xticks([])
        tax.set_yticks([])
    from matplotlib.patches import Patch

    fig.legend([Patch(color=c) for c in LANE_COLOURS], LANE_LABELS, loc="lower center", ncol=5, fontsize=7,
               frameon=False)
    fig.suptitle(f"Figure 8 (seed {seed}): lane preference at each evaluation; demonstrations above, "
                 f"collision % below", fontsize=8)
    fig.savefig(path)
    return path


def figure9(result, path, *, seed=None, method="cba"):
    """Figure 9 for one seed's CBA run: requests and corrections per 100 timesteps, and cumulative.

    Returns:
        ``path``.
    """
    seed = result["seeds"][0] if seed is None else seed
    runs = [r for r in runs_for(result, method) if r["seed"] == seed]
    if not runs:
        raise ValueError(f"figure9: no {method} run for seed {seed}")
    tl = runs[0]["timeline"]
    width = tl["interval"]
    req = np.asarray(tl["requested"], dtype=float)
    cor = np.asarray(tl["corrective"], dtype=float)
    ini = np.asarray(tl["initial"], dtype=float)
    x = np.arange(len(req)) * width
    fig = _figure(9.0, 4.2)
    gs = fig.add_gridspec(2, 2, width_ratios=[1.4, 1], hspace=0.35, wspace=0.25, left=0.07, right=0.98,
                          top=0.88, bottom=0.12)
    top = fig.add_subplot(gs[0, 0])
    bottom = fig.add_subplot(gs[1, 0], sharex=top)
    for ax, values, label, colour in ((top, req, "requests (CE)", "#3182bd"), (bottom, cor, "corrections (CD)",
                                                                             "#e6550d")):
        ax.bar(x, values, width * 0.9, align="edge", color=colour)
        ax.bar(x, ini, width * 0.9, bottom=values, align="edge", color="#d9d9d9")
        ax.set_ylabel(label, fontsize=7)
        ax.set_ylim(0, max(5.0, 1.15 * max(values.max(initial=0), 1.0)))
        ax.tick_params(labelsize=6)
    bottom.set_xlabel("training timestep (grey: the non-interactive start, off the scale)", fontsize=7)
    top.set_title("(a) demonstrations per 100-timestep interval", fontsize=8)
    cum = fig.add_subplot(gs[:, 1])
    cum.plot(x + width, np.cumsum(req), label="requests (CE)", color="#3182bd")
    cum.plot(x + width, np.cumsum(cor), label="corrections (CD)", color="#e6550d")
    cum.plot(x + width, np.cumsum(req + cor + ini), label="total (with the start)", color="black")
    cum.set_xlabel("training timestep", fontsize=7)
    cum.set_title("(b) cumulative demonstrations", fontsize=8)
    cum.legend(fontsize=7, frameon=False)
    cum.tick_params(labelsize=6)
    total_interactive = req.sum() + cor.sum()
    share = 100.0 * req.sum() / total_interactive if total_interactive else float("nan")
    fig.suptitle(f"Figure 9 (seed {seed}, {_TITLES.get(method, method)}): Confident Execution gave "
                 f"{share:.0f}% of the interactive demonstrations", fontsize=8)
    fig.savefig(path)
    return path


def make_figures(result, directory, *, seeds=None) -> list:
    """Write ``figure8_seed{s}.png`` (and ``figure9_seed{s}.png`` when CBA ran) for each seed.

    Returns:
        The paths written.
    """
    os.makedirs(directory, exist_ok=True)
    out = []
    for s in (result["seeds"] if seeds is None else seeds):
        out.append(figure8(result, os.path.join(directory, f"figure8_seed{s}.png"), seed=s))
        if any(r["method"] == "cba" and r["seed"] == s for r in result["runs"]):
            out.append(figure9(result, os.path.join(directory, f"figure9_seed{s}.png"), seed=s))
    return out
