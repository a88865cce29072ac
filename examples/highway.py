"""Teach highway-env's own ``highway-fast-v0`` (lateral actions only) by Confidence-Based Autonomy.

The env is wrapped as it is: its Kinematics observation (5 vehicles x presence, x, y, vx, vy,
normalised, relative to the ego vehicle) is flattened to 25 numbers for the learner. The
actions are LANE_LEFT (0), IDLE (1), LANE_RIGHT (2); the ego vehicle keeps its speed, so it
must change lanes to get past slower traffic. The scripted teacher, `wrappers.HighwayLaneExpert`,
keeps the lane while it is free and otherwise moves to the freer neighbouring lane.

The policy is a random forest (``policy="random-forest"``): the teacher's rule is a set of
thresholds on gaps, which trees follow well; the paper's Gaussian mixtures do poorly on this
raw 25-number observation. After teaching, the learned policy drives alone on other seeds and
is compared with the teacher and with always keeping the lane.

Run:
    python examples/highway.py [--episodes 8] [--eval 6] [--seed 0] [--record highway.jsonl]
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from wrappers import ConfidenceBasedAutonomy, HighwayLaneExpert, ScriptedTeacher

ENV_ID = "highway-fast-v0"
CONFIG = {"action": {"type": "DiscreteMetaAction", "longitudinal": False, "lateral": True}}
EVAL_SEEDS = range(100, 106)


def make_env(**kwargs):
    import highway_env  # noqa: F401  (registers highway-fast-v0)

    return gym.make(ENV_ID, config=CONFIG, **kwargs)


def make_teaching_env(seed=0, record=None, **options):
    """highway-fast-v0 inside the wrapper, taught (and corrected) by the lane-keeping expert."""
    options.setdefault("policy", "random-forest")
    return ConfidenceBasedAutonomy(make_env(), ScriptedTeacher(HighwayLaneExpert(lanes=3)), record=record,
                                   method="cba", seed=seed, **options)


def teach_episode(env, seed):
    """One episode of Algorithm 2; returns (steps, requests, crashed)."""
    env.reset(seed=seed)
    steps = asked = 0
    while True:
        _, _, terminated, truncated, info = env.step()
        steps += 1
        asked += info["cba"]["asked"]
        if terminated or truncated:
            return steps, asked, bool(info.get("crashed"))


def evaluate(policy, seeds=EVAL_SEEDS, expert=None):
    """Drive ``policy(obs) -> action`` alone: (steps, crashes, share of steps where it chose the expert's action)."""
    expert = expert or HighwayLaneExpert(lanes=3)
    env = make_env()
    steps = crashes = agree = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        while True:
            a = int(policy(obs))
            agree += a == expert(obs)
            steps += 1
            obs, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                crashes += bool(info.get("crashed"))
                break
    env.close()
    return steps, crashes, agree / steps


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8, help="teaching episodes")
    parser.add_argument("--eval", type=int, default=len(EVAL_SEEDS), help="evaluation episodes")
    parser.add_argument("--seed", type=int, default=0, help="the learner's seed")
    parser.add_argument("--record", default=None, help="write the session to this JSON Lines file")
    args = parser.parse_args(argv)

    env = make_teaching_env(args.seed, args.record)
    for episode in range(args.episodes):
        steps, asked, crashed = teach_episode(env, seed=episode)
        print(f"episode {episode + 1}: {steps} steps, asked {asked} times{', crashed' if crashed else ''}; "
              f"{len(env.learner.demonstrations)} demonstrations so far")
    env.close()
    seeds = range(100, 100 + args.eval)
    for name, policy in [("learned policy", lambda obs: env.learner.act(obs.reshape(-1))), ("always IDLE", lambda obs: 1),
                         ("the teacher", HighwayLaneExpert(lanes=3))]:
        steps, crashes, agree = evaluate(policy, seeds)
        print(f"{name:>15}: {crashes}/{len(seeds)} episodes crashed, {steps} steps, "
              f"chose the teacher's action {agree:.0%} of the time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
