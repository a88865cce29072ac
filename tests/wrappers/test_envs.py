"""wrappers.envs: action names, the terminal's render mode, the Discrete check, seeded evaluation episodes;
and the env checks teach shares with replay."""

from __future__ import annotations

import gymnasium as gym
import pytest
from gymnasium import spaces

import wrappers
from wrappers.envs import ACTION_MEANINGS, ENV_NOTES, action_meanings, check_teachable, env_note, evaluate_episodes, \
    view_mode
from wrappers.recording import RecordingError
from wrappers.replay import Replay, check_env_id, check_env_kwargs

GYMNASIUM_OWN = {"CartPole": "CartPole-v1", "MountainCar": "MountainCar-v0", "Acrobot": "Acrobot-v1",
                 "FrozenLake": "FrozenLake-v1", "CliffWalking": "CliffWalking-v1", "Taxi": "Taxi-v4",
                 "Blackjack": "Blackjack-v1"}


@pytest.mark.parametrize("name", sorted(GYMNASIUM_OWN))
def test_every_known_env_gets_one_name_per_action_and_a_note(name):
    env = gym.make(GYMNASIUM_OWN[name])
    names = action_meanings(env)
    assert names == ACTION_MEANINGS[name] and len(names) == env.action_space.n
    assert env_note(env) == ENV_NOTES[name] and len(ENV_NOTES[name]) <= 78


class _Published(gym.Env):
    action_space = spaces.Discrete(2)
    observation_space = spaces.Discrete(2)

    def __init__(self, meanings):
        self._meanings = meanings

    def get_action_meanings(self):
        return self._meanings


def test_an_env_s_own_names_come_first_and_wrong_ones_are_not_taken():
    assert action_meanings(_Published(["NOOP", "FIRE"])) == ("NOOP", "FIRE")
    assert action_meanings(_Published(["NOOP"])) is None  # one name for two actions
    assert action_meanings(_Published([1, 2])) is None
    highway = gym.make(wrappers.ENV_ID)
    assert action_meanings(highway) == ("forward", "left", "right")  # unwrapped.action_names
    assert action_meanings(gym.make("MountainCarContinuous-v0")) is None  # not Discrete
    assert env_note(highway) is None


def test_the_terminal_shows_ansi_where_there_is_one_else_rgb():
    assert [view_mode(i) for i in ("FrozenLake-v1", "Taxi-v4", "CartPole-v1", wrappers.ENV_ID)] == [
        "ansi", "ansi", "rgb_array", "ansi"]


def test_only_discrete_actions_are_teachable():
    check_teachable(gym.make("CartPole-v1"))
    with pytest.raises(TypeError, match=r"^Acrobot has the action space|^MountainCarContinuous-v0 has the action "):
        check_teachable(gym.make("MountainCarContinuous-v0"), "MountainCarContinuous-v0")


def test_evaluation_episodes_are_seeded_and_capped():
    def policy(obs, info):
        return int(obs[2] > 0)

    a = evaluate_episodes("CartPole-v1", policy, episodes=4)
    assert a == evaluate_episodes("CartPole-v1", policy, episodes=4)  # the same seeds, the same returns
    assert a["seeds"] == [10000, 10001, 10002, 10003] and a["episodes"] == 4
    assert a["mean_return"] == pytest.approx(sum(a["returns"]) / 4) and a["lengths"] == [int(r) for r in a["returns"]]
    capped = evaluate_episodes("CartPole-v1", policy, episodes=2, steps=10)
    assert capped["lengths"] == [10, 10] and capped["ended"] == 0
    other = evaluate_episodes("CartPole-v1", policy, episodes=4, seed=0)
    assert other["seeds"] == [0, 1, 2, 3]
    with pytest.raises(ValueError, match="episodes must be an integer >= 1"):
        evaluate_episodes("CartPole-v1", policy, episodes=0)


def test_env_checks_shared_by_teach_and_replay():
    assert check_env_id("FrozenLake-v1") == "FrozenLake-v1"
    with pytest.raises(RecordingError, match="is not a registered env"):
        check_env_id("NoSuchEnv-v0", "--env")
    with pytest.raises(RecordingError, match="names a module to import"):
        check_env_id("os:Env-v0")
    assert check_env_kwargs(None) == {}
    with pytest.raises(RecordingError, match="could name Python code"):
        check_env_kwargs({"deep": [{"x": "highway_env.vehicle.behavior.IDMVehicle"}]})
    # highway-env imports whatever precedes a string's last ".", so every such shape is refused
    for text in ("this.x ", " this.x", "this .x", "this.x.", "1mod.X", "evil-mod.X", "this.x\t", "os:getcwd"):
        with pytest.raises(RecordingError, match="could name Python code"):
            check_env_kwargs({"config": {"other_vehicles_type": text}})
    with pytest.raises(RecordingError, match="key 'a.b' must be a string"):
        check_env_kwargs({"a.b": 1})
    assert check_env_kwargs({"x": "0.5", "y": "-1e-3", "z": "plain words"}) == {"x": "0.5", "y": "-1e-3",
                                                                            "z": "plain words"}


def test_a_recorded_env_setting_never_imports_a_module(tmp_path, monkeypatch):
    """A header naming a module in highway-env's vehicle type is refused before anything is imported."""
    import json
    import sys

    from wrappers.replay import check_recording

    (tmp_path / "cba_probe_module.py").write_text("IMPORTED = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    path = tmp_path / "hostile.jsonl"
    header = {"type": "header", "schema": 1, "env": {"id": "highway-fast-v0", "kwargs": {
        "config": {"other_vehicles_type": "cba_probe_module.x "}}}}  # the space got past a pattern once
    path.write_text(json.dumps(header) + "\n")
    with pytest.raises(RecordingError, match="could name Python code"):
        check_recording(path)
    assert "cba_probe_module" not in sys.modules


def test_a_replay_takes_no_render_mode_from_the_file(tmp_path):
    """The file's env kwargs may not choose how the replay shows the env (a window, say)."""
    import json

    from wrappers import ConfidenceBasedAutonomy
    from wrappers.replay import Replay

    path = tmp_path / "frozen.jsonl"
    w = ConfidenceBasedAutonomy(gym.make("FrozenLake-v1"), None, record=path)
    w.reset(seed=0)
    w.step(0)
    w.close()
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header["env"]["kwargs"] = {"render_mode": "human"}
    path.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    replay = Replay(path)
    assert replay.wrapper.unwrapped.render_mode is None
    replay.wrapper.close()


def test_a_replay_chooses_the_view_of_its_env(tmp_path):
    from wrappers import ConfidenceBasedAutonomy

    for env_id, kind in (("CartPole-v1", "ndarray"), ("FrozenLake-v1", "str")):
        path = tmp_path / f"{env_id}.jsonl"
        w = ConfidenceBasedAutonomy(gym.make(env_id), None, record=path)
        w.reset(seed=0)
        w.step(0)
        w.close()
        replay = Replay(path, render_mode="auto")
        list(replay)
        assert type(replay.render()).__name__ == kind
        replay.wrapper.close()
