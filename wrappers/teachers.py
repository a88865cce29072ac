"""Teachers for `ConfidenceBasedAutonomy`: scripted experts, and a teacher that answers from a recording.

A teacher is any callable ``teacher(obs, info) -> action | None`` (None: no answer yet). It may
also offer ``correct(obs, action_taken, next_obs, info) -> action | None``, which the wrapper calls
after each autonomous step: a non-None answer is a corrective demonstration (Algorithm 2, lines
22-26). `Teacher` spells the protocol out.

Every scripted teacher in the project (`ScriptedTeacher`, the highway's `ScriptedDriver` and
`FeatureDriver`, the experiment's simulated teachers and `Judge`, the toy road's driver, the
app's `cbatui.scripted.ScriptedKeys`) stands on one `Driver` protocol (its action for a state,
the actions it accepts, whether an action would collide) and one judgement, `is_mistake`.

Inside:

- `ScriptedTeacher`: turns an expert ``policy(obs) -> action`` into a teacher that answers
  requests and corrects the agent's autonomous actions where they differ from its own;
- the experts `cartpole_expert`, `mountaincar_expert`, `acrobot_expert`, `FrozenLakeExpert`
  (``is_slippery=False``), `TaxiExpert` and `HighwayLaneExpert` (lateral actions of highway-env's
  ``highway-v0``/``highway-fast-v0`` with the Kinematics observation); each Gymnasium expert's
  docstring gives its mean return over the 20 seeded episodes ``bench/tasks.py`` judges with
  (seeds 10000-10019);
- `ReplayTeacher`: the keys of a recording (`wrappers.recording`), in order.

Example:
    >>> teacher = ScriptedTeacher(cartpole_expert)
    >>> teacher([0.0, 0.0, 0.05, 0.0], {})          # the pole leans right: push right
    1
    >>> teacher.correct([0.0, 0.0, 0.05, 0.0], 0, None, {})   # the agent pushed left: correct it
    1
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from wrappers.recording import read_recording

__all__ = ["Teacher", "Driver", "is_mistake", "as_driver", "PolicyDriver", "ScriptedTeacher", "ReplayTeacher",
           "cartpole_expert", "mountaincar_expert", "acrobot_expert", "FrozenLakeExpert", "TaxiExpert",
           "HighwayLaneExpert"]


@runtime_checkable
class Teacher(Protocol):
    """What `ConfidenceBasedAutonomy` calls: ``teacher(obs, info) -> action | None``.

    ``correct(obs, action_taken, next_obs, info) -> action | None`` is optional (the wrapper looks
    it up with ``getattr``); it is not part of this protocol's runtime check.
    """

    def __call__(self, obs, info): ...


@runtime_checkable
class Driver(Protocol):
    """A scripted driver: what a simulated person knows of the task.

    - ``driver(obs, info) -> action``: its action for the state (called once per decision point);
    - ``acceptable_actions(info) -> tuple``: other actions it accepts here (as good, and safe);
    - ``would_collide(info, action) -> bool``: whether an action puts the agent on a collision
      course (False when it cannot tell).

    Example:
        >>> isinstance(PolicyDriver(cartpole_expert), Driver)
        True
    """

    def __call__(self, obs, info): ...

    def acceptable_actions(self, info): ...

    def would_collide(self, info, action): ...


def is_mistake(driver: Driver, info, action, teacher_action) -> bool:
    """The one judgement of a scripted teacher: ``action`` is a mistake when it is neither the
    driver's own action for this state (``teacher_action``) nor one it accepts here.

    Example:
        >>> d = PolicyDriver(cartpole_expert)
        >>> is_mistake(d, {}, 0, teacher_action=1), is_mistake(d, {}, 1, teacher_action=1)
        (True, False)
    """
    a = int(action)
    return a != int(teacher_action) and a not in tuple(int(x) for x in driver.acceptable_actions(info))


class PolicyDriver:
    """An expert ``policy(obs) -> action`` as a `Driver`: it accepts only its own action and cannot
    tell collisions.

    Example:
        >>> PolicyDriver(mountaincar_expert)([-0.5, 0.01], {})
        2
    """

    def __init__(self, policy):
        if not callable(policy):
            raise TypeError(f"PolicyDriver needs a callable policy(obs) -> action, got {type(policy).__name__}")
        self.policy = policy

    def __call__(self, obs, info):
        return int(self.policy(obs))

    def acceptable_actions(self, info):
        return ()

    def would_collide(self, info, action):
        return False


def as_driver(driver) -> Driver:
    """``driver`` itself when it is a `Driver`, else a callable ``driver(obs, info) -> action`` as a
    `Driver` that accepts only its own action and cannot tell collisions.

    Example:
        >>> d = as_driver(lambda obs, info: 2)
        >>> d(None, {}), d.acceptable_actions({}), isinstance(d, Driver)
        (2, (), True)
    """
    if isinstance(driver, Driver):
        return driver
    if not callable(driver):
        raise TypeError(f"a driver must be callable as driver(obs, info) -> action, got {type(driver).__name__}")
    return _CallableDriver(driver)


class _CallableDriver:
    def __init__(self, f):
        self.f = f

    def __call__(self, obs, info):
        return int(self.f(obs, info))

    def acceptable_actions(self, info):
        return ()

    def would_collide(self, info, action):
        return False


class ScriptedTeacher:
    """An expert ``policy(obs) -> action`` as a teacher that also corrects the agent.

    It answers every request with ``policy(obs)``. After an autonomous step, `correct` returns
    ``policy(obs)`` when the action the agent took is a mistake (`is_mistake`: for a plain policy,
    any other action; for a `Driver`, one it does not accept), a corrective demonstration for the
    state of that decision, else None. Counts of both are kept.

    Args:
        policy: the expert, ``policy(obs) -> int``, or a `Driver` (called as ``driver(obs, info)``).
        corrects: whether `correct` corrects (False: it always returns None, Confident Execution
            only).

    Example:
        >>> t = ScriptedTeacher(mountaincar_expert, corrects=False)
        >>> t([-0.5, 0.01], {}), t.correct([-0.5, 0.01], 0, None, {}), t.answers
        (2, None, 1)
    """

    def __init__(self, policy, *, corrects=True):
        if not callable(policy):
            raise TypeError(f"ScriptedTeacher needs a callable policy(obs) -> action, got {type(policy).__name__}")
        self.policy = policy
        self.driver = policy if isinstance(policy, Driver) else PolicyDriver(policy)
        """The `Driver` it judges with."""
        self.corrects = bool(corrects)
        self.answers = 0
        """How many requests it answered."""
        self.corrections = 0
        """How many autonomous actions it corrected."""

    def __call__(self, obs, info):
        self.answers += 1
        return int(self.driver(obs, info))

    def correct(self, obs, action_taken, next_obs, info):
        if not self.corrects:
            return None
        a = int(self.driver(obs, info))
        if not is_mistake(self.driver, info, action_taken, a):
            return None
        self.corrections += 1
        return a

    def __repr__(self):
        name = getattr(self.policy, "__name__", type(self.policy).__name__)
        return f"ScriptedTeacher({name}, corrects={self.corrects})"


def cartpole_expert(obs) -> int:
    """CartPole-v1: push toward the side the pole leans, damped by its angular velocity.

    ``1`` (push right) when ``theta + 0.5 * theta_dot > 0``, else ``0``. Keeps the pole up for the
    full 500 steps from every start we tried: return 500 on each of the 20 seeded episodes (seeds
    10000-10019), and on seeds 0-99.

    Example:
        >>> cartpole_expert([0.0, 0.0, -0.02, 0.1]), cartpole_expert([0.0, 0.0, -0.02, -0.1])
        (1, 0)
    """
    return int(obs[2] + 0.5 * obs[3] > 0.0)


def mountaincar_expert(obs) -> int:
    """MountainCar-v0: push in the direction of motion (``2`` right when the velocity is > 0, else ``0`` left).

    It swings the car up to the flag from every start: mean return -135.2 over the 20 seeded episodes
    (seeds 10000-10019; returns -89 to -171), -125.9 over seeds 0-99.

    Example:
        >>> mountaincar_expert([-0.5, 0.0]), mountaincar_expert([-0.5, 0.002])
        (0, 2)
    """
    return 2 if obs[1] > 0.0 else 0


def acrobot_expert(obs) -> int:
    """Acrobot-v1: torque in the direction the second link swings (``2``, torque +1, when its angular
    velocity ``obs[5]`` is > 0, else ``0``, torque -1), which pumps energy into the swing.

    Mean return -75.8 over the 20 seeded episodes (seeds 10000-10019; returns -64 to -127, the tip
    is swung above the line in every one), -84.35 over seeds 0-99 (at worst -210; the limit is 500 steps).

    Example:
        >>> acrobot_expert([1.0, 0.0, 1.0, 0.0, 0.0, 0.3]), acrobot_expert([1.0, 0.0, 1.0, 0.0, 0.0, -0.3])
        (2, 0)
    """
    return 2 if obs[5] > 0.0 else 0


class FrozenLakeExpert:
    """FrozenLake-v1 with ``is_slippery=False``: a shortest path to the goal that avoids the holes.

    Breadth-first search from the goal over the map's tiles (holes excluded) gives each tile its
    distance; the action is the first of LEFT (0), DOWN (1), RIGHT (2), UP (3) that moves to a tile
    nearer the goal (0 on a hole, on the goal, or where the goal cannot be reached). On the slippery
    lake the action still aims the same way, but the ice moves the agent elsewhere two times in three.

    On the default 4x4 map every episode is the same six steps (down, down, right, down, right,
    right): return 1.0 on each of the 20 seeded episodes (seeds 10000-10019).

    Args:
        desc: the map as rows of ``S``, ``F``, ``H``, ``G`` (strings, or ``env.unwrapped.desc``);
            default: Gymnasium's ``"4x4"`` map.

    Example:
        >>> expert = FrozenLakeExpert()
        >>> [expert(s) for s in (0, 4, 8, 9, 13, 14)]
        [1, 1, 2, 1, 2, 2]
    """

    MOVES = ((0, -1), (1, 0), (0, 1), (-1, 0))
    """(row, column) step of each action: LEFT, DOWN, RIGHT, UP."""

    def __init__(self, desc=None):
        if desc is None:
            from gymnasium.envs.toy_text.frozen_lake import MAPS

            desc = MAPS["4x4"]
        try:
            rows = ["".join(c.decode() if isinstance(c, bytes) else str(c) for c in row) for row in desc]
        except (TypeError, UnicodeDecodeError):
            raise ValueError(f"FrozenLakeExpert: desc must be rows of 'S', 'F', 'H', 'G', got {desc!r}") from None
        if not rows or len({len(r) for r in rows}) != 1 or not rows[0] or set("".join(rows)) - set("SFHG") \
                or "G" not in "".join(rows):
            hint = (f" (a map's name: use gymnasium's MAPS[{desc!r}])" if isinstance(desc, str) else "")
            raise ValueError(f"FrozenLakeExpert: desc must be equal-length rows of 'S', 'F', 'H', 'G' with a goal, "
                             f"got {rows!r}{hint}")
        self.desc = tuple(rows)
        nrow, ncol = len(rows), len(rows[0])
        dist = np.full((nrow, ncol), np.inf)
        frontier = [(r, c) for r in range(nrow) for c in range(ncol) if rows[r][c] == "G"]
        for r, c in frontier:
            dist[r, c] = 0
        while frontier:  # breadth-first from the goal(s)
            nxt = []
            for r, c in frontier:
                for dr, dc in self.MOVES:
                    rr, cc = r - dr, c - dc  # a tile from which this move reaches (r, c)
                    if 0 <= rr < nrow and 0 <= cc < ncol and rows[rr][cc] != "H" and dist[rr, cc] == np.inf:
                        dist[rr, cc] = dist[r, c] + 1
                        nxt.append((rr, cc))
            frontier = nxt
        policy = []
        for r in range(nrow):
            for c in range(ncol):
                best = 0
                for a, (dr, dc) in enumerate(self.MOVES):
                    rr, cc = min(max(r + dr, 0), nrow - 1), min(max(c + dc, 0), ncol - 1)
                    if rows[r][c] not in "HG" and dist[rr, cc] < dist[r, c]:
                        best = a
                        break
                policy.append(best)
        self.policy = tuple(policy)
        """The action of each state (row-major tile index, the env's observation)."""

    def __call__(self, obs, info=None) -> int:
        try:
            s = int(obs)
        except (TypeError, ValueError, OverflowError):
            s = -1
        if isinstance(obs, (bool, np.bool_)) or s != obs or not 0 <= s < len(self.policy):  # 3.5 is no tile
            raise ValueError(f"FrozenLakeExpert: state {obs!r} is not a tile of the {len(self.desc)}x"
                             f"{len(self.desc[0])} map")
        return self.policy[s]


class TaxiExpert:
    """Taxi-v4 (Gymnasium's Taxi, deterministic by default): a shortest way to pick the passenger up
    and drop them at the destination.

    Each state's number of steps to the successful drop-off is computed from the env's transition
    table (``env.unwrapped.P``; Bellman-Ford over its 500 states); the action is the first of SOUTH
    (0), NORTH (1), EAST (2), WEST (3), PICKUP (4), DROPOFF (5) that moves one step nearer (0 where
    no step does: a terminal state). Mean return over the 20 seeded episodes (seeds 10000-10019):
    8.5 (between 4 and 15 each: +20 for the drop-off, -1 per step).

    Args:
        P: the transition table ``{state: {action: [(p, next, reward, terminated)]}}`` of a
            deterministic Taxi (one outcome per action); default: that of ``Taxi-v4``.

    Example:
        >>> expert = TaxiExpert()
        >>> expert(328)     # taxi at (3, 1), passenger at Y (4, 0): walls on the way, so go north
        1
    """

    ACTIONS = ("south", "north", "east", "west", "pickup", "dropoff")

    def __init__(self, P=None):
        if P is None:
            import gymnasium as gym

            env = gym.make("Taxi-v4")
            P = env.unwrapped.P
            env.close()
        try:
            n = len(P)
            moves = [[P[s][a] for a in range(len(self.ACTIONS))] for s in range(n)]
            if not all(len(outcomes) == 1 for row in moves for outcomes in row):
                raise ValueError("TaxiExpert: P must be deterministic (one outcome per state and action)")
            nxt = np.array([[int(o[0][1]) for o in row] for row in moves])
            done = np.array([[bool(o[0][3]) for o in row] for row in moves])
        except (TypeError, KeyError, IndexError) as e:
            raise ValueError(f"TaxiExpert: P must be Taxi's transition table {{state: {{action: [(p, next, "
                             f"reward, terminated)]}}}} with actions 0-5, got {type(P).__name__} ({e})") from None
        dist = np.full(n, np.inf)
        for _ in range(n):  # Bellman-Ford: each pass settles one more step
            cost = np.where(done, 1.0, 1.0 + dist[nxt])
            new = np.minimum(dist, cost.min(axis=1))
            if np.array_equal(new, dist):
                break
            dist = new
        cost = np.where(done, 1.0, 1.0 + dist[nxt])
        self.policy = tuple(int(np.argmax(c == c.min())) if np.isfinite(c.min()) else 0 for c in cost)
        """The action of each state (Taxi's encoded state, the env's observation)."""
        self.steps = tuple(float(d) for d in dist)
        """Steps to the drop-off from each state (inf where there is none)."""

    def __call__(self, obs, info=None) -> int:
        try:
            s = int(obs)
        except (TypeError, ValueError):
            s = -1
        if not 0 <= s < len(self.policy) or s != obs:
            raise ValueError(f"TaxiExpert: {obs!r} is not one of Taxi's {len(self.policy)} states")
        return self.policy[s]


class HighwayLaneExpert:
    """highway-env lateral-only driving: stay in lane while it is free, else move to the freer lane.

    For ``highway-v0``/``highway-fast-v0`` with ``{"action": {"type": "DiscreteMetaAction",
    "longitudinal": False, "lateral": True}}`` (actions 0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT) and the
    default Kinematics observation (rows: ego then the nearest vehicles; columns presence, x, y,
    vx, vy; normalised, others relative to the ego vehicle: x by 200 m, y by ``lanes`` x 4 m).

    The rule: the gap ahead in a lane is the distance to the nearest observed vehicle ahead in it.
    If the own lane's gap is at least ``safe_gap`` metres, keep the lane (1). Otherwise move to
    the neighbouring lane with the largest gap, if it is larger than the own one and no vehicle
    is alongside there (from ``rear_gap`` metres behind to ``side_gap`` metres ahead); else keep
    the lane. A tie goes to the right (highway-env rewards the right lanes). On highway-fast-v0
    (lateral actions only, seeds 0-11) it crashed in 2 of 12 episodes; always keeping the lane
    crashed in all 12.

    Args:
        lanes: the env's ``lanes_count`` (highway-fast-v0: 3, highway-v0: 4).
        safe_gap: metres ahead that count as a free lane.
        side_gap: metres ahead in the target lane that must be empty to change.
        rear_gap: metres behind in the target lane that must be empty to change.

    Example:
        >>> expert = HighwayLaneExpert(lanes=3)
        >>> obs = np.array([[1, 0.5, 1/3, 0.3, 0], [1, 0.1, 0.0, -0.05, 0], [0, 0, 0, 0, 0],
        ...                 [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]])
        >>> expert(obs)          # a car 20 m ahead in the own (middle) lane, both sides free: right
        2
    """

    def __init__(self, lanes=3, *, safe_gap=50.0, side_gap=8.0, rear_gap=5.0):
        if int(lanes) < 1:
            raise ValueError(f"lanes must be >= 1, got {lanes!r}")
        self.lanes = int(lanes)
        self.safe_gap = float(safe_gap)
        self.side_gap = float(side_gap)
        self.rear_gap = float(rear_gap)

    def gaps(self, obs):
        """Metres ahead to the nearest vehicle in lanes -1, 0, +1 (relative), inf when free; and
        whether each has a vehicle alongside."""
        o = np.asarray(obs, dtype=float).reshape(-1, 5)
        ego_lane = int(round(o[0, 2] * self.lanes))
        ahead = {-1: np.inf, 0: np.inf, 1: np.inf}
        beside = {-1: False, 0: False, 1: False}
        for row in o[1:]:
            if row[0] < 0.5:
                continue
            dx, off = row[1] * 200.0, row[2] * self.lanes
            lane = int(round(off))
            if lane not in ahead or abs(off - lane) > 0.35:
                continue
            if dx > 0:
                ahead[lane] = min(ahead[lane], dx)
            if -self.rear_gap < dx < self.side_gap:
                beside[lane] = True
        for off in (-1, 1):
            if not 0 <= ego_lane + off < self.lanes:
                ahead[off], beside[off] = -np.inf, True
        return ahead, beside

    def __call__(self, obs, info=None) -> int:
        ahead, beside = self.gaps(obs)
        if ahead[0] >= self.safe_gap:
            return 1
        options = [(ahead[off], -abs(off), off) for off in (-1, 1) if not beside[off] and ahead[off] > ahead[0]]
        if not options:
            return 1
        return 0 if max(options)[2] == -1 else 2


class ReplayTeacher:
    """A teacher that answers from a recording's keys, in order.

    Every frame of the recording that posed a question to the teacher becomes one answer: a
    request of the agent or a step of the initial phase (answered by ``__call__``, None where the
    teacher did not answer: the agent then waits) and an autonomous step (answered by `correct`:
    the correction given then, or None). Taught by this teacher, a wrapper with the recording's
    learner configuration on the same env and seeds makes the same decisions and gets the same
    demonstrations as the recorded session when the recorded inputs were the teacher object's
    answers (or keys given to ``step`` while the agent asked). Keys given to ``step`` while the
    agent acted on its own are replayed as the nearest answer a teacher object can give (a key
    right after an autonomous step becomes that step's ``correct`` answer), which is not always
    the same input: two inputs for one step (a ``correct`` answer, then a key correcting the same
    decision) cannot be one answer, and under the teacher-guided method `correct` can only label,
    not execute. For an exact frame-by-frame replay with checks use `wrappers.replay.Replay`.

    A request always takes the next request's answer: pending corrections before it are dropped,
    and `correct` answers None while the next answer belongs to a request, so a learner that asks
    at other moments still gets the recorded demonstrations in order.

    Args:
        path: a recording (`wrappers.recording`; a cut-off last line is dropped).

    Example:
        >>> import tempfile, os
        >>> from wrappers.recording import RecordingWriter
        >>> p = os.path.join(tempfile.mkdtemp(), "r.jsonl")
        >>> with RecordingWriter(p, {"mode": "cba"}) as w:
        ...     w.write({"type": "frame", "frame": 0, "state": [0.0], "decision": None, "key": 1,
        ...              "counted_as": "initial", "action": 1})
        >>> t = ReplayTeacher(p)
        >>> t([0.0], {}), t.exhausted
        (1, True)
    """

    def __init__(self, path):
        self.recording = read_recording(path)
        self._events = _events(self.recording.frames)
        self._next = 0

    @property
    def remaining(self) -> int:
        """How many recorded answers (requests and corrections) are left."""
        return len(self._events) - self._next

    @property
    def exhausted(self) -> bool:
        """True when every recorded answer has been given; requests are then answered None."""
        return self._next >= len(self._events)

    def __call__(self, obs, info):
        while self._next < len(self._events) and self._events[self._next][0] != "ask":
            self._next += 1
        if self._next >= len(self._events):
            return None
        key = self._events[self._next][1]
        self._next += 1
        return key

    def correct(self, obs, action_taken, next_obs, info):
        if self._next < len(self._events) and self._events[self._next][0] == "correct":
            key = self._events[self._next][1]
            self._next += 1
            return key
        return None


def _events(frames) -> list:
    """The teacher's answers of a recording in order. A key given to ``step`` right after an
    autonomous step corrects that step: it is the previous step's ``correct`` answer (which is
    when a teacher object gives it), and this frame's own question gets no answer from it."""
    events = []
    running_autonomous = False
    for f in frames:
        e = _event(f)
        if e is not None and f.get("key_from") == "step" and f.get("counted_as") == "corrective" \
                and f.get("decision") is not None and running_autonomous and events \
                and events[-1] == ("correct", None):
            events[-1] = ("correct", f.get("key"))
            e = (e[0], None)
        if e is not None:
            events.append(e)
        d = f.get("decision")
        if f.get("action") is None:
            running_autonomous = False
        elif d is not None:
            running_autonomous = isinstance(d, dict) and d.get("autonomous") is True \
                and f.get("source") in ("agent", "correction")
    return events


def _event(frame):
    """``("ask" | "correct", key)`` for a frame that posed a teacher question, else None."""
    call = frame.get("teacher_call", _MISSING)
    if call is _MISSING:  # a recording without the wrapper's extra keys: infer from counted_as
        counted, decision = frame.get("counted_as"), frame.get("decision")
        if counted in ("initial", "requested", "waiting"):
            call = "ask"
        elif counted in ("corrective", "teacher", "ignored") or (decision or {}).get("autonomous"):
            call = "correct"
        else:
            call = None
    if call not in ("ask", "correct"):
        return None
    return call, frame.get("key")


_MISSING = object()
