"""How the labels of recorded highway sessions agree with the teacher's rule on the states they label.

A session's demonstrations (`wrappers.export.recording_demonstrations`: the states and labels the
learner was trained on, withdrawn ones left out) are compared with what `FeatureDriver`'s rule does
on the same recorded state, the agent's observation. That is the label a person following the rule
would give without a reaction delay, a wrong key or a misread distance. The disagreements are
counted by where the label came from: the initial phase (``initial``: every frame a demonstration,
so a lane-change key that lands late leaves the frames before it labelled "keep the lane"), an
answer to a request (``requested``: the road is frozen, so only a wrong key or a misread distance
disagrees) and a correction (``corrective``). ``bench/refit.py --labels rule`` fits the same states
with the rule's labels, to see what the disagreements cost the policy.

Run:
    python bench/teaching.py --json --seed 0      # its last line names the recording ("record")
    python bench/labels.py RECORDING.jsonl [...] [--json]

Example:
    >>> r = audit(["recordings/sample-cba.jsonl"])
    >>> r["by_source"]["initial"]["labels"], 0 <= r["disagreement_share"] <= 1
    (100, True)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: The sources of a demonstration, in the order they are reported.
SOURCES = ("initial", "requested", "corrective", "teacher")


def rule_labels(path):
    """``(demonstrations, rule's labels)`` of a highway recording: `recording_demonstrations` and
    `FeatureDriver().rule_action` on each demonstration's state, with the recording's lane-change
    duration (its env's ``lane_change_steps``, else the env's default).

    Raises:
        ValueError: the recording is not of the highway (``cba/PaperHighway-v0``).
        wrappers.recording.RecordingError: not a readable recording.
    """
    from wrappers.export import recording_demonstrations
    from wrappers.recording import read_recording

    env = read_recording(path).header.get("env") or {}
    if env.get("id") != "cba/PaperHighway-v0":
        raise ValueError(f"{path} is a recording of {env.get('id')!r}; the teacher's rule is the highway's "
                         f"(cba/PaperHighway-v0)")
    d = recording_demonstrations(path)
    return d, rule_actions(d.states, env.get("kwargs"))


def rule_actions(states, env_kwargs=None):
    """`FeatureDriver().rule_action` on each state, with the lane-change duration of the highway's
    ``env_kwargs`` (``lane_change_steps``, else the env's default)."""
    import numpy as np

    from wrappers.highway import FeatureDriver, PaperHighwayEnv

    kwargs = env_kwargs or {}
    steps = int(kwargs.get("lane_change_steps", PaperHighwayEnv.default_config()["lane_change_steps"]))
    rule = FeatureDriver()
    return np.array([rule.rule_action(s, steps) for s in states], dtype=np.int64)


def audit(paths) -> dict:
    """The labels of the recordings against the rule's, pooled: per source, the labels, the
    disagreements and their share, and the (rule's action, label) pairs of the disagreements."""
    by_source = {}
    for path in paths:
        d, rule = rule_labels(path)
        for source, label, want in zip(d.sources, d.actions.tolist(), rule.tolist()):
            s = by_source.setdefault(source, {"labels": 0, "disagree": 0, "pairs": {}})
            s["labels"] += 1
            if label != want:
                s["disagree"] += 1
                key = f"{want}->{label}"
                s["pairs"][key] = s["pairs"].get(key, 0) + 1
    for s in by_source.values():
        s["share"] = s["disagree"] / s["labels"]
        s["pairs"] = dict(sorted(s["pairs"].items(), key=lambda kv: (-kv[1], kv[0])))
    order = {k: i for i, k in enumerate(SOURCES)}
    by_source = dict(sorted(by_source.items(), key=lambda kv: order.get(kv[0], len(order))))
    labels = sum(s["labels"] for s in by_source.values())
    disagree = sum(s["disagree"] for s in by_source.values())
    return {"recordings": len(paths), "labels": labels, "disagree": disagree,
            "disagreement_share": disagree / labels if labels else None, "by_source": by_source}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recordings", nargs="+", help="highway recordings (cbatui teach --record, bench/teaching.py's 'record')")
    p.add_argument("--json", action="store_true", help="print the counts as one JSON object")
    args = p.parse_args(argv)
    from wrappers.recording import RecordingError

    try:
        r = audit(args.recordings)
    except (OSError, ValueError, RecordingError) as e:
        print(f"labels: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(r))
        return 0
    from wrappers.highway import ACTION_NAMES

    share = "—" if r["disagreement_share"] is None else f"{r['disagreement_share']:.1%}"
    print(f"{r['recordings']} recording(s), {r['labels']} labels, {r['disagree']} ({share}) not the rule's "
          f"action on the state they label")
    for source, s in r["by_source"].items():
        pairs = ", ".join(f"rule {ACTION_NAMES[int(k.split('->')[0])]} labelled "
                          f"{ACTION_NAMES[int(k.split('->')[1])]} {n}" for k, n in list(s["pairs"].items())[:4])
        print(f"  {source}: {s['labels']} labels, {s['disagree']} ({s['share']:.1%}) disagree"
              + (f"; {pairs}" if pairs else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
