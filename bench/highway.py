"""Benchmark: median ``step()`` time of cba/PaperHighway-v0 vs highway-env's highway-fast-v0.

Run: ``python bench/highway.py [--steps N] [--seed S]``. Prints both medians and their ratio
(target: ratio <= 0.35). Both envs are created with ``gymnasium.make`` in the same process
and driven with the same seeded random actions; episodes are reset when they end. Timing
covers ``step()`` only (not ``reset()``). A benchmark, not a test: numbers depend on the
machine and its load, so run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402,F401  (registers highway-fast-v0)
import numpy as np  # noqa: E402

import wrappers  # noqa: E402,F401  (registers cba/PaperHighway-v0)


def step_times(env_id: str, steps: int, seed: int) -> list[float]:
    """Seconds per ``step()`` for ``steps`` steps of ``env_id`` under seeded random actions."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    times = []
    for _ in range(steps):
        action = int(rng.integers(env.action_space.n))
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        times.append(time.perf_counter() - start)
        if terminated or truncated:
            env.reset()
    env.close()
    return times


def main(argv: list[str] | None = None) -> float:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps per env (default 2000)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    ours = step_times("cba/PaperHighway-v0", args.steps, args.seed)
    fast = step_times("highway-fast-v0", args.steps, args.seed)
    m_ours, m_fast = statistics.median(ours), statistics.median(fast)
    ratio = m_ours / m_fast
    print(f"cba/PaperHighway-v0  median step {1e3 * m_ours:.3f} ms  (p90 {1e3 * np.percentile(ours, 90):.3f} ms)")
    print(f"highway-fast-v0      median step {1e3 * m_fast:.3f} ms  (p90 {1e3 * np.percentile(fast, 90):.3f} ms)")
    print(f"ratio {ratio:.3f}  (target <= 0.35: {'met' if ratio <= 0.35 else 'NOT met'})")
    return ratio


if __name__ == "__main__":
    main()
