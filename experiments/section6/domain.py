"""Where the experiment runs: `Domain` names an environment, its scripted driver and its evaluation.

A `Domain` is plain data (it crosses process boundaries): ``Domain("highway")`` is the paper's
road (``cba/PaperHighway-v0``, `wrappers.highway.FeatureDriver` by default, `wrappers.highway.evaluate`);
``Domain("toy")`` is the tiny stand-in of `experiments.section6.toy` that the unit tests use.

Example:
    >>> d = Domain("toy")
    >>> env = d.make_env()
    >>> obs, info = env.reset(seed=0)
    >>> d.make_driver(0)(obs, info) in (0, 1, 2)
    True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Domain", "DOMAINS", "DRIVERS"]

#: The Gymnasium id of the paper's highway.
from wrappers import ENV_ID
#: The domains a `Domain` can name.
DOMAINS = ("highway", "toy")
#: The highway's teachers: ``"feature"`` (`wrappers.highway.FeatureDriver`, a function of the
#: noise-free state; the default) or ``"planner"`` (`wrappers.highway.ScriptedDriver`, plans over
#: every car). The toy domain has only its `ToyDriver`, named ``"toy"``.
DRIVERS = ("feature", "planner")


@dataclass(frozen=True)
class Domain:
    """An environment, its scripted teacher and its fixed evaluation segment, by name.

    Example:
        >>> Domain("moon")
        Traceback (most recent call last):
        ...
        ValueError: unknown domain 'moon'; expected one of ('highway', 'toy')
    """

    name: str = "highway"
    """``"highway"`` (the paper's road) or ``"toy"`` (a tiny stand-in for tests)."""
    env_kwargs: dict = field(default_factory=dict)
    """Configuration for the environment."""
    teacher_kwargs: dict = field(default_factory=dict)
    """Options for the scripted driver (e.g. ``inconsistency``)."""
    driver: str = ""
    """The highway's teacher, one of `DRIVERS`; empty for the domain's own (``"feature"`` on the
    highway, ``"toy"`` on the toy road, which has only its `ToyDriver`)."""

    def __post_init__(self):
        if self.name not in DOMAINS:
            raise ValueError(f"unknown domain {self.name!r}; expected one of {DOMAINS}")
        if not self.driver:
            object.__setattr__(self, "driver", "toy" if self.name == "toy" else DRIVERS[0])
        if self.name == "toy":
            if self.driver != "toy":
                raise ValueError(f"the toy domain has only its ToyDriver; driver {self.driver!r} needs the highway")
        elif self.driver not in DRIVERS:
            raise ValueError(f"unknown driver {self.driver!r}; expected one of {DRIVERS}")

    def make_env(self):
        """A new training environment (seed it with ``reset(seed=...)``)."""
        if self.name == "toy":
            from .toy import ToyRoad

            return ToyRoad(**self.env_kwargs)
        import gymnasium

        return gymnasium.make(ENV_ID, **self.env_kwargs)

    def make_driver(self, seed):
        """The scripted teacher, seeded (its inconsistency, if any, draws from that seed)."""
        if self.name == "toy":
            from .toy import ToyDriver

            return ToyDriver(seed, **self.teacher_kwargs)
        from wrappers.highway import FeatureDriver, ScriptedDriver

        cls = FeatureDriver if self.driver == "feature" else ScriptedDriver
        return cls(seed, **self.teacher_kwargs)

    def evaluate_segments(self, policy, steps, segments, *, batched=False) -> dict:
        """``policy`` over a fixed set of further segments: the mean collision percentage with its
        95% interval, each segment's, and the mean lane preference (`wrappers.highway.evaluate_segments`;
        ``batched``: ``policy(observations, infos) -> actions``, the segments run in step)."""
        if self.name == "toy":
            if batched:  # the toy road drives one segment at a time: one row a call
                batch = policy

                def policy(obs, info):
                    return batch([obs], [info])[0]
            from wrappers.highway.evaluation import mean_interval

            from .toy import toy_evaluate

            runs = [toy_evaluate(policy, steps, seed=12345 + k, **self.env_kwargs) for k in range(1, segments + 1)]
            per = [float(r["collision_percent"]) for r in runs]
            mean, low, high = mean_interval(per)
            return {"collision_percent": mean, "collision_ci95": [max(0.0, low), high], "collision_max": max(per),
                    "per_segment": per, "segments": segments, "steps": int(steps),
                    "lane_preference": [float(x) for x in np.mean([r["lane_preference"] for r in runs], axis=0)]}
        from wrappers.highway import evaluate_segments

        return evaluate_segments(policy, segments=segments, steps=steps, config=dict(self.env_kwargs), batched=batched)

    def evaluate(self, policy, steps) -> dict:
        """Lane preference and collision percentage of ``policy(obs, info)`` on the fixed evaluation segment."""
        if self.name == "toy":
            from .toy import toy_evaluate

            return toy_evaluate(policy, steps, **self.env_kwargs)
        from wrappers.highway import evaluate

        return evaluate(policy, steps=steps, config=dict(self.env_kwargs))
