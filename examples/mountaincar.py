"""Teach MountainCar-v0 by Confidence-Based Autonomy with a scripted expert, then let the policy drive alone.

The expert pushes in the direction of motion (`wrappers.mountaincar_expert`), which swings
the car up to the flag. The agent learns with the default policy (extremely randomised trees);
after each teaching episode the learned policy (`act`, never asking) drives 10 seeded
episodes alone, and teaching stops when it reaches the flag in all of them.

Run:
    python examples/mountaincar.py [--episodes 10] [--seed 0] [--record mountaincar.jsonl]
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, mountaincar_expert

EVAL_SEEDS = range(100, 110)


def make_teaching_env(seed=0, record=None, **options):
    """MountainCar-v0 inside the wrapper, taught by the scripted expert (which also corrects)."""
    return ConfidenceBasedAutonomy(gym.make("MountainCar-v0"), ScriptedTeacher(mountaincar_expert), record=record,
                                   method="cba", seed=seed, **options)


def teach_episode(env, seed):
    """One episode of Algorithm 2; returns (steps, reached the flag)."""
    env.reset(seed=seed)
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step()
        steps += 1
        if terminated or truncated:
            return steps, terminated


def evaluate(policy, seeds=EVAL_SEEDS):
    """``(steps, reached the flag)`` of ``policy(obs) -> action`` on seeded MountainCar-v0 episodes (200-step limit)."""
    env = gym.make("MountainCar-v0")
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        n = 0
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            n += 1
            if terminated or truncated:
                break
        out.append((n, terminated))
    env.close()
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10, help="at most this many teaching episodes")
    parser.add_argument("--seed", type=int, default=0, help="the learner's seed")
    parser.add_argument("--record", default=None, help="write the session to this JSON Lines file")
    args = parser.parse_args(argv)

    env = make_teaching_env(args.seed, args.record)
    for episode in range(args.episodes):
        steps, reached = teach_episode(env, seed=episode)
        results = evaluate(env.learner.act)
        flags = sum(r for _, r in results)
        print(f"episode {episode + 1}: {steps} steps ({'flag' if reached else 'no flag'}); "
              f"{len(env.learner.demonstrations)} demonstrations so far; alone: reached the flag in {flags}/10 "
              f"(slowest {max(n for n, _ in results)} steps)")
        if flags == len(results):
            break
    env.close()
    counts = env.learner.demonstration_counts()
    print(f"needed {len(env.learner.demonstrations)} demonstrations ({counts['requested']} requested, "
          f"{counts['corrective']} corrections) in {episode + 1} teaching episode{'s' * (episode > 0)}")
    return 0 if flags == len(results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
