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
- on the highway, the requests per lane.

Run:
    python bench/requests.py RECORDING.jsonl [...] [--json]

Example:
    >>> r = summarize(["recordings/sample-cba.jsonl"])
    >>> r["requests"] > 0 and 0 <= r["redundant_share"] <= 1
    True
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: A confidence threshold at least this high asks about almost every state of its boundary.
SATURATED = 0.999
#: A request this many decisions or fewer after the previous one is a repeat.
REPEAT_DECISIONS = 3


def _number(x):
    """A recorded float: recordings write non-finite ones as "inf", "-inf", "nan"."""
    if isinstance(x, str) and x in ("inf", "-inf", "nan"):
        return float(x)
    return x


def _share(part, whole):
    return None if not whole else part / whole


def summarize(paths) -> dict:
    """The request counts over the recordings at ``paths`` (see the module docstring)."""
    from wrappers.recording import read_recording

    n = red = low = unf = both = sat = sat_red = low_red = unf_red = repeats = decisions = 0
    lanes: dict[int, list[int]] = {}
    for path in paths:
        rec = read_recording(path)
        last_request = None
        for f in rec.frames:
            d = f.get("decision")
            if d is None or f.get("counted_as") == "waiting":  # frames spent waiting for the answer
                continue
            decisions += 1
            if f.get("counted_as") != "requested":
                continue
            n += 1
            same = d.get("action") is not None and d["action"] == f.get("action")
            red += same
            c, tc = _number(d.get("confidence")), _number(d.get("confidence_threshold"))
            dist, td = _number(d.get("distance")), _number(d.get("distance_threshold"))
            is_low = not (c > tc)  # the learner's own tests (`cba.Decision.confident`, `.familiar`)
            is_unf = not (dist < td)
            low += is_low and not is_unf
            unf += is_unf and not is_low
            both += is_low and is_unf
            low_red += is_low and same
            unf_red += is_unf and same
            if is_low and SATURATED <= tc <= 1.0:  # inf: no model yet
                sat += 1
                sat_red += same
            if last_request is not None and decisions - last_request <= REPEAT_DECISIONS:
                repeats += 1
            last_request = decisions
            lane = (f.get("info") or {}).get("lane")
            if isinstance(lane, int):
                lanes.setdefault(lane, [0, 0])
                lanes[lane][0] += 1
                lanes[lane][1] += same
    lows = low + both
    unfs = unf + both
    return {
        "recordings": len(paths), "decisions": decisions, "requests": n,
        "requests_per_decision": _share(n, decisions), "redundant_share": _share(red, n),
        "low_confidence_only": low, "unfamiliar_only": unf, "both": both,
        "redundant_share_low_confidence": _share(low_red, lows), "redundant_share_unfamiliar": _share(unf_red, unfs),
        "saturated": sat, "saturated_share_of_low_confidence": _share(sat, lows), "redundant_share_saturated": _share(sat_red, sat),
        "repeats": repeats, "repeat_share": _share(repeats, n),
        "by_lane": {str(k): {"requests": v[0], "redundant_share": _share(v[1], v[0])} for k, v in sorted(lanes.items())},
    }


def _pct(x):
    return "—" if x is None else f"{100 * x:.0f}%"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("recordings", nargs="+", help="recording files (.jsonl)")
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    args = p.parse_args(argv)
    from wrappers.recording import RecordingError

    try:
        r = summarize(args.recordings)
    except (OSError, RecordingError, ValueError) as e:
        print(f"bench/requests.py: {e}", file=sys.stderr)
        return 2
    print(f"{r['recordings']} recording(s), {r['decisions']} decisions, {r['requests']} requests "
          f"({_pct(r['requests_per_decision'])} of decisions); redundant {_pct(r['redundant_share'])}")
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
    if args.json:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
