"""Recordings as a hostile user writes them: nothing in a file runs code, every bad field is a clean
error naming file and line, a teacher that raises loses no frame, and the wrapper refuses to step
past the end of an episode."""

from __future__ import annotations

import json
import sys

import gymnasium as gym
import hypothesis.strategies as st
import pytest
from gymnasium.error import ResetNeeded
from hypothesis import HealthCheck, given, settings

from cba import CBALearner
from wrappers.recording import RecordingError, read_recording
from wrappers import ConfidenceBasedAutonomy, Replay, ScriptedTeacher, cartpole_expert, check_recording, resume

TRACE_MODULE = "cba_hostile_trace_module"


def teach(path, steps=40, **options):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  initial_demos=8, retrain_every=5, seed=1, **options)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset()
    env.close()
    return path


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    path = teach(tmp_path_factory.mktemp("hostile") / "cartpole.jsonl")
    return path.read_bytes()


def with_header(tmp_path, original, edit, name="edited.jsonl"):
    lines = original.split(b"\n")
    header = json.loads(lines[0])
    edit(header)
    path = tmp_path / name
    path.write_bytes(b"\n".join([json.dumps(header).encode(), *lines[1:]]))
    return path


@pytest.fixture
def trace(tmp_path, monkeypatch):
    """A module that leaves a file behind when it is imported (a hostile env id or kwarg names it)."""
    out = tmp_path / "trace"
    (tmp_path / f"{TRACE_MODULE}.py").write_text(
        f"open({str(out)!r}, 'w').write('imported')\n"
        "import gymnasium\nclass Env(gymnasium.Env):\n    pass\nVehicle = Env\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield out
    sys.modules.pop(TRACE_MODULE, None)


def loaders(path):
    """Every way a recording is loaded: replay, check, resume."""
    return [lambda: list(Replay(path)), lambda: check_recording(path), lambda: resume(path).close()]


def hostile_headers(trace):
    writer = {"X": [[1.0]], "y": [1.0], "f": str(trace)}
    return {
        "policy-writes-a-file": lambda h: h["learner"].update(
            policy={"class": "sklearn.datasets.dump_svmlight_file", "params": writer}),
        "policy-runs-a-script": lambda h: h["learner"].update(
            policy={"class": "sklearn.utils._testing.assert_run_python_script_without_output",
                    "params": {"source_code": f"open({str(trace)!r}, 'w').write('ran')"}}),
        "env-id-imports-a-module": lambda h: h["env"].update(id=f"{TRACE_MODULE}:Env"),
        "env-kwarg-names-a-class": lambda h: h["env"].update(
            id="highway-v0", kwargs={"config": {"other_vehicles_type": f"{TRACE_MODULE}.Vehicle"}}),
        "learner-state-is-a-path": lambda h: h.update(learner_state=str(trace.parent / "learner.json")),
    }


@pytest.mark.parametrize("case", ["policy-writes-a-file", "policy-runs-a-script", "env-id-imports-a-module",
                                  "env-kwarg-names-a-class", "learner-state-is-a-path"])
def test_a_hostile_header_runs_nothing(tmp_path, original, trace, case):
    # a saved learner beside it that would write the trace if it were ever loaded
    hostile = CBALearner().fit([[0.0] * 4, [1.0] * 4], [0, 1]).to_dict()
    hostile["config"]["policy"] = {"class": "sklearn.datasets.dump_svmlight_file",
                                   "params": {"X": [[1.0]], "y": [1.0], "f": str(trace)}}
    (tmp_path / "learner.json").write_text(json.dumps(hostile))
    path = with_header(tmp_path, original, hostile_headers(trace)[case])
    before = path.read_bytes()
    for load in loaders(path):
        with pytest.raises(ValueError, match=f"^{path}:1: "):
            load()
    assert not trace.exists(), "loading the recording ran code"
    assert TRACE_MODULE not in sys.modules
    assert path.read_bytes() == before


@pytest.mark.parametrize("edit, message", [
    (lambda h: h["env"].update(id="NoSuchEnv-v9"), "'NoSuchEnv-v9' is not a registered env"),
    (lambda h: h["env"].update(id=7), "env.id must be a string"),
    (lambda h: h.update(env="CartPole-v1"), "env must be an object"),
    (lambda h: h["env"].update(kwargs=[1]), "env.kwargs must be an object"),
    (lambda h: h["env"].update(kwargs={"no_such_option": 1}), "cannot be made with the recorded settings"),
    (lambda h: h["env"].update(max_episode_steps=-3), "max_episode_steps"),
    (lambda h: h.update(learner_state={"format": "cba-learner", "version": 1, "config": {},
                                       "demonstrations": [{"state": [0.0] * 4}]}),
     r"learner_state: demonstrations\[0\]: missing action, source, step"),
    (lambda h: h.update(learner_state={"format": "nope"}), "learner_state: not a saved cba learner"),
    (lambda h: h["learner"].update(retrain_every="abc"), "learner configuration: retrain_every"),
    (lambda h: h["learner"].update(autonomy=2), "autonomy must be a number in"),
    (lambda h: h.update(mode="bogus"), "mode must be one of"),
    (lambda h: h.update(initial_demos="3"), "initial_demos"),
    (lambda h: h.update(idle_action=0.5), "idle_action"),
    (lambda h: h.update(seed=-4), "seed"),
    (lambda h: h.update(learner=[]), "learner must be an object"),
    (lambda h: h.pop("learner"), r"the header has no learner settings \(learner\)"),
])
def test_a_bad_header_field_is_one_error_naming_the_file_and_line_1(tmp_path, original, edit, message):
    path = with_header(tmp_path, original, edit)
    with pytest.raises(RecordingError, match=f"^{path}:1: .*{message}"):
        Replay(path)


def frames_edited(tmp_path, original, index, edit):
    lines = original.split(b"\n")
    frame_lines = [i for i, raw in enumerate(lines) if raw and json.loads(raw).get("type") == "frame"]
    rec = json.loads(lines[frame_lines[index]])
    edit(rec)
    lines[frame_lines[index]] = json.dumps(rec).encode()
    path = tmp_path / "frames.jsonl"
    path.write_bytes(b"\n".join(lines))
    return path, frame_lines[index] + 1


@pytest.mark.parametrize("edit, message", [
    (lambda r: r.update(key=99, key_from="step"), "step\\(\\) action 99 is not an action"),
    (lambda r: r.update(key="left", key_from="step"), "is not an action"),
    (lambda r: r.update(key_from="elsewhere"), "key_from"),
    (lambda r: r.update(model={"trained_on": 10**6}), "model.trained_on"),
    (lambda r: r.update(model={"trained_on": 3, "components": {"0": "many"}}), "model.components"),
    (lambda r: r.update(model="x"), "model: must be an object"),
    (lambda r: r.update(autonomy="high"), "autonomy"),
    (lambda r: r.update(decision=[1, 2]), "decision must be an object"),
])
def test_a_bad_frame_field_names_file_and_line(tmp_path, original, edit, message):
    path, line = frames_edited(tmp_path, original, 20, edit)
    with pytest.raises(RecordingError, match=f"^{path}:{line}: frame 20: .*{message}"):
        list(Replay(path))
    result = check_recording(path)
    assert result.mismatches == 1 and result.first_mismatch == 20 and result.line == line
    assert f"{path}:{line}" in result.detail and result.frames_checked == 20


# -- a teacher that raises loses no frame -------------------------------------------------------

class Flaky(ScriptedTeacher):
    """The CartPole expert whose correct() raises on its n-th call."""

    def __init__(self, n):
        super().__init__(cartpole_expert)
        self.n, self.calls = n, 0

    def correct(self, obs, action_taken, next_obs, info):
        self.calls += 1
        if self.calls == self.n:
            raise RuntimeError("the teacher fell over")
        return super().correct(obs, action_taken, next_obs, info)


def test_a_teacher_whose_correct_raises_loses_no_frame(tmp_path):
    path = tmp_path / "flaky.jsonl"
    teacher = Flaky(3)
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), teacher, record=path, method="cd", autonomy=1.0, seed=0)
    env.learner.fit([[0, 0, -0.1, 0], [0, 0, 0.1, 0]], [0, 1])
    env.reset(seed=0)
    steps = raised = 0
    while steps < 20:
        try:
            _, _, terminated, truncated, _ = env.step()
        except RuntimeError:
            raised += 1
        steps += 1
        if env.last_info is not None and steps == 20:
            break
    env.close()
    assert raised == 1 and teacher.calls >= 3
    assert len(read_recording(path).frames) == 20
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches) == (20, 0), result.detail


# -- the episode's end ------------------------------------------------------------------------------

def test_stepping_after_the_episode_ended_is_refused_until_reset():
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(lambda obs: 1), seed=0)
    env.reset(seed=0)
    for _ in range(200):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            break
    assert terminated
    n = len(env.learner.demonstrations)
    for _ in range(2):
        with pytest.raises(ResetNeeded, match="the episode is over .*terminated=True.*call reset"):
            env.step()
        with pytest.raises(ResetNeeded):
            env.step(0)
    assert len(env.learner.demonstrations) == n
    env.reset(seed=1)
    env.step()
    assert len(env.learner.demonstrations) == n + 1


# -- property: any JSON value in any field, any bytes -------------------------------------------

JSON = st.recursive(st.none() | st.booleans() | st.integers(-10**20, 10**20) | st.floats(allow_nan=True)
                    | st.text(max_size=8), lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=5), inner, max_size=3), max_leaves=6)


def _paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value[:2]):
            yield from _paths(v, prefix + (i,))


@pytest.fixture(scope="module")
def short_recording(tmp_path_factory):
    path = teach(tmp_path_factory.mktemp("prop") / "short.jsonl", steps=14)
    lines = [json.loads(raw) for raw in path.read_bytes().split(b"\n") if raw]
    fields = [(i, p) for i, obj in enumerate(lines) for p in _paths(obj) if p]
    return lines, fields


def replay_or_clean_error(path):
    """Replay ``path`` fully; the only error allowed is a ValueError that names the file."""
    try:
        for _ in Replay(path):
            pass
    except ValueError as e:
        assert str(path) in str(e), e
    try:
        result = check_recording(path)
    except ValueError as e:
        assert str(path) in str(e), e
    else:
        assert result.mismatches == 0 or result.detail


@settings(max_examples=int(__import__("os").environ.get("FUZZ", 120)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_value_in_any_field_replays_or_names_the_file(tmp_path, short_recording, data):
    lines, fields = short_recording
    doc = json.loads(json.dumps(lines))
    line, where = data.draw(st.sampled_from(fields))
    target = doc[line]
    for k in where[:-1]:
        target = target[k]
    target[where[-1]] = data.draw(JSON)
    path = tmp_path / "fuzz.jsonl"
    path.write_text("".join(json.dumps(obj) + "\n" for obj in doc))
    before = path.read_bytes()
    replay_or_clean_error(path)
    assert path.read_bytes() == before


@settings(max_examples=int(__import__("os").environ.get("FUZZ", 60)), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 10**6), junk=st.binary(max_size=40))
def test_any_bytes_spliced_in_replay_or_name_the_file(tmp_path, original, cut, junk):
    at = cut % (len(original) + 1)
    path = tmp_path / "bytes.jsonl"
    path.write_bytes(original[:at] + junk + original[at:])
    before = path.read_bytes()
    replay_or_clean_error(path)
    assert path.read_bytes() == before


# -- numbers no float holds, and frames after an episode's end ----------------------------------

@pytest.mark.parametrize("edit", [
    lambda r: r["decision"].update(confidence=10**400) if r.get("decision") else r.update(state=[10**400] * 4),
    lambda r: r.update(state=[10**400, 0, 0, 0]),
    lambda r: r.update(key=10**400, key_from="step"),
])
def test_integers_too_large_for_a_float_end_cleanly(tmp_path, original, edit):
    lines = original.split(b"\n")
    frames = [i for i, raw in enumerate(lines) if raw and json.loads(raw).get("type") == "frame"]
    rec = json.loads(lines[frames[15]])
    edit(rec)
    lines[frames[15]] = json.dumps(rec).encode()
    path = tmp_path / "big.jsonl"
    path.write_bytes(b"\n".join(lines))
    replay_or_clean_error(path)
    result = check_recording(path)
    assert result.mismatches >= 1 and result.first_mismatch == 15


def test_a_frame_after_the_episode_ended_without_a_reset_is_a_clean_error(tmp_path):
    path = tmp_path / "end.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(lambda o: 1), record=path, seed=0)
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            break
    env.close()
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines + [lines[-1]]) + "\n")  # one more frame, no reset before it
    with pytest.raises(RecordingError, match="follows the end of an episode without a reset record"):
        list(Replay(path))
    assert check_recording(path).mismatches == 1
