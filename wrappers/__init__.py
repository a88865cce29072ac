"""Gymnasium side of cba-teach: Confidence-Based Autonomy around any discrete-action env.

- `ConfidenceBasedAutonomy`: the wrapper (each `step` is one time step of Algorithm 2).
- `ScriptedTeacher`, `ReplayTeacher`, `cartpole_expert`, `mountaincar_expert`, `acrobot_expert`,
  `FrozenLakeExpert`, `TaxiExpert`, `HighwayLaneExpert`: teachers (`wrappers.teachers`).
- `recording` (the JSON Lines format) and `replay` (`Replay`, `check_recording`, `resume`).
- `envs`: what teaching any registered env by keyboard needs (action names, the terminal's render
  mode, seeded evaluation episodes); imported on use.
- `highway`: the paper's five-lane road, registered as `ENV_ID` (``cba/PaperHighway-v0``).

Importing this package is light: it registers the highway with an entry-point string, so
highway-env, pygame, pandas and matplotlib are imported only when the highway is made or
``wrappers.highway`` is used.

Example:
    >>> import sys, gymnasium as gym, wrappers
    >>> "highway_env" in sys.modules or wrappers.ENV_ID in gym.registry
    True
"""

import gymnasium as _gym

#: The paper's highway (`wrappers.highway.PaperHighwayEnv`), the env the terminal app teaches on.
ENV_ID = "cba/PaperHighway-v0"
#: The values of the highway's config key ``features``: which car of a lane its distances describe
#: (``"nearest"``, the paper's and the default, or ``"ahead"``; `wrappers.highway.env`).
HIGHWAY_FEATURES = ("nearest", "ahead")

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="wrappers.highway.env:PaperHighwayEnv")

from wrappers import recording, replay  # noqa: E402
from wrappers.autonomy import STEP_SOURCES, ConfidenceBasedAutonomy, ObservationRefused  # noqa: E402
from wrappers.replay import Replay, ReplayResult, ReplayStep, check_recording, resume  # noqa: E402
from wrappers.teachers import (FrozenLakeExpert, HighwayLaneExpert, ReplayTeacher, ScriptedTeacher,  # noqa: E402
                               TaxiExpert, Teacher, acrobot_expert, cartpole_expert, mountaincar_expert)

__all__ = ["ENV_ID", "HIGHWAY_FEATURES", "ConfidenceBasedAutonomy", "ObservationRefused", "STEP_SOURCES", "Teacher", "ScriptedTeacher", "ReplayTeacher",
           "HighwayLaneExpert", "cartpole_expert", "mountaincar_expert", "acrobot_expert", "FrozenLakeExpert",
           "TaxiExpert", "recording", "replay", "Replay", "ReplayStep", "ReplayResult", "check_recording", "resume",
           "highway"]


def __getattr__(name):
    if name == "highway":  # imported on first use: it brings highway-env and pygame
        import importlib

        return importlib.import_module("wrappers.highway")
    raise AttributeError(f"module 'wrappers' has no attribute {name!r}")
