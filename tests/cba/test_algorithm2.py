"""`cba.Algorithm2`'s own checks: what it is built on and the keys of the non-interactive start."""

import numpy as np
import pytest

from cba import Algorithm2, CBALearner


@pytest.mark.parametrize("key", [1.7, "1", True, np.float64(1.0), 5])
def test_a_bad_key_in_the_initial_phase_is_refused_and_nothing_is_added(key):
    loop = Algorithm2(CBALearner(actions=2), initial_demos=3)
    with pytest.raises(ValueError, match="action"):
        loop.step([0.0], key)
    assert loop.learner.demonstrations == () and loop.in_initial_phase
    assert loop.step([0.0], np.int64(1)).action == 1  # a numpy integer is an integer
    assert [d.action for d in loop.learner.demonstrations] == [1]


@pytest.mark.parametrize("kwargs, error, message", [
    ({"initial_demos": -1}, ValueError, r"initial_demos must be an integer >= 0, got -1"),
    ({"initial_demos": 1.7}, ValueError, r"initial_demos must be an integer >= 0, got 1.7"),
    ({"initial_demos": True}, ValueError, r"initial_demos"),
    ({"idle_action": 3, "initial_demos": 1}, ValueError, r"action 3 is not one of the known actions \[0, 1\]"),
    ({"idle_action": 0.5, "initial_demos": 1}, ValueError, r"action must be an integer, got 0.5"),
])
def test_bad_settings_are_named(kwargs, error, message):
    with pytest.raises(error, match=message):
        Algorithm2(CBALearner(actions=2), **kwargs)


def test_it_needs_a_learner():
    with pytest.raises(TypeError, match=r"Algorithm2 needs a cba.CBALearner .*, got str"):
        Algorithm2("x")


def test_the_idle_action_is_checked_only_where_there_is_an_initial_phase():
    loop = Algorithm2(CBALearner(actions=[1, 2, 3]))  # no initial phase: the default idle action 0 is never used
    assert loop.step([0.0], 2).action == 2
    with pytest.raises(ValueError, match=r"action 0 is not one of the known actions \[1, 2, 3\]"):
        Algorithm2(CBALearner(actions=[1, 2, 3]), initial_demos=2)
