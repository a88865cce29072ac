"""How much the confidence thresholds hang on the held-out split: a recording's demonstrations refitted
with other learner seeds.

Section 4.2.2 of the paper sets a boundary's threshold from the held-out points it misclassified;
which points are held out is drawn at random at each retrain (`cba.CBAOptions.holdout`, a quarter by
default). This replays a recording (`wrappers.replay.Replay`) to get its demonstrations, then fits,
for the first N of them (N: each of ``--at``, shares of the demonstrations), one learner with the
recording's options for each learner seed, and reports the thresholds per decision boundary and the
share of the recording's states on which that learner would ask (the distance test included). A
learner's seed draws its split and a GMM's seed; the named forests keep their own ``random_state``
(0), so with them the spread over seeds is the split's alone. For a forest the same is done with
``holdout="out-of-bag"`` (no split: the forest's own out-of-bag classification of every
demonstration, `docs/core.md`): the thresholds with no split to draw. Nothing is written.

Run:
    python bench/thresholds.py RECORDING.jsonl [--seeds 0-4] [--at 0.5,1] [--json]

Example:
    >>> r = measure("recordings/sample-cba.jsonl", seeds=[0, 1], at=[1.0])
    >>> [row["holdout"] for row in r["rows"]], r["rows"][0]["demonstrations"] == r["demonstrations"]
    ([0.25, 'out-of-bag'], True)
    >>> all(0 <= s <= 1 for row in r["rows"] for s in row["ask_share"])
    True
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def _demonstrations(path):
    """The recording's learner options, its demonstrations ``(states, actions)`` in order, and the
    states of its frames (what the session met)."""
    from wrappers.replay import replay_to_end

    replay = replay_to_end(path)
    learner = replay.wrapper.learner
    demos = learner.demonstrations
    states = np.array([r["state"] for r in replay.recording.records if r.get("type") == "frame"], dtype=float)
    options = learner.options.to_dict()
    return options, np.array([d.state for d in demos], dtype=float), np.array([d.action for d in demos]), states


def _fit(options, X, y, seed, holdout):
    from cba import CBALearner

    learner = CBALearner(**{**options, "seed": seed, "holdout": holdout, "auto_retrain": False})
    for s, a in zip(X, y):
        learner.demonstrate(s, int(a), retrain=False)
    return learner.retrain()


def _holdouts(options):
    """The recording's own split, and the out-of-bag one where its policy has it."""
    from cba.options import OUT_OF_BAG, OUT_OF_BAG_POLICIES

    own = options.get("holdout", 0.25)
    policy = options.get("policy")
    return [own] + ([OUT_OF_BAG] if own != OUT_OF_BAG and isinstance(policy, str) and policy in OUT_OF_BAG_POLICIES
                    else [])


def measure(path, seeds=(0, 1, 2, 3, 4), at=(0.5, 1.0)) -> dict:
    """The thresholds and ask shares of learners refitted on the recording's demonstrations (see the
    module docstring): one row per (N, holdout), each with one entry per seed."""
    from cba.saved import policy_to_json

    options, X, y, states = _demonstrations(path)
    if len(X) < 4:
        raise ValueError(f"{path}: {len(X)} demonstrations; a threshold needs at least 4")
    for share in at:
        if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0.0 < share <= 1.0:
            raise ValueError(f"--at: each share of the demonstrations must be in (0, 1], got {share!r}")
    rows = []
    for share in at:
        n = max(4, int(round(share * len(X))))
        for holdout in _holdouts(options):
            thresholds, asks = [], []
            for seed in seeds:
                learner = _fit(options, X[:n], y[:n], int(seed), holdout)
                conf = learner.thresholds["confidence"]
                thresholds.append(conf if isinstance(conf, list) else [conf])
                decisions = [learner.decide(s) for s in states]
                asks.append(float(np.mean([not d.autonomous for d in decisions])))
            rows.append({"demonstrations": n, "holdout": holdout, "seeds": [int(s) for s in seeds],
                         "thresholds": thresholds, "ask_share": asks})
    return {"recording": str(path), "policy": policy_to_json(options.get("policy")), "demonstrations": len(X),
            "states": len(states), "rows": rows}


def _span(values):
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "—"
    return f"{np.mean(v):.3f} [{min(v):.3f}, {max(v):.3f}]"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recording", help="a recording (.jsonl)")
    p.add_argument("--seeds", default="0-4", help="learner seeds, e.g. 0-4 or 0,3 (default 0-4)")
    p.add_argument("--at", default="0.5,1", help="shares of the demonstrations to refit on (default 0.5,1)")
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    args = p.parse_args(argv)
    from experiments.section6 import parse_seeds
    from wrappers.recording import RecordingError

    try:
        seeds = parse_seeds(args.seeds)
        try:
            at = [float(x) for x in args.at.split(",") if x.strip()]
        except ValueError:
            raise ValueError(f"--at: shares look like 0.5,1, got {args.at!r}") from None
        r = measure(args.recording, seeds=seeds, at=at)
    except (OSError, RecordingError, ValueError) as e:
        print(f"bench/thresholds.py: {e}", file=sys.stderr)
        return 2
    print(f"{r['recording']}: {r['demonstrations']} demonstrations, {r['states']} states, policy {r['policy']}; "
          f"learner seeds {','.join(map(str, seeds))}: mean [min, max]")
    for row in r["rows"]:
        per = list(zip(*row["thresholds"]))
        print(f"  first {row['demonstrations']} demonstrations, holdout {row['holdout']}: asks on "
              f"{_span(row['ask_share'])} of the states; thresholds "
              + ", ".join(f"boundary {i} {_span(t)}" for i, t in enumerate(per)))
    if args.json:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
