"""Teachers: the scripted experts do their job, ScriptedTeacher corrects, ReplayTeacher answers from a recording."""

from __future__ import annotations


import gymnasium as gym
import numpy as np
import pytest

import wrappers.teachers
from wrappers.recording import RecordingWriter
from wrappers import (ConfidenceBasedAutonomy, HighwayLaneExpert, ReplayTeacher, ScriptedTeacher, Teacher,
                      cartpole_expert, mountaincar_expert)
from wrappers.teachers import FrozenLakeExpert, TaxiExpert, acrobot_expert


def run(env_id, policy, seed, **make):
    env = gym.make(env_id, **make)
    obs, _ = env.reset(seed=seed)
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        steps += 1
        if terminated or truncated:
            return steps, terminated


@pytest.mark.parametrize("seed", range(10))
def test_cartpole_expert_keeps_the_pole_up(seed):
    assert run("CartPole-v1", cartpole_expert, seed) == (500, False)


@pytest.mark.parametrize("seed", range(10))
def test_mountaincar_expert_reaches_the_flag(seed):
    steps, reached = run("MountainCar-v0", mountaincar_expert, seed)
    assert reached and steps < 200


@pytest.mark.parametrize("seed", range(10))
def test_acrobot_expert_swings_up(seed):
    steps, reached = run("Acrobot-v1", acrobot_expert, seed)
    assert reached and steps < 250


@pytest.mark.parametrize("map_name, steps", [("4x4", 6), ("8x8", 14)])
def test_frozenlake_expert_takes_a_shortest_path(map_name, steps):
    env = gym.make("FrozenLake-v1", is_slippery=False, map_name=map_name)
    expert = FrozenLakeExpert(env.unwrapped.desc)
    obs, _ = env.reset(seed=0)
    n, reward, terminated = 0, 0.0, False
    while not terminated:
        obs, reward, terminated, _, _ = env.step(expert(obs))
        n += 1
    assert (n, reward) == (steps, 1.0)


@pytest.mark.parametrize("desc", [["SFX"], ["SF", "F"], ["SFFH"], [], [""], 5])
def test_frozenlake_expert_rejects_bad_maps(desc):
    with pytest.raises(ValueError, match="FrozenLakeExpert: desc must be"):
        FrozenLakeExpert(desc)


def test_frozenlake_expert_rejects_a_state_off_the_map():
    with pytest.raises(ValueError, match="not a tile"):
        FrozenLakeExpert()(16)


def test_frozenlake_expert_avoids_holes_on_a_small_map():
    # S F        0 1
    # H G        2 3: from 0 the only way is right, then down
    expert = FrozenLakeExpert(["SF", "HG"])
    assert (expert(0), expert(1)) == (2, 1)


def test_taxi_expert_delivers_by_a_shortest_way():
    """On the 20 evaluation seeds: every episode ends with the drop-off, its return is 20 - steps + 1
    with steps the expert's own count from the start, and the mean is its docstring's 8.5."""
    env = gym.make("Taxi-v4")
    expert = TaxiExpert()
    returns = []
    for seed in range(10_000, 10_020):
        obs, _ = env.reset(seed=seed)
        steps, ret, done, terminated = expert.steps[obs], 0.0, False, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(expert(obs))
            ret, done = ret + r, terminated or truncated
        assert terminated and ret == 21 - steps
        returns.append(ret)
    assert np.mean(returns) == 8.5


def test_taxi_expert_rejects_what_is_not_a_taxi_state_or_table():
    expert = TaxiExpert()
    for bad in (500, -1, 1.5, "x", None):
        with pytest.raises(ValueError, match="not one of Taxi's 500 states"):
            expert(bad)
    with pytest.raises(ValueError, match="TaxiExpert: P must be"):
        TaxiExpert({0: {0: [(1.0, 0, -1, False)]}})
    with pytest.raises(ValueError, match="deterministic"):
        TaxiExpert(gym.make("Taxi-v4", is_rainy=True).unwrapped.P)


@pytest.mark.parametrize("obs,expected", [
    ([0.0, 0.0, 0.05, 0.0], 1),    # leans right: push right
    ([0.0, 0.0, -0.05, 0.0], 0),   # leans left: push left
    ([0.0, 0.0, 0.02, -0.1], 0),   # leans right but already falling back fast: damp, push left
    ([0.0, 0.0, -0.02, 0.1], 1),
    ([2.0, 1.0, -0.01, 0.0], 0),   # the cart's position and speed do not matter
])
def test_cartpole_expert_table(obs, expected):
    assert cartpole_expert(obs) == expected


def _obs(ego_lane, others, lanes=3):
    """A Kinematics observation: ego in ``ego_lane``; others as (metres ahead, lane offset)."""
    rows = [[1.0, 0.5, ego_lane / lanes, 0.3, 0.0]]
    for dx, off in others:
        rows.append([1.0, dx / 200.0, off / lanes, -0.05, 0.0])
    while len(rows) < 5:
        rows.append([0.0] * 5)
    return np.array(rows)


@pytest.mark.parametrize("ego_lane,others,expected", [
    (1, [], 1),                                # nothing ahead: keep the lane
    (1, [(80.0, 0)], 1),                       # far ahead: keep
    (1, [(20.0, 0)], 2),                       # close ahead, both sides free: right (ties go right)
    (1, [(20.0, 0), (30.0, 1)], 0),            # right lane has a car closer than the left: left
    (1, [(20.0, 0), (3.0, -1), (2.0, 1)], 1),  # cars alongside on both sides: keep
    (0, [(20.0, 0), (2.0, 1)], 1),             # leftmost lane, right blocked alongside: keep
    (0, [(20.0, 0)], 2),                       # leftmost lane, right free: right
    (2, [(20.0, 0)], 0),                       # rightmost lane: left
    (2, [(20.0, 0), (-4.0, -1)], 1),           # a car just behind in the left lane: keep
    (2, [(20.0, 0), (-10.0, -1)], 0),          # far enough behind: go
    (1, [(20.0, 0), (10.0, 1), (10.0, -1)], 1),  # neighbours' gaps no larger than our own: keep
])
def test_highway_lane_expert(ego_lane, others, expected):
    assert HighwayLaneExpert(lanes=3)(_obs(ego_lane, others)) == expected


def test_highway_lane_expert_ignores_vehicles_not_present():
    obs = _obs(1, [(20.0, 0)])
    obs[1, 0] = 0.0
    assert HighwayLaneExpert(lanes=3)(obs) == 1


def test_highway_lane_expert_rejects_bad_lanes():
    with pytest.raises(ValueError, match="lanes must be >= 1"):
        HighwayLaneExpert(lanes=0)


def test_scripted_teacher_answers_and_corrects():
    t = ScriptedTeacher(cartpole_expert)
    assert isinstance(t, Teacher)
    s = [0.0, 0.0, -0.1, 0.0]
    assert t(s, {}) == 0 and t.answers == 1
    assert t.correct(s, 0, None, {}) is None and t.correct(s, 1, None, {}) == 0 and t.corrections == 1
    assert ScriptedTeacher(cartpole_expert, corrects=False).correct(s, 1, None, {}) is None
    with pytest.raises(TypeError, match="callable policy"):
        ScriptedTeacher(3)


def _session(path, steps, teacher, **options):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), teacher, record=path, **options)
    env.reset(seed=7)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset(seed=8)
    env.close()
    return env


@pytest.mark.parametrize("method", ["cba", "ce_m", "cd"])
def test_replay_teacher_reproduces_a_session(tmp_path, method):
    first = _session(tmp_path / "a.jsonl", 150, ScriptedTeacher(cartpole_expert), method=method, initial_demos=5,
                     seed=1)
    teacher = ReplayTeacher(tmp_path / "a.jsonl")
    second = _session(tmp_path / "b.jsonl", 150, teacher, method=method, initial_demos=5, seed=1)
    assert second.learner.demonstrations == first.learner.demonstrations and len(first.learner.demonstrations) > 20
    assert teacher.exhausted and teacher.remaining == 0


def test_replay_teacher_reproduces_waiting(tmp_path):
    calls = []

    def hesitant(obs, info):
        calls.append(1)
        return cartpole_expert(obs) if len(calls) % 2 else None

    first = _session(tmp_path / "a.jsonl", 80, hesitant)
    second = _session(tmp_path / "b.jsonl", 80, ReplayTeacher(tmp_path / "a.jsonl"))
    assert second.learner.demonstrations == first.learner.demonstrations and second.learner.timestep == first.learner.timestep


def test_replay_teacher_for_a_different_learner_gives_the_answers_in_order(tmp_path):
    _session(tmp_path / "a.jsonl", 100, ScriptedTeacher(cartpole_expert), method="cba")
    teacher = ReplayTeacher(tmp_path / "a.jsonl")
    answers = [teacher([0.0] * 4, {}) for _ in range(5)]
    from wrappers.recording import read_recording

    asked = [f["key"] for f in read_recording(tmp_path / "a.jsonl").frames if f["teacher_call"] == "ask"][:5]
    assert answers == asked
    assert teacher.correct(None, 0, None, {}) in (None, 0, 1)


def test_replay_teacher_without_the_wrappers_extra_keys(tmp_path):
    path = tmp_path / "other.jsonl"
    with RecordingWriter(path, {"mode": "cba"}) as w:
        for i, (key, counted, decision) in enumerate([
                (1, "initial", None), (None, "waiting", {"autonomous": False}), (0, "requested", {"autonomous": False}),
                (None, None, {"autonomous": True}), (1, "corrective", {"autonomous": True}), (None, None, None)]):
            w.write({"type": "frame", "frame": i, "state": [0.0], "decision": decision, "key": key,
                     "counted_as": counted, "action": key})
    t = ReplayTeacher(path)
    assert t.remaining == 5
    assert [t(None, {}), t(None, {}), t(None, {})] == [1, None, 0]
    assert [t.correct(None, 0, None, {}), t.correct(None, 0, None, {})] == [None, 1]
    assert t.exhausted and t(None, {}) is None

