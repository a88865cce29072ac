"""What a person reads off the app's road against what the agent senses (a measurement, not a test).

The teacher of the highway (`wrappers.highway.FeatureDriver`) drives a few training segments.
At every decision the rule's action is computed twice: on the env's noise-free features (what
the agent senses, without its noise) and on the features a person reads off the app's road
(`cbatui.scripted.read_road`: the view shows 6 units behind to 33 ahead, to half a unit). A
disagreement is a state where a person who follows the same rule on what the screen shows gives
another answer than the state calls for: to the learner, a label that contradicts its features.

For each of the env's ``features`` (``nearest``, the paper's: the nearest car by absolute distance,
which can be behind, out of the view; ``ahead``: the nearest car not wholly behind) it prints the
decisions, the disagreements, and how many of them had, in a lane, the sensed car behind the
agent out of the view.

Usage::

    python bench/perception.py                     # 3 training segments of 1500 steps, both features
    python bench/perception.py --segments 5 --json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wrappers.highway import VIEW_BEHIND_UNITS  # noqa: E402

#: The view's last unit behind the agent (`wrappers.highway.render`: 6 units behind).
VIEW_BEHIND = -VIEW_BEHIND_UNITS


def measure(features: str, *, segments: int = 3, steps: int = 1500, first_seed: int = 100) -> dict:
    """Rule on the screen against rule on the state, over ``segments`` training segments.

    Example:
        >>> r = measure("ahead", segments=1, steps=30)
        >>> r["features"], r["decisions"] > 0, r["disagreements"] <= r["decisions"]
        ('ahead', True, True)
    """
    import gymnasium as gym
    import numpy as np

    import wrappers  # noqa: F401 - registers the highway
    from cbatui.road import road_text
    from cbatui.scripted import read_road
    from wrappers.highway import FeatureDriver

    driver = FeatureDriver()
    decisions = disagreements = hidden_behind = 0
    for k in range(int(segments)):
        env = gym.make("cba/PaperHighway-v0", render_mode="ansi", features=features)
        obs, info = env.reset(seed=first_seed + k)
        for _ in range(int(steps)):
            read = read_road(road_text(env.render()).plain, features)
            if read is not None and read[2] and info["action_complete"]:
                true = np.asarray(info["true_features"], dtype=float)
                decisions += 1
                if driver.rule_action(true) != driver.rule_action(read[1]):
                    disagreements += 1
                    hidden_behind += bool(np.any((true[1:] < VIEW_BEHIND) & (true[1:] > -25.0)))
            obs, _, terminated, truncated, info = env.step(driver(obs, info) if info["action_complete"] else 0)
            if terminated or truncated:
                break
        env.close()
    return {"features": features, "segments": int(segments), "steps": int(steps), "decisions": decisions,
            "disagreements": disagreements, "disagreement_percent": 100.0 * disagreements / max(decisions, 1),
            "with_a_sensed_car_behind_out_of_view": hidden_behind}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=3, help="training segments (seeds 100, 101, ...; default 3)")
    p.add_argument("--steps", type=int, default=1500, help="steps per segment (default 1500)")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    args = p.parse_args(argv)
    if args.segments < 1 or args.steps < 1:
        p.error("--segments and --steps must be at least 1")
    from wrappers import HIGHWAY_FEATURES

    rows = [measure(f, segments=args.segments, steps=args.steps) for f in HIGHWAY_FEATURES]
    if args.json:
        print(json.dumps(rows))
        return 0
    for r in rows:
        print(f"features {r['features']:<8} {r['decisions']} decisions: the rule on the screen differs from the rule "
              f"on the state at {r['disagreements']} ({r['disagreement_percent']:.1f}%); of these, "
              f"{r['with_a_sensed_car_behind_out_of_view']} with a sensed car behind out of the view")
    return 0


if __name__ == "__main__":
    sys.exit(main())
