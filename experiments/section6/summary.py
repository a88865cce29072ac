"""Summaries of an experiment: per method, the mean and standard deviation over seeds, and a text table.

`summarize` picks CE_S's best threshold from the sweep (the lowest mean final score, collision
percentage + 100 x lane-preference total-variation distance; ties go to fewer demonstrations),
as the paper reports the best fixed threshold, and keeps the whole sweep. `format_summary`
renders the compact terminal table.

Example:
    >>> stats([1.0, 3.0])
    {'mean': 2.0, 'std': 1.0, 'n': 2, 'values': [1.0, 3.0]}
"""

from __future__ import annotations

import math

import numpy as np

from .protocol import METHOD_NAMES, PAPER_RESULTS

__all__ = ["summarize", "format_summary", "format_markdown", "format_segments", "segment_rows", "stats", "METRICS", "runs_for"]

#: Summary metrics: name -> how to read it from one run.
METRICS = {
    "demonstrations": lambda r: r["demonstrations"]["total"],
    "initial": lambda r: r["demonstrations"]["initial"],
    "requested": lambda r: r["demonstrations"]["requested"],
    "corrective": lambda r: r["demonstrations"]["corrective"],
    "teacher": lambda r: r["demonstrations"]["teacher"],
    "collision_percent": lambda r: r["final"]["collision_percent"],
    "tv_distance": lambda r: r["final"]["tv_distance"],
    "training_collisions": lambda r: r["training"]["collisions"],
    "training_collision_steps": lambda r: r["training"]["collision_steps"],
    "context_switches": lambda r: r["training"]["context_switches"],
    "steps": lambda r: r["training"]["steps"],
    "wall_time_s": lambda r: r["wall_time_s"],
    "cpu_time_s": lambda r: r.get("cpu_time_s", r["wall_time_s"]),
}


def stats(values) -> dict:
    """Mean, (population) standard deviation, count and the values themselves."""
    v = [float(x) for x in values]
    if not v:
        return {"mean": math.nan, "std": math.nan, "n": 0, "values": []}
    return {"mean": float(np.mean(v)), "std": float(np.std(v)), "n": len(v), "values": v}


def runs_for(result, method, threshold=None) -> list:
    """The runs of ``method`` (for ce_s: of one ``threshold``; None means the summary's best)."""
    runs = [r for r in result["runs"] if r["method"] == method]
    if method == "ce_s":
        if threshold is None:
            threshold = (result.get("summary") or {}).get("ce_s_best")
            if threshold is None:
                threshold = _ce_s_sweep(runs)[1]
        runs = [r for r in runs if r["threshold"] is not None and math.isclose(r["threshold"], threshold)]
    return sorted(runs, key=lambda r: r["seed"])


def _ce_s_sweep(runs):
    rows = []
    for th in sorted({r["threshold"] for r in runs}):
        rs = [r for r in runs if r["threshold"] == th]
        rows.append({"threshold": th, "score": stats(r["final"]["score"] for r in rs)["mean"],
                     "demonstrations": stats(r["demonstrations"]["total"] for r in rs)["mean"],
                     "collision_percent": stats(r["final"]["collision_percent"] for r in rs)["mean"],
                     "tv_distance": stats(r["final"]["tv_distance"] for r in rs)["mean"],
                     "cap_hits": sum(r["cap_hit"] for r in rs), "n": len(rs)})
    best = min(rows, key=lambda x: (x["score"], x["demonstrations"]))["threshold"] if rows else None
    return rows, best


def summarize(result) -> dict:
    """Per method: `stats` of every metric in `METRICS` over seeds, cap hits and stop reasons.

    Returns:
        ``{"methods": {method: {metric: stats, "cap_hits", "stopped"}}, "ce_s_sweep": [...],
        "ce_s_best": threshold or None, "teacher": stats of the teacher's collisions}``
    """
    out = {"methods": {}, "ce_s_sweep": [], "ce_s_best": None}
    ce_s = [r for r in result["runs"] if r["method"] == "ce_s"]
    if ce_s:
        out["ce_s_sweep"], out["ce_s_best"] = _ce_s_sweep(ce_s)
    for m in METHOD_NAMES:
        runs = runs_for({"runs": result["runs"], "summary": out}, m)
        if not runs:
            continue
        row = {k: stats(f(r) for r in runs) for k, f in METRICS.items()}
        row["cap_hits"] = sum(r["cap_hit"] for r in runs)
        row["stopped"] = [r["stopped"] for r in runs]
        if m == "ce_s":
            row["threshold"] = out["ce_s_best"]
        out["methods"][m] = row
    teachers = result.get("teacher") or []
    out["teacher"] = {"collision_percent": stats(t["evaluation"]["collision_percent"] for t in teachers),
                      "lane_preference": np.mean([t["evaluation"]["lane_preference"] for t in teachers], axis=0).tolist()
                      if teachers else []}
    return out


def _fmt(s, digits=0):
    if s["n"] == 0:
        return "-"
    if s["n"] == 1:
        return f"{s['mean']:.{digits}f}"
    return f"{s['mean']:.{digits}f}±{s['std']:.{digits}f}"


def format_summary(result) -> str:
    """The compact terminal table: one line per method, the paper's numbers beside ours.

    Example:
        >>> print(format_summary({"runs": [], "summary": {"methods": {}, "ce_s_sweep": [], "teacher":
        ...     {"collision_percent": stats([]), "lane_preference": []}}, "seeds": []}).splitlines()[0])
        method       demos (init/req/corr/teach)    coll%  TV    train coll  switches  steps   wall s  stop        paper
    """
    summ = result["summary"]
    lines = [f"{'method':<12} {'demos (init/req/corr/teach)':<30} {'coll%':<6} {'TV':<5} {'train coll':<11} "
             f"{'switches':<9} {'steps':<7} {'wall s':<7} {'stop':<11} paper"]
    for m, row in summ["methods"].items():
        name = m if m != "ce_s" else f"ce_s@{row['threshold']:g}"
        split = "/".join(_fmt(row[k]) for k in ("initial", "requested", "corrective", "teacher"))
        demos = f"{_fmt(row['demonstrations'])} ({split})"
        stops = ",".join(sorted(set(row["stopped"])))
        if row["cap_hits"]:
            stops += f" cap×{row['cap_hits']}"
        paper = PAPER_RESULTS.get(m)
        ptxt = ""
        if paper:
            ptxt = f"{paper['demonstrations']} demos, {paper['collision_percent']}%"
            if "training_collisions" in paper:
                ptxt += f", {paper['training_collisions']} train coll"
        lines.append(f"{name:<12} {demos:<30} {_fmt(row['collision_percent'], 1):<6} {_fmt(row['tv_distance'], 2):<5} "
                     f"{_fmt(row['training_collisions']):<11} {_fmt(row['context_switches']):<9} "
                     f"{_fmt(row['steps']):<7} {_fmt(row['wall_time_s']):<7} {stops:<11} {ptxt}")
    t = summ.get("teacher") or {}
    if t.get("lane_preference"):
        lp = " ".join(f"{x:.2f}" for x in t["lane_preference"])
        lines.append(f"{'teacher':<12} lanes 0-4: {lp}  coll% {_fmt(t['collision_percent'], 1)}")
    if summ.get("ce_s_sweep"):
        lines.append("ce_s sweep: " + "; ".join(
            f"{r['threshold']:g}: {r['demonstrations']:.0f} demos, {r['collision_percent']:.1f}%, TV {r['tv_distance']:.2f}"
            + (f" (cap×{r['cap_hits']})" if r["cap_hits"] else "") for r in summ["ce_s_sweep"]))
    n = len(result.get("seeds") or [])
    if n > 1:
        lines.append(f"mean±std over {n} seeds")
    lines.extend(format_segments(result))
    return "\n".join(lines)


def segment_rows(result) -> list[dict]:
    """Per method (CE_S: the best threshold of the table), the final policy over the set of further
    segments: mean collision percentage over seeds of each seed's mean over segments, the mean of
    each seed's 95% interval bounds, the worst segment, and the lane TV to the teacher on the same
    segments. The teacher's own row comes first."""
    teachers = {t["seed"]: t.get("segments") for t in result.get("teacher") or []}
    best = {m: row.get("threshold") for m, row in (result.get("summary") or {}).get("methods", {}).items()}
    rows = []
    segs = [t for t in teachers.values() if t]
    if segs:
        rows.append({"method": "teacher", "collision_percent": float(np.mean([t["collision_percent"] for t in segs])),
                     "ci95": np.mean([t["collision_ci95"] for t in segs], axis=0).tolist(),
                     "max": max(t["collision_max"] for t in segs), "tv_distance": 0.0, "segments": segs[0]["segments"]})
    by_method = {}
    for run in result.get("runs") or []:
        fs = run.get("final_segments")
        if not fs or (run["method"] == "ce_s" and run["threshold"] != best.get("ce_s")):
            continue
        teacher = teachers.get(run["seed"])
        tv = None
        if teacher:
            tv = 0.5 * float(np.abs(np.asarray(fs["lane_preference"]) - np.asarray(teacher["lane_preference"])).sum())
        by_method.setdefault(run["method"], []).append((fs, tv))
    for m, items in by_method.items():
        tvs = [tv for _, tv in items if tv is not None]
        rows.append({"method": m, "collision_percent": float(np.mean([fs["collision_percent"] for fs, _ in items])),
                     "ci95": np.mean([fs["collision_ci95"] for fs, _ in items], axis=0).tolist(),
                     "max": max(fs["collision_max"] for fs, _ in items),
                     "tv_distance": float(np.mean(tvs)) if tvs else None, "segments": items[0][0]["segments"]})
    return rows


def format_segments(result) -> list[str]:
    """The lines of `segment_rows` for the terminal (nothing when the runs have no segment set)."""
    rows = segment_rows(result)
    if not rows:
        return []
    out = [f"final policy over {rows[0]['segments']} further segments: coll% mean [95% interval]  worst  lane TV"]
    for r in rows:
        tv = "-" if r["tv_distance"] is None else f"{r['tv_distance']:.2f}"
        out.append(f"  {r['method']:<10} {r['collision_percent']:5.2f} [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}]"
                   f"  {r['max']:5.1f}  {tv}")
    return out


def format_markdown(result) -> str:
    """The results table as Markdown (mean ± std over seeds), the paper's numbers in the last columns.

    Example:
        >>> print(format_markdown({"runs": [], "summary": {"methods": {}}}).splitlines()[0][:40])
        | method | demonstrations | initial / re
    """
    head = ("| method | demonstrations | initial / requested / corrective / teacher | final collision % "
            "| lane TV to teacher | training collisions (events / steps) | context switches | training steps "
            "| stopped | paper: demos | paper: collision % | paper: training collisions |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for m, row in result["summary"]["methods"].items():
        name = m if m != "ce_s" else f"ce_s ({row['threshold']:g})"
        split = " / ".join(_fmt(row[k]) for k in ("initial", "requested", "corrective", "teacher"))
        stops = ", ".join(f"{k} ×{row['stopped'].count(k)}" for k in sorted(set(row["stopped"])))
        paper = PAPER_RESULTS.get(m, {})
        lines.append(
            f"| {name} | {_fmt(row['demonstrations'])} | {split} | {_fmt(row['collision_percent'], 1)} "
            f"| {_fmt(row['tv_distance'], 2)} | {_fmt(row['training_collisions'])} / "
            f"{_fmt(row['training_collision_steps'])} | {_fmt(row['context_switches'])} | {_fmt(row['steps'])} "
            f"| {stops} | {paper.get('demonstrations', '–')} | {paper.get('collision_percent', '–')} "
            f"| {paper.get('training_collisions', '–')} |")
    return "\n".join(lines)
