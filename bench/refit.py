"""The same demonstrations, other classifiers: refit a highway recording's labels and judge each policy.

A teaching session's outcome mixes two things: which states the agent asked about (its classifier's
confidence chose them) and how well the classifier learns from them. This script holds the first
fixed: it takes the demonstrations of a recording (`wrappers.export.recording_demonstrations`, in the
order they were given, withdrawn ones left out), fits a `cba.CBALearner` with each policy on the
first N of them, and drives the learned policy alone over the evaluation segments
(`wrappers.highway.evaluate_segments`, with the recording's env settings), beside the teacher
(`FeatureDriver`) on the same segments. It prints one line a (N, policy): mean collision % with its
95% interval, the worst segment, and the lane preference's total variation to the teacher's.

``--labels`` holds the states fixed and changes the labels: ``rule`` gives every demonstration the
teacher's rule's action on its state (`bench/labels.py`: the label a person following the rule gives
without a delay, a wrong key or a misread distance), ``rule-initial`` only those of the initial
phase, ``rule-after-start`` only the answers and corrections; so the difference to ``person`` (the
recording's own labels, the default) is what the person's label noise costs the policy.

``--gate`` also asks of each policy whether Confident Execution's gate would have caught its
collisions: over the decisions in the `GATE_LOOKBACK` before each contact begins, how many the
learner would have asked about instead of acting (`cba.CBALearner.query`: not confident or not
familiar) and how many were not the teacher's rule's action on the observation. The segments then
run one after another (slower).

Usage::

    python bench/teaching.py --json --seed 0      # its last line names the recording ("record")
    python bench/refit.py RECORDING --sizes 350,400,450,500 --policies extra-trees,extra-trees-all
    python bench/refit.py RECORDING --json        # one JSON object a line
    python bench/refit.py RECORDING --sizes 450,500 --policies extra-trees-hybrid-balanced --labels rule
    python bench/refit.py RECORDING --sizes 450 --policies extra-trees-hybrid-balanced --gate
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _bench_labels():
    """bench/labels.py, beside this file (bench/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_labels", Path(__file__).resolve().parent / "labels.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: ``--labels``: which demonstrations get the teacher's rule's action on their state instead of their label.
LABELS = ("person", "rule", "rule-initial", "rule-after-start")


#: ``--gate``: how many decisions before a contact begins are judged.
GATE_LOOKBACK = 3


def before_contacts(log, lookback=GATE_LOOKBACK):
    """The gate's record before the contacts of a drive: ``log`` holds one dict a decision, in order,
    with ``step`` (it falls at a new segment), ``collision`` (in contact when deciding), ``asks``
    and ``rule`` (the decision was the rule's action). A contact begins at a decision in contact
    whose previous decision in the segment was not; the ``lookback`` decisions before it are judged
    (fewer at a segment's start).

    Example:
        >>> log = [dict(step=s, collision=c, asks=a, rule=r) for s, c, a, r in
        ...        [(1, False, False, True), (2, False, True, False), (3, True, False, True), (4, True, False, True),
        ...         (1, False, False, False), (2, True, False, True)]]
        >>> before_contacts(log, 2)
        {'contacts': 2, 'decisions': 3, 'would_ask': 1, 'not_rule': 2, 'not_rule_would_ask': 1}
    """
    out = {"contacts": 0, "decisions": 0, "would_ask": 0, "not_rule": 0, "not_rule_would_ask": 0}
    start = 0  # the index of the segment's first decision
    for i, e in enumerate(log):
        if i and e["step"] < log[i - 1]["step"]:
            start = i
        if e["collision"] and i > start and not log[i - 1]["collision"]:
            out["contacts"] += 1
            for b in log[max(start, i - lookback):i]:
                out["decisions"] += 1
                out["would_ask"] += bool(b["asks"])
                out["not_rule"] += not b["rule"]
                out["not_rule_would_ask"] += bool(b["asks"]) and not b["rule"]
    return out


def refit(path, sizes, policies, *, segments=10, seed=0, labels="person", gate=False):
    """Yield one row (a dict) per size and policy; the first row is the teacher's. ``labels`` is one
    of `LABELS`; with ``gate``, each row also holds `before_contacts` of its drive (``"gate"``)."""
    import numpy as np

    from cba import CBALearner
    from experiments.section6.runner import tv_distance
    from wrappers.export import recording_demonstrations
    from wrappers.highway import FeatureDriver, evaluate_segments
    from wrappers.recording import read_recording

    header = read_recording(path).header
    env = header.get("env") or {}
    if env.get("id") != "cba/PaperHighway-v0":
        raise ValueError(f"{path} is a recording of {env.get('id')!r}; this benchmark judges the highway "
                         f"(cba/PaperHighway-v0) only")
    config = env.get("kwargs") or None
    if labels not in LABELS:
        raise ValueError(f"labels must be one of {', '.join(LABELS)}, got {labels!r}")
    d = recording_demonstrations(path)
    X, y = np.asarray(d.states, dtype=float), np.asarray(d.actions)
    if labels != "person":
        rule = _bench_labels().rule_actions(X, config)
        initial = np.array([s == "initial" for s in d.sources], dtype=bool)
        take = {"rule": np.ones_like(initial), "rule-initial": initial, "rule-after-start": ~initial}[labels]
        y = np.where(take, rule, y)
    teacher = evaluate_segments(FeatureDriver(), segments=segments, config=config)
    yield {"n": None, "policy": "teacher (FeatureDriver)", "collision_percent": teacher["collision_percent"],
           "collision_ci95": teacher["collision_ci95"], "collision_max": teacher["collision_max"], "lane_tv": 0.0,
           "lane_preference": teacher["lane_preference"]}
    for n in sizes:
        if n > len(y):
            raise ValueError(f"{path} holds {len(y)} demonstrations, fewer than --sizes asks ({n})")
        for policy in policies:
            learner = CBALearner(policy, seed=seed).fit(X[:n], y[:n])
            extra = {}
            if gate:
                log, rule = [], FeatureDriver()

                def judged(obs, info, learner=learner, log=log):
                    d = learner.query(obs)
                    log.append({"step": info["step"], "collision": bool(info["collision"]), "asks": d.asks,
                                "rule": d.action == rule.rule_action(obs, info["lane_change_steps"])})
                    return d.action

                r = evaluate_segments(judged, segments=segments, config=config)
                extra["gate"] = before_contacts(log)
            else:
                r = evaluate_segments(lambda obs, infos: learner.act_batch(np.stack(obs)), segments=segments,
                                      config=config, batched=True)
            yield {**extra, "n": n, "policy": policy, "labels": labels, "collision_percent": r["collision_percent"],
                   "collision_ci95": r["collision_ci95"], "collision_max": r["collision_max"],
                   "lane_tv": tv_distance(r["lane_preference"], teacher["lane_preference"]),
                   "lane_preference": r["lane_preference"]}


def _gate_line(g):
    return (f"  before {g['contacts']} contacts: {g['decisions']} decisions, would ask {g['would_ask']}, "
            f"not the rule's {g['not_rule']} (asked {g['not_rule_would_ask']})")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", help="a highway recording (cbatui teach --record, bench/teaching.py's 'record')")
    p.add_argument("--sizes", default="350,400,450,500", help="the numbers of first demonstrations to fit on")
    p.add_argument("--policies", default="extra-trees,extra-trees-all", help="built-in classifier names, commas")
    p.add_argument("--segments", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="the learner's seed")
    p.add_argument("--labels", choices=LABELS, default="person",
                   help="person: the recording's labels (default); rule: every demonstration labelled with the "
                        "teacher's rule's action on its state; rule-initial / rule-after-start: only the initial "
                        "phase's, or only the answers' and corrections'")
    p.add_argument("--gate", action="store_true",
                   help=f"also count, over the {GATE_LOOKBACK} decisions before each contact begins, those the learner "
                        f"would have asked about and those that were not the rule's action")
    p.add_argument("--json", action="store_true", help="one JSON object a line")
    args = p.parse_args(argv)
    from cba import CLASSIFIER_NAMES

    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        p.error(f"--sizes: expected integers separated by commas, got {args.sizes!r}")
    if any(n < 2 for n in sizes):
        p.error(f"--sizes: each size must be at least 2, got {args.sizes!r}")
    policies = args.policies.split(",")
    unknown = [q for q in policies if q not in CLASSIFIER_NAMES]
    if unknown:
        p.error(f"--policies: unknown {', '.join(unknown)}; expected some of {', '.join(CLASSIFIER_NAMES)}")
    try:
        for row in refit(args.recording, sizes, policies, segments=args.segments, seed=args.seed,
                         labels=args.labels, gate=args.gate):
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                lo, hi = row["collision_ci95"]
                lanes = " ".join(f"{v:.2f}" for v in row["lane_preference"])
                print(f"{row['n'] if row['n'] else '':>5} {row['policy']:<24} {row.get('labels', ''):<16} "
                      f"{row['collision_percent']:5.2f}% "
                      f"[{lo:.2f}, {hi:.2f}] worst {row['collision_max']:4.1f}%  lane TV {row['lane_tv']:.2f}  "
                      f"lanes {lanes}" + (_gate_line(row["gate"]) if "gate" in row else ""), flush=True)
    except (OSError, ValueError) as e:
        print(f"refit: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
