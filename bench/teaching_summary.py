"""The table rows and the means of `bench/teaching.py` runs, from their ``--json`` output.

docs/tui.md's tables of simulated sessions and the means beside them come from this script, so a
reader can make them again from the runs' output:

    python bench/teaching.py --json --seed 0 --view sensed > runs/s0.json     # one file a run
    python bench/teaching.py --json --seed 1 --view sensed > runs/s1.json
    python bench/teaching_summary.py runs/s0.json runs/s1.json                # the rows, then the means
    python bench/teaching_summary.py --json runs/*.json                       # the means as one JSON object

Each file is what `bench/teaching.py --json` printed: its last line is the run's JSON object (the
lines before it, one per evaluation, are skipped). A row is labelled by the view, ``ahead`` with the
features ahead, and the seed. The means: how many runs were collision-free within their budget (and
at which minutes), the requests a minute after minute 3, the frozen share, the demonstrations and
corrections, the training collision timesteps, and the last evaluation's collisions and lane TV (for
a collision-free run, the evaluation that stopped it), plus the labels a minute (answers and
corrections) from minute 3 to the earliest minute every run reached (or ``--labels-until M``),
which does not favour runs that stopped early as the requests a minute after minute 3 do.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys

__all__ = ["read_run", "row", "summary"]


def read_run(path):
    """The JSON object on the last non-empty line of ``path`` (`bench/teaching.py --json`'s output).

    Raises:
        ValueError: the file has no such line, or it is not a run's object.
    """
    try:
        with open(path, encoding="utf-8") as f:
            lines = [line for line in f.read().splitlines() if line.strip()]
    except OSError as e:
        raise ValueError(f"{path}: cannot be read ({e.strerror or e})") from None
    try:
        run = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        run = None
    need = ("seed", "minutes_to_collision_free", "requests_per_minute_after_3", "frozen_share", "evaluations")
    if not isinstance(run, dict) or any(k not in run for k in need) or not run["evaluations"]:
        raise ValueError(f"{path}: its last line is not the JSON object of a `bench/teaching.py --json` run "
                         f"with evaluations")
    return run


def _evaluation(e):
    lo, hi = e["collision_ci95"]
    return f"{e['collision_percent']:.2f}% [{lo:.2f}, {hi:.2f}], TV {e['lane_tv']:.2f}"


def label(run) -> str:
    """``sensed, 3`` or ``sensed, ahead, 3``: the view, the features ahead, the seed."""
    parts = [str(run.get("view") or "road")] + (["ahead"] if run.get("features") == "ahead" else [])
    return ", ".join(parts + [str(run["seed"])])


def row(run) -> str:
    """The run's row of docs/tui.md's tables: minutes to collision-free, requests a minute after
    minute 3, frozen share, redundant requests, demonstrations (initial / answers / corrections),
    training collisions, the best minute with lane TV at most 0.2 and the last minute."""
    evals, counts = run["evaluations"], run.get("counts") or {}
    minute = run["minutes_to_collision_free"]
    if minute is not None:
        first, best, last = f"**{minute}** ({_evaluation(evals[-1])})", "–", "–"
    else:
        budget = run.get("budget_minutes", 20)
        first = f"never in {budget:g}"
        within = [e for e in evals if e["lane_tv"] <= 0.2]
        top = min(within, key=lambda e: e["collision_percent"]) if within else None
        best = f"{_evaluation(top)} (minute {top['minute']})" if top else "–"
        last = f"{evals[-1]['collision_percent']:.2f}%, TV {evals[-1]['lane_tv']:.2f}"
    rpm = run["requests_per_minute_after_3"]
    redundant = run.get("redundant_request_share")
    return (f"| {label(run)} | {first} | {'–' if rpm is None else f'{rpm:.1f}'} | {100 * run['frozen_share']:.1f}% | "
            f"{'–' if redundant is None else f'{100 * redundant:.0f}%'} | "
            f"{run.get('demonstrations')} ({counts.get('initial')} / {counts.get('requested')} / "
            f"{counts.get('corrective')}) | {run.get('training_collision_timesteps')} | {best} | {last} |")


def summary(runs, labels_until=None) -> dict:
    """The means over ``runs`` (`read_run`'s objects); see the module's text. ``labels_until``: the
    last minute of the labels a minute (default: the earliest minute every run reached; None in the
    result when a run did not reach it).

    Example:
        >>> e = {"minute": 1, "collision_percent": 0.2, "collision_ci95": [0.1, 0.3], "lane_tv": 0.1,
        ...      "demonstrations": 310}
        >>> run = {"seed": 0, "minutes_to_collision_free": 1, "requests_per_minute_after_3": None,
        ...        "frozen_share": 0.1, "evaluations": [e], "counts": {"corrective": 2}}
        >>> s = summary([run])
        >>> s["collision_free"], s["minutes"], s["last_collision_percent"]
        (1, [1], 0.2)
    """
    runs = list(runs)
    if not runs:
        raise ValueError("summary needs at least one run")

    def mean(values):
        values = [v for v in values if v is not None]
        return statistics.fmean(values) if values else None

    rpm = [r["requests_per_minute_after_3"] for r in runs]
    last = [r["evaluations"][-1] for r in runs]
    reached = min(r["evaluations"][-1]["minute"] for r in runs) if labels_until is None else int(labels_until)
    labels = None
    if reached > 3:
        per_run = []
        for r in runs:
            at = {e["minute"]: e.get("demonstrations") for e in r["evaluations"]}
            if at.get(3) is not None and at.get(reached) is not None:
                per_run.append((at[reached] - at[3]) / (reached - 3))
        labels = mean(per_run) if len(per_run) == len(runs) else None
    return {
        "runs": len(runs),
        "collision_free": sum(r["minutes_to_collision_free"] is not None for r in runs),
        "minutes": sorted(r["minutes_to_collision_free"] for r in runs if r["minutes_to_collision_free"] is not None),
        "requests_per_minute_after_3": mean(rpm),
        "requests_per_minute_range": [min(v for v in rpm if v is not None), max(v for v in rpm if v is not None)]
        if any(v is not None for v in rpm) else None,
        "frozen_share": mean(r["frozen_share"] for r in runs),
        "demonstrations": mean(r.get("demonstrations") for r in runs),
        "corrections": mean((r.get("counts") or {}).get("corrective") for r in runs),
        "training_collision_timesteps": mean(r.get("training_collision_timesteps") for r in runs),
        "last_collision_percent": mean(e["collision_percent"] for e in last),
        "last_lane_tv": mean(e["lane_tv"] for e in last),
        "labels_per_minute": labels, "labels_minutes": [3, reached] if labels is not None else None,
    }


def _fmt(x, spec):
    return "–" if x is None else format(x, spec)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", nargs="+", help="the output of `bench/teaching.py --json`, one file a run")
    p.add_argument("--json", action="store_true", help="print the means as one JSON object instead")
    p.add_argument("--labels-until", type=int, default=None, metavar="M",
                   help="the labels a minute from minute 3 to M (default: the earliest minute every run reached)")
    args = p.parse_args(argv)
    if args.labels_until is not None and args.labels_until <= 3:
        p.error(f"--labels-until must be a minute after 3, got {args.labels_until}")
    try:
        runs = [read_run(path) for path in args.files]
    except ValueError as e:
        print(f"teaching_summary: {e}", file=sys.stderr)
        return 2
    s = summary(runs, args.labels_until)
    if args.json:
        print(json.dumps(s))
        return 0
    for r in runs:
        print(row(r))
    lo_hi = s["requests_per_minute_range"]
    print(f"\n{s['runs']} runs: {s['collision_free']} collision-free within their budget"
          + (f" (at minutes {', '.join(map(str, s['minutes']))})" if s["minutes"] else "")
          + f"; requests a minute after minute 3 {_fmt(s['requests_per_minute_after_3'], '.1f')}"
          + (f" ({lo_hi[0]:.1f} to {lo_hi[1]:.1f})" if lo_hi else "")
          + f"; frozen {_fmt(s['frozen_share'] and 100 * s['frozen_share'], '.1f')}%;"
          f" {_fmt(s['demonstrations'], '.0f')} demonstrations, {_fmt(s['corrections'], '.1f')} corrections;"
          f" {_fmt(s['training_collision_timesteps'], '.1f')} training collision timesteps;"
          f" at the last evaluation {_fmt(s['last_collision_percent'], '.2f')}% collisions, lane TV"
          f" {_fmt(s['last_lane_tv'], '.2f')}"
          + (f"; labels a minute in minutes {s['labels_minutes'][0]}-{s['labels_minutes'][1]}"
             f" {s['labels_per_minute']:.1f}" if s["labels_per_minute"] is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
