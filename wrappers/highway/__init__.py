"""The CBA paper's highway (section 6.1) on highway-env, its evaluation protocol and a scripted teacher.

``cba/PaperHighway-v0`` (`wrappers.ENV_ID`) is registered by ``import wrappers``, with an
entry-point string: this package is imported when the env is made.

- :class:`PaperHighwayEnv` (``env``): the five-lane road; ``default_config()`` documents the keys.
- :class:`RoadView`, :func:`render_road` (``render``): the plain-ASCII top-down view; :func:`sensed_view` the road as the agent senses it.
- :class:`ScriptedDriver` (``driver``): the simulated teacher, with judgement helpers;
  :class:`FeatureDriver`: one whose action is a function of the noise-free state.
- :func:`evaluate`, :func:`make_eval_env` (``evaluation``): the paper's evaluation segment.
- ``geometry``: units, sizes, the contact rule.

Example:
    >>> import gymnasium as gym
    >>> import wrappers.highway
    >>> env = gym.make("cba/PaperHighway-v0", render_mode="ansi")
    >>> _ = env.reset(seed=0)
    >>> len(env.render().splitlines()) <= 14
    True
"""

from __future__ import annotations


from wrappers import ENV_ID
from wrappers.highway.driver import FeatureDriver, ScriptedDriver
from wrappers.highway.env import FEATURES, PaperHighwayEnv
from wrappers.highway.evaluation import (EVAL_NOISE_SEED, EVAL_SEGMENTS, EVAL_STEPS, evaluate, evaluate_segments,
                                         make_eval_env, mean_interval)
from wrappers.highway.geometry import ACTION_NAMES, DECISIONS_PER_SECOND, DISTANCE_UNIT_M, FEATURE_RANGE
from wrappers.highway.render import VIEW_BEHIND_UNITS, RoadView, render_road, sensed_view

__all__ = [
    "ACTION_NAMES",
    "DECISIONS_PER_SECOND",
    "DISTANCE_UNIT_M",
    "ENV_ID",
    "EVAL_NOISE_SEED",
    "EVAL_STEPS",
    "FEATURE_RANGE",
    "FEATURES",
    "FeatureDriver",
    "PaperHighwayEnv",
    "RoadView",
    "ScriptedDriver",
    "VIEW_BEHIND_UNITS",
    "evaluate",
    "evaluate_segments",
    "EVAL_SEGMENTS",
    "mean_interval",
    "make_eval_env",
    "render_road",
    "sensed_view",
]


