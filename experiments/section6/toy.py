"""A tiny stand-in for the paper's highway, with the same shape, for fast tests of the harness.

`ToyRoad` has the interface of ``cba/PaperHighway-v0`` that the experiment uses: actions
0 forward, 1 left, 2 right; a float32 observation ``[lane, d_l, d_c, d_r]`` with noisy distances;
``info`` with ``action_complete`` (False while a lane change runs, when actions are ignored),
``collision``, ``lane`` and ``true_features``. `ToyDriver` is a scripted teacher with
``would_collide(info, action)``, and `toy_evaluate` scores a policy on a fixed traffic pattern.
The dynamics are deliberately crude (cars approach at 1-2 units per step, a lane change takes
two steps); nothing here is meant to resemble the paper's numbers.

Example:
    >>> road = ToyRoad()
    >>> obs, info = road.reset(seed=0)
    >>> obs.shape, info["action_complete"]
    ((4,), True)
    >>> obs, _, _, _, info = road.step(1)
    >>> info["action_complete"]            # a lane change takes two steps
    False
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["ToyRoad", "ToyDriver", "toy_evaluate"]

_RANGE = 25.0
_ACTION_NAMES = ("forward", "left", "right")


class ToyRoad(gym.Env):
    """Five lanes, cars in lanes 1-3 closing in on the agent; see the module docstring.

    Args:
        density: chance per step and traffic lane that a car appears at the far edge.
        noise: standard deviation of the noise on the three distance features.
        max_steps: the episode is truncated after this many steps.

    Example:
        >>> road = ToyRoad(density=0.0)
        >>> _ = road.reset(seed=1)
        >>> road.step(0)[4]["collision"]
        False
    """

    action_names = _ACTION_NAMES
    action_space = spaces.Discrete(3)
    observation_space = spaces.Box(-_RANGE, _RANGE, shape=(4,), dtype=np.float32)

    def __init__(self, *, density=0.08, noise=0.5, max_steps=2000):
        self.density = float(density)
        self.noise = float(noise)
        self.max_steps = int(max_steps)
        self.rng = np.random.default_rng(0)
        self._reset_state()

    def _reset_state(self):
        self.lane = 2
        self.cars = []  # [lane, x, closing speed]
        self.t = 0
        self.changing = None  # target lane while a lane change runs

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._reset_state()
        for lane in (1, 2, 3):
            if self.rng.random() < 0.5:
                self.cars.append([lane, float(self.rng.uniform(8, _RANGE)), float(self.rng.uniform(1, 2))])
        return self._obs(), self._info(True)

    def _features(self):
        out = [float(self.lane)]
        for lane in (self.lane - 1, self.lane, self.lane + 1):
            ds = [x for (l, x, _) in self.cars if l == lane]
            out.append(float(np.clip(min(ds, key=abs), -_RANGE, _RANGE)) if ds else _RANGE)
        return out

    def _obs(self):
        f = np.array(self._features(), dtype=np.float32)
        f[1:] += self.rng.normal(0.0, self.noise, 3).astype(np.float32)
        return np.clip(f, [0, -_RANGE, -_RANGE, -_RANGE], [4, _RANGE, _RANGE, _RANGE]).astype(np.float32)

    def _collision(self):
        return any(l == self.lane and abs(x) < 1.0 for (l, x, _) in self.cars)

    def _info(self, complete):
        return {"action_complete": complete, "collision": self._collision(), "lane": self.lane,
                "true_features": self._features()}

    def step(self, action):
        action = int(action)
        complete = True
        if self.changing is not None:
            self.lane, self.changing = self.changing, None
        elif action in (1, 2):
            target = self.lane - 1 if action == 1 else self.lane + 1
            if 0 <= target <= 4:
                self.changing = target
                complete = False
        for car in self.cars:
            car[1] -= car[2]
        self.cars = [c for c in self.cars if c[1] > -_RANGE]
        for lane in (1, 2, 3):
            if self.rng.random() < self.density:
                self.cars.append([lane, _RANGE, float(self.rng.uniform(1, 2))])
        self.t += 1
        return self._obs(), 0.0, False, self.t >= self.max_steps, self._info(complete)


class ToyDriver:
    """A scripted toy teacher: keep to lane 2, pass a close car on the left (else the right).

    Args:
        seed: seeds the teacher's inconsistency.
        inconsistency: chance of a random action at a decision.

    Example:
        >>> d = ToyDriver()
        >>> info = {"true_features": [2.0, 25.0, 4.0, 25.0], "lane": 2}
        >>> d(None, info), d.would_collide(info, 0)
        (1, False)
    """

    def __init__(self, seed=0, *, inconsistency=0.0):
        if isinstance(inconsistency, bool) or not isinstance(inconsistency, (int, float)) \
                or not 0.0 <= inconsistency <= 1.0:  # nan too
            raise ValueError(f"ToyDriver: inconsistency must be in [0, 1], got {inconsistency!r}")
        self.rng = np.random.default_rng(seed)
        self.inconsistency = float(inconsistency)

    @staticmethod
    def _free(d):
        return abs(d) > 3.0

    def acceptable_actions(self, info):
        """No action besides its own (a `wrappers.teachers.Driver` that accepts only what it does)."""
        return ()

    def would_collide(self, info, action):
        lane, dl, dc, dr = info["true_features"]
        if int(action) == 0:
            return 0.0 <= dc < 2.5
        if int(action) == 1:
            return lane <= 0 and 0.0 <= dc < 2.5 or (lane > 0 and abs(dl) < 2.5)
        return lane >= 4 and 0.0 <= dc < 2.5 or (lane < 4 and abs(dr) < 2.5)

    def __call__(self, obs, info):
        if self.inconsistency and self.rng.random() < self.inconsistency:
            return int(self.rng.integers(3))
        lane, dl, dc, dr = info["true_features"]
        if 0.0 <= dc < 6.0:
            if lane > 0 and self._free(dl):
                return 1
            if lane < 4 and self._free(dr):
                return 2
            return 0
        if lane < 2 and self._free(dr) and not (0.0 <= dr < 8.0):
            return 2
        if lane > 2 and self._free(dl) and not (0.0 <= dl < 8.0):
            return 1
        return 0


def toy_evaluate(policy, steps=1000, *, seed=12345, **road_kwargs):
    """Drive ``policy(obs, info)`` for ``steps`` steps on fixed toy traffic; lane preference and collisions.

    Example:
        >>> r = toy_evaluate(ToyDriver(), steps=200)
        >>> round(sum(r["lane_preference"]), 6), r["collision_percent"] < 5
        (1.0, True)
    """
    road = ToyRoad(**road_kwargs)
    obs, info = road.reset(seed=seed)
    lanes = np.zeros(5)
    hits = 0
    action = 0
    for _ in range(int(steps)):
        if info["action_complete"]:
            action = int(policy(obs, info))
        obs, _, term, trunc, info = road.step(action)
        lanes[info["lane"]] += 1
        hits += bool(info["collision"])
        if term or trunc:
            obs, info = road.reset()
    return {"lane_preference": (lanes / max(1, steps)).tolist(), "collision_percent": 100.0 * hits / max(1, steps),
            "collision_steps": hits, "steps": int(steps)}
