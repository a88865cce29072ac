"""Does the agent ask about a square it was never shown? CE_S on FrozenLake 8x8, not slippery.

A fixed confidence threshold (CE_S, 0.6) after 5 initial demonstrations from `FrozenLakeExpert`,
then ``--episodes`` episodes through `wrappers.ConfidenceBasedAutonomy` with that expert as the
teacher. For each episode it prints the return, the requests, and the autonomous steps taken
from a square no demonstration had at that moment (the agent acting alone where it was never
shown what to do). One-hot squares are all sqrt(2) apart, so the paper's distance test calls
every unseen square familiar; ``familiar_cells`` (the default since 2026-12-21,
`cba.CBAOptions`) makes a square no demonstration has unfamiliar. ``--option KEY=VALUE`` sets a
learner option (``familiar_cells=false`` for the rule before).

Run:
    python bench/unseen.py [--episodes 5] [--seed 0] [--option familiar_cells=false ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def run(episodes=5, seed=0, options=None) -> list[dict]:
    """One row per episode: ``return``, ``requests``, ``blind_steps`` (autonomous steps from a
    square never demonstrated) and ``steps``.

    Example:
        >>> [r["blind_steps"] for r in run(episodes=2)]
        [0, 0]
    """
    import gymnasium as gym
    import numpy as np

    from wrappers import ConfidenceBasedAutonomy, FrozenLakeExpert, ScriptedTeacher

    base = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False)
    expert = FrozenLakeExpert(base.unwrapped.desc)
    env = ConfidenceBasedAutonomy(base, ScriptedTeacher(expert), seed=seed, method="ce_s", confidence=0.6,
                                  initial_demos=5, **(options or {}))
    rows = []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        done, row = False, {"return": 0.0, "requests": 0, "blind_steps": 0, "steps": 0}
        while not done:
            shown = {int(np.argmax(d.state)) for d in env.learner.demonstrations}
            square = int(obs)
            obs, reward, terminated, truncated, info = env.step(None)
            cba = info["cba"]
            row["requests"] += bool(cba["asked"])
            row["blind_steps"] += cba["source"] == "agent" and square not in shown
            row["return"] += float(reward)
            row["steps"] += 1
            done = terminated or truncated
        rows.append(row)
        obs, _ = env.reset()
    env.close()
    return rows


def _option(text):
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--option takes KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--option", type=_option, action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.seed < 0:
        p.error("--episodes must be at least 1 and --seed at least 0")
    try:
        rows = run(args.episodes, args.seed, dict(args.option))
    except (TypeError, ValueError) as e:
        p.error(str(e))
    if args.json:
        print(json.dumps(rows))
        return 0
    for i, r in enumerate(rows):
        print(f"episode {i}: return {r['return']:g}, requests {r['requests']}, autonomous steps from unseen squares "
              f"{r['blind_steps']}, steps {r['steps']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
