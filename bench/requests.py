"""Why the agent asked: the requests of recorded sessions, by reason, and how many were redundant.

Reads recordings (the app's, the wrapper's, `cbatui experiment --export`'s or `bench/teaching.py`'s;
nothing is re-run) and, over the frames where the agent asked and the answer became a requested
demonstration, counts

- **redundant**: the agent's own action (the decision's) was the one the teacher gave;
- **low confidence** (confidence at or below its boundary's threshold) and **unfamiliar** (distance
  at or above tau_dist), alone or both, by the learner's own tests (`cba.Decision`; before the
  first model both fail);
- **saturated**: low-confidence requests whose boundary's threshold is at least 0.999, i.e. the
  held-out points that boundary misclassified had a confidence of nearly 1, so it asks about
  nearly every state it claims;
- **repeats**: requests within 3 decisions of the previous request (the model retrains every 10
  demonstrations, so the next, nearly equal state is judged by the same model);
- on the highway, the requests per lane;
- **by the agent's own action** (the one it would have taken): the requests, how many were
  redundant, and the median confidence and threshold of the boundary that claimed the state
  (which action's boundary makes the agent ask, and how high its threshold sits);
- **requests a minute of road** in minutes 3-20 and after minute 20 of each session (road time:
  the frames that moved, i.e. not those spent waiting for an answer, each 1/fps s at the frame
  rate then in force: the header's, changed by the app's ``fps`` events; ``--fps`` for a
  recording whose header has none).

Run:
    python bench/requests.py RECORDING.jsonl [...] [--json] [--fps 5]

Example:
    >>> r = summarize(["recordings/sample-cba.jsonl"])
    >>> r["requests"] > 0 and 0 <= r["redundant_share"] <= 1
    True
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: A confidence threshold at least this high asks about almost every state of its boundary.
SATURATED = 0.999
#: A request this many decisions or fewer after the previous one is a repeat.
REPEAT_DECISIONS = 3
#: The windows of road time (minutes) over which requests a minute are reported.
MINUTE_WINDOWS = ((3.0, 20.0), (20.0, float("inf")))


def _share(part, whole):
    return None if not whole else part / whole


def _decision(d, where):
    """The recorded decision as a `cba.Decision` (its own tests say confident and familiar), checked."""
    from cba import Decision

    if not isinstance(d, dict):
        raise ValueError(f"{where}: decision must be an object, got {type(d).__name__}")
    try:
        decision = Decision.from_dict(d)
    except TypeError as e:
        raise ValueError(f"{where}: decision: {e}") from None
    for key in ("confidence", "confidence_threshold", "distance", "distance_threshold"):
        x = getattr(decision, key)
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ValueError(f"{where}: decision.{key} must be a number, got {x!r}")
    return decision


def summarize(paths, fps=None) -> dict:
    """The request counts over the recordings at ``paths`` (see the module docstring).

    A decision is a frame where the agent acted alone or had its request answered (the frames
    spent waiting for the answer are the same decision). A demonstration the teacher took back
    (a ``withdraw`` record, the app's undo) is not counted. ``fps`` is the frame rate of
    recordings whose header has none; without either, their requests a minute are not counted.
    """
    from wrappers.recording import read_recording

    fps = _rate(fps, "fps")
    requests, decisions = [], 0
    road = [0.0] * len(MINUTE_WINDOWS)      # minutes of road in each window, over the recordings
    for path in paths:
        rec = read_recording(path)
        rate = _rate(rec.header.get("fps"), f"{path}: header fps") or fps
        base, moved = (0.0 if rate else None), 0   # road minutes at the last rate change, frames since

        def road_minutes():
            return base + moved / rate / 60.0
        demos = []  # the index into `requests` of each demonstration (None: not a requested one)
        for r in rec.records:
            kind = r.get("type")
            if kind == "fps" and base is not None:
                base, moved = road_minutes(), 0
                where = f"{path}: fps event at frame {r.get('frame')}"
                rate = _rate(r.get("fps"), where)
                if rate is None:
                    raise ValueError(f"{where} has no fps (the new frame rate)")
                continue
            if kind == "withdraw":
                if demos:
                    i = demos.pop()
                    if i is not None:
                        requests[i]["withdrawn"] = True
                continue
            if kind != "frame":
                continue
            start = None if base is None else road_minutes()
            if r.get("source") != "waiting":
                moved += 1
            counted = r.get("counted_as")
            request = None
            d = r.get("decision")
            if d is not None:
                dec = _decision(d, f"{path}: frame {r.get('frame')}")
                if dec.autonomous or counted == "requested":
                    decisions += 1
                if counted == "requested":
                    request = len(requests)
                    requests.append({
                        "decision": decisions, "same": dec.action is not None and dec.action == r.get("action"),
                        "low": not dec.confident, "unfamiliar": not dec.familiar,
                        "saturated": not dec.confident and SATURATED <= dec.confidence_threshold <= 1.0,  # inf: no model yet
                        "lane": (r.get("info") or {}).get("lane"), "withdrawn": False, "path": str(path),
                        "action": dec.action, "confidence": dec.confidence, "threshold": dec.confidence_threshold,
                        "minute": start})
            if counted in ("initial", "requested", "corrective", "teacher"):
                demos.append(request)
        if base is not None:
            minutes = road_minutes()
            for i, (lo, hi) in enumerate(MINUTE_WINDOWS):
                road[i] += max(0.0, min(minutes, hi) - lo)
    kept = [q for q in requests if not q["withdrawn"]]
    n = len(kept)
    count = lambda test: sum(1 for q in kept if test(q))
    low = count(lambda q: q["low"] and not q["unfamiliar"])
    unf = count(lambda q: q["unfamiliar"] and not q["low"])
    both = count(lambda q: q["low"] and q["unfamiliar"])
    lows, unfs, sat = low + both, unf + both, count(lambda q: q["saturated"])
    repeats = sum(1 for p, q in zip(kept, kept[1:])
                  if p["path"] == q["path"] and q["decision"] - p["decision"] <= REPEAT_DECISIONS)
    lanes = sorted({q["lane"] for q in kept if isinstance(q["lane"], int)})
    by_lane = {}
    for lane in lanes:
        here = [q for q in kept if q["lane"] == lane]
        by_lane[str(lane)] = {"requests": len(here), "redundant_share": _share(sum(q["same"] for q in here), len(here))}
    by_action = {}
    for action in sorted({q["action"] for q in kept if q["action"] is not None}):
        here = [q for q in kept if q["action"] == action]
        by_action[str(action)] = {
            "requests": len(here), "redundant_share": _share(sum(q["same"] for q in here), len(here)),
            "median_confidence": _median([q["confidence"] for q in here]),
            "median_threshold": _median([q["threshold"] for q in here])}
    return {
        "recordings": len(paths), "decisions": decisions, "requests": n,
        "withdrawn": len(requests) - n,
        "requests_per_decision": _share(n, decisions), "redundant_share": _share(count(lambda q: q["same"]), n),
        "low_confidence_only": low, "unfamiliar_only": unf, "both": both,
        "redundant_share_low_confidence": _share(count(lambda q: q["low"] and q["same"]), lows),
        "redundant_share_unfamiliar": _share(count(lambda q: q["unfamiliar"] and q["same"]), unfs),
        "saturated": sat, "saturated_share_of_low_confidence": _share(sat, lows),
        "redundant_share_saturated": _share(count(lambda q: q["saturated"] and q["same"]), sat),
        "repeats": repeats, "repeat_share": _share(repeats, n),
        "by_lane": by_lane, "by_action": by_action,
        "requests_per_minute": {_window(lo, hi): None if not road[i] else
                                count(lambda q: q["minute"] is not None and lo <= q["minute"] < hi) / road[i]
                                for i, (lo, hi) in enumerate(MINUTE_WINDOWS)},
    }


def _median(values):
    """The median of the finite values (None if there is none: before the first model, inf)."""
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else None


def _rate(x, where):
    """A frame rate read from a recording: None, or a number > 0 (else a ValueError naming where)."""
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not x > 0:
        raise ValueError(f"{where} must be a number > 0, got {x!r}")
    return float(x)


def _window(lo, hi) -> str:
    return f"{lo:g}-{hi:g}" if hi != float("inf") else f"{lo:g}-"


def _num(x):
    return "—" if x is None else f"{x:.2f}"


def _pct(x):
    return "—" if x is None else f"{100 * x:.0f}%"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recordings", nargs="+", help="recording files (.jsonl)")
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    p.add_argument("--fps", type=float, default=None,
                   help="frames a second of a recording whose header has none")
    args = p.parse_args(argv)
    from wrappers.recording import RecordingError

    try:
        r = summarize(args.recordings, fps=args.fps)
    except (OSError, RecordingError, ValueError) as e:
        print(f"bench/requests.py: {e}", file=sys.stderr)
        return 2
    print(f"{r['recordings']} recording(s), {r['decisions']} decisions, {r['requests']} requests "
          f"({_pct(r['requests_per_decision'])} of decisions; {r['withdrawn']} more taken back); "
          f"redundant {_pct(r['redundant_share'])}")
    print(f"low confidence only {r['low_confidence_only']}, unfamiliar only {r['unfamiliar_only']}, both {r['both']}; "
          f"redundant among low-confidence {_pct(r['redundant_share_low_confidence'])}, among unfamiliar "
          f"{_pct(r['redundant_share_unfamiliar'])}")
    print(f"saturated thresholds (>= {SATURATED}): {r['saturated']} requests "
          f"({_pct(r['saturated_share_of_low_confidence'])} of the low-confidence ones), redundant "
          f"{_pct(r['redundant_share_saturated'])}; repeats within {REPEAT_DECISIONS} decisions: {r['repeats']} "
          f"({_pct(r['repeat_share'])})")
    if r["by_lane"]:
        print("by lane: " + ", ".join(f"{k}: {v['requests']} ({_pct(v['redundant_share'])} redundant)"
                                      for k, v in r["by_lane"].items()))
    if r["by_action"]:
        print("by the agent's own action (median confidence against the threshold of its boundary):")
        for k, v in r["by_action"].items():
            print(f"  {k}: {v['requests']} requests, {_pct(v['redundant_share'])} redundant, confidence "
                  f"{_num(v['median_confidence'])} against {_num(v['median_threshold'])}")
    rpm = r["requests_per_minute"]
    print("requests a minute of road: " + ", ".join(
        f"minutes {k}: {'—' if v is None else f'{v:.1f}'}" for k, v in rpm.items()))
    if args.json:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
