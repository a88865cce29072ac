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

__all__ = ["EVAL_NOISE_SEED", "EVAL_STEPS", "EVAL_SEGMENTS", "evaluate", "evaluate_segments", "make_eval_env",
           "mean_interval"]

EVAL_STEPS = 1000
"""The paper's evaluation length in steps (200 simulated seconds)."""
EVAL_NOISE_SEED = 61
"""``reset(seed=...)`` of every evaluation run: fixes the observation noise."""


def make_eval_env(*, steps: int = EVAL_STEPS, render_mode: str | None = None, noise_std: float | None = None,
                  config: dict | None = None, segment: int = 0) -> gym.Env:
    """The evaluation segment as a gymnasium env (reset it with ``seed=EVAL_NOISE_SEED``).

    Args:
        steps: episode length in steps (the segment is the same for any length: a longer run
            only sees more of it).
        render_mode: as for ``cba/PaperHighway-v0``.
        noise_std: observation noise [distance units]; ``None`` keeps the env's default.
        config: further settings of ``cba/PaperHighway-v0`` (e.g. the training env's), applied
            to the evaluation env too; its ``segment`` and ``duration`` are the evaluation's.
        segment: which fixed segment: 0 the paper's, 1..`EVAL_SEGMENTS` the set of `evaluate_segments`.

    Example:
        >>> env = make_eval_env(steps=10)
        >>> env.unwrapped.config["segment"]
        'evaluation'
    """
    settings: dict[str, Any] = {**(config or {}), "segment": "evaluation", "duration": int(steps),
                                "evaluation_segment": int(segment)}
    if noise_std is not None:
        settings["noise_std"] = noise_std
    return gym.make(ENV_ID, render_mode=render_mode, **settings)


def evaluate(policy: Callable[[np.ndarray, dict], int], steps: int = EVAL_STEPS, *, config: dict | None = None,
             segment: int = 0, noise_seed: int = EVAL_NOISE_SEED) -> dict:
    """Drive ``policy`` over the evaluation segment and return the paper's two metrics.

    Args:
        policy: ``policy(obs, info) -> action`` (0 forward, 1 left, 2 right). It is called only
            when ``info["action_complete"]`` is True; otherwise the car keeps doing what it does.
        steps: how many steps to drive (>= 1; the paper uses 1000).
        config: env settings (e.g. the training env's ``noise_std``), as for `make_eval_env`.
        segment: 0 (the paper's fixed segment, noise seed `EVAL_NOISE_SEED`) or k >= 1 (segment k
            of the set, noise seed ``EVAL_NOISE_SEED + k``).
        noise_seed: another draw of the observation noise on the same traffic (segment k is reset
            with ``noise_seed + k``); the default is the evaluation's. For measuring how much a
            policy's result is the noise's draw, never for judging a policy.

    Returns:
        ``{"lane_preference": [five fractions of the steps, lane 0 (left shoulder) first],
        "collision_percent": percentage of the steps in contact with another car}``.
    """
    if isinstance(steps, bool) or int(steps) != steps or steps < 1:
        raise ValueError(f"evaluate: steps must be an integer >= 1, got {steps!r}")
    if not callable(policy):
        raise TypeError(f"evaluate requires a callable policy(obs, info) -> action, got {type(policy).__name__}")
    steps = int(steps)
    if isinstance(segment, bool) or not isinstance(segment, int) or segment < 0:
        raise ValueError(f"evaluate: segment must be an integer >= 0, got {segment!r}")
    _check_noise_seed("evaluate", noise_seed)
    return _drive(lambda observations, infos: [policy(observations[0], infos[0])], steps, config, [segment],
                  noise_seed)[0]


#: How many fixed segments `evaluate_segments` drives (segments 1..10, apart from the paper's 0).
EVAL_SEGMENTS = 10

# two-sided 95% quantiles of Student's t, by degrees of freedom (1..30; beyond that 1.96 is close)
_T975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)


def mean_interval(values) -> tuple[float, float, float]:
    """Mean and 95% interval (Student's t) of a few numbers: ``(mean, low, high)``.

    Example:
        >>> [round(x, 3) for x in mean_interval([1.0, 2.0, 3.0])]
        [2.0, -0.484, 4.484]
    """
    x = np.asarray(values, dtype=float)
    m = float(x.mean())
    if len(x) < 2:
        return m, m, m
    half = (_T975[len(x) - 2] if len(x) - 1 <= len(_T975) else 1.96) * float(x.std(ddof=1)) / float(np.sqrt(len(x)))
    return m, m - half, m + half


def evaluate_segments(policy: Callable, *, segments: int = EVAL_SEGMENTS, steps: int = EVAL_STEPS,
                      config: dict | None = None, batched: bool = False, noise_seed: int = EVAL_NOISE_SEED) -> dict:
    """Drive ``policy`` over a fixed set of evaluation segments (1..``segments``, each ``steps``
    long, its own traffic and noise; none is a training segment, nor the paper's segment 0).

    One segment is too noisy to judge a policy (the same model on the same traffic swings by
    15 points of collisions when only the noise seed changes), so claims are made on the mean
    over the set, with its 95% interval, and with the lane preference beside it.

    Args:
        policy: ``policy(obs, info) -> action``, called when ``info["action_complete"]``; with
            ``batched=True``, ``policy(observations, infos) -> actions`` instead, called once a step
            for all segments that need a decision (the segments then run in step; e.g.
            ``lambda obs, infos: learner.act_batch(np.stack(obs))``). Either gives the same result
            for a deterministic policy.
        segments, steps, config: how many segments, their length, further env settings (`evaluate`).
        noise_seed: another draw of the observation noise on the same segments (`evaluate`).

    Returns:
        ``{"collision_percent": mean, "collision_ci95": [low, high], "collision_max": worst
        segment, "per_segment": [collision % of each], "lane_preference": mean of the five
        fractions, "segments": n, "steps": steps}``.

    Example:
        >>> r = evaluate_segments(lambda obs, info: 0, segments=2, steps=20)
        >>> r["segments"], len(r["per_segment"]), round(sum(r["lane_preference"]), 6)
        (2, 2, 1.0)
        >>> evaluate_segments(lambda obs, infos: [0] * len(obs), segments=2, steps=20, batched=True) == r
        True
    """
    if isinstance(segments, bool) or not isinstance(segments, int) or segments < 1:
        raise ValueError(f"evaluate_segments: segments must be an integer >= 1, got {segments!r}")
    _check_noise_seed("evaluate_segments", noise_seed)
    if batched:
        if isinstance(steps, bool) or int(steps) != steps or steps < 1:
            raise ValueError(f"evaluate_segments: steps must be an integer >= 1, got {steps!r}")
        if not callable(policy):
            raise TypeError(f"evaluate_segments requires a callable policy(observations, infos) -> actions, "
                            f"got {type(policy).__name__}")
        runs = _drive(policy, int(steps), config, range(1, segments + 1), noise_seed)
    else:
        runs = [evaluate(policy, steps, config=config, segment=k, noise_seed=noise_seed) for k in range(1, segments + 1)]
    per = [r["collision_percent"] for r in runs]
    mean, low, high = mean_interval(per)
    return {"collision_percent": mean, "collision_ci95": [max(0.0, float(low)), float(high)], "collision_max": max(per),
            "per_segment": per, "lane_preference": np.mean([r["lane_preference"] for r in runs], axis=0).tolist(),
            "segments": segments, "steps": int(steps)}


def _check_noise_seed(name, noise_seed) -> None:
    if isinstance(noise_seed, bool) or not isinstance(noise_seed, (int, np.integer)) or noise_seed < 0:
        raise ValueError(f"{name}: noise_seed must be an integer >= 0, got {noise_seed!r}")


def _drive(policy, steps, config, segments, noise_seed=EVAL_NOISE_SEED) -> list[dict]:
    """The segments in step, one ``policy(observations, infos) -> actions`` call a step for those
    whose action is complete (the others keep doing what they do); the two metrics of each."""
    segments = list(segments)
    envs = []
    try:
        for k in segments:
            envs.append(make_eval_env(steps=steps, config=config, segment=k))
        state = [env.reset(seed=int(noise_seed) + k) for env, k in zip(envs, segments)]
        lanes = np.zeros((len(envs), N_LANES), dtype=np.int64)
        collisions = np.zeros(len(envs), dtype=np.int64)
        for _ in range(steps):
            actions = [FORWARD] * len(envs)
            ask = [i for i, (_, info) in enumerate(state) if info["action_complete"]]
            if ask:
                chosen = list(policy([state[i][0] for i in ask], [state[i][1] for i in ask]))
                if len(chosen) != len(ask):
                    raise ValueError(f"evaluate_segments: the batched policy returned {len(chosen)} actions "
                                     f"for {len(ask)} observations")
                for i, a in zip(ask, chosen):
                    actions[i] = a
            for i, env in enumerate(envs):
                obs, _, _, _, info = env.step(actions[i])
                state[i] = (obs, info)
                lanes[i, info["lane"]] += 1
                collisions[i] += bool(info["collision"])
    finally:
        for env in envs:
            env.close()
    return [{"lane_preference": (lanes[i] / steps).tolist(), "collision_percent": 100.0 * int(collisions[i]) / steps}
            for i in range(len(envs))]
