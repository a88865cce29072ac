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


@pytest.mark.parametrize("key", [7, 1.5, "1"])
def test_a_bad_key_after_the_start_changes_nothing(key):
    """A bad key is refused before the step begins: no decision is counted, nothing starts to run,
    and the next key does not correct an action that never ran."""
    learner = CBALearner(method="cba", autonomy=1.0, actions=2).fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
    loop = Algorithm2(learner)
    with pytest.raises(ValueError, match="action"):
        loop.step([0.5], key=key)
    assert learner.timestep == 0 and loop.phase.name == "DECIDING" and loop.running is None
    loop.step([5.5], key=1)  # corrects this decision (nothing ran before it), not [0.5]
    assert [(d.state, d.source) for d in learner.demonstrations][4:] == [((5.5,), "corrective")]


def test_a_bad_answer_from_ask_leaves_the_machine_waiting():
    learner = CBALearner(method="cba", actions=2)  # no model: it asks
    loop = Algorithm2(learner)
    with pytest.raises(ValueError, match="the teacher's answer: action 9 is not one of the known actions"):
        loop.step([0.5], ask=lambda: 9)
    assert loop.phase.name == "WAITING" and learner.demonstrations == ()
    assert loop.step([0.5], ask=lambda: 1).source == "demonstration"
    assert [d.action for d in learner.demonstrations] == [1]


def test_the_start_reopens_after_a_restore_with_fewer_demonstrations():
    """`step` re-checks the initial phase itself, whether or not anything read `phase` first."""
    learner = CBALearner(method="cba", actions=2)
    loop = Algorithm2(learner, initial_demos=3)
    for s in (0.0, 1.0, 2.0):
        loop.step([s], key=1)
    assert not loop.in_initial_phase
    learner.restore(CBALearner(actions=2).to_dict())
    assert loop.step([0.5], key=1).source == "initial"
    assert [d.source for d in learner.demonstrations] == ["initial"]
