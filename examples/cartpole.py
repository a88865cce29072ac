"""Teach CartPole-v1 by Confidence-Based Autonomy with a scripted expert, then let the policy drive alone.

The expert pushes toward the side the pole leans, damped by its angular velocity
(`wrappers.cartpole_expert`). The agent asks for a demonstration whenever it is unsure or
the state is unfamiliar, and the expert corrects its autonomous mistakes (`ScriptedTeacher`).
After each teaching episode the learned policy (`act`, never asking) runs 10 seeded episodes
on its own; teaching stops when it keeps the pole up for all 500 steps in every one of them.

The policy is the learner's default, extremely randomised trees with out-of-bag confidence (no
special classifier is needed: ``docs/tasks.md`` measures the defaults on CartPole and four other
tasks). Seed 0: 160 demonstrations in 2 teaching episodes, then 500 steps in all 10 episodes.

Run:
    python examples/cartpole.py [--episodes 10] [--seed 0] [--record cartpole.jsonl]
"""

from __future__ import annotations

import argparse

import gymnasium as gym

from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

EVAL_SEEDS = range(100, 110)


def make_teaching_env(seed=0, record=None, **options):
    """CartPole-v1 inside the wrapper, taught by the scripted expert (which also corrects)."""
    return ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=record,
                                   method="cba", seed=seed, **options)


def teach_episode(env, seed):
    """One episode of Algorithm 2; returns (steps, how many times the agent asked)."""
    env.reset(seed=seed)
    steps = asked = 0
    while True:
        _, _, terminated, truncated, info = env.step()
        steps += 1
        asked += info["cba"]["asked"]
        if terminated or truncated:
            return steps, asked


def evaluate(policy, seeds=EVAL_SEEDS):
    """Episode lengths of ``policy(obs) -> action`` on seeded CartPole-v1 episodes (500 = the pole stayed up)."""
    env = gym.make("CartPole-v1")
    lengths = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        n = 0
        while True:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            n += 1
            if terminated or truncated:
                break
        lengths.append(n)
    env.close()
    return lengths


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10, help="at most this many teaching episodes")
    parser.add_argument("--seed", type=int, default=0, help="the learner's seed")
    parser.add_argument("--record", default=None, help="write the session to this JSON Lines file")
    args = parser.parse_args(argv)

    env = make_teaching_env(args.seed, args.record)
    for episode in range(args.episodes):
        steps, asked = teach_episode(env, seed=episode)
        lengths = evaluate(env.learner.act)
        print(f"episode {episode + 1}: {steps} steps, asked {asked} times; {len(env.learner.demonstrations)} "
              f"demonstrations so far; alone: {sum(n == 500 for n in lengths)}/10 episodes kept the pole up "
              f"(shortest {min(lengths)} steps)")
        if min(lengths) == 500:
            break
    env.close()
    counts = env.learner.demonstration_counts()
    print(f"needed {len(env.learner.demonstrations)} demonstrations ({counts['requested']} requested, "
          f"{counts['corrective']} corrections) in {episode + 1} teaching episode{'s' * (episode > 0)}")
    return 0 if min(lengths) == 500 else 1


if __name__ == "__main__":
    raise SystemExit(main())
