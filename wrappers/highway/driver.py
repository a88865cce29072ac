"""``ScriptedDriver``: a simulated teacher that drives the paper's highway the way its teacher did.

It reads only ``info`` (the noise-free road: every car's lane, distance and closing speed,
and the agent's own lateral position) and plans by dynamic programming over the next
``horizon`` steps: the state is (step, lane) at the moments a decision is due, the moves are
the three actions (a lane change lasts ``lane_change_steps`` steps and follows the same
lateral profile as the env, :func:`~wrappers.highway.geometry.lane_change_offsets`), and the
cost of a plan is

- ``CONTACT_COST`` for every step in contact with a car (the env's own contact rule),
- ``NEAR_COST`` for every step within ``margin_m`` of touching a car,
- ``HEADWAY_COST`` for every step closer to a car ahead than the distance it closes in
  ``headway_s`` seconds (so the driver moves out of a slower car's way in good time rather
  than at the last moment, when the lane it moves to allows it),
- a per-step lane cost that encodes the paper's teacher: centre and left lanes first, then
  the left shoulder, then the right shoulder, the right lane last,
- ``CHANGE_COST`` per lane change (so it does not weave for nothing).

Since traffic moves at constant speed the prediction is exact, and as the shoulders are
always free a contact-free plan practically always exists: on the evaluation segment it
drives 1000 steps with no collision. The judgement helpers (:meth:`ScriptedDriver.action_costs`,
:meth:`ScriptedDriver.would_collide`, :meth:`ScriptedDriver.acceptable_actions`,
:meth:`ScriptedDriver.preferred_action`) make both drivers `wrappers.teachers.Driver` objects, so
`wrappers.teachers.is_mistake` (the one judgement every scripted teacher uses) decides when a
simulated teacher corrects an agent.

Example:
    >>> import gymnasium as gym
    >>> import wrappers
    >>> env = gym.make("cba/PaperHighway-v0")
    >>> obs, info = env.reset(seed=0)
    >>> driver = ScriptedDriver(seed=0)
    >>> collisions = 0
    >>> for _ in range(200):
    ...     action = driver(obs, info) if info["action_complete"] else 0
    ...     obs, reward, terminated, truncated, info = env.step(action)
    ...     collisions += info["collision"]
    >>> collisions
    0
"""

from __future__ import annotations

import numpy as np

from wrappers.highway.geometry import (
    CAR_LENGTH_M,
    DISTANCE_UNIT_M,
    DT,
    FEATURE_RANGE,
    FORWARD,
    LEFT,
    N_LANES,
    RIGHT,
    TRAFFIC_LANES,
    lane_change_offsets,
    lateral_overlap,
)

__all__ = [
    "BLOCKED_COST",
    "CHANGE_COST",
    "CONTACT_COST",
    "FEATURE_LANE_RANK",
    "HEADWAY_COST",
    "LANE_COST",
    "MAX_CLOSING_MPS",
    "NEAR_COST",
    "FeatureDriver",
    "ScriptedDriver",
    "lane_change_exposure",
]

CONTACT_COST = 10_000.0
"""Cost of one step in contact with a car; larger than any sum of the other costs over a horizon."""
NEAR_COST = 20.0
"""Cost of one step closer than the safety margin to touching a car."""
HEADWAY_COST = 0.5
"""Cost of one step closer than the headway to a car ahead (comparable to the lane costs)."""
LANE_COST: tuple[float, ...] = (0.8, 0.1, 0.0, 1.5, 0.9)
"""Cost of one step in each lane 0..4: centre, then left lane, left shoulder, right shoulder, right lane."""
CHANGE_COST = 0.3
"""Cost of starting a lane change."""
BLOCKED_COST = 1.0
"""Extra cost of asking to leave the road beyond a shoulder (the env drives forward instead)."""


class ScriptedDriver:
    """The paper's teacher as a policy ``(obs, info) -> action`` that reads only ``info``.

    Args:
        seed: seed of the generator behind ``inconsistency`` (the only randomness).
        inconsistency: probability (0..1) of picking uniformly among the acceptable actions
            (see :meth:`acceptable_actions`) instead of the best one, like a person who does
            not always make the same choice between equally good options.
        reaction_delay: the driver sees the other cars where they were this many steps ago
            (>= 0), like a person who reacts late; 0 is perfect perception.
        horizon: planning horizon in steps (>= 1); 20 steps = 4 s.
        margin_m: extra distance [m] below which being near a car costs ``NEAR_COST``.
        headway_s: time gap [s] kept to a slower car ahead in the same lane (>= 0).
        tolerance: actions whose cost is within this of the best one, and that are not
            unsafe, count as equally good ("acceptable").

    Example:
        >>> driver = ScriptedDriver(seed=1, inconsistency=0.2, reaction_delay=1)
        >>> driver.inconsistency, driver.reaction_delay
        (0.2, 1)
    """

    def __init__(
        self,
        seed: int = 0,
        *,
        inconsistency: float = 0.0,
        reaction_delay: int = 0,
        horizon: int = 20,
        margin_m: float = 2.5,
        headway_s: float = 1.0,
        tolerance: float = 0.5,
    ) -> None:
        if not 0.0 <= inconsistency <= 1.0:
            raise ValueError(f"ScriptedDriver: inconsistency must be in [0, 1], got {inconsistency!r}")
        if isinstance(reaction_delay, bool) or int(reaction_delay) != reaction_delay or reaction_delay < 0:
            raise ValueError(f"ScriptedDriver: reaction_delay must be an integer >= 0, got {reaction_delay!r}")
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
            raise ValueError(f"ScriptedDriver: horizon must be an integer >= 1, got {horizon!r}")
        if not margin_m >= 0:
            raise ValueError(f"ScriptedDriver: margin_m must be >= 0, got {margin_m!r}")
        if not headway_s >= 0:
            raise ValueError(f"ScriptedDriver: headway_s must be >= 0, got {headway_s!r}")
        if not tolerance >= 0:
            raise ValueError(f"ScriptedDriver: tolerance must be >= 0, got {tolerance!r}")
        self.seed = seed
        self.inconsistency = float(inconsistency)
        self.reaction_delay = int(reaction_delay)
        self.horizon = int(horizon)
        self.margin_m = float(margin_m)
        self.headway_s = float(headway_s)
        self.tolerance = float(tolerance)
        self.rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ policy
    def __call__(self, obs, info: dict) -> int:
        """The action to take now (``obs`` is ignored: the driver sees the true road in ``info``)."""
        costs = self._costs(info, delay=self.reaction_delay)
        best = int(np.argmin(costs))
        if self.inconsistency > 0 and self.rng.random() < self.inconsistency:
            choices = self._acceptable(costs)
            return int(choices[self.rng.integers(len(choices))])
        return best

    # ------------------------------------------------------------------ judgement
    def action_costs(self, info: dict) -> np.ndarray:
        """Planned cost of each action (forward, left, right) from this state, with perfect perception.

        A cost of ``CONTACT_COST`` or more means every continuation touches a car within the horizon.
        """
        return self._costs(info, delay=0)

    def preferred_action(self, info: dict) -> int:
        """The single best action, without inconsistency or reaction delay."""
        return int(np.argmin(self.action_costs(info)))

    def would_collide(self, info: dict, action: int) -> bool:
        """True if, after ``action``, no way of driving avoids touching a car within the horizon.

        Example:
            >>> info = {"lateral": 2.0, "target_lane": 2, "maneuver_steps_left": 0, "lane_change_steps": 3,
            ...         "cars": np.array([[2.0, 10.0, 15.0], [1.0, 10.0, 15.0], [3.0, 10.0, 15.0]])}
            >>> d = ScriptedDriver()
            >>> [d.would_collide(info, a) for a in (0, 1, 2)]
            [True, True, True]
            >>> info["cars"] = np.array([[2.0, 10.0, 15.0]])
            >>> [d.would_collide(info, a) for a in (0, 1, 2)]
            [True, False, False]
        """
        return bool(self.action_costs(info)[_check_action(action)] >= CONTACT_COST)

    def acceptable_actions(self, info: dict) -> tuple[int, ...]:
        """The actions as good as the best one (within ``tolerance``) that are not unsafe.

        When every action is unsafe, only the best ones count.
        """
        return self._acceptable(self.action_costs(info))

    # ------------------------------------------------------------------ planning
    def _acceptable(self, costs: np.ndarray) -> tuple[int, ...]:
        best = float(costs.min())
        limit = best + self.tolerance
        return tuple(
            a
            for a in range(3)
            if costs[a] <= limit and (costs[a] < CONTACT_COST or best >= CONTACT_COST)
        )

    def _costs(self, info: dict, *, delay: int) -> np.ndarray:
        """Cost of each action now, by dynamic programming over (step, lane) decision states."""
        H = self.horizon
        n_change = int(info["lane_change_steps"])
        offsets = lane_change_offsets(n_change)
        cars = np.asarray(info["cars"], dtype=float).reshape(-1, 3)
        lanes, dx, closing = cars[:, 0], cars[:, 1], cars[:, 2]
        if delay:
            dx = dx + closing * delay * DT  # where the cars were `delay` steps ago
        tau = np.arange(1, H + 1) * DT
        rel = dx[None, :] - closing[None, :] * tau[:, None]  # (H, n) at the end of each step
        touching = (np.abs(rel) < CAR_LENGTH_M).astype(float)
        # Too close: within the margin, or closer than the headway to a car ahead. A late driver
        # keeps more room: its margin grows by how far each car closes while it reacts.
        margin = (self.margin_m + closing * delay * DT)[None, :]
        ahead_room = margin + (closing * self.headway_s)[None, :]
        near = (np.abs(rel) < CAR_LENGTH_M + margin).astype(float)
        close = ((rel >= 0) & (rel < CAR_LENGTH_M + ahead_room)).astype(float)

        # Lateral positions visited: lane centres, then every intermediate lane-change position.
        ys = [float(l) for l in range(N_LANES)]
        change_y = {}
        for lane in range(N_LANES):
            for sign in (-1, 1):
                if 0 <= lane + sign < N_LANES:
                    idx = []
                    for k in range(n_change - 1):
                        idx.append(len(ys))
                        ys.append(lane + sign * float(offsets[k]))
                    idx.append(lane + sign)
                    change_y[lane, sign] = idx
        steps_left = int(info["maneuver_steps_left"])
        in_progress = []
        if steps_left:
            target = int(info["target_lane"])
            sign = 1 if target > float(info["lateral"]) else -1
            done = n_change - steps_left
            for k in range(done, n_change - 1):
                in_progress.append(len(ys))
                ys.append(target - sign + sign * float(offsets[k]))
            in_progress.append(target)
        y = np.asarray(ys)
        overlap = lateral_overlap(y[:, None], lanes[None, :]).astype(float)  # (m, n)
        lane_of = np.floor(y + 0.5).astype(int)
        step_cost = (
            CONTACT_COST * (touching @ overlap.T > 0)
            + NEAR_COST * (near @ overlap.T > 0)
            + HEADWAY_COST * (close @ overlap.T > 0)
            + np.asarray(LANE_COST)[lane_of][None, :]
        )  # (H, m): cost of being at lateral y at the end of step t+1

        def segment(t0: int, idx: list[int]) -> tuple[float, int]:
            """Cost of visiting idx[0], idx[1], ... at steps t0+1, t0+2, ... (cut at the horizon)."""
            stop = min(len(idx), H - t0)
            return float(sum(step_cost[t0 + k, idx[k]] for k in range(stop))), t0 + len(idx)

        value = np.zeros((H + 1, N_LANES))
        for t in range(H - 1, -1, -1):
            for lane in range(N_LANES):
                best = step_cost[t, lane] + value[t + 1, lane]
                for sign in (-1, 1):
                    if (lane, sign) in change_y:
                        c, end = segment(t, change_y[lane, sign])
                        c += CHANGE_COST + (value[end, lane + sign] if end <= H else 0.0)
                        best = min(best, c)
                value[t, lane] = best

        if in_progress:
            c, end = segment(0, in_progress)
            total = c + (value[end, int(info["target_lane"])] if end <= H else 0.0)
            return np.full(3, total)
        lane = int(round(float(info["lateral"])))
        costs = np.empty(3)
        costs[FORWARD] = step_cost[0, lane] + value[1, lane]
        for action, sign in ((LEFT, -1), (RIGHT, 1)):
            if (lane, sign) in change_y:
                c, end = segment(0, change_y[lane, sign])
                costs[action] = c + CHANGE_COST + (value[end, lane + sign] if end <= H else 0.0)
            else:  # beyond a shoulder: the env drives forward, but it is a pointless key to press
                costs[action] = costs[FORWARD] + BLOCKED_COST
        return costs


FEATURE_LANE_RANK: tuple[int, ...] = (2, 1, 0, 4, 3)
"""`FeatureDriver`'s preference rank of lanes 0..4 (0 best): centre, left lane, left shoulder,
right shoulder, right lane (the paper's teacher, as in `LANE_COST`)."""

#: The largest closing speed [m/s] of the default road (60 mph against a 20 mph car).
MAX_CLOSING_MPS = (60.0 - 20.0) * 0.44704


def lane_change_exposure(lane_change_steps: int) -> int:
    """How many steps of a lane change pass before the agent no longer overlaps its old lane.

    Example:
        >>> [lane_change_exposure(n) for n in (1, 2, 3, 5)]
        [1, 2, 2, 3]
    """
    offsets = lane_change_offsets(lane_change_steps)
    return 1 + int(np.argmax(~lateral_overlap(offsets, 0.0)))


class FeatureDriver:
    """A teacher whose action is a function of the noise-free state ``info["true_features"]`` only,
    with room derived from the road's physics rather than tuned.

    The state is (lane, d_l, d_c, d_r): the agent's lane 0..4 and the signed distance [units of
    2.5 m, clipped to +-25] to the nearest car *by absolute distance* in each traffic lane 1..3
    (ahead > 0). What the rule knows of a lane is its **free distance** ``F``: how far ahead the
    lane is certainly free. A car ahead at ``d`` gives ``F = d``; a car behind at ``d <= -2`` gives
    ``F = |d|`` (a car ahead, hidden by it, can be no nearer than it); a car alongside
    (``-2 < d < 0``) makes the lane blocked; the shoulders are always free. Every other car is slower
    than the agent, so a car behind never catches up, and one ahead closes at most ``c`` units per
    step (``max_closing_mps``, 40 mph on the default road). With ``n`` steps per lane change, of
    which the first ``k`` still overlap the old lane (`lane_change_exposure`), and ``slack`` units
    of room a person keeps on top:

    - ``room = 2 + k c + slack``: the agent can stay one more step and still get out of the lane;
    - ``safe = room + n c``: a lane the agent can move into without having to leave it at once;
    - ``clear = safe + n c`` and ``centre_clear = clear + n c`` for the centre lane, which has no
      always-free neighbour: the rule leaves the centre at ``clear`` (so that it can wait for a
      side lane to open) and moves into it only at ``centre_clear``.

    The rules: when the own lane's free distance is below ``room`` (the left and right lanes,
    which always have a shoulder to escape to) or ``clear`` (the centre), move to the better
    adjacent lane (by `FEATURE_LANE_RANK`) that has room to be entered (``safe``; the centre:
    ``centre_clear``), else to one that is ``safe``, else keep the lane while it has ``room``, else
    take the freest neighbour. Otherwise move back towards the centre: from a shoulder into a
    ``safe`` lane (from the right shoulder only when the centre is safe too), from the left or
    right lane into a centre with ``centre_clear``.

    What it cannot see: the second car of a lane, and closing speeds. So it waits on a shoulder
    until a lane is certainly free, which is often on the paper's dense road (``docs/highway.md``
    has its lane preference and collisions over the evaluation segments). With the env's
    ``features="ahead"`` no car wholly behind is reported, so nothing hides the car ahead and the
    same rules enter the traffic lanes far more often (``docs/highway.md``).

    Its safety judgement (`would_collide`) looks at the whole road: it is a `ScriptedDriver`'s
    prediction with perfect perception. `acceptable_actions` are the actions the rule takes
    anywhere within ``tolerance`` units of the true distances (a person cannot tell distances that
    close apart, and the agent sees them through noise), or, when those are on a collision
    course, every action that is not.

    Args:
        seed: seed of the generator behind ``inconsistency``.
        inconsistency: probability (0..1) of a uniform pick among the acceptable actions.
        slack: room [units] kept on top of the physical minimum (>= 0).
        tolerance: half-width [units] of the band of distances judged alike (>= 0).
        max_closing_mps: the largest closing speed of a car ahead [m/s] (> 0).

    Example:
        >>> d = FeatureDriver()
        >>> info = {"true_features": [2.0, 25.0, 6.0, 3.0]}    # centre, a car 15 m ahead
        >>> d(None, info)                                       # the left lane is free: go left
        1
        >>> info["true_features"] = [2.0, 5.0, 6.0, 25.0]       # the left lane is not
        >>> d(None, info)
        2
        >>> d(None, {"true_features": [0.0, 25.0, 25.0, 25.0]})  # back from the left shoulder
        2
        >>> d(None, {"true_features": [0.0, -8.0, 25.0, 25.0]})  # a car ahead may hide behind it
        0
    """

    def __init__(self, seed: int = 0, *, inconsistency: float = 0.0, slack: float = 0.5, tolerance: float = 1.0,
                 max_closing_mps: float = MAX_CLOSING_MPS) -> None:
        if not 0.0 <= inconsistency <= 1.0:
            raise ValueError(f"FeatureDriver: inconsistency must be in [0, 1], got {inconsistency!r}")
        for name, value, low in (("slack", slack, 0.0), ("tolerance", tolerance, 0.0)):
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= low):
                raise ValueError(f"FeatureDriver: {name} must be a finite number >= {low:g}, got {value!r}")
        if not (isinstance(max_closing_mps, (int, float)) and np.isfinite(max_closing_mps) and max_closing_mps > 0):
            raise ValueError(f"FeatureDriver: max_closing_mps must be a finite number > 0, got {max_closing_mps!r}")
        self.seed = seed
        self.inconsistency = float(inconsistency)
        self.slack, self.tolerance = float(slack), float(tolerance)
        self.max_closing_mps = float(max_closing_mps)
        self.rng = np.random.default_rng(seed)
        self._planner = ScriptedDriver(seed)

    def thresholds(self, lane_change_steps: int = 3) -> dict[str, float]:
        """The rule's distances [units] for a lane change of ``lane_change_steps`` steps.

        Example:
            >>> {k: round(v, 2) for k, v in FeatureDriver().thresholds(3).items()}
            {'room': 5.36, 'safe': 9.65, 'clear': 13.94, 'centre_clear': 18.24}
        """
        n = int(lane_change_steps)
        c = self.max_closing_mps * DT / DISTANCE_UNIT_M
        k = lane_change_exposure(n)
        touch = CAR_LENGTH_M / DISTANCE_UNIT_M
        room = touch + k * c + self.slack
        return {"room": room, "safe": room + n * c, "clear": room + 2 * n * c, "centre_clear": room + 3 * n * c}

    # ------------------------------------------------------------------ policy
    def __call__(self, obs, info: dict) -> int:
        """The rule's action for ``info["true_features"]`` (``obs`` is ignored)."""
        if self.inconsistency > 0 and self.rng.random() < self.inconsistency:
            choices = self.acceptable_actions(info)
            return int(choices[self.rng.integers(len(choices))])
        return self.rule_action(info["true_features"], info.get("lane_change_steps", 3))

    def rule_action(self, features, lane_change_steps: int = 3) -> int:
        """The action of the rules for the noise-free state ``(lane, d_l, d_c, d_r)``.

        Example:
            >>> FeatureDriver().rule_action([3.0, 25.0, 25.0, 25.0])   # right lane, centre clear
            1
        """
        f = np.asarray(features, dtype=float).reshape(-1)
        if f.shape != (4,):
            raise ValueError(f"FeatureDriver: features must be (lane, d_l, d_c, d_r), got shape {f.shape}")
        lane = int(round(f[0]))
        if not 0 <= lane < N_LANES:
            raise ValueError(f"FeatureDriver: lane must be 0..{N_LANES - 1}, got {f[0]!r}")
        t = self.thresholds(lane_change_steps)
        touch = CAR_LENGTH_M / DISTANCE_UNIT_M
        dist = {l: float(f[1 + i]) for i, l in enumerate(TRAFFIC_LANES)}

        def free(l: int) -> float:
            if l not in dist:
                return np.inf
            d = dist[l]
            return d if d >= 0 else (-d if d <= -touch else -np.inf)

        def clear(l: int) -> float:
            return t["centre_clear"] if l == 2 else t["safe"]

        own = free(lane)
        if own < (t["clear"] if lane == 2 else t["room"]):
            moves = sorted((FEATURE_LANE_RANK[lane + s], a, lane + s)
                           for a, s in ((LEFT, -1), (RIGHT, 1)) if 0 <= lane + s < N_LANES)
            for _, action, target in moves:
                if free(target) >= clear(target):
                    return action
            for _, action, target in moves:
                if free(target) >= t["safe"]:
                    return action
            if own > t["room"]:
                return FORWARD
            return max(moves, key=lambda m: free(m[2]))[1]
        if lane == 0 and free(1) >= t["safe"]:
            return RIGHT
        if lane in (1, 3) and free(2) >= t["centre_clear"]:
            return RIGHT if lane == 1 else LEFT
        if lane == 4 and free(3) >= t["safe"] and free(2) >= t["safe"]:
            return LEFT
        return FORWARD

    def posterior(self, observation, noise_std: float, samples: int, rng: np.random.Generator,
                  lane_change_steps: int = 3) -> np.ndarray:
        """How likely each action is to be the rule's, given an ``observation`` whose distances carry
        the env's noise: the share of ``samples`` redraws of that noise around it (flat prior,
        clipped to the feature range as the env clips) on which `rule_action` takes each action.

        This is what an agent that sees only the observation can know of the teacher's choice; its
        most likely action is the best single-frame imitation of the rule (``bench/tasks.py
        --reference``, ``bench/calibration.py``).

        Example:
            >>> d, rng = FeatureDriver(), np.random.default_rng(0)
            >>> d.posterior([2.0, 25.0, 25.0, 25.0], 0.5, 100, rng).tolist()     # nothing near a boundary
            [1.0, 0.0, 0.0]
            >>> p = d.posterior([2.0, 25.0, 13.94, 25.0], 0.5, 400, rng)       # the centre's "clear"
            >>> bool(0.3 < p[1] < 0.7), round(float(p.sum()), 6)
            (True, 1.0)
        """
        if not (isinstance(noise_std, (int, float)) and not isinstance(noise_std, bool) and np.isfinite(noise_std)
                and noise_std >= 0):
            raise ValueError(f"FeatureDriver.posterior: noise_std must be a finite number >= 0, got {noise_std!r}")
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
            raise ValueError(f"FeatureDriver.posterior: samples must be an integer >= 1, got {samples!r}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"FeatureDriver.posterior: rng must be a numpy.random.Generator, got {type(rng).__name__}")
        f = np.asarray(observation, dtype=float).reshape(-1)
        if f.shape != (4,):
            raise ValueError(f"FeatureDriver: features must be (lane, d_l, d_c, d_r), got shape {f.shape}")
        draws = np.repeat(f[None, :], int(samples), axis=0)
        draws[:, 1:] = np.clip(draws[:, 1:] + rng.normal(0.0, float(noise_std), (int(samples), 3)),
                               -FEATURE_RANGE, FEATURE_RANGE)
        actions = [self.rule_action(d, lane_change_steps) for d in draws]
        return np.bincount(actions, minlength=3) / float(samples)

    # ------------------------------------------------------------------ judgement
    def preferred_action(self, info: dict) -> int:
        """The rule's action, without inconsistency."""
        return self.rule_action(info["true_features"], info.get("lane_change_steps", 3))

    def rule_actions(self, info: dict) -> tuple[int, ...]:
        """Every action the rule takes for distances within ``tolerance`` of the true ones (the
        corners of that box and its centre), in increasing order.

        Example:
            >>> d = FeatureDriver()
            >>> d.rule_actions({"true_features": [2.0, 25.0, 25.0, 25.0]})
            (0,)
            >>> d.rule_actions({"true_features": [2.0, 25.0, 13.5, 25.0]})   # at the rule's edge
            (0, 1)
        """
        f = np.asarray(info["true_features"], dtype=float).reshape(-1)
        n = info.get("lane_change_steps", 3)
        found = {self.rule_action(f, n)}
        if self.tolerance > 0:
            for signs in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
                g = f.copy()
                g[1:] = np.clip(f[1:] + signs * self.tolerance, -25.0, 25.0)
                found.add(self.rule_action(g, n))
        return tuple(sorted(found))

    def would_collide(self, info: dict, action: int) -> bool:
        """True if, after ``action``, no way of driving avoids touching a car (`ScriptedDriver.would_collide`)."""
        return self._planner.would_collide(info, action)

    def acceptable_actions(self, info: dict) -> tuple[int, ...]:
        """`rule_actions` that are not on a collision course; if all are, the actions that are not
        (if any); failing that the rule's own action."""
        rule = self.rule_actions(info)
        safe = tuple(a for a in rule if not self.would_collide(info, a))
        if safe:
            return safe
        others = tuple(a for a in range(3) if a not in rule and not self.would_collide(info, a))
        return others or (self.preferred_action(info),)


def _check_action(action) -> int:
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)) or not 0 <= action <= 2:
        raise ValueError(f"ScriptedDriver: action must be an integer 0..2, got {action!r}")
    return int(action)
