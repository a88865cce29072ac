"""``PaperHighwayEnv``: the five-lane highway of the CBA paper (section 6.1) on highway-env's road.

The road is highway-env's straight highway (``RoadNetwork.straight_road_network``) with five
lanes: the left shoulder (0), three traffic lanes (1, 2, 3) and the right shoulder (4). The
agent drives at a fixed 60 mph and only chooses ``forward``, ``left`` or ``right``; every other
car keeps its traffic lane at its own constant speed between 20 and 40 mph, so every car is
overtaken. Cars never collide with each other, and touching a car never stops the agent or ends
the episode: it is counted as a collision timestep, the paper's metric.

The simulation is deliberately cheap: cars are highway-env ``Vehicle`` objects whose positions
are set from closed-form constant-speed motion (no bicycle model, no IDM, no collision checks
among them), and the four features are computed directly, not through highway-env's pandas
Kinematics observation.

Observation (float32, shape (4,)): ``[l, d_l, d_c, d_r]``: the agent's lane 0..4 and the signed
centre-to-centre distance to the nearest car in traffic lanes 1, 2, 3 (left, centre, right), in
units of 2.5 m (half a car length), negative when the car is behind, plus Gaussian noise of
``noise_std`` units, clipped to [-25, 25] (+-62.5 m). A lane with no car in the window reads +25.
Two cars touch when they share a lane and ``|d| < 2``.

Which car is "the nearest" is the config key ``features``: ``"nearest"`` (the default, the
paper's: the nearest by absolute distance, which can be behind the agent and then hides the car
ahead) or ``"ahead"`` (the nearest that is not wholly behind the agent, ``d > -2``: the car ahead
or alongside; every other car is slower than the agent, so a car wholly behind never matters).

Example:
    >>> import gymnasium as gym
    >>> import wrappers  # registers cba/PaperHighway-v0
    >>> env = gym.make("cba/PaperHighway-v0", noise_std=0.0)
    >>> obs, info = env.reset(seed=3)
    >>> obs.shape, obs.dtype.name, int(obs[0]), info["action_complete"]
    ((4,), 'float32', 2, True)
    >>> env.unwrapped.action_names
    ('forward', 'left', 'right')
    >>> obs, reward, terminated, truncated, info = env.step(1)  # start a lane change to the left
    >>> info["action_complete"], info["target_lane"]
    (False, 1)
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.highway_env import HighwayEnv
from highway_env.road.lane import LineType
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.graphics import VehicleGraphics
from highway_env.vehicle.kinematics import Vehicle

from wrappers import HIGHWAY_FEATURES
from wrappers.highway.geometry import (
    ACTION_NAMES,
    CAR_LENGTH_M,
    DECISIONS_PER_SECOND,
    DISTANCE_UNIT_M,
    DT,
    FEATURE_RANGE,
    FORWARD,
    LANE_WIDTH_M,
    LEFT,
    MPH,
    N_LANES,
    TRAFFIC_LANES,
    in_contact,
    lane_change_offsets,
)
from wrappers.highway.render import RoadView, render_road, sensed_view
from wrappers.highway.traffic import TrafficStream

__all__ = ["EVAL_TRAFFIC_ENTROPY", "FEATURES", "PaperHighwayEnv", "TrafficCar"]

EVAL_TRAFFIC_ENTROPY = 20090601
"""Entropy of the evaluation segment's traffic (used with its own spawn key, see ``_TRAFFIC_KEYS``)."""
_TRAFFIC_KEYS = {"training": (1,), "evaluation": (2,)}
"""``SeedSequence`` spawn keys: no training seed can produce the evaluation segment's traffic."""
#: The values of the config key ``features``: which car of a lane the distance features describe.
FEATURES = HIGHWAY_FEATURES
_NOISE_KEY = (3,)

AHEAD_M = 150.0
"""Cars enter the simulated window this far ahead of the agent [m]."""
BEHIND_M = 100.0
"""Cars leave the simulated window this far behind the agent [m]."""
_START_X = 200.0  # the agent's start position along highway-env's road [m]
_START_CLEAR = (-10.0, 50.0)  # no initial car in the agent's start lane within this dx range [m]


class TrafficCar(Vehicle):
    """A highway-env vehicle that keeps its lane and speed and never checks collisions.

    The env sets its position every step from closed-form constant-speed motion, so
    ``act`` and ``step`` are never needed; ``step`` is kept exact for callers who use it.
    """

    def __init__(self, road: Road, position, heading: float = 0.0, speed: float = 0.0) -> None:
        super().__init__(road, position, heading, speed)
        self.check_collisions = False
        self.collidable = False
        self.color = VehicleGraphics.DEFAULT_COLOR

    def act(self, action=None) -> None:  # noqa: D102 - constant speed, nothing to decide
        return None

    def step(self, dt: float) -> None:  # noqa: D102
        self.position[0] += self.speed * dt


def _check_int(key: str, value: Any, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in {low}..{high}"
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be {bound}, got {value!r}")
    return int(value)


def _check_float(key: str, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be a finite number, got {value!r}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


def _check_bool(key: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be True or False, got {value!r}")
    return bool(value)


def _check_pair(key: str, value: Any) -> tuple[float, float]:
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f"PaperHighwayEnv: config {key!r} must be a pair of numbers, got {value!r}") from None
    return _check_float(key, low), _check_float(key, high)


def _validate_config(config: dict, base: dict) -> dict:
    """``base`` updated with ``config``, every key known and every value checked."""
    if not isinstance(config, dict):
        raise TypeError(f"PaperHighwayEnv: config must be a dict, got {type(config).__name__}")
    known = PaperHighwayEnv.default_config()
    for key in config:
        if key not in known:
            raise ValueError(
                f"PaperHighwayEnv: unknown config key {key!r}; known keys: {', '.join(sorted(known))}"
            )
    out = dict(base)
    out.update(config)
    out["duration"] = _check_int("duration", out["duration"], 1)
    out["noise_std"] = _check_float("noise_std", out["noise_std"])
    out["traffic_density"] = _check_float("traffic_density", out["traffic_density"])
    out["ego_speed_mph"] = _check_float("ego_speed_mph", out["ego_speed_mph"], positive=True)
    low, high = _check_pair("car_speed_range_mph", out["car_speed_range_mph"])
    if not 0 < low <= high < out["ego_speed_mph"]:
        raise ValueError(
            "PaperHighwayEnv: config 'car_speed_range_mph' must satisfy 0 < low <= high < ego_speed_mph "
            f"({out['ego_speed_mph']:g}), got {out['car_speed_range_mph']!r}"
        )
    out["car_speed_range_mph"] = (low, high)
    out["lane_change_steps"] = _check_int("lane_change_steps", out["lane_change_steps"], 1, 50)
    out["initial_lane"] = _check_int("initial_lane", out["initial_lane"], 0, N_LANES - 1)
    out["evaluation_segment"] = _check_int("evaluation_segment", out.get("evaluation_segment", 0), 0, 10**6)
    if out["features"] not in FEATURES:
        raise ValueError(f"PaperHighwayEnv: config 'features' must be one of {list(FEATURES)}, got {out['features']!r}")
    if out["segment"] not in _TRAFFIC_KEYS:
        raise ValueError(
            f"PaperHighwayEnv: config 'segment' must be one of {sorted(_TRAFFIC_KEYS)}, got {out['segment']!r}"
        )
    for key in ("screen_width", "screen_height"):
        out[key] = _check_int(key, out[key], 1)
    out["scaling"] = _check_float("scaling", out["scaling"], positive=True)
    out["centering_position"] = list(_check_pair("centering_position", out["centering_position"]))
    for key in ("show_trajectories", "render_agent", "offscreen_rendering", "real_time_rendering"):
        out[key] = _check_bool(key, out[key])
    for key in ("policy_frequency", "simulation_frequency"):
        if out[key] != DECISIONS_PER_SECOND:
            raise ValueError(
                f"PaperHighwayEnv: config {key!r} is fixed at {DECISIONS_PER_SECOND} (the paper's 5 fps), got {out[key]!r}"
            )
    return out


def _validate_action(action: Any) -> int:
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral):
        raise ValueError(f"PaperHighwayEnv: action must be an integer 0..2 {ACTION_NAMES}, got {action!r}")
    if not 0 <= action <= 2:
        raise ValueError(f"PaperHighwayEnv: action must be 0..2 {ACTION_NAMES}, got {action!r}")
    return int(action)


class PaperHighwayEnv(HighwayEnv):
    """The CBA paper's driving domain: five lanes, fixed-speed agent, three actions, 5 fps.

    Create it with ``gymnasium.make("cba/PaperHighway-v0", render_mode=None, **config)`` after
    ``import wrappers``; the keys of :meth:`default_config` are the config (unknown keys and bad
    values are a ``ValueError`` that names them).

    Dynamics: one ``step()`` is 0.2 s. ``forward`` keeps the lane; ``left``/``right`` start a lane
    change to the neighbouring lane that takes ``lane_change_steps`` steps (``left`` towards lane 0);
    asking to leave the road beyond a shoulder is a one-step ``forward`` (``info["blocked"]``).
    While a lane change is in progress ``info["action_complete"]`` is False and the env ignores
    (does not even check) the action it is given.

    ``info`` on every reset and step (plain python / numpy):

    - ``action_complete`` (bool), ``collision`` (bool: this timestep the agent touches a car),
      ``lane`` (int 0..4, nearest lane centre), ``true_features`` (float32 (4,), the noise-free obs);
    - ``lateral`` (float, lane units), ``target_lane`` (int), ``maneuver_steps_left`` (int),
      ``lane_change_steps`` (int), ``blocked`` (bool), ``action_taken`` (int the agent executed this
      step, -1 after reset);
    - ``cars``: float64 (n, 3) rows ``[lane, dx (m, ahead > 0), closing speed (m/s, > 0)]`` of every
      car within 150 m ahead and 100 m behind, centre to centre;
    - ``gap_ahead`` / ``gap_behind``: float64 (5,) bumper-to-bumper metres to the nearest car ahead
      / behind in each lane (``inf`` when none, negative while overlapping);
    - ``collision_steps`` (int, this episode), ``step`` (int), ``time`` (float, s).

    Reward: -1 for a collision timestep, else 0 (the paper learns without reward). Never terminated;
    truncated after ``duration`` steps (the traffic keeps coming if you carry on).

    Args:
        config: a dict of config keys (highway-env style), merged with ``**config_kwargs``.
        render_mode: ``None``, ``"ansi"`` (the ASCII road of :func:`render_road`) or
            ``"rgb_array"`` (highway-env's viewer; headless with ``SDL_VIDEODRIVER=offscreen``).
        **config_kwargs: config keys as keyword arguments (what ``gymnasium.make`` passes).

    Example:
        >>> env = PaperHighwayEnv(noise_std=0.0, duration=5)
        >>> obs, info = env.reset(seed=0)
        >>> np.array_equal(obs, info["true_features"])
        True
        >>> for _ in range(5):
        ...     obs, reward, terminated, truncated, info = env.step(0)
        >>> terminated, truncated, info["step"]
        (False, True, 5)
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": DECISIONS_PER_SECOND}
    action_names: tuple[str, str, str] = ACTION_NAMES
    """``("forward", "left", "right")``: the name of each action number."""

    def __init__(self, config: dict | None = None, render_mode: str | None = None, **config_kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"PaperHighwayEnv: render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        merged = dict(config or {})
        merged.update(config_kwargs)
        # Not AbstractEnv.__init__: it calls reset(); the state below is what it would set.
        gym.Env.__init__(self)
        self.render_mode = render_mode
        self.viewer = None
        self._record_video_wrapper = None
        self.enable_auto_render = False
        self.config = _validate_config(merged, self.default_config())
        self.road = None
        self.controlled_vehicles = []
        self.action_type = None
        self.observation_type = None
        self.action_space = spaces.Discrete(len(ACTION_NAMES))
        low = np.array([0.0, -FEATURE_RANGE, -FEATURE_RANGE, -FEATURE_RANGE], dtype=np.float32)
        high = np.array([N_LANES - 1, FEATURE_RANGE, FEATURE_RANGE, FEATURE_RANGE], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.time = 0.0
        self.steps = 0
        self.done = False
        self._cfg = dict(self.config)  # the config of the running episode, fixed at reset
        self._streams: list[TrafficStream] = []
        self._noise_rng: np.random.Generator | None = None

    @classmethod
    def default_config(cls) -> dict:
        """The config keys, their defaults and units.

        - ``duration`` [steps]: truncate the episode after this many decisions (1000 = 200 s,
          the paper's evaluation length).
        - ``noise_std`` [distance units, 1 unit = 2.5 m]: standard deviation of the Gaussian
          noise added to ``d_l, d_c, d_r`` (0 turns it off).
        - ``traffic_density`` [cars per km per traffic lane]: 35.7 makes driving straight in
          one lane touch a car 30% of the time on average (``1 - exp(-density * 10 m)``).
        - ``car_speed_range_mph`` [mph]: each other car's constant speed, uniform in the range.
        - ``ego_speed_mph`` [mph]: the agent's fixed speed.
        - ``lane_change_steps`` [steps]: decisions one lane change takes (3 = 0.6 s).
        - ``initial_lane``: the lane the agent starts in (0..4).
        - ``features``: ``"nearest"`` (the paper's: the car nearest by absolute distance in each
          traffic lane, ahead or behind) or ``"ahead"`` (the nearest car that is not wholly behind
          the agent: ahead or alongside); see the module's docstring.
        - ``segment``: ``"training"`` (traffic drawn from ``reset(seed)``) or ``"evaluation"``
          (a fixed evaluation segment; ``reset(seed)`` then only seeds the noise).
        - ``evaluation_segment``: which fixed segment ``"evaluation"`` means: 0 the paper's (the
          one `wrappers.highway.evaluate` drives), 1, 2, ... the set of
          `wrappers.highway.evaluate_segments`; none of them is a training segment.
        - ``screen_width``, ``screen_height`` [px], ``scaling`` [px/m], ``centering_position``,
          ``show_trajectories``, ``render_agent``, ``offscreen_rendering``,
          ``real_time_rendering``: highway-env's viewer for ``render_mode="rgb_array"``.
        - ``policy_frequency``, ``simulation_frequency`` [Hz]: fixed at 5, the paper's fps.

        Example:
            >>> PaperHighwayEnv.default_config()["lane_change_steps"]
            3
        """
        return {
            "duration": 1000,
            "noise_std": 0.5,
            "traffic_density": 35.7,
            "car_speed_range_mph": (20.0, 40.0),
            "ego_speed_mph": 60.0,
            "lane_change_steps": 3,
            "initial_lane": 2,
            "features": "nearest",
            "segment": "training",
            "evaluation_segment": 0,
            "screen_width": 600,
            "screen_height": 150,
            "scaling": 5.5,
            "centering_position": [0.3, 0.5],
            "show_trajectories": False,
            "render_agent": True,
            "offscreen_rendering": True,
            "real_time_rendering": False,
            "policy_frequency": DECISIONS_PER_SECOND,
            "simulation_frequency": DECISIONS_PER_SECOND,
        }

    def configure(self, config: dict) -> None:
        """Validate ``config`` and merge it into ``self.config`` (takes effect at the next reset)."""
        if config:
            self.config = _validate_config(dict(config), self.config)

    def define_spaces(self) -> None:
        """The spaces are fixed and set in ``__init__``; nothing to do."""

    # ------------------------------------------------------------------ scene
    @property
    def _ego_speed(self) -> float:
        return self._cfg["ego_speed_mph"] * MPH

    def _ego_x(self) -> float:
        return _START_X + self._ego_speed * self.time

    def _create_road(self) -> None:
        """highway-env's straight road with five lanes; solid lines mark the two shoulders."""
        length = _START_X + self._ego_speed * DT * self._cfg["duration"] + 2 * AHEAD_M + 1000.0
        network = RoadNetwork.straight_road_network(N_LANES, length=length, speed_limit=self._ego_speed)
        lanes = network.graph["0"]["1"]
        lanes[0].line_types = [LineType.CONTINUOUS_LINE, LineType.NONE]
        lanes[1].line_types = [LineType.CONTINUOUS_LINE, LineType.NONE]
        lanes[2].line_types = [LineType.STRIPED, LineType.NONE]
        lanes[3].line_types = [LineType.STRIPED, LineType.NONE]
        lanes[4].line_types = [LineType.CONTINUOUS_LINE, LineType.CONTINUOUS_LINE]
        self.road = Road(network=network, np_random=self.np_random, record_history=self.config["show_trajectories"])

    def _create_vehicles(self) -> None:
        """The agent and the initial traffic; later traffic arrives in :meth:`_advance_traffic`."""
        lane = self._cfg["initial_lane"]
        self._lateral = float(lane)
        self._target = lane
        self._path: list[float] = []
        ego = Vehicle(self.road, [self._ego_x(), lane * LANE_WIDTH_M], 0.0, self._ego_speed)
        ego.color = VehicleGraphics.EGO_COLOR
        ego.check_collisions = False
        self.controlled_vehicles = [ego]

        low, high = self._cfg["car_speed_range_mph"]
        closing = (self._ego_speed - high * MPH, self._ego_speed - low * MPH)
        density = self._cfg["traffic_density"] / 1000.0
        lanes, anchors, speeds = [], [], []
        for lane_id, stream in zip(TRAFFIC_LANES, self._streams_seed.spawn(len(TRAFFIC_LANES))):
            stream = TrafficStream(
                lane_id,
                np.random.default_rng(stream),
                density=density,
                closing_speed=closing,
                ahead_m=AHEAD_M,
                behind_m=BEHIND_M,
            )
            self._streams.append(stream)
            x, v = stream.initial_cars()
            if lane_id == lane:
                keep = (x < _START_CLEAR[0]) | (x > _START_CLEAR[1])
                x, v = x[keep], v[keep]
            lanes.append(np.full(x.size, lane_id))
            anchors.append(x)
            speeds.append(v)
        self._car_lane = np.concatenate(lanes).astype(np.int64)
        self._car_anchor = np.concatenate(anchors)  # dx(t) = anchor - closing * t
        self._car_closing = np.concatenate(speeds)
        self._car_vehicles = [
            TrafficCar(self.road, [self._ego_x() + a, l * LANE_WIDTH_M], 0.0, self._ego_speed - c)
            for l, a, c in zip(self._car_lane, self._car_anchor, self._car_closing)
        ]
        self.road.vehicles = [ego, *self._car_vehicles]

    def _car_dx(self) -> np.ndarray:
        return self._car_anchor - self._car_closing * self.time

    def _advance_traffic(self) -> None:
        """Add the cars that entered the window, drop those that left it, move the rest."""
        new_lane, new_anchor, new_closing = [], [], []
        for stream in self._streams:
            times, closing = stream.arrivals_until(self.time)
            if times.size:
                new_lane.append(np.full(times.size, stream.lane))
                new_anchor.append(AHEAD_M + closing * times)
                new_closing.append(closing)
        ego_x = self._ego_x()
        if new_lane:
            lanes = np.concatenate(new_lane)
            anchors = np.concatenate(new_anchor)
            closing = np.concatenate(new_closing)
            for l, a, c in zip(lanes, anchors, closing):
                dx = a - c * self.time
                self._car_vehicles.append(
                    TrafficCar(self.road, [ego_x + dx, l * LANE_WIDTH_M], 0.0, self._ego_speed - c)
                )
            self._car_lane = np.concatenate([self._car_lane, lanes])
            self._car_anchor = np.concatenate([self._car_anchor, anchors])
            self._car_closing = np.concatenate([self._car_closing, closing])
        dx = self._car_dx()
        keep = dx >= -BEHIND_M
        if not keep.all():
            self._car_lane = self._car_lane[keep]
            self._car_anchor = self._car_anchor[keep]
            self._car_closing = self._car_closing[keep]
            self._car_vehicles = [v for v, k in zip(self._car_vehicles, keep) if k]
            dx = dx[keep]
        for vehicle, d in zip(self._car_vehicles, dx):
            vehicle.position[0] = ego_x + d
        ego = self.vehicle
        ego.position[0] = ego_x
        ego.position[1] = self._lateral * LANE_WIDTH_M
        self.road.vehicles = [ego, *self._car_vehicles]

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode. ``seed`` fixes the traffic (training segment) and the noise.

        ``options={"config": {...}}`` reconfigures first, as in highway-env.
        """
        gym.Env.reset(self, seed=seed)
        if options and "config" in options:
            self.configure(options["config"])
        self._cfg = dict(self.config)
        entropy = int(self.np_random.integers(0, 2**63 - 1))
        if self.config["segment"] == "evaluation":
            k = self.config["evaluation_segment"]
            traffic_entropy = EVAL_TRAFFIC_ENTROPY if k == 0 else [EVAL_TRAFFIC_ENTROPY, k]
        else:
            traffic_entropy = entropy
        self._streams_seed = np.random.SeedSequence(traffic_entropy, spawn_key=_TRAFFIC_KEYS[self.config["segment"]])
        self._noise_rng = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=_NOISE_KEY))
        self._streams = []
        self.time = 0.0
        self.steps = 0
        self.done = False
        self._collision_steps = 0
        self._blocked = False
        self._action_taken = -1
        self._reset()  # HighwayEnv: _create_road(), _create_vehicles()
        self._advance_traffic()
        obs, info = self._observe()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Advance 0.2 s. ``action`` is used (and checked) only when the previous one is complete."""
        if self.road is None:
            raise RuntimeError("PaperHighwayEnv: call reset() before step()")
        self._blocked = False
        if not self._path:
            act = _validate_action(action)
            self._action_taken = act
            if act != FORWARD:
                target = self._target + (-1 if act == LEFT else 1)
                if 0 <= target < N_LANES:
                    sign = target - self._target
                    self._path = [self._target + sign * float(o) for o in lane_change_offsets(self._cfg["lane_change_steps"])]
                    self._target = target
                else:
                    self._blocked = True
        previous = self._lateral
        if self._path:
            self._lateral = self._path.pop(0)
            if not self._path:
                self._lateral = float(self._target)
        self.steps += 1
        self.time = self.steps * DT
        self._advance_traffic()
        ego = self.vehicle
        ego.heading = math.atan2((self._lateral - previous) * LANE_WIDTH_M, self._ego_speed * DT)
        obs, info = self._observe()
        if info["collision"]:
            self._collision_steps += 1
            info["collision_steps"] = self._collision_steps
        reward = -1.0 if info["collision"] else 0.0
        truncated = self.steps >= self._cfg["duration"]
        return obs, reward, False, truncated, info

    def _lane(self) -> int:
        lane = math.floor(self._lateral + 0.5)
        if self._lateral - math.floor(self._lateral) == 0.5:
            lane = self._target
        return int(lane)

    def _observe(self) -> tuple[np.ndarray, dict]:
        dx = self._car_dx()
        lanes = self._car_lane
        lane = self._lane()
        true = np.empty(4, dtype=np.float32)
        true[0] = lane
        gap_ahead = np.full(N_LANES, np.inf)
        gap_behind = np.full(N_LANES, np.inf)
        ahead_only = self._cfg["features"] == "ahead"
        for i, lane_id in enumerate(TRAFFIC_LANES):
            d = dx[lanes == lane_id]
            seen = d[d > -CAR_LENGTH_M] if ahead_only else d  # "ahead": not wholly behind the agent
            true[1 + i] = (np.clip(seen[np.argmin(np.abs(seen))] / DISTANCE_UNIT_M, -FEATURE_RANGE, FEATURE_RANGE)
                           if seen.size else FEATURE_RANGE)
            if d.size:
                ahead = d[d >= 0]
                behind = d[d < 0]
                if ahead.size:
                    gap_ahead[lane_id] = ahead.min() - CAR_LENGTH_M
                if behind.size:
                    gap_behind[lane_id] = -behind.max() - CAR_LENGTH_M
        noise = self._noise_rng.standard_normal(3) * self._cfg["noise_std"]
        obs = true.copy()
        obs[1:] = np.clip(true[1:] + noise, -FEATURE_RANGE, FEATURE_RANGE)
        self._last_obs = obs.copy()
        collision = bool(np.any(in_contact(dx, self._lateral, lanes)))
        self.vehicle.crashed = collision  # display only: highway-env draws it red
        order = np.lexsort((dx, lanes))
        cars = np.column_stack([lanes[order].astype(np.float64), dx[order], self._car_closing[order]])
        info = {
            "action_complete": not self._path,
            "collision": collision,
            "lane": lane,
            "true_features": true,
            "lateral": float(self._lateral),
            "target_lane": int(self._target),
            "maneuver_steps_left": len(self._path),
            "lane_change_steps": int(self._cfg["lane_change_steps"]),
            "blocked": bool(self._blocked),
            "action_taken": int(self._action_taken),
            "cars": cars.reshape(-1, 3),
            "gap_ahead": gap_ahead,
            "gap_behind": gap_behind,
            "collision_steps": int(self._collision_steps),
            "step": int(self.steps),
            "time": float(self.time),
        }
        return obs, info

    def set_traffic(self, cars) -> tuple[np.ndarray, dict]:
        """Replace the cars on the road, for constructed scenarios (tests, tutorials).

        New cars keep arriving from the traffic streams unless the config ``traffic_density``
        is 0. The observation is recomputed (this draws one noise sample).

        Args:
            cars: rows ``(lane, dx, closing)``: traffic lane 1..3, centre-to-centre distance ahead
                of the agent [m] (negative behind), closing speed [m/s] (>= 0; the car's speed
                is the agent's minus this).

        Returns:
            ``(obs, info)`` for the current moment, as ``reset`` returns them.

        Example:
            >>> env = PaperHighwayEnv(traffic_density=0.0, noise_std=0.0)
            >>> _ = env.reset(seed=0)
            >>> obs, info = env.set_traffic([(1, 20.0, 10.0), (3, -10.0, 10.0)])
            >>> obs.tolist()
            [2.0, 8.0, 25.0, -4.0]
        """
        if self.road is None:
            raise RuntimeError("PaperHighwayEnv: call reset() before set_traffic()")
        rows = [tuple(car) for car in cars]
        for row in rows:
            if len(row) != 3:
                raise ValueError(f"PaperHighwayEnv.set_traffic: each car is (lane, dx, closing), got {row!r}")
            lane, dx, closing = row
            if lane not in TRAFFIC_LANES:
                raise ValueError(f"PaperHighwayEnv.set_traffic: lane must be one of {TRAFFIC_LANES}, got {lane!r}")
            if not (math.isfinite(dx) and math.isfinite(closing) and closing >= 0):
                raise ValueError(
                    f"PaperHighwayEnv.set_traffic: dx must be finite and closing finite and >= 0, got {row!r}"
                )
        self._car_lane = np.array([int(r[0]) for r in rows], dtype=np.int64)
        self._car_closing = np.array([float(r[2]) for r in rows], dtype=float)
        self._car_anchor = np.array([float(r[1]) for r in rows], dtype=float) + self._car_closing * self.time
        ego_x = self._ego_x()
        self._car_vehicles = [
            TrafficCar(self.road, [ego_x + d, l * LANE_WIDTH_M], 0.0, self._ego_speed - c)
            for l, d, c in zip(self._car_lane, self._car_dx(), self._car_closing)
        ]
        self.road.vehicles = [self.vehicle, *self._car_vehicles]
        return self._observe()

    def road_view(self, sensed: bool = False) -> RoadView:
        """A frozen snapshot of the road for :func:`~wrappers.highway.render.render_road`; with
        ``sensed=True`` the road as the agent senses it, from the last observation
        (:func:`~wrappers.highway.render.sensed_view`: one car per traffic lane, noise included).

        Example:
            >>> env = PaperHighwayEnv()
            >>> _ = env.reset(seed=0)
            >>> env.road_view().ego_lane
            2
            >>> len(env.road_view(sensed=True).cars) <= 3
            True
        """
        if self.road is None:
            raise RuntimeError("PaperHighwayEnv: call reset() before road_view()")
        if sensed:
            return sensed_view(self._last_obs, ego_lateral=self._lateral, collision=bool(self.vehicle.crashed),
                               ego_x=self._ego_x())
        dx = self._car_dx()
        return RoadView(
            ego_lateral=self._lateral,
            cars=tuple(zip(self._car_lane.tolist(), dx.tolist())),
            collision=bool(self.vehicle.crashed),
            ego_x=self._ego_x(),
        )

    def render(self):
        """``"ansi"``: the ASCII road as one string; ``"rgb_array"``: highway-env's image."""
        if self.render_mode is None:
            gym.logger.warn(
                'PaperHighwayEnv.render() was called without a render_mode; use render_mode="ansi" or "rgb_array"'
            )
            return None
        if self.road is None:
            raise RuntimeError("PaperHighwayEnv: call reset() before render()")
        if self.render_mode == "ansi":
            return "\n".join(render_road(self.road_view()))
        return super().render()

    def _reward(self, action) -> float:  # highway-env hooks, unused by step()
        return 0.0

    def _is_terminated(self) -> bool:
        return False

    def _is_truncated(self) -> bool:
        return self.steps >= self._cfg["duration"]
