"""The wrapper on real tasks, through the example scripts: CartPole-v1, MountainCar-v0, highway-fast-v0.

Each test teaches on a fixed schedule (fixed seeds, no peeking at the evaluation) and then lets
the learned policy (`act`, never asking) run on other seeds.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from wrappers.recording import read_recording
from wrappers import check_recording

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def example(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cartpole_policy_keeps_the_pole_up_alone(capsys):
    cartpole = example("cartpole")
    env = cartpole.make_teaching_env(seed=0)
    asked = [cartpole.teach_episode(env, seed=episode) for episode in range(3)]
    lengths = cartpole.evaluate(env.learner.act)  # seeds 100..109, never seen while teaching
    counts = env.learner.demonstration_counts()
    print(f"CartPole: {len(env.learner.demonstrations)} demonstrations ({counts}) -> alone: {lengths}")
    assert lengths == [500] * 10
    assert counts["requested"] > 0 and counts["corrective"] > 0
    assert asked[-1][1] / asked[-1][0] < asked[0][1] / asked[0][0]  # it asks less as it learns
    assert len(env.learner.demonstrations) < sum(steps for steps, _ in asked)  # it acted alone on part of the steps


def test_mountaincar_policy_reaches_the_flag_alone():
    mountaincar = example("mountaincar")
    env = mountaincar.make_teaching_env(seed=0)
    for episode in range(4):
        mountaincar.teach_episode(env, seed=episode)
    results = mountaincar.evaluate(env.learner.act)
    print(f"MountainCar: {len(env.learner.demonstrations)} demonstrations -> alone: {results}")
    assert all(reached for _, reached in results) and len(results) == 10


def test_cartpole_example_main_records_a_replayable_session(tmp_path, capsys):
    path = tmp_path / "cartpole.jsonl"
    assert example("cartpole").main(["--episodes", "3", "--record", str(path)]) == 0
    out = capsys.readouterr().out
    assert "needed" in out and "10/10 episodes kept the pole up" in out
    rec = read_recording(path)
    assert rec.header["learner"]["policy"] == "extra-trees"  # the default, by name (a file never names code)
    result = check_recording(path)
    assert result.mismatches == 0 and result.frames_checked == len(rec.frames)


@pytest.mark.slow
def test_highway_fast_lateral_policy_beats_keeping_the_lane(tmp_path):
    highway = example("highway")
    path = tmp_path / "highway.jsonl"
    env = highway.make_teaching_env(seed=0, record=path)
    assert env.learner.cba_config["n_features"] == 25  # the 5 x 5 Kinematics observation, flattened
    requests = [highway.teach_episode(env, seed=e) for e in range(8)]
    env.close()
    learned = highway.evaluate(lambda obs: env.learner.act(obs.reshape(-1)))
    idle = highway.evaluate(lambda obs: 1)
    print(f"highway: requests per episode {requests}; learned {learned}; idle {idle}")
    assert learned[2] > idle[2]  # chooses the teacher's action more often than keeping the lane
    assert learned[1] <= idle[1]  # and crashes no more often
    assert check_recording(path).mismatches == 0
