"""ScriptedDriver: the simulated teacher drives safely, like the paper's teacher, and judges actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import wrappers  # noqa: F401
from wrappers.highway import FeatureDriver, ScriptedDriver, evaluate, evaluate_segments
from wrappers.highway.driver import CONTACT_COST
from wrappers.highway.geometry import FORWARD, LEFT, RIGHT
from wrappers.teachers import Driver, is_mistake


def road(cars, *, lane=2):
    """An empty, noise-free road in `lane` with the given (lane, dx, closing) cars; returns (env, info)."""
    env = gym.make("cba/PaperHighway-v0", traffic_density=0.0, noise_std=0.0, initial_lane=lane).unwrapped
    env.reset(seed=0)
    _, info = env.set_traffic(cars)
    return env, info


def drive(env, driver, steps):
    obs, info = env._observe()
    collisions, lanes = 0, []
    for _ in range(steps):
        action = driver(obs, info) if info["action_complete"] else FORWARD
        obs, _, _, _, info = env.step(action)
        collisions += info["collision"]
        lanes.append(info["lane"])
    return collisions, lanes


# --------------------------------------------------------------------------- the paper's teacher
@pytest.mark.slow
def test_drives_the_evaluation_segment_without_collisions_in_the_papers_lane_order():
    result = evaluate(ScriptedDriver(seed=0))
    p0, p1, p2, p3, p4 = result["lane_preference"]
    assert result["collision_percent"] == 0.0
    # centre and left lanes, then the left shoulder, then the right shoulder and the right lane
    assert min(p2, p1) > p0 > p4 > p3 > 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_no_collisions_on_training_roads(seed):
    env = gym.make("cba/PaperHighway-v0").unwrapped
    env.reset(seed=seed)
    collisions, lanes = drive(env, ScriptedDriver(seed=seed), 1000)
    assert collisions == 0
    assert lanes.count(2) + lanes.count(1) > 500


@pytest.mark.parametrize(
    "cars, visits, avoids",
    [
        ([], {2}, {0, 1, 3, 4}),  # free road: stay in the centre lane
        ([(2, 25.0, 15.0)], {1, 2}, {0, 3, 4}),  # a slower car ahead: pass it on the left
        ([(2, 25.0, 15.0), (1, 25.0, 15.0)], {0, 1, 2}, {3, 4}),  # left lane too: the left shoulder
        ([(2, 20.0, 15.0), (1, 5.0, 9.0)], {2, 3}, {0, 1, 4}),  # left lane taken now: on the right
    ],
)
def test_passes_slower_cars(cars, visits, avoids):
    env, _ = road(cars)
    collisions, lanes = drive(env, ScriptedDriver(), 40)
    assert collisions == 0
    assert visits <= set(lanes) and not avoids & set(lanes)
    assert lanes[-1] == 2  # and comes back to the centre


def test_goes_back_to_the_preferred_lanes():
    env, _ = road([], lane=4)
    _, lanes = drive(env, ScriptedDriver(), 30)
    assert lanes[-1] == 2 and 3 in lanes


# --------------------------------------------------------------------------- judgement helpers
WALL = [(1, 10.0, 15.0), (2, 10.0, 15.0), (3, 10.0, 15.0)]


@pytest.mark.parametrize(
    "cars, lane, collide",
    [
        ([], 2, [False, False, False]),
        ([(2, 15.0, 15.0)], 2, [False, False, False]),  # contact in 0.67 s: there is still time
        ([(2, 10.0, 15.0)], 2, [True, False, False]),  # contact in 0.33 s: only a change now escapes
        ([(2, 10.0, 15.0), (1, 5.0, 9.0)], 2, [True, True, False]),
        (WALL, 2, [True, True, True]),  # no escape from a wall 10 m ahead
        (WALL, 1, [True, False, True]),  # the left shoulder is
        ([(1, 0.0, 9.0)], 0, [False, False, True]),  # "left" on the left shoulder is a no-op
    ],
)
def test_would_collide(cars, lane, collide):
    _, info = road(cars, lane=lane)
    driver = ScriptedDriver()
    assert [driver.would_collide(info, a) for a in (FORWARD, LEFT, RIGHT)] == collide
    costs = driver.action_costs(info)
    assert [bool(c >= CONTACT_COST) for c in costs] == collide


def test_acceptable_actions_and_mistakes():
    driver = ScriptedDriver()
    _, info = road([(2, 10.0, 15.0)])
    assert driver.preferred_action(info) == LEFT
    assert driver.acceptable_actions(info) == (LEFT,)
    assert isinstance(driver, Driver)
    assert is_mistake(driver, info, FORWARD, LEFT) and is_mistake(driver, info, RIGHT, LEFT)
    assert not is_mistake(driver, info, LEFT, LEFT)
    assert not is_mistake(driver, info, RIGHT, RIGHT)  # the driver's own action (its inconsistency) is no mistake
    _, info = road([])
    assert driver.acceptable_actions(info) == (FORWARD,)
    _, info = road(WALL)  # everything collides: the least bad is still acceptable
    assert len(driver.acceptable_actions(info)) >= 1


def test_a_manoeuvre_in_progress_makes_every_action_equal():
    env, _ = road([(2, 40.0, 15.0)])
    _, _, _, _, info = env.step(LEFT)
    assert not info["action_complete"]
    costs = ScriptedDriver().action_costs(info)
    assert costs[0] == costs[1] == costs[2] < CONTACT_COST


# --------------------------------------------------------------------------- more human
def test_inconsistency_picks_among_acceptable_actions_only():
    _, info = road([(2, 10.0, 15.0)])  # forward would collide
    driver = ScriptedDriver(seed=3, inconsistency=1.0, tolerance=1e6)
    picks = {driver(None, info) for _ in range(200)}
    assert picks == {LEFT, RIGHT}
    _, info = road([])
    picks = {driver(None, info) for _ in range(200)}
    assert picks == {FORWARD, LEFT, RIGHT}


def test_inconsistency_is_seeded():
    _, info = road([])
    a = ScriptedDriver(seed=5, inconsistency=0.5, tolerance=1e6)
    b = ScriptedDriver(seed=5, inconsistency=0.5, tolerance=1e6)
    assert [a(None, info) for _ in range(50)] == [b(None, info) for _ in range(50)]
    c = ScriptedDriver(seed=6, inconsistency=0.5, tolerance=1e6)
    assert [a(None, info) for _ in range(50)] != [c(None, info) for _ in range(50)]


def test_reaction_delay_sees_the_cars_late():
    # Cars 12 m ahead in lanes 1 and 2 closing at 17 m/s; a driver 5 steps late sees them 29 m away.
    _, info = road([(2, 12.0, 17.0), (1, 12.0, 17.0)])
    prompt = ScriptedDriver(headway_s=0.0)
    late = ScriptedDriver(reaction_delay=5, headway_s=0.0, margin_m=0.0)
    assert prompt(None, info) == RIGHT
    assert late(None, info) == FORWARD
    # The judgement helpers always use the true road.
    np.testing.assert_array_equal(late.action_costs(info), ScriptedDriver(headway_s=0.0, margin_m=0.0).action_costs(info))


def test_reaction_delay_changes_the_driving():
    a = evaluate(ScriptedDriver(), steps=300)
    b = evaluate(ScriptedDriver(reaction_delay=3), steps=300)
    assert a != b


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"inconsistency": 1.5}, "inconsistency"),
        ({"inconsistency": -0.1}, "inconsistency"),
        ({"reaction_delay": -1}, "reaction_delay"),
        ({"reaction_delay": 1.5}, "reaction_delay"),
        ({"horizon": 0}, "horizon"),
        ({"margin_m": -1.0}, "margin_m"),
        ({"headway_s": -1.0}, "headway_s"),
        ({"tolerance": -1.0}, "tolerance"),
    ],
)
def test_bad_arguments(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        ScriptedDriver(**kwargs)


@pytest.mark.parametrize("action", [3, -1, 1.0, None])
def test_bad_action_to_judge(action):
    _, info = road([])
    with pytest.raises(ValueError, match="action"):
        ScriptedDriver().would_collide(info, action)


# --------------------------------------------------------------------------- a teacher of the state
def _features_only(driver, info):
    """The driver's action when it is shown nothing but the noise-free features."""
    return driver(None, {"true_features": np.asarray(info["true_features"]).copy()})


def test_feature_driver_is_a_function_of_the_noise_free_features():
    """Two roads with the same features but different traffic beyond them get the same action."""
    d = FeatureDriver()
    # a car 15 m ahead in the centre; the left lane free
    _, a = road([(2, 15.0, 5.0)])
    _, b = road([(2, 15.0, 15.0), (2, 40.0, 15.0), (1, -40.0, 10.0)])
    assert np.allclose(a["true_features"][[0, 2]], b["true_features"][[0, 2]])
    b["true_features"][1] = a["true_features"][1]
    assert d(None, a) == d(None, b) == _features_only(d, a)
    # the action changes with the features, so it is not constant
    assert d(None, a) == LEFT
    _, c = road([])
    assert d(None, c) == FORWARD


@pytest.mark.parametrize(
    "features, action",
    [
        ((2, 25, 25, 25), FORWARD),    # nothing close: keep the lane
        ((2, 25, 5, 25), LEFT),        # close ahead: the left lane first
        ((2, 25, 12, 25), LEFT),       # the centre is left earlier (it has no always-free neighbour)
        ((2, 4, 5, 25), RIGHT),        # the left lane is taken: the right lane
        ((2, 4, 8, 3), FORWARD),       # nowhere to go, but room for one more step
        ((2, 4, 5, 3), LEFT),          # nowhere to go and no room: the freest neighbour
        ((1, 25, 25, 25), RIGHT),      # the left lane: move to a clear centre
        ((1, 12, 15, 25), FORWARD),    # ... not into a centre that is only safe
        ((1, 5, 3, 25), LEFT),         # boxed in on the left lane: the left shoulder
        ((3, 25, 12, 5), RIGHT),       # close ahead on the right lane, centre not clear: the shoulder
        ((3, 25, 12, 8), FORWARD),     # ... the shoulder is always free, so it leaves only at the last safe step
        ((0, 25, 25, 25), RIGHT),      # back from the left shoulder
        ((0, -3, 25, 25), FORWARD),    # ... not behind a car that just passed (it may hide one ahead)
        ((0, -15, 25, 25), RIGHT),     # ... once it is far enough behind
        ((0, -1, 25, 25), FORWARD),    # ... nor beside one
        ((3, 25, 25, 25), LEFT),       # from the right lane to the centre
        ((4, 25, 25, 25), LEFT),       # back from the right shoulder
        ((4, 25, 25, 4), FORWARD),     # ... not while the right lane is taken
        ((4, 25, 5, 25), FORWARD),     # ... nor while the centre is not safe
    ],
)
def test_feature_driver_rules(features, action):
    assert FeatureDriver().rule_action(features) == action


def test_feature_driver_judgement_uses_the_whole_road():
    d = FeatureDriver()
    _, info = road([(2, 7.0, 15.0), (1, 7.0, 15.0), (3, 7.0, 15.0)])
    assert d.would_collide(info, FORWARD)
    assert d.acceptable_actions(info) == (d(None, info),)  # all unsafe: only the own action ...
    _, info = road([(2, 12.0, 15.0)])
    assert not d.would_collide(info, FORWARD)  # ... here there is still time to move out
    # the rule's own action is the only acceptable one while it is safe
    own = d(None, info)
    assert d.acceptable_actions(info) == (own,) and own == LEFT
    assert isinstance(d, Driver) and is_mistake(d, info, FORWARD, own) and not is_mistake(d, info, LEFT, own)


def test_feature_driver_inconsistency_is_seeded_and_within_the_acceptable():
    _, info = road([(2, 50.0, 15.0)])
    a = [FeatureDriver(seed=3, inconsistency=1.0)(None, info) for _ in range(5)]
    d = FeatureDriver(seed=3, inconsistency=1.0)
    assert [d(None, info) for _ in range(1)] == a[:1]
    assert set(a) <= set(FeatureDriver().acceptable_actions(info))


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"inconsistency": 2.0}, "inconsistency"),
        ({"slack": -1.0}, "slack"),
        ({"tolerance": float("nan")}, "tolerance"),
        ({"max_closing_mps": 0.0}, "max_closing_mps"),
    ],
)
def test_feature_driver_bad_arguments(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment):
        FeatureDriver(**kwargs)


def test_feature_driver_bad_features():
    with pytest.raises(ValueError, match="features"):
        FeatureDriver().rule_action([2.0, 1.0])
    with pytest.raises(ValueError, match="lane"):
        FeatureDriver().rule_action([7.0, 1.0, 1.0, 1.0])


def test_feature_driver_posterior_is_the_rule_under_redrawn_noise():
    d = FeatureDriver()
    edge = [2.0, 25.0, 13.94, 25.0]  # the centre's free distance at "clear": left or keep the lane
    p = d.posterior(edge, 0.5, 400, np.random.default_rng(3))
    assert p.shape == (3,) and p.sum() == pytest.approx(1.0) and p[0] > 0.2 and p[1] > 0.2 and p[2] == 0.0
    assert np.array_equal(p, d.posterior(edge, 0.5, 400, np.random.default_rng(3)))  # seeded
    # without noise, or far from every boundary, all the mass is on the rule's action
    for f in (edge, [0.0, 25.0, 25.0, 25.0], [4.0, 3.0, 25.0, 25.0]):
        assert d.posterior(f, 0.0, 10, np.random.default_rng(0)).tolist() == \
            [1.0 * (a == d.rule_action(f)) for a in range(3)]
    # more noise spreads it further: each share near a boundary moves towards the middle
    wide = d.posterior([2.0, 25.0, 12.0, 25.0], 2.0, 400, np.random.default_rng(0))
    narrow = d.posterior([2.0, 25.0, 12.0, 25.0], 0.25, 400, np.random.default_rng(0))
    assert narrow[1] > wide[1] > 0.5


@pytest.mark.parametrize(
    "args, error, fragment",
    [
        (([2.0, 1.0, 1.0, 1.0], -0.5, 10), ValueError, "noise_std must be a finite number >= 0"),
        (([2.0, 1.0, 1.0, 1.0], float("inf"), 10), ValueError, "noise_std"),
        (([2.0, 1.0, 1.0, 1.0], 0.5, 0), ValueError, "samples must be an integer >= 1"),
        (([2.0, 1.0, 1.0, 1.0], 0.5, 2.5), ValueError, "samples"),
        (([2.0, 1.0], 0.5, 10), ValueError, "features must be"),
    ],
)
def test_feature_driver_posterior_bad_arguments(args, error, fragment):
    with pytest.raises(error, match=fragment):
        FeatureDriver().posterior(*args, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        FeatureDriver().posterior([2.0, 1.0, 1.0, 1.0], 0.5, 10, 0)


def test_feature_driver_never_moves_towards_a_hidden_car():
    """A car behind in a lane hides the one ahead: the rule treats the lane as free only as far
    as the car behind is, and the judgement agrees that moving in would touch the hidden car."""
    d = FeatureDriver()
    # the agent on the left shoulder; lane 1 has a car 7.5 m behind and a hidden one 15 m ahead
    _, info = road([(1, -7.5, 5.0), (1, 15.0, 15.0)], lane=0)
    assert info["true_features"][1] == pytest.approx(-3.0)
    assert d(None, info) == FORWARD
    assert d.acceptable_actions(info) == (FORWARD,)
    assert d.would_collide(info, RIGHT)


def test_feature_driver_thresholds_follow_the_lane_change():
    """Longer lane changes need more room; the thresholds are ordered."""
    d = FeatureDriver()
    for n in (1, 3, 5):
        t = d.thresholds(n)
        assert t["room"] < t["safe"] < t["clear"] < t["centre_clear"]
    assert d.thresholds(1)["safe"] < d.thresholds(3)["safe"] < d.thresholds(5)["safe"]
    assert FeatureDriver(slack=2.0).thresholds(3)["safe"] == pytest.approx(d.thresholds(3)["safe"] + 1.5)


def test_feature_driver_tolerates_choices_within_its_band():
    """At the edge of a rule both actions are acceptable; far from every edge only one is."""
    d = FeatureDriver()
    edge = d.thresholds(3)["clear"]
    _, info = road([(2, (edge + 0.3) * 2.5, 10.0)])
    assert set(d.acceptable_actions(info)) == {FORWARD, LEFT}
    assert FeatureDriver(tolerance=0.0).acceptable_actions(info) == (FORWARD,)
    _, info = road([])
    assert d.acceptable_actions(info) == (FORWARD,)


@pytest.mark.slow
def test_feature_driver_is_safe_over_the_segments():
    """Issue #11's bar for the default teacher: collision-free on the paper's segment, at most
    0.2% of the timesteps averaged over the evaluation segments."""
    assert evaluate(FeatureDriver())["collision_percent"] == 0.0
    result = evaluate_segments(FeatureDriver())
    assert result["collision_percent"] <= 0.2

