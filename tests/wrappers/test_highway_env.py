"""cba/PaperHighway-v0: API, seeding, dynamics, features, collisions, bad input, evaluation."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import wrappers  # noqa: F401  (registers the env)
from wrappers.highway import (
    ACTION_NAMES,
    EVAL_NOISE_SEED,
    PaperHighwayEnv,
    evaluate,
    make_eval_env,
    render_road,
)
from wrappers.highway.geometry import DT, MPH

V = 60 * MPH  # the agent's speed [m/s]


def make(**config) -> PaperHighwayEnv:
    return gym.make("cba/PaperHighway-v0", **config).unwrapped


def empty_road(**config) -> PaperHighwayEnv:
    """An env without traffic and without noise, reset; add cars with set_traffic()."""
    env = make(traffic_density=0.0, noise_std=0.0, **config)
    env.reset(seed=0)
    return env


def run(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        obs, _, _, _, info = env.step(a)
        out.append((obs, info))
    return out


# --------------------------------------------------------------------------- API
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_check_env_passes(render_mode):
    env = gym.make("cba/PaperHighway-v0", render_mode=render_mode)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_spaces_and_action_names():
    env = gym.make("cba/PaperHighway-v0")
    assert env.unwrapped.action_names == ("forward", "left", "right") == ACTION_NAMES
    assert env.action_space == gym.spaces.Discrete(3)
    space = env.observation_space
    assert space.shape == (4,) and space.dtype == np.float32
    assert space.low.tolist() == [0, -25, -25, -25] and space.high.tolist() == [4, 25, 25, 25]


INFO_KEYS = {
    "action_complete": bool,
    "collision": bool,
    "lane": int,
    "true_features": np.ndarray,
    "lateral": float,
    "target_lane": int,
    "maneuver_steps_left": int,
    "lane_change_steps": int,
    "blocked": bool,
    "action_taken": int,
    "cars": np.ndarray,
    "gap_ahead": np.ndarray,
    "gap_behind": np.ndarray,
    "collision_steps": int,
    "step": int,
    "time": float,
}


def test_info_keys_on_reset_and_step():
    env = make()
    obs, info = env.reset(seed=1)
    infos = [info] + [env.step(a)[4] for a in (0, 2, 0, 0, 1)]
    for info in infos:
        for key, kind in INFO_KEYS.items():
            assert type(info[key]) is kind, key
        assert info["true_features"].shape == (4,)
        assert info["cars"].ndim == 2 and info["cars"].shape[1] == 3
        assert info["gap_ahead"].shape == info["gap_behind"].shape == (5,)
        assert 0 <= info["lane"] <= 4


def test_five_decisions_per_simulated_second():
    env = empty_road()
    x0 = env.road_view().ego_x
    for _ in range(5):
        _, _, _, _, info = env.step(0)
    assert info["time"] == pytest.approx(1.0)
    assert env.road_view().ego_x - x0 == pytest.approx(V)  # 60 mph for one second


# --------------------------------------------------------------------------- seeding
def test_same_seed_same_trajectory():
    actions = [0, 1, 5, 5, 0, 2, 0, 0, 2, 0, 0, 0] * 10  # 5s are ignored mid-lane-change
    a, b = run(make(), actions, seed=7), run(make(), actions, seed=7)
    for (obs_a, info_a), (obs_b, info_b) in zip(a, b):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(info_a["cars"], info_b["cars"])
        assert info_a["lane"] == info_b["lane"] and info_a["collision"] == info_b["collision"]


def test_different_seeds_give_different_traffic():
    a = make().reset(seed=1)[1]["cars"]
    b = make().reset(seed=2)[1]["cars"]
    assert a.shape != b.shape or not np.allclose(a, b)


def test_traffic_and_noise_do_not_depend_on_the_actions():
    straight = run(make(), [0] * 60, seed=3)
    weaving = run(make(), [1, 0, 0, 1, 0, 0, 2, 0, 0, 0] * 6, seed=3)
    for (obs_a, info_a), (obs_b, info_b) in zip(straight, weaving):
        np.testing.assert_array_equal(info_a["cars"], info_b["cars"])
        noise_a = obs_a[1:] - info_a["true_features"][1:]
        noise_b = obs_b[1:] - info_b["true_features"][1:]
        unclipped = (np.abs(obs_a[1:]) < 25) & (np.abs(obs_b[1:]) < 25)
        np.testing.assert_allclose(noise_a[unclipped], noise_b[unclipped], atol=1e-5)


def test_reset_without_seed_continues_the_seeded_sequence():
    env_a, env_b = make(), make()
    env_a.reset(seed=11)
    env_b.reset(seed=11)
    np.testing.assert_array_equal(env_a.reset()[1]["cars"], env_b.reset()[1]["cars"])


# --------------------------------------------------------------------------- noise and features
def test_noise_on_by_default_and_off_with_zero():
    env = make()
    assert env.config["noise_std"] > 0
    obs, info = env.reset(seed=0)
    diffs = []
    for _ in range(50):
        obs, _, _, _, info = env.step(0)
        diffs.append(obs - info["true_features"])
    diffs = np.array(diffs)
    assert np.all(diffs[:, 0] == 0)  # the lane is not noisy
    assert np.std(diffs[:, 1:]) > 0.2
    env = make(noise_std=0.0)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, info["true_features"])


@pytest.mark.parametrize(
    "cars, expected",
    [
        ([], [2, 25, 25, 25]),  # no car at all
        ([(1, 20.0, 10.0)], [2, 8, 25, 25]),  # ahead: 20 m = 8 units
        ([(3, -10.0, 10.0)], [2, 25, 25, -4]),  # behind
        ([(2, 100.0, 10.0)], [2, 25, 25, 25]),  # out of range: clipped
        ([(2, -70.0, 10.0)], [2, 25, -25, 25]),  # far behind: clipped
        ([(2, 30.0, 10.0), (2, -12.5, 10.0)], [2, 25, -5, 25]),  # the nearest one
        ([(1, 5.0, 10.0), (2, 0.0, 10.0), (3, -62.5, 10.0)], [2, 2, 0, -25]),
    ],
)
def test_features_on_a_constructed_road(cars, expected):
    env = empty_road()
    obs, info = env.set_traffic(cars)
    np.testing.assert_allclose(obs, expected, atol=1e-5)
    np.testing.assert_allclose(info["true_features"], expected, atol=1e-5)


@pytest.mark.parametrize(
    "cars, expected",
    [
        ([(2, 30.0, 10.0), (2, -12.5, 10.0)], [2, 25, 12, 25]),  # the car behind no longer hides the one ahead
        ([(3, -10.0, 10.0)], [2, 25, 25, 25]),  # wholly behind: as if not there
        ([(1, -4.0, 10.0), (1, 20.0, 10.0)], [2, -1.6, 25, 25]),  # alongside (less than a car length behind)
        ([(2, -5.0, 10.0), (2, 40.0, 10.0)], [2, 25, 16, 25]),  # exactly a car length behind: wholly behind
        ([(1, 5.0, 10.0), (2, 0.0, 10.0), (3, 70.0, 10.0)], [2, 2, 0, 25]),
    ],
)
def test_features_ahead_count_only_cars_not_wholly_behind(cars, expected):
    env = empty_road(features="ahead")
    obs, info = env.set_traffic(cars)
    np.testing.assert_allclose(info["true_features"], expected, atol=1e-5)
    np.testing.assert_allclose(obs, expected, atol=1e-5)


def test_features_nearest_is_the_default_and_the_gaps_do_not_depend_on_the_features():
    assert PaperHighwayEnv.default_config()["features"] == "nearest"
    cars = [(2, 30.0, 10.0), (2, -12.5, 10.0)]
    _, near = empty_road().set_traffic(cars)
    _, ahead = empty_road(features="ahead").set_traffic(cars)
    assert near["true_features"][2] == -5.0 and ahead["true_features"][2] == 12.0
    for key in ("gap_ahead", "gap_behind", "cars"):
        np.testing.assert_array_equal(near[key], ahead[key])


def test_gaps_are_bumper_to_bumper():
    env = empty_road()
    _, info = env.set_traffic([(1, 20.0, 10.0), (1, -12.0, 10.0), (3, 3.0, 10.0)])
    assert info["gap_ahead"].tolist() == [math.inf, 15.0, math.inf, -2.0, math.inf]
    assert info["gap_behind"].tolist() == [math.inf, 7.0, math.inf, math.inf, math.inf]


# --------------------------------------------------------------------------- dynamics
def test_lane_change_takes_several_steps_and_ignores_actions_meanwhile():
    env = empty_road()
    steps = env.config["lane_change_steps"]
    assert steps >= 2
    _, _, _, _, info = env.step(1)  # left: towards lane 0
    seen = [info]
    while not info["action_complete"]:
        _, _, _, _, info = env.step(None)  # anything goes while the manoeuvre runs
        seen.append(info)
    assert len(seen) == steps
    assert [i["action_complete"] for i in seen] == [False] * (steps - 1) + [True]
    assert [i["target_lane"] for i in seen] == [1] * steps
    laterals = [i["lateral"] for i in seen]
    assert all(b < a for a, b in zip([2.0] + laterals, laterals)) and laterals[-1] == 1.0
    assert seen[-1]["lane"] == 1


def test_lane_numbers_and_shoulders():
    env = empty_road(initial_lane=1)
    lanes = []
    for action in (1, 1, 2, 2, 2, 2, 2):  # left to the shoulder, beyond it, then all the way right
        _, _, _, _, info = env.step(action)
        while not info["action_complete"]:
            _, _, _, _, info = env.step(0)
        lanes.append((info["lane"], info["blocked"]))
    assert lanes == [(0, False), (0, True), (1, False), (2, False), (3, False), (4, False), (4, True)]


def test_collision_timesteps_are_counted_exactly():
    env = empty_road()
    # A car 30 m ahead in the agent's lane closing at 10 m/s: |30 - 10 t| < 5 for t in (2.5, 3.5) s,
    # i.e. steps 13..17 (t = 0.2 n): exactly 5 collision timesteps, and the agent drives through.
    env.set_traffic([(2, 30.0, 10.0)])
    flags = []
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(0)
        flags.append(info["collision"])
        assert not terminated and not truncated
        assert reward == (-1.0 if info["collision"] else 0.0)
    assert [n + 1 for n, f in enumerate(flags) if f] == [13, 14, 15, 16, 17]
    assert info["collision_steps"] == 5
    assert env.road_view().ego_x == pytest.approx(200.0 + V * 30 * DT)  # never stopped


def test_collision_during_a_lane_change_follows_the_lateral_position():
    # Right from lane 2 with a car in lane 3 alongside (closing 0): after step 1 the agent is
    # 1 m off centre (still clear of lane 3), after step 2 it is 1 m from lane 3's centre (touching).
    env = empty_road()
    env.set_traffic([(3, 0.0, 0.0)])
    flags = [env.step(2)[4]["collision"] for _ in range(3)]
    assert flags == [False, True, True]
    env = empty_road()
    env.set_traffic([(2, 0.0, 0.0)])  # and leaving a car in lane 2 behind sideways
    flags = [env.step(2)[4]["collision"] for _ in range(3)]
    assert flags == [True, False, False]


def test_truncated_after_duration_and_traffic_keeps_coming():
    env = make(duration=3000, noise_std=0.0)
    env.reset(seed=5)
    far = 0
    for n in range(1, 3001):
        _, _, terminated, truncated, info = env.step(0)
        assert not terminated
        assert truncated == (n == 3000)
        if n > 2500:
            far += bool(np.all(np.abs(info["true_features"][1:]) == 25))
            assert len(info["cars"]) < 60  # the window is bounded
    assert far < 50  # cars are still there after 10 simulated minutes


def test_straight_driving_touches_cars_about_30_percent_of_the_time_on_training_roads():
    # Expected 1 - exp(-35.7/km * 10 m) = 30% per lane; 6000 steps on one seed.
    env = make(duration=6000)
    env.reset(seed=2)
    hits = sum(env.step(0)[4]["collision"] for _ in range(6000))
    assert 0.25 < hits / 6000 < 0.35


# --------------------------------------------------------------------------- rendering
def test_ansi_render_is_the_ascii_road():
    env = gym.make("cba/PaperHighway-v0", render_mode="ansi")
    env.reset(seed=0)
    env.step(1)
    text = env.render()
    assert text == "\n".join(render_road(env.unwrapped.road_view()))
    lines = text.split("\n")
    assert len(lines) <= 14 and max(map(len, lines)) <= 80
    assert "[@@>" in text or "[**>" in text


def test_rgb_array_render_works_headless():
    env = gym.make("cba/PaperHighway-v0", render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    env.close()
    assert image.shape == (150, 600, 3) and image.dtype == np.uint8
    assert image.std() > 0  # offscreen draws a road, not a black frame


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "config, fragment",
    [
        ({"lanes_count": 4}, "lanes_count"),
        ({"noise_std": -0.1}, "noise_std"),
        ({"noise_std": float("nan")}, "noise_std"),
        ({"duration": 0}, "duration"),
        ({"duration": 10.5}, "duration"),
        ({"traffic_density": -1}, "traffic_density"),
        ({"car_speed_range_mph": (20, 70)}, "car_speed_range_mph"),
        ({"lane_change_steps": 0}, "lane_change_steps"),
        ({"initial_lane": 5}, "initial_lane"),
        ({"segment": "test"}, "segment"),
        ({"features": "behind"}, "features"),
        ({"features": None}, "features"),
        ({"policy_frequency": 15}, "policy_frequency"),
    ],
)
def test_bad_config_is_a_value_error_naming_it(config, fragment):
    with pytest.raises(ValueError, match=fragment):
        gym.make("cba/PaperHighway-v0", **config)


def test_bad_config_via_reset_options_and_render_mode():
    env = make()
    with pytest.raises(ValueError, match="nosie_std"):
        env.reset(seed=0, options={"config": {"nosie_std": 1.0}})
    with pytest.raises(ValueError, match="render_mode"):
        PaperHighwayEnv(render_mode="human")


@pytest.mark.parametrize("action", [3, -1, 1.0, "left", None, True, np.array([1])])
def test_bad_action_is_a_value_error(action):
    env = empty_road()
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_numpy_integer_actions_are_fine():
    env = empty_road()
    assert env.step(np.int64(1))[4]["target_lane"] == 1
    env = empty_road()
    assert env.step(np.array(2))[4]["target_lane"] == 3


# --------------------------------------------------------------------------- evaluation
def test_evaluation_segment_is_fixed_and_reserved():
    first = make_eval_env().unwrapped.reset(seed=0)[1]["cars"]
    again = make_eval_env().unwrapped.reset(seed=123)[1]["cars"]
    np.testing.assert_array_equal(first, again)  # the seed only moves the noise
    for seed in range(20):
        cars = make().reset(seed=seed)[1]["cars"]
        assert cars.shape != first.shape or not np.allclose(cars, first)


def test_evaluate_straight_in_the_centre_lane():
    result = evaluate(lambda obs, info: 0)
    assert result["lane_preference"] == [0.0, 0.0, 1.0, 0.0, 0.0]
    assert 20.0 < result["collision_percent"] < 40.0  # the paper: about 30%
    assert evaluate(lambda obs, info: 0) == result


def test_evaluate_calls_the_policy_only_when_the_action_is_complete():
    calls = []

    def policy(obs, info):
        assert info["action_complete"]
        calls.append(info["step"])
        return 1 if info["lane"] > 0 else 0

    result = evaluate(policy, steps=40)
    assert calls[:3] == [0, 3, 6]  # two lane changes of 3 steps each, then forward
    assert result["lane_preference"][0] > 0.8
    assert sum(result["lane_preference"]) == pytest.approx(1.0)


def test_evaluate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="steps"):
        evaluate(lambda obs, info: 0, steps=0)
    with pytest.raises(TypeError, match="policy"):
        evaluate("forward")


def test_eval_noise_seed_is_what_evaluate_uses():
    env = make_eval_env(steps=5)
    obs, info = env.reset(seed=EVAL_NOISE_SEED)
    seen = []

    def policy(o, i):
        seen.append(o)
        return 0

    evaluate(policy, steps=1)
    np.testing.assert_array_equal(seen[0], obs)


def test_configure_takes_effect_at_the_next_reset():
    env = make(noise_std=0.0, lane_change_steps=3)
    env.reset(seed=0)
    env.configure({"lane_change_steps": 5, "noise_std": 2.0})
    obs, _, _, _, info = env.step(1)
    assert info["lane_change_steps"] == 3 and np.array_equal(obs, info["true_features"])
    _, info = env.reset(seed=0)
    assert info["lane_change_steps"] == 5


# -- the fixed set of evaluation segments ---------------------------------------------------------

def test_segment_zero_is_the_papers_and_the_set_differs_from_it():
    from wrappers.highway import EVAL_NOISE_SEED, evaluate, evaluate_segments, make_eval_env

    forward = lambda obs, info: 0  # noqa: E731
    assert evaluate(forward, 200) == evaluate(forward, 200, segment=0)
    env0, env1 = make_eval_env(steps=50), make_eval_env(steps=50, segment=1)
    o0, i0 = env0.reset(seed=EVAL_NOISE_SEED)
    o1, i1 = env1.reset(seed=EVAL_NOISE_SEED + 1)
    assert i0["cars"].tolist() != i1["cars"].tolist()
    # the same segment gives the same traffic every time; a training seed never gives it
    again = make_eval_env(steps=50, segment=1).reset(seed=EVAL_NOISE_SEED + 1)[1]
    assert again["cars"].tolist() == i1["cars"].tolist()
    train = gym.make("cba/PaperHighway-v0")
    assert all(train.reset(seed=s)[1]["cars"].tolist() != i1["cars"].tolist() for s in range(20))
    r = evaluate_segments(forward, segments=3, steps=100)
    assert r["segments"] == 3 and len(r["per_segment"]) == 3
    assert r["collision_ci95"][0] <= r["collision_percent"] <= r["collision_ci95"][1]
    assert r["collision_max"] == max(r["per_segment"])


def test_another_noise_draw_moves_only_what_reads_the_observation():
    from wrappers.highway import EVAL_NOISE_SEED, FeatureDriver, evaluate, evaluate_segments

    teacher = FeatureDriver(0)  # reads the noise-free state only
    rule_on_obs = lambda obs, info: teacher.rule_action(obs)  # noqa: E731
    assert evaluate_segments(teacher, segments=2, steps=300) == evaluate_segments(teacher, segments=2, steps=300,
                                                                                  noise_seed=EVAL_NOISE_SEED + 500)
    default = evaluate_segments(rule_on_obs, segments=2, steps=300)
    assert default == evaluate_segments(rule_on_obs, segments=2, steps=300, noise_seed=EVAL_NOISE_SEED)
    other = evaluate_segments(rule_on_obs, segments=2, steps=300, noise_seed=EVAL_NOISE_SEED + 500)
    assert other["lane_preference"] != default["lane_preference"]
    batched = evaluate_segments(lambda obs, infos: [teacher.rule_action(o) for o in obs], segments=2, steps=300,
                                noise_seed=EVAL_NOISE_SEED + 500, batched=True)
    assert batched == other
    assert evaluate(rule_on_obs, 300, segment=1, noise_seed=EVAL_NOISE_SEED + 500)["lane_preference"] == \
        evaluate_segments(rule_on_obs, segments=1, steps=300, noise_seed=EVAL_NOISE_SEED + 500)["lane_preference"]
    for bad in (-1, 1.5, True, "61"):
        with pytest.raises(ValueError, match="^evaluate_segments: noise_seed must be an integer >= 0"):
            evaluate_segments(teacher, segments=1, steps=10, noise_seed=bad)
        with pytest.raises(ValueError, match="^evaluate: noise_seed must be an integer >= 0"):
            evaluate(teacher, 10, noise_seed=bad)


def test_segments_in_step_give_the_same_result_as_one_by_one():
    from cba import CBALearner
    from wrappers.highway import FeatureDriver, evaluate_segments

    # a learned policy that changes lanes (so lane changes interleave across the segments)
    env = gym.make("cba/PaperHighway-v0")
    driver, X, y = FeatureDriver(0), [], []
    obs, info = env.reset(seed=5)
    for _ in range(400):
        a = driver(obs, info) if info["action_complete"] else 0
        if info["action_complete"]:
            X.append(obs)
            y.append(a)
        obs, _, _, _, info = env.step(a)
    env.close()
    learner = CBALearner(seed=0).fit(X, y)
    calls = []

    def batch(observations, infos):
        calls.append(len(observations))
        return learner.act_batch(np.stack(observations))

    one = evaluate_segments(lambda o, i: learner.act(o), segments=3, steps=150)
    assert evaluate_segments(batch, segments=3, steps=150, batched=True) == one
    assert len(calls) <= 150 and max(calls) == 3 and min(calls) < 3  # one call a step; lane changes skip
    assert max(one["lane_preference"]) < 1.0  # it did change lanes


def test_segments_in_step_check_the_policy():
    from wrappers.highway import evaluate_segments

    with pytest.raises(ValueError, match="returned 1 actions for 2 observations"):
        evaluate_segments(lambda obs, infos: [0], segments=2, steps=5, batched=True)
    with pytest.raises(TypeError, match="callable policy"):
        evaluate_segments(None, segments=2, steps=5, batched=True)
    with pytest.raises(ValueError, match="steps must be an integer >= 1"):
        evaluate_segments(lambda obs, infos: [0] * len(obs), segments=2, steps=0, batched=True)


def test_mean_interval_and_bad_segments():
    from wrappers.highway import evaluate, evaluate_segments, mean_interval

    m, lo, hi = mean_interval([0.0, 2.0, 4.0, 6.0])
    assert m == 3.0 and (hi - m) == pytest.approx(3.182 * np.std([0, 2, 4, 6], ddof=1) / 2)
    assert mean_interval([1.5]) == (1.5, 1.5, 1.5)
    with pytest.raises(ValueError, match="segments must be an integer >= 1"):
        evaluate_segments(lambda o, i: 0, segments=0)
    with pytest.raises(ValueError, match="segment must be an integer >= 0"):
        evaluate(lambda o, i: 0, 10, segment=-1)
    with pytest.raises(ValueError, match="evaluation_segment"):
        gym.make("cba/PaperHighway-v0", evaluation_segment=-2).reset()


def test_the_sensed_road_view_is_the_last_observation():
    """``road_view(sensed=True)``: one car per traffic lane at the observation's distance (noise included)."""
    from wrappers.highway import sensed_view

    env = gym.make("cba/PaperHighway-v0")
    obs, info = env.reset(seed=3)
    seen = 0
    for step in range(200):
        view = env.unwrapped.road_view(sensed=True)
        assert view == sensed_view(obs, ego_lateral=info["lateral"], collision=info["collision"],
                                   ego_x=env.unwrapped.road_view().ego_x)
        assert [lane for lane, _ in view.cars] == [k for k, d in zip((1, 2, 3), obs[1:]) if d < 25.0]
        seen += len(view.cars)
        obs, _, terminated, truncated, info = env.step(step % 3 if info["action_complete"] else 0)
        if terminated or truncated:
            obs, info = env.reset()
    assert seen > 200
