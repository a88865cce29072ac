"""bench/labels.py: a highway recording's labels against the teacher's rule on the states they label."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "labels.py"
SAMPLE = ROOT / "recordings" / "sample-cba.jsonl"
_spec = importlib.util.spec_from_file_location("bench_labels", SCRIPT)
labels = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(labels)


def _session(path, answer, steps=120):
    """A highway session of the wrapper (CE_M: requests, no corrections) whose teacher answers with
    ``answer(rule's action on the observation)``, recorded to ``path``."""
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher
    from wrappers.highway import FeatureDriver

    rule = FeatureDriver()
    teacher = ScriptedTeacher(lambda obs: answer(rule.rule_action(obs, 2)), corrects=False)
    env = ConfidenceBasedAutonomy(gym.make("cba/PaperHighway-v0", features="ahead", lane_change_steps=2), teacher,
                                  record=path, initial_demos=30, method="ce_m", seed=0)
    env.reset(seed=3)
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset()
    env.close()


def test_a_teacher_that_follows_the_rule_on_the_observation_never_disagrees(tmp_path):
    path = tmp_path / "rule.jsonl"
    _session(path, lambda a: a)  # the recording's own lane-change duration (2) must be the one judged by
    r = labels.audit([path])
    assert r["by_source"]["initial"]["labels"] == 30 and r["by_source"]["requested"]["labels"] > 0
    assert r["disagree"] == 0 and r["disagreement_share"] == 0.0


def test_a_teacher_that_answers_otherwise_disagrees_on_every_label(tmp_path):
    path = tmp_path / "other.jsonl"
    _session(path, lambda a: (a + 1) % 3)
    r = labels.audit([path])
    assert r["by_source"]["initial"]["labels"] == 30
    for s in r["by_source"].values():
        assert s["disagree"] == s["labels"] > 0 and s["share"] == 1.0
        assert set(s["pairs"]) <= {"0->1", "1->2", "2->0"} and sum(s["pairs"].values()) == s["labels"]
    assert r["labels"] == sum(s["labels"] for s in r["by_source"].values())


def test_the_counts_pool_the_recordings_and_follow_the_demonstrations():
    from wrappers.export import recording_demonstrations

    one, two = labels.audit([SAMPLE]), labels.audit([SAMPLE, SAMPLE])
    d = recording_demonstrations(SAMPLE)
    assert one["labels"] == len(d.actions) and two["labels"] == 2 * one["labels"]
    assert two["disagree"] == 2 * one["disagree"]
    assert {k: v["labels"] for k, v in one["by_source"].items()} == {s: d.sources.count(s) for s in set(d.sources)}


def test_the_command_line_prints_the_counts_and_refuses_bad_input_in_one_line(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT)

    r = run(str(SAMPLE), "--json")
    assert r.returncode == 0 and json.loads(r.stdout.splitlines()[-1]) == labels.audit([SAMPLE])
    r = run(str(SAMPLE))
    assert r.returncode == 0 and "not the rule's action on the state they label" in r.stdout
    other = tmp_path / "cp.jsonl"
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=other, seed=0)
    env.reset(seed=0)
    env.step()
    env.close()
    for bad, says in ((other, "is a recording of 'CartPole-v1'"), (ROOT / "README.md", "not a recording"),
                      (tmp_path / "missing.jsonl", "missing.jsonl")):
        r = run(str(bad))
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
