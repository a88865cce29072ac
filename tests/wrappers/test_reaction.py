"""`ConfidenceBasedAutonomy.reaction_frames`: in the initial phase a key other than the idle action
takes back the idle demonstrations made just before it without input (the frames a person's
reaction took), as recorded ``withdraw`` records that every reader applies."""

from __future__ import annotations

import re

import gymnasium as gym
import pytest

from wrappers import ConfidenceBasedAutonomy
from wrappers.export import recording_demonstrations
from wrappers.recording import read_recording
from wrappers.replay import check_recording, resume


def session(path=None, reaction_frames=2, initial_demos=20):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), record=path, initial_demos=initial_demos, seed=0)
    env.reaction_frames = reaction_frames
    env.reset(seed=1)
    return env


def sources(env):
    return [(d.action, d.source) for d in env.learner.demonstrations]


def test_a_key_takes_back_the_idle_frames_before_it_up_to_the_allowance(tmp_path):
    env = session(tmp_path / "r.jsonl")
    for _ in range(4):
        env.step(None)              # four idle demonstrations (CartPole's idle action is 0)
    env.step(1)                     # the key: the last two idle ones were the reaction's
    assert sources(env) == [(0, "initial"), (0, "initial"), (1, "initial")]
    env.step(1)                     # right after another key: nothing idle to take back
    env.step(None)
    env.step(0)                     # the idle action itself takes nothing back
    assert [a for a, _ in sources(env)] == [0, 0, 1, 1, 0, 0]
    env.step(None)
    env.step(1)                     # one idle frame before it: only that one goes
    assert [a for a, _ in sources(env)] == [0, 0, 1, 1, 0, 0, 1]
    env.close()
    rec = read_recording(tmp_path / "r.jsonl")
    withdrawn = [r for r in rec.records if r.get("type") == "withdraw"]
    assert [(r["frame"], r["demonstrations"], r["action"]) for r in withdrawn] == [(4, 3, 0), (4, 2, 0), (9, 6, 0)]
    assert check_recording(tmp_path / "r.jsonl").mismatches == 0     # the replay applies the records
    data = recording_demonstrations(tmp_path / "r.jsonl")
    assert data.actions.tolist() == [0, 0, 1, 1, 0, 0, 1]             # so does the export


def test_no_allowance_takes_nothing_back_and_an_answer_is_not_idle():
    env = session(reaction_frames=0)
    for a in (None, None, 1):
        env.step(a)
    assert [a for a, _ in sources(env)] == [0, 0, 1]
    env.close()
    # a teacher's answer is input: the frames it labelled "idle" are its own, and stay
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), lambda obs, info: 0, initial_demos=10, seed=0)
    env.reaction_frames = 3
    env.reset(seed=1)
    env.step(None), env.step(None), env.step(1)
    assert [a for a, _ in sources(env)] == [0, 0, 1]
    env.close()


def test_only_the_initial_phase_and_only_idle_demonstrations_of_this_episode_are_taken_back():
    env = session(initial_demos=3)
    env.step(None), env.step(None)
    env.reset(seed=2)               # a new episode: the last one's frames are not this key's reaction
    env.step(1)
    assert [a for a, _ in sources(env)] == [0, 0, 1]
    env.step(None)                  # past the start: the agent decides; a key now is a correction
    env.step(1)
    assert [s for _, s in sources(env)][:3] == ["initial"] * 3 and len(env.learner.demonstrations) >= 3
    env.close()
    env = session()
    env.step(None), env.step(None)
    env.withdraw()                  # the person's own undo: the count starts again
    env.step(1)
    assert [a for a, _ in sources(env)] == [0, 1]
    env.close()


def test_a_resumed_session_replays_the_records_and_starts_with_no_allowance(tmp_path):
    path = tmp_path / "r.jsonl"
    env = session(path)
    for a in (None, None, None, 1, None):
        env.step(a)
    before = sources(env)
    env.close()
    again = resume(path)
    assert sources(again) == before == [(0, "initial"), (1, "initial"), (0, "initial")]
    assert again.reaction_frames == 0   # the caller's to set (the app sets it from its frame rate)
    again.close()


def test_a_bad_allowance_is_a_clear_error():
    env = session(reaction_frames=0)
    for bad in (-1, 1.5, "2", True, None):
        with pytest.raises(ValueError, match="reaction_frames must be an integer >= 0"):
            env.reaction_frames = bad
    assert env.reaction_frames == 0
    env.close()


def test_relabelling_gives_the_reaction_frames_the_key_and_every_reader_applies_it(tmp_path):
    path = tmp_path / "l.jsonl"
    env = session(path)
    env.reaction_relabel = True
    for a in (None, None, None, 1, None, 1):
        env.step(a)
    assert sources(env) == [(0, "initial"), (1, "initial"), (1, "initial"), (1, "initial"), (1, "initial"),
                            (1, "initial")]
    states = [d.state for d in env.learner.demonstrations]
    assert len(set(states)) == 6                # the frames' own states, only their labels changed
    env.close()
    rec = read_recording(path)
    relabels = [(r["frame"], r["count"], r["action"], r["demonstrations"]) for r in rec.records
                if r.get("type") == "relabel"]
    assert relabels == [(3, 2, 1, 3), (5, 1, 1, 5)] and not any(r.get("type") == "withdraw" for r in rec.records)
    assert check_recording(path).mismatches == 0
    assert recording_demonstrations(path).actions.tolist() == [0, 1, 1, 1, 1, 1]
    again = resume(path)
    assert sources(again) == sources(env)
    again.close()


def test_a_relabel_record_the_records_do_not_allow_is_a_clear_error(tmp_path):
    import json

    from wrappers.recording import RecordingError
    from wrappers.replay import Replay

    path = tmp_path / "l.jsonl"
    env = session(path)
    env.reaction_relabel = True
    for a in (None, None, None, 1):
        env.step(a)
    env.close()
    lines = path.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if '"relabel"' in line)
    for change, words in (({"count": 9}, "count must be an integer in [1, 3]"),
                          ({"demonstrations": 7}, "the recording says 7"),
                          ({"action": 5}, "relabel:")):
        bad = tmp_path / f"bad-{len(words)}.jsonl"
        record = {**json.loads(lines[i]), **change}
        bad.write_text("\n".join([*lines[:i], json.dumps(record), *lines[i + 1:]]) + "\n")
        with pytest.raises(RecordingError, match=re.escape(words)):
            for _ in Replay(bad):
                pass
        with pytest.raises(RecordingError, match="a relabel record that the records before it do not allow"):
            recording_demonstrations(bad)


def test_relabel_is_checked_and_keeps_no_model_trained_on_the_old_labels():
    from cba import Algorithm2, CBALearner

    learner = CBALearner(retrain_every=1, seed=0, actions=2).fit([[0.0], [1.0], [2.0], [3.0]], [0, 0, 1, 1])
    loop = Algorithm2(learner)
    for bad in (-1, 5, 1.5, True):
        with pytest.raises(ValueError, match="relabel count must be an integer in"):
            loop.relabel(bad, 0)
    with pytest.raises(ValueError):
        loop.relabel(1, 7)                       # not an action of the learner
    assert [d.action for d in loop.relabel(1, 0)] == [0]
    assert learner.trained_on == 3              # the model that saw the old label is gone
    env = session(reaction_frames=0)
    for bad in (1, "yes", None):
        with pytest.raises(ValueError, match="reaction_relabel must be True or False"):
            env.reaction_relabel = bad
    with pytest.raises(ValueError, match="a record type of its own"):
        env.record_event("relabel")
    env.close()



def test_the_records_say_which_withdrawals_were_the_allowance(tmp_path):
    path = tmp_path / "u.jsonl"
    env = session(path)
    for key in (None, None, 1, None, "undo", None, None, None, 1):   # the allowance: 2, the person: 1, then 2
        env.withdraw() if key == "undo" else env.step(key)
    env.close()
    marks = [r.get("reaction", False) for r in read_recording(path).records if r.get("type") == "withdraw"]
    assert marks == [True, True, False, True, True]
    assert check_recording(path).mismatches == 0
