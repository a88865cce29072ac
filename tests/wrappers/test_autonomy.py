"""`wrappers.ConfidenceBasedAutonomy` step by step on a tiny fake env: routing, info, spaces, bad input."""

from __future__ import annotations

import copy
import math
import re
import warnings

import gymnasium as gym

from cba import CBALearner
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env

import wrappers.autonomy
from wrappers.recording import read_recording
from wrappers.replay import check_recording
from wrappers import STEP_SOURCES, ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

INFO_KEYS = {"source", "action", "confidence", "distance", "confidence_threshold", "distance_threshold", "asked",
             "counted_as", "decision"}


class FakeEnv(gym.Env):
    """Observations walk along a line (``[t/10, 0]``); an injectable ``step_fn(env, action)`` overrides step."""

    metadata = {"render_modes": []}

    def __init__(self, observation_space=None, n_actions=3, step_fn=None, obs_fn=None, reset_fn=None):
        self.observation_space = observation_space or spaces.Box(-10.0, 10.0, (2,), np.float64)
        self.action_space = spaces.Discrete(n_actions)
        self.step_fn, self.obs_fn, self.reset_fn = step_fn, obs_fn, reset_fn
        self.executed = []
        self.t = 0

    def obs(self):
        if self.obs_fn is not None:
            return self.obs_fn(self)
        return np.array([self.t / 10.0, 0.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        if self.reset_fn is not None:
            return self.reset_fn(self)
        return self.obs(), {}

    def step(self, action):
        self.executed.append(int(action))
        self.t += 1
        if self.step_fn is not None:
            return self.step_fn(self, action)
        return self.obs(), 1.0, False, False, {}


class Recorder:
    """A teacher that answers from a list and remembers every call; ``correct`` answers from another."""

    def __init__(self, answers=(), corrections=None):
        self.answers = list(answers)
        self.corrections = None if corrections is None else list(corrections)
        self.calls, self.correct_calls = [], []

    def __call__(self, obs, info):
        self.calls.append(np.array(obs))
        return self.answers.pop(0) if self.answers else None

    def correct(self, obs, action_taken, next_obs, info):
        self.correct_calls.append((np.array(obs), action_taken, np.array(next_obs)))
        if self.corrections is None:
            return None
        return self.corrections.pop(0) if self.corrections else None


def trained(env, action=0):
    """Give the learner a model that answers ``action`` near the fake env's states (and 1 far away)."""
    env.learner.fit([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.3, 0.0], [5.0, 5.0], [5.1, 5.0], [5.2, 5.0], [5.3, 5.0]],
            [action] * 4 + [1] * 4)
    return env


def make(method="cba", teacher=None, autonomy=0.5, env=None, **kw):
    return ConfidenceBasedAutonomy(env or FakeEnv(), teacher, method=method, autonomy=autonomy, **kw)


# -- who acts, what a key means -------------------------------------------------------------------

ROUTING = [
    # method, autonomy (1: acts, 0: asks), key, source, counted_as, executed ("agent" = the agent's action 0)
    ("cba", 1.0, None, "agent", None, "agent"),
    ("cba", 1.0, 2, "correction", "corrective", "agent"),
    ("cd", 1.0, 2, "correction", "corrective", "agent"),
    ("ce_m", 1.0, 2, "agent", "ignored", "agent"),
    ("ce_s", 1.0, 2, "agent", "ignored", "agent"),
    ("tg", 1.0, 2, "teacher", "teacher", 2),
    ("tg", 1.0, None, "agent", None, "agent"),
    ("cba", 0.0, 2, "demonstration", "requested", 2),
    ("ce_m", 0.0, 2, "demonstration", "requested", 2),
    ("tg", 0.0, 2, "demonstration", "requested", 2),
]


@pytest.mark.parametrize("method,autonomy,key,source,counted,executed", ROUTING)
def test_routing_of_a_key(method, autonomy, key, source, counted, executed):
    env = trained(make(method, autonomy=autonomy))
    env.reset(seed=0)
    state = env.last_obs.tolist()
    n = len(env.learner.demonstrations)
    _, _, _, _, info = env.step(key)
    cba = info["cba"]
    assert set(cba) == INFO_KEYS
    assert (cba["source"], cba["counted_as"]) == (source, counted)
    assert cba["asked"] is (autonomy == 0.0)
    expected = cba["decision"].action if executed == "agent" else executed
    assert cba["action"] == expected == env.unwrapped.executed[-1]
    if counted in ("corrective", "teacher", "requested"):
        demo = env.learner.demonstrations[-1]
        assert (demo.source, demo.action, list(demo.state)) == (counted, key, state)
        assert len(env.learner.demonstrations) == n + 1
    else:
        assert len(env.learner.demonstrations) == n


def test_a_key_after_an_autonomous_step_corrects_that_steps_state_and_the_agent_acts_on():
    env = trained(make("cba", autonomy=1.0))
    first, _ = env.reset(seed=0)
    env.step()  # the agent acts on its own at `first`
    _, _, _, _, info = env.step(2)  # the key, seen while that action ran
    assert env.learner.demonstrations[-1].state == tuple(first.tolist())  # s_c: the previous decision's state
    assert env.learner.demonstrations[-1].source == "corrective" and env.learner.demonstrations[-1].action == 2
    # the key is used up: the agent decided the current state and its own action ran
    assert info["cba"]["decision"].action == 0 and env.unwrapped.executed == [0, 0]
    assert info["cba"]["source"] == "correction"


@pytest.mark.parametrize("method", ["ce_m", "ce_s"])
def test_a_key_after_an_autonomous_step_is_ignored_by_methods_without_corrections(method):
    env = trained(make(method, autonomy=1.0))
    env.reset(seed=0)
    env.step()
    n = len(env.learner.demonstrations)
    _, _, _, _, info = env.step(2)
    assert len(env.learner.demonstrations) == n and info["cba"]["counted_as"] == "ignored"


def test_info_carries_the_decision_numbers():
    env = trained(make("cba", autonomy=0.5))
    env.reset(seed=0)
    _, _, _, _, info = env.step(0)
    d, cba = info["cba"]["decision"], info["cba"]
    assert (cba["confidence"], cba["distance"], cba["confidence_threshold"], cba["distance_threshold"]) == (
        d.confidence, d.distance, d.confidence_threshold, d.distance_threshold)
    assert cba["asked"] == d.asks and cba["source"] in STEP_SOURCES


# -- asking, waiting ------------------------------------------------------------------------------

def test_no_answer_waits_without_stepping_the_env():
    teacher = Recorder(answers=[None, None, 2])
    env = make("cba", teacher)
    obs0, _ = env.reset(seed=0)
    for _ in range(2):
        obs, reward, terminated, truncated, info = env.step()
        assert info["cba"]["source"] == "waiting" and info["cba"]["counted_as"] == "waiting"
        assert info["cba"]["action"] is None and info["cba"]["asked"] is True
        assert (reward, terminated, truncated) == (0.0, False, False)
        assert np.array_equal(obs, obs0) and obs is not obs0  # the same observation, a new object
    assert env.unwrapped.executed == [] and env.learner.timestep == 2
    _, _, _, _, info = env.step()
    assert info["cba"]["source"] == "demonstration" and env.unwrapped.executed == [2]
    assert len(teacher.calls) == 3 and env.learner.demonstrations[-1].source == "requested"


def test_no_teacher_means_waiting_until_a_key_is_given():
    env = make("cba")
    env.reset(seed=0)
    assert env.step()[4]["cba"]["source"] == "waiting"
    assert env.step(1)[4]["cba"]["source"] == "demonstration"


def test_the_teacher_sees_the_raw_observation_and_the_last_info():
    seen = []
    env = make("cba", lambda obs, info: seen.append((obs, info)) or 1,
               env=FakeEnv(step_fn=lambda e, a: (e.obs(), 0.0, False, False, {"lane": e.t})))
    env.reset(seed=0)
    env.step()
    env.step()
    assert seen[1][1] == {"lane": 1} and isinstance(seen[0][0], np.ndarray)


# -- the corrector hook ---------------------------------------------------------------------------

@pytest.mark.parametrize("method,counted,source", [("cba", "corrective", "correction"),
                                                    ("cd", "corrective", "correction"), ("tg", "teacher", "teacher")])
def test_correct_is_called_after_an_autonomous_step(method, counted, source):
    teacher = Recorder(corrections=[2])
    env = trained(make(method, teacher, autonomy=1.0))
    obs0, _ = env.reset(seed=0)
    obs1, _, _, _, info = env.step()
    (seen_obs, taken, seen_next), = teacher.correct_calls
    assert seen_obs.tolist() == obs0.tolist() and seen_next.tolist() == obs1.tolist() and taken == 0
    assert env.unwrapped.executed == [0]  # the agent's action ran
    assert (info["cba"]["counted_as"], info["cba"]["source"]) == (counted, source)
    demo = env.learner.demonstrations[-1]
    assert (demo.source, demo.action, list(demo.state)) == (counted, 2, obs0.tolist())


@pytest.mark.parametrize("method", ["ce_m", "ce_s"])
def test_correct_is_not_called_by_methods_without_corrections(method):
    teacher = Recorder(corrections=[2])
    env = trained(make(method, teacher, autonomy=1.0))
    env.reset(seed=0)
    env.step()
    assert teacher.correct_calls == []


def test_correct_is_not_called_when_a_key_was_given_or_the_agent_asked():
    teacher = Recorder(answers=[1], corrections=[2, 2])
    env = trained(make("cba", teacher, autonomy=1.0))
    env.reset(seed=0)
    env.step(1)
    env.learner.autonomy = 0.0
    env.step()
    assert teacher.correct_calls == [] and len(teacher.calls) == 1


# -- the initial phase ----------------------------------------------------------------------------

def test_initial_phase_demonstrates_then_decides():
    teacher = Recorder(answers=[2, None])
    env = make("cba", teacher, initial_demos=3, idle_action=1)
    env.reset(seed=0)
    sources = []
    for key in (None, None, 0):
        _, _, _, _, info = env.step(key)
        sources.append((info["cba"]["source"], info["cba"]["counted_as"], info["cba"]["decision"],
                        info["cba"]["asked"], info["cba"]["confidence"]))
    assert sources == [("initial", "initial", None, False, None)] * 3
    assert env.unwrapped.executed == [2, 1, 0]  # the teacher's answer, idle for None, the given key
    assert [d.action for d in env.learner.demonstrations] == [2, 1, 0]
    assert env.learner.trained_on == 3 and not env.in_initial_phase  # retrained when the phase ended
    _, _, _, _, info = env.step(1)
    assert info["cba"]["decision"] is not None


def test_initial_phase_without_teacher_uses_action_0():
    env = make("cba", initial_demos=2)
    env.reset(seed=0)
    env.step()
    env.step()
    assert env.unwrapped.executed == [0, 0] and env.learner.demonstration_counts()["initial"] == 2


# -- actions that take several steps (action_complete) --------------------------------------------

def multi_step_env(length=3):
    """Each action runs ``length`` env steps; ``info["action_complete"]`` says when it is done."""

    def step(e, action):
        e.phase = getattr(e, "phase", 0) + 1
        done = e.phase >= length
        if done:
            e.phase = 0
        return e.obs(), 1.0, False, False, {"action_complete": done}

    return FakeEnv(step_fn=step)


def test_no_decision_while_an_action_runs():
    env = trained(make("cba", autonomy=1.0, env=multi_step_env(3)))
    env.reset(seed=0)
    decisions = [env.step()[4]["cba"]["decision"] is not None for _ in range(6)]
    assert decisions == [True, False, False, True, False, False]
    assert env.learner.timestep == 2 and env.unwrapped.executed == [0] * 6


@pytest.mark.parametrize("method,counted", [("cba", "corrective"), ("cd", "corrective"), ("ce_m", "ignored"),
                                            ("tg", "teacher")])
def test_a_key_while_an_autonomous_action_runs(method, counted):
    env = trained(make(method, autonomy=1.0, env=multi_step_env(3)))
    env.reset(seed=0)
    decided_on = env.last_obs.tolist()
    env.step()
    now = env.last_obs.tolist()
    _, _, _, _, info = env.step(2)
    assert info["cba"]["decision"] is None and info["cba"]["counted_as"] == counted
    assert env.unwrapped.executed == [0, 0]  # the running action continues
    if counted == "corrective":  # the state of the decision, not the current one
        assert list(env.learner.demonstrations[-1].state) == decided_on
    elif counted == "teacher":
        assert list(env.learner.demonstrations[-1].state) == now


def test_a_key_while_a_demonstrated_action_runs_is_ignored_except_tg():
    env = trained(make("cba", autonomy=0.0, env=multi_step_env(2)))
    env.reset(seed=0)
    env.step(2)
    n = len(env.learner.demonstrations)
    info = env.step(1)[4]
    assert info["cba"]["counted_as"] == "ignored" and info["cba"]["source"] == "demonstration"
    assert len(env.learner.demonstrations) == n and env.unwrapped.executed == [2, 2]


def test_correct_is_called_while_an_autonomous_action_runs():
    teacher = Recorder(corrections=[None, 2])
    env = trained(make("cba", teacher, autonomy=1.0, env=multi_step_env(3)))
    env.reset(seed=0)
    decided_on = env.last_obs.tolist()
    env.step()
    info = env.step()[4]
    assert len(teacher.correct_calls) == 2 and info["cba"]["counted_as"] == "corrective"
    assert list(env.learner.demonstrations[-1].state) == decided_on


# -- observations ---------------------------------------------------------------------------------

OBS_SPACES = [
    (spaces.Box(-1.0, 1.0, (2, 3)), lambda e: np.arange(6.0).reshape(2, 3) / 10, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]),
    (spaces.Discrete(4), lambda e: 2, [0.0, 0.0, 1.0, 0.0]),
    (spaces.Discrete(3, start=5), lambda e: 6, [0.0, 1.0, 0.0]),
    (spaces.Tuple((spaces.Box(-1.0, 1.0, (2,)), spaces.Discrete(3))), lambda e: (np.array([0.5, -0.5]), 1),
     [0.5, -0.5, 0.0, 1.0, 0.0]),
    (spaces.Dict({"b": spaces.Discrete(2), "a": spaces.Box(-1.0, 1.0, (1,))}),
     lambda e: {"a": np.array([0.25]), "b": 1}, [0.25, 0.0, 1.0]),
]


@pytest.mark.parametrize("space,obs_fn,flat", OBS_SPACES)
def test_observations_are_flattened(space, obs_fn, flat):
    env = make("cba", env=FakeEnv(observation_space=space, obs_fn=obs_fn))
    obs, _ = env.reset(seed=0)
    assert env.learner.cba_config["n_features"] == len(flat)
    env.step(1)
    assert list(env.learner.demonstrations[-1].state) == pytest.approx(flat)


@pytest.mark.parametrize("obs", [1.7, "1", None, 4, math.inf])
def test_a_discrete_observation_that_is_not_a_state_is_refused(obs):
    """1.7 was read as state 1; every such value is now a ValueError naming it and the space."""
    from wrappers.autonomy import observation_flattener

    with pytest.raises(ValueError, match=f"observation {re.escape(repr(obs))} is not in Discrete\\(4\\)"):
        observation_flattener(spaces.Discrete(4))(obs)
    assert observation_flattener(spaces.Discrete(4))(np.int64(3)).tolist() == [0.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize("space,discrete", [(OBS_SPACES[0][0], None), (OBS_SPACES[1][0], (0, 1, 2, 3)),
                                            (OBS_SPACES[3][0], (2, 3, 4)), (OBS_SPACES[4][0], (1, 2))])
def test_discrete_parts_of_a_tuple_or_dict_become_the_learners_discrete_features(space, discrete):
    """A Discrete space's or part's one-hot columns are the learner's discrete features (the cells
    of the distance test and of the GMM); a Box has none, and an explicit option wins."""
    obs_fn = dict((id(sp), fn) for sp, fn, _ in OBS_SPACES)[id(space)]
    env = make("cba", env=FakeEnv(observation_space=space, obs_fn=obs_fn))
    assert env.learner.options.discrete_features == discrete
    if discrete:
        env = make("cba", env=FakeEnv(observation_space=space, obs_fn=obs_fn), discrete_features=[0])
        assert env.learner.options.discrete_features == (0,)


@pytest.mark.parametrize("space", [spaces.Box(-1.0, 1.0, (3,)), spaces.Dict({"x": spaces.Box(-1.0, 1.0, (2,)),
                                                                            "d": spaces.Discrete(3)})])
def test_check_env_passes(space):
    space.seed(0)
    sample = space.sample()
    # the checker steps from the same seeded reset twice and wants the same info; this env shows one
    # state only, and a learner that retrains on a repeated state (the default) has learned between
    env = make("cba", ScriptedTeacher(lambda obs: 1),
               env=FakeEnv(observation_space=space, obs_fn=lambda e: copy.deepcopy(sample)), retrain_on_repeat=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env)


def test_check_env_passes_on_cartpole():
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env)


# -- bad input ------------------------------------------------------------------------------------

class SpaceEnv(FakeEnv):
    def __init__(self, action_space=None, observation_space=None):
        super().__init__(observation_space=observation_space)
        if action_space is not None:
            self.action_space = action_space


@pytest.mark.parametrize("action_space,name", [
    (spaces.Box(-1.0, 1.0, (1,)), "Box"),
    (spaces.MultiDiscrete([3, 3]), "MultiDiscrete"),
    (spaces.MultiBinary(2), "MultiBinary"),
])
def test_non_discrete_action_space_is_a_type_error(action_space, name):
    with pytest.raises(TypeError, match=rf"ConfidenceBasedAutonomy requires a Discrete action space, got {name}"):
        ConfidenceBasedAutonomy(SpaceEnv(action_space=action_space))


@pytest.mark.parametrize("space,name", [
    (spaces.MultiBinary(3), "MultiBinary"),
    (spaces.Text(5), "Text"),
    (spaces.Tuple((spaces.Box(-1.0, 1.0, (1,)), spaces.MultiDiscrete([2, 2]))), "MultiDiscrete"),
    (spaces.Graph(spaces.Box(-1.0, 1.0, (1,)), None), "Graph"),
])
def test_unflattenable_observation_space_is_a_type_error(space, name):
    with pytest.raises(TypeError, match=rf"ConfidenceBasedAutonomy requires a Box, Discrete.*got .*{name}"):
        ConfidenceBasedAutonomy(SpaceEnv(observation_space=space))


@pytest.mark.parametrize("kwargs,error,match", [
    ({"teacher": 3}, TypeError, "teacher must be callable"),
    ({"initial_demos": -1}, ValueError, "initial_demos must be an integer >= 0, got -1"),
    ({"initial_demos": 2.5}, ValueError, "initial_demos"),
    ({"retrain_every": 0}, ValueError, "retrain_every"),
    ({"method": "nope"}, ValueError, "unknown method"),
    ({"idle_action": 7}, ValueError, "idle_action 7 is not an action of Discrete"),
    ({"record_header": ["fps"]}, TypeError, "record_header must be a dict"),
])
def test_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        ConfidenceBasedAutonomy(FakeEnv(), **kwargs)


@pytest.mark.parametrize("action", [3, -1, True, 1.0, "1"])
def test_step_with_an_action_outside_the_space(action):
    env = make("cba")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"step\(\) action .* is not an action of Discrete\(3\)"):
        env.step(action)
    assert env.unwrapped.executed == []


def test_step_before_reset():
    with pytest.raises(ResetNeeded, match="reset"):
        make("cba").step(0)


def test_a_teacher_answer_outside_the_space_is_an_error_and_the_recording_keeps_what_was_there(tmp_path):
    path = tmp_path / "r.jsonl"
    env = make("cba", Recorder(answers=[1, 1, 7]), record=path)
    env.reset(seed=0)
    env.step()
    env.step()
    with pytest.raises(ValueError, match=r"the teacher returned 7, which|the teacher returned 7 is not an action"):
        env.step()
    rec = read_recording(path)
    assert len(rec.frames) == 2 and not rec.truncated and rec.frames[-1]["key"] == 1


def test_a_correction_outside_the_space_is_an_error_after_the_frame_is_written(tmp_path):
    path = tmp_path / "r.jsonl"
    env = trained(make("cba", Recorder(corrections=[9]), autonomy=1.0, record=path))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"teacher.correct\(\) returned 9"):
        env.step()
    assert len(read_recording(path).frames) == 1 and env.unwrapped.executed == [0]


def test_nan_in_an_observation(tmp_path):
    path = tmp_path / "r.jsonl"

    def step(e, a):
        return (np.array([np.nan, 0.0]) if e.t == 2 else e.obs()), 0.0, False, False, {}

    env = make("cba", lambda obs, info: 1, env=FakeEnv(step_fn=step), record=path)
    env.reset(seed=0)
    env.step()
    with pytest.raises(ValueError, match=r"observation from step\(\) contains NaN or inf \(flat positions \[0\]\)"):
        env.step()
    with pytest.raises(ValueError, match="NaN"):
        env.step()  # stays broken until reset
    assert len(read_recording(path).frames) == 2  # the step that produced it is recorded
    env.reset(seed=1)
    env.step()


def _raising_env(at=3):
    """An env whose ``at``-th step raises, once."""
    def step(e, a):
        if len(e.executed) == at:
            raise RuntimeError("the simulator blew up")
        return e.obs(), 1.0, False, False, {}

    return FakeEnv(step_fn=step)


def test_an_env_that_raises_in_step_needs_a_reset_and_the_recording_replays(tmp_path):
    """The env's error is raised as it is; the wrapper does not step on the old observation after it,
    and the replay meets the same error at the same frame and goes on from the reset."""
    path = tmp_path / "r.jsonl"
    env = make("cba", lambda obs, info: 1, env=_raising_env(), record=path)
    env.reset(seed=0)
    env.step()
    env.step()
    with pytest.raises(RuntimeError, match="the simulator blew up"):
        env.step()
    with pytest.raises(ValueError, match=r"the env raised RuntimeError in step\(\); reset\(\) the env"):
        env.step()
    env.reset(seed=1)
    for _ in range(4):
        env.step()
    env.close()
    frames = read_recording(path).frames
    assert len(frames) == 7 and frames[2]["info"] == {"error": "RuntimeError: the simulator blew up"}
    result = check_recording(path, make_env=_raising_env)
    assert (result.frames_checked, result.mismatches, result.stopped) == (7, 0, None)
    # an env that does not raise there is a mismatch at that frame, not a crash of the replay
    other = check_recording(path, make_env=FakeEnv)
    assert other.mismatches >= 1 and other.first_mismatch == 2 and other.stopped is None


def test_record_header_may_not_set_what_the_wrapper_writes_and_must_be_json(tmp_path):
    """The wrapper writes the fields a replay relies on; a record_header cannot replace them (a file
    its own replay would refuse, or fake versions), and a value that is not JSON is refused at once."""
    for key, value in (("learner_state", "/etc/passwd"), ("versions", {"numpy": 5}), ("seed", 3), ("env", {})):
        with pytest.raises(ValueError, match=rf"record_header\['{key}'\]: the wrapper writes this field itself"):
            make("cba", record=tmp_path / "r.jsonl", record_header={key: value})
    with pytest.raises(TypeError, match=r"record_header\['note'\] must be a JSON value"):
        make("cba", record=tmp_path / "r.jsonl", record_header={"note": print})
    with pytest.raises(TypeError, match="record_header keys must be strings"):
        make("cba", record_header={1: "x"})
    assert not (tmp_path / "r.jsonl").exists()  # nothing written by a refused wrapper
    env = make("cba", lambda obs, info: 1, record=tmp_path / "ok.jsonl",
               record_header={"made_by": "a test", "fps": np.float32(5.0), "notes": [1, "two"]})
    env.reset(seed=0)
    env.step()
    env.close()
    header = read_recording(tmp_path / "ok.jsonl").header
    assert (header["made_by"], header["fps"], header["notes"]) == ("a test", 5.0, [1, "two"])
    assert check_recording(tmp_path / "ok.jsonl", make_env=FakeEnv).mismatches == 0


def test_recording_a_wrapped_env_warns_that_the_replay_needs_make_env(tmp_path):
    """The header names the env by its id; wrappers added after gym.make are not in it."""
    base = gym.make("CartPole-v1")
    wrapped = gym.wrappers.TransformObservation(base, lambda o: o * 2, base.observation_space)
    with pytest.warns(UserWarning, match=r"names the env 'CartPole-v1' but not the wrappers around it "
                                         r"\(TransformObservation\).*make_env="):
        ConfidenceBasedAutonomy(wrapped, None, record=tmp_path / "w.jsonl")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ConfidenceBasedAutonomy(gym.wrappers.TimeLimit(gym.make("CartPole-v1"), 50), None, record=tmp_path / "t.jsonl")
        ConfidenceBasedAutonomy(wrapped, None)  # nothing recorded: nothing to say


def test_observations_that_are_not_numbers_are_refused_by_name():
    """act() and the teachers refuse what is not an observation of the space, instead of numpy's
    words or a silent guess (True as square 1, 3.5 as square 3, a complex number's real part)."""
    from wrappers.teachers import FrozenLakeExpert

    env = make("cba", lambda obs, info: 1)
    env.reset(seed=0)
    for _ in range(12):
        env.step()
    for bad in ("abc", None, [1 + 2j, 0.0], [None, 0.0]):
        with pytest.raises(ValueError, match=r"act\(\) does not fit Box.*not an array of real numbers"):
            env.act(bad)
    with pytest.raises(ValueError, match=r"act\(\) has 4 values, expected 2"):
        env.act(np.zeros((2, 2)))
    lake = ConfidenceBasedAutonomy(gym.make("FrozenLake-v1"), ScriptedTeacher(FrozenLakeExpert()), seed=0)
    lake.reset(seed=0)
    for _ in range(12):
        if lake.step()[2]:
            lake.reset(seed=0)
    with pytest.raises(ValueError, match=r"observation True is not in Discrete\(16\)"):
        lake.act(True)
    for bad in (3.5, True, "3", None):
        with pytest.raises(ValueError, match="is not a tile of the 4x4 map"):
            FrozenLakeExpert()(bad)
    assert FrozenLakeExpert()(np.int64(14)) == FrozenLakeExpert()(14)
    with pytest.raises(ValueError, match=r"a map's name: use gymnasium's MAPS\['8x8'\]"):
        FrozenLakeExpert("8x8")
    for seed in (-1, 1.5, True):
        with pytest.raises(ValueError, match="reset\\(\\) seed must be None or an integer >= 0"):
            env.reset(seed=seed)


def test_nan_at_reset():
    env = make("cba", env=FakeEnv(reset_fn=lambda e: (np.array([0.0, np.inf]), {})))
    with pytest.raises(ValueError, match=r"reset\(\) contains NaN or inf"):
        env.reset(seed=0)


def test_recording_path_must_be_new(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text("{}\n")
    with pytest.raises(FileExistsError, match="already exists"):
        make("cba", record=path)


def test_an_env_error_is_recorded_then_raised(tmp_path):
    path = tmp_path / "r.jsonl"

    def step(e, a):
        raise RuntimeError("road closed")

    env = make("cba", lambda obs, info: 1, env=FakeEnv(step_fn=step), record=path)
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="road closed"):
        env.step()
    frame, = read_recording(path).frames
    assert frame["info"] == {"error": "RuntimeError: road closed"} and frame["action"] == 1


# -- the learner's API is on the wrapper ----------------------------------------------------------

def test_the_wrapper_holds_its_learner(tmp_path):
    env = trained(make("cba", seed=3))
    assert isinstance(env.learner, CBALearner) and env.loop.learner is env.learner
    assert env.learner.act([5.1, 5.0]) == 1
    data = env.learner.to_dict()
    other = make("cba", seed=3)
    other.learner.restore(data)
    assert other.learner.decide([0.1, 0.0]) == env.learner.decide([0.1, 0.0])
    assert env.learner.cba_config["actions"] == [0, 1, 2] and env.learner.cba_config["seed"] == 3
    env.learner.save(tmp_path / "l.json")
    assert "ConfidenceBasedAutonomy" in repr(env)


def test_reset_clears_an_action_in_progress():
    env = trained(make("cba", autonomy=1.0, env=multi_step_env(5)))
    env.reset(seed=0)
    env.step()
    env.reset(seed=0)
    assert env.step()[4]["cba"]["decision"] is not None



def test_confidence_is_none_before_any_model():
    env = make("cba")
    env.reset(seed=0)
    info = env.step()[4]["cba"]
    assert info["confidence"] is None and math.isnan(info["decision"].confidence)


def test_record_event_appends_an_event_that_replays_skip(tmp_path):
    path = tmp_path / "events.jsonl"
    env = make("cba", env=gym.make("CartPole-v1"), record=path)
    env.reset(seed=0)
    env.step(0)
    env.record_event("fps", fps=2.0)
    env.step(0)
    with pytest.raises(ValueError, match="'frame' is a record type"):
        env.record_event("frame")
    env.close()
    records = read_recording(path).records
    assert [r["type"] for r in records] == ["reset", "frame", "fps", "frame"]
    assert records[2] == {"type": "fps", "frame": 1, "fps": 2.0}
    assert check_recording(path).mismatches == 0


def test_a_given_learner_is_used_and_checked():
    learner = CBALearner(method="cd", seed=4)
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), learner=learner)
    assert env.learner is learner and learner.options.n_features == 4 and env.method.name == "cd"
    with pytest.raises(ValueError, match="give a learner or learner options, not both"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), learner=CBALearner(), seed=3)
    with pytest.raises(ValueError, match="actions \\[0, 1, 2\\] are not all actions"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), learner=CBALearner(actions=3))
    with pytest.raises(ValueError, match="states of length 2"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), learner=CBALearner(n_features=2))
    with pytest.raises(TypeError, match="must be a cba.CBALearner"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), learner="gmm")


# -- the initial phase's single retrain, and a learner whose demonstrations were replaced ---------

def test_no_retrain_during_the_initial_phase_even_from_a_tg_key():
    env = make("tg", env=multi_step_env(2), initial_demos=4, retrain_every=2)
    env.reset(seed=0)
    steps = 0
    while env.in_initial_phase:
        env.step(1 if steps % 2 else None)  # a key while an initial action runs: a teacher label
        steps += 1
        assert env.in_initial_phase is False or env.learner.trained_on == 0
    # the phase ended: one retrain on everything it collected, before the first decision
    assert env.learner.trained_on == len(env.learner.demonstrations) >= 4
    decisions = [env.step()[4]["cba"]["decision"] for _ in range(2)]  # the last initial action may still run
    d = next(d for d in decisions if d is not None)
    assert d.trained_on == len(env.learner.demonstrations)


def test_restoring_fewer_demonstrations_reopens_the_initial_phase():
    env = make("cba", env=FakeEnv(), initial_demos=3)
    env.reset(seed=0)
    for _ in range(3):
        env.step(0)
    assert not env.in_initial_phase
    empty = CBALearner(method="cba").to_dict()
    env.learner.restore(empty)
    assert env.in_initial_phase


# -- bad input found by a new user's tries (2026-12-18) ------------------------------------------

@pytest.mark.parametrize("make, error, message", [
    (lambda: ConfidenceBasedAutonomy("CartPole-v1"), TypeError,
     r"wraps a gymnasium.Env \(e.g. gym.make\('CartPole-v1'\) for an id\), got str"),
    (lambda: ConfidenceBasedAutonomy(gym.make("CartPole-v1"), cartpole_expert), TypeError,
     r"cartpole_expert takes \(obs\).*wrappers.teachers.ScriptedTeacher\(cartpole_expert\)"),
    (lambda: ConfidenceBasedAutonomy(gym.make("CartPole-v1"), lambda obs, info: 0,
                                     learner=CBALearner(autonomy=1.0).fit([[0.0] * 4, [1.0] * 4], [7, 0])),
     ValueError, r"the learner was taught actions \[7\], which are not actions of the env \(\[0, 1\]\)"),
])
def test_what_the_wrapper_is_given_is_checked_when_it_is_made(make, error, message):
    with pytest.raises(error, match=message):
        make()


def test_a_folder_as_the_recording_is_a_value_error(tmp_path):
    (tmp_path / "old.jsonl").write_text("keep me\n")
    with pytest.raises(ValueError, match="it is a folder"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=tmp_path)
    assert (tmp_path / "old.jsonl").read_text() == "keep me\n"


def test_an_observation_space_without_values_is_named():
    class Empty(gym.Env):
        observation_space = spaces.Box(0.0, 1.0, (0,))
        action_space = spaces.Discrete(2)

    with pytest.raises(ValueError, match=r"the observation space Box\(\[\], \[\], \(0,\), float32\) holds no "
                                         r"values to learn from"):
        ConfidenceBasedAutonomy(Empty())


# -- what a new user of the API met (2026-12-18) ---------------------------------------------------

def test_act_takes_the_envs_own_observation():
    """``env.learner.act(obs)`` failed on a Discrete observation (a scalar, not the one-hot state);
    ``env.act(obs)`` flattens it as the learner sees it."""
    from wrappers.teachers import FrozenLakeExpert, ScriptedTeacher

    env = ConfidenceBasedAutonomy(gym.make("FrozenLake-v1", is_slippery=False), ScriptedTeacher(FrozenLakeExpert()),
                                  seed=0)
    env.reset(seed=0)
    for _ in range(30):
        _, _, term, trunc, _ = env.step()
        if term or trunc:
            env.reset(seed=0)
    assert env.act(0) == env.learner.act(np.eye(16)[0])
    with pytest.raises(ValueError, match="state must be a flat vector"):
        env.learner.act(0)


def test_a_tuple_observation_with_the_wrong_parts_is_named():
    from wrappers.autonomy import observation_flattener

    flat = observation_flattener(spaces.Tuple((spaces.Discrete(3), spaces.Box(0.0, 1.0, (2,)))))
    with pytest.raises(ValueError, match="it has 1 parts, the space 2"):
        flat((1,))
    with pytest.raises(ValueError, match="its keys are \\['a'\\], the space's \\['a', 'b'\\]"):
        observation_flattener(spaces.Dict({"a": spaces.Discrete(2), "b": spaces.Box(0.0, 1.0, (1,))}))({"a": 1})


def test_a_learner_that_does_not_know_every_action_of_the_env_is_refused_up_front():
    with pytest.raises(ValueError, match=r"the env's actions \[2\] are not among the learner's actions \[0, 1\]"):
        ConfidenceBasedAutonomy(gym.make("Acrobot-v1"), learner=CBALearner(actions=[0, 1]))


def test_recording_a_policy_a_file_cannot_name_is_refused_when_the_wrapper_is_made(tmp_path):
    from sklearn.ensemble import HistGradientBoostingClassifier

    with pytest.raises(ValueError, match="cannot record this session: cannot save a policy of class "
                                         "sklearn.ensemble.*HistGradientBoostingClassifier"):
        ConfidenceBasedAutonomy(gym.make("CartPole-v1"), policy=HistGradientBoostingClassifier(),
                                record=tmp_path / "r.jsonl")
    assert not (tmp_path / "r.jsonl").exists()


def test_a_discrete_task_asks_on_every_square_it_was_not_shown():
    """One-hot squares are all sqrt(2) apart, so the paper's distance test calls an unseen square
    familiar once tau_dist exceeds sqrt(2); with the wrapper's discrete features (familiar_cells)
    each unseen square is unfamiliar, each shown one familiar."""
    space = spaces.Discrete(6)
    seen = [0, 1, 2]
    for cells, unseen_familiar in ((True, False), (False, True)):
        env = make("cba", env=FakeEnv(observation_space=space, obs_fn=lambda e: 0), familiar_cells=cells)
        env.learner.fit(np.eye(6)[seen], [0, 1, 0])  # three squares, one each: tau_dist = 10 sqrt(2)
        flat = wrappers.autonomy.observation_flattener(space)
        decisions = {s: env.learner.decide(flat(s)) for s in range(6)}
        assert all(decisions[s].familiar for s in seen)
        assert all(decisions[s].familiar == unseen_familiar for s in range(3, 6))
        if cells:
            assert all(decisions[s].distance == math.inf for s in range(3, 6))


def test_a_large_discrete_observation_space_is_wrapped_with_its_cells():
    """Discrete(1001) failed once the wrapper passed its one-hot columns (a 1000-column cap on
    discrete_features, whose error listed all 1001 indices)."""
    env = make("cba", env=FakeEnv(observation_space=spaces.Discrete(1001), obs_fn=lambda e: 3))
    assert env.learner.options.discrete_features == tuple(range(1001))
    with pytest.raises(ValueError, match=r"distinct column indices >= 0, got \[0, 0, 1, 2, 3, 4, \.\.\.\]"):
        CBALearner(discrete_features=[0, 0, *range(1, 2000)])
