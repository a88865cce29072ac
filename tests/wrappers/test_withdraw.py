"""Undo: `ConfidenceBasedAutonomy.withdraw` takes the last demonstration back (`cba.Algorithm2.withdraw`),
records a ``withdraw`` record, and every reader of the recording applies it: the replay (decisions
stay exact), `resume`, and `recording_demonstrations`."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

from cba import Algorithm2, CBALearner
from wrappers import ConfidenceBasedAutonomy
from wrappers.export import recording_demonstrations
from wrappers.recording import RecordingError, read_recording
from wrappers.replay import Replay, check_recording, resume
from wrappers.teachers import ScriptedTeacher, cartpole_expert


def test_algorithm2_withdraw_retrains_a_model_that_used_it_and_reopens_the_start():
    learner = CBALearner(retrain_every=1, seed=0)
    loop = Algorithm2(learner, initial_demos=3)
    for s, a in (([0.0], 0), ([1.0], 1), ([2.0], 1)):
        loop.step(s, a)
    assert not loop.in_initial_phase
    learner.retrain()
    assert learner.trained_on == 3
    demo = loop.withdraw()
    assert (demo.state, demo.action, demo.source) == ((2.0,), 1, "initial")
    assert learner.trained_on == 2 and len(learner.demonstrations) == 2
    # the model is the one trained on what is left: the same decisions as a learner fitted on it
    fresh = CBALearner(retrain_every=1, seed=0)
    fresh._demos = list(learner.demonstrations)
    fresh.retrain()
    for x in ([0.2], [1.4], [3.0]):
        assert fresh.decide(x).to_dict() == learner.decide(x).to_dict()
    assert loop.in_initial_phase  # a withdrawn initial demonstration reopens the start
    assert loop.step([2.5], 0).source == "initial"
    assert not loop.in_initial_phase
    loop.withdraw(), loop.withdraw(), loop.withdraw()
    assert learner.model is None and learner.demonstrations == ()
    assert loop.withdraw() is None


def test_a_withdrawn_model_is_never_one_trained_on_the_withdrawn_label():
    learner = CBALearner(retrain_every=10, seed=0).fit([[0.0], [1.0], [2.0], [3.0]], [0, 0, 1, 1])
    loop = Algorithm2(learner)
    learner.demonstrate([4.0], 1, source="teacher", retrain=False)  # not trained on yet
    before = learner.model
    loop.withdraw()
    assert learner.model is before  # nothing to retrain: the model never saw it


def cartpole_session(path, frames=60, withdraw_at=(), seed=3):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  initial_demos=5, retrain_every=1, seed=0)
    env.reset(seed=seed)
    withdrawn = []
    for i in range(frames):
        if i in withdraw_at:
            withdrawn.append(env.withdraw())
        *_, terminated, truncated, info = env.step(1 if i % 7 == 3 else None)
        if terminated or truncated:
            env.reset()
    n = len(env.learner.demonstrations)
    env.close()
    return withdrawn, n


def test_withdraw_is_recorded_and_the_replay_applies_it(tmp_path):
    path = tmp_path / "w.jsonl"
    withdrawn, n = cartpole_session(path, withdraw_at=(3, 20, 21, 40))
    assert all(d is not None for d in withdrawn)
    records = [r for r in read_recording(path).records if r["type"] == "withdraw"]
    assert len(records) == 4 and records[0]["source"] == "initial"
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches) == (60, 0), result.detail
    steps = list(Replay(path))
    with_events = [s for s in steps if s.events]
    assert [s.index for s in with_events] == [3, 20, 21, 40]  # each frame holds the undo made before it
    assert all([e["type"] for e in s.events] == ["withdraw"] for s in with_events)
    assert len(recording_demonstrations(path).actions) == n
    # resume: the continued learner holds the same training set as the live one had
    w = resume(path, teacher=ScriptedTeacher(cartpole_expert))
    assert len(w.learner.demonstrations) == n
    w.withdraw()
    w.step(0)
    n = len(w.learner.demonstrations)
    w.close()
    assert check_recording(path).mismatches == 0
    assert len(recording_demonstrations(path).actions) == n


def test_the_same_session_without_the_withdraw_record_does_not_replay(tmp_path):
    path = tmp_path / "w.jsonl"
    cartpole_session(path, withdraw_at=(30,))
    lines = path.read_text().splitlines()
    broken = tmp_path / "broken.jsonl"
    broken.write_text("\n".join(line for line in lines if '"type":"withdraw"' not in line) + "\n")
    assert check_recording(broken).mismatches > 0  # the record is what keeps the replay exact


def test_a_bad_withdraw_record_is_an_error_naming_the_line(tmp_path):
    path = tmp_path / "w.jsonl"
    cartpole_session(path, frames=12, withdraw_at=(8,))
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if '"type":"withdraw"' in line)
    for bad, words in (("x", "demonstrations must be an integer"), (99, "the recording says 100")):
        rec = json.loads(lines[i])
        rec["demonstrations"] = bad
        copy = tmp_path / f"bad-{bad}.jsonl"
        copy.write_text("\n".join([*lines[:i], json.dumps(rec), *lines[i + 1:]]) + "\n")
        with pytest.raises(RecordingError, match=f"{copy}:{i + 1}: withdraw: .*{words}"):
            list(Replay(copy))
        result = check_recording(copy)
        assert result.mismatches == 1 and words in result.detail


def test_record_event_refuses_the_withdraw_type(tmp_path):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), record=tmp_path / "r.jsonl")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="record type of its own"):
        env.record_event("withdraw", demonstrations=0)
    assert env.withdraw() is None  # nothing to take back: nothing recorded
    env.close()
    assert [r["type"] for r in read_recording(tmp_path / "r.jsonl").records] == ["reset"]
