"""The paper's evaluation protocol (section 6.1): 1000 steps on a fixed road segment.

The evaluation segment's traffic comes from a reserved seed sequence that no training
``reset(seed)`` can reach (see ``PaperHighwayEnv`` config ``segment``), and its noise from a
fixed seed, so :func:`evaluate` gives the same traffic every time and is deterministic for a
deterministic policy. The two metrics are the paper's: the fraction of timesteps spent in each
lane (lane preference) and the percentage of timesteps in contact with another car.

Example:
    >>> result = evaluate(lambda obs, info: 0, steps=50)  # drive straight in the centre lane
    >>> sorted(result), result["lane_preference"]
    (['collision_percent', 'lane_preference'], [0.0, 0.0, 1.0, 0.0, 0.0])
"""

from __future__ import annotations

from typing import Any, Callable

import gymnasium as gym
import numpy as np

from wrappers import ENV_ID
from wrappers.highway.geometry import FORWARD, N_LANES

__all__ = ["EVAL_NOISE_SEED", "EVAL_STEPS", "evaluate", "make_eval_env"]

EVAL_STEPS = 1000
"""The paper's evaluation length in steps (200 simulated seconds)."""
EVAL_NOISE_SEED = 61
"""``reset(seed=...)`` of every evaluation run: fixes the observation noise."""


def make_eval_env(*, steps: int = EVAL_STEPS, render_mode: str | None = None, noise_std: float | None = None,
                  config: dict | None = None) -> gym.Env:
    """The evaluation segment as a gymnasium env (reset it with ``seed=EVAL_NOISE_SEED``).

    Args:
        steps: episode length in steps (the segment is the same for any length: a longer run
            only sees more of it).
        render_mode: as for ``cba/PaperHighway-v0``.
        noise_std: observation noise [distance units]; ``None`` keeps the env's default.
        config: further settings of ``cba/PaperHighway-v0`` (e.g. the training env's), applied
            to the evaluation env too; its ``segment`` and ``duration`` are the evaluation's.

    Example:
        >>> env = make_eval_env(steps=10)
        >>> env.unwrapped.config["segment"]
        'evaluation'
    """
    settings: dict[str, Any] = {**(config or {}), "segment": "evaluation", "duration": int(steps)}
    if noise_std is not None:
        settings["noise_std"] = noise_std
    return gym.make(ENV_ID, render_mode=render_mode, **settings)


def evaluate(policy: Callable[[np.ndarray, dict], int], steps: int = EVAL_STEPS, *, config: dict | None = None) -> dict:
    """Drive ``policy`` over the evaluation segment and return the paper's two metrics.

    Args:
        policy: ``policy(obs, info) -> action`` (0 forward, 1 left, 2 right). It is called only
            when ``info["action_complete"]`` is True; otherwise the car keeps doing what it does.
        steps: how many steps to drive (>= 1; the paper uses 1000).
        config: env settings (e.g. the training env's ``noise_std``), as for `make_eval_env`.

    Returns:
        ``{"lane_preference": [five fractions of the steps, lane 0 (left shoulder) first],
        "collision_percent": percentage of the steps in contact with another car}``.
    """
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise ValueError(f"evaluate: steps must be an integer >= 1, got {steps!r}")
    if not callable(policy):
        raise TypeError(f"evaluate requires a callable policy(obs, info) -> action, got {type(policy).__name__}")
    steps = int(steps)
    env = make_eval_env(steps=steps, config=config)
    try:
        obs, info = env.reset(seed=EVAL_NOISE_SEED)
        lanes = np.zeros(N_LANES, dtype=np.int64)
        collisions = 0
        for _ in range(steps):
            action = policy(obs, info) if info["action_complete"] else FORWARD
            obs, _, _, _, info = env.step(action)
            lanes[info["lane"]] += 1
            collisions += bool(info["collision"])
    finally:
        env.close()
    return {
        "lane_preference": (lanes / steps).tolist(),
        "collision_percent": 100.0 * collisions / steps,
    }
