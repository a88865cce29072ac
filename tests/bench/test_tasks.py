"""bench/tasks.py: a ``--quick`` run prints rows of the right shape; its evaluation is ``learner.act``'s.

The quick run uses tiny budgets: it checks the output, not the numbers (those are in docs/tasks.md).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "tasks.py"


def _module():
    spec = importlib.util.spec_from_file_location("bench_tasks", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


tasks = _module()


def _run(*args, timeout=900):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


ROW_KEYS = {"task", "method", "seed", "reached", "labels_to_expert", "labels", "label_sources", "return",
            "best_return", "expert_return", "target", "mistakes", "decisions", "steps", "stopped", "components",
            "curve", "wall_time_s", "cpu_time_s", "eval_time_s"}


@pytest.fixture(scope="module")
def quick():
    out = _run("--quick", "--json", "--seeds", "0,1", "--workers", "2")
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout)


@pytest.mark.slow
def test_quick_run_has_a_row_per_task_method_and_seed(quick):
    assert [t["name"] for t in quick["tasks"]] == list(tasks.TASKS)
    assert quick["methods"] == list(tasks.METHODS) and quick["seeds"] == [0, 1]
    got = [(r["task"], r["method"], r["seed"]) for r in quick["rows"]]
    assert got == [(t, m, s) for t in tasks.TASKS for m in tasks.METHODS for s in (0, 1)]
    assert [(s["task"], s["method"], s["runs"]) for s in quick["summary"]] == \
        [(t, m, 2) for t in tasks.TASKS for m in tasks.METHODS]
    assert {e["task"] for e in quick["experts"]} == set(tasks.TASKS)


@pytest.mark.slow
def test_quick_rows_add_up(quick):
    budgets = {t["name"]: t["budget"] for t in quick["tasks"]}
    for r in quick["rows"]:
        assert set(r) >= ROW_KEYS, r["task"]
        assert r["labels"] == sum(r["label_sources"].values())
        assert r["stopped"] in ("expert", "budget", "steps")
        assert r["reached"] == (r["stopped"] == "expert") == (r["labels_to_expert"] is not None)
        assert r["labels"] <= budgets[r["task"]]  # one label a step at most
        assert 0 <= r["mistakes"] <= r["decisions"] <= r["steps"]
        xs = [p[0] for p in r["curve"]]
        assert xs == sorted(xs) and all(x <= r["labels"] for x in xs)
        if r["curve"]:
            assert r["return"] == r["curve"][-1][1] and r["best_return"] == max(p[1] for p in r["curve"])
        if r["reached"]:
            assert r["labels_to_expert"] == xs[-1] and r["return"] >= r["target"]
        else:
            assert all(p[1] < r["target"] for p in r["curve"])
        if r["task"] == "highway":
            assert set(r["final"]) == {"collision_percent", "collision_ci95", "lane_preference", "tv_distance"}


@pytest.mark.slow
def test_quick_rows_follow_each_method(quick):
    for r in quick["rows"]:
        src = {k for k, v in r["label_sources"].items() if v}
        if r["method"] == "bc":
            assert src <= {"teacher"} and r["mistakes"] == 0  # the expert drives
        elif r["method"] in ("dagger", "hg-dagger"):
            assert src <= {"initial", "teacher"} and r["label_sources"]["initial"] == min(10, r["labels"])
        elif r["method"] == "ce_m":
            assert src <= {"requested"}
        elif r["method"] == "cd":
            assert src <= {"requested", "corrective"} and r["label_sources"]["requested"] <= 10  # before a model
        else:
            assert src <= {"requested", "corrective"}


@pytest.mark.slow
def test_quick_run_is_deterministic_and_the_same_in_one_process(quick):
    out = _run("--quick", "--json", "--seeds", "1", "--tasks", "cartpole,frozenlake", "--workers", "1")
    assert out.returncode == 0, out.stderr[-3000:]
    timing = ("wall_time_s", "cpu_time_s", "eval_time_s")
    again = {(r["task"], r["method"]): {k: v for k, v in r.items() if k not in timing}
             for r in json.loads(out.stdout)["rows"]}
    for r in quick["rows"]:
        if (r["task"], r["method"]) in again and r["seed"] == 1:
            assert {k: v for k, v in r.items() if k not in timing} == again[(r["task"], r["method"])]


@pytest.mark.slow
def test_quick_table_and_plot(tmp_path):
    plot = tmp_path / "curves.png"
    out = _run("--quick", "--seeds", "0", "--tasks", "cartpole,frozenlake", "--methods", "bc,cba", "--workers", "1",
               "--plot", str(plot))
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [line for line in out.stdout.splitlines() if line.startswith("| cartpole") or
             line.startswith("| frozenlake")]
    assert len(lines) == 4 and "total wall time" in out.stdout
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("args, message", [
    (["--tasks", "moon"], "unknown task moon"),
    (["--methods", "bc,ppo"], "unknown method ppo"),
    (["--seeds", "x"], "seeds must look like"),
    (["--option", "holdout=1.5"], "holdout must be a number in (0, 1)"),
    (["--option", "holdout"], "--option needs KEY=VALUE"),
    (["--policy", "gmm:colour=2"], "--policy gmm:colour=2"),
    (["--policy", "knn"], "unknown classifier 'knn'"),
    (["--profile", "best"], "unknown profile 'best'"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--level", "1.5"], "--level must be in (0, 1]"),
])
def test_bad_arguments_are_one_line_errors(args, message):
    out = _run(*args, timeout=60)
    assert out.returncode == 2 and message in out.stderr
    assert "Traceback" not in out.stderr


def test_the_batched_evaluation_is_the_policy_alone():
    """The evaluation runs ``learner.act``'s classifier on many episodes at once: the same returns
    as episodes driven one step at a time by ``learner.act``."""
    from cba import CBALearner
    from wrappers.teachers import cartpole_expert

    rng = np.random.default_rng(0)
    X = rng.normal(0, [0.5, 0.5, 0.1, 0.5], size=(60, 4))
    learner = CBALearner("gmm", actions=2, seed=0).fit(X, [cartpole_expert(x) for x in X])
    task = tasks.TASKS["cartpole"]
    ev = tasks.Evaluator(task)
    batched = ev.learner(learner)
    ev.close()
    env = gym.make("CartPole-v1")
    one_by_one = []
    for i in range(task.episodes):
        obs, _ = env.reset(seed=tasks.EVAL_SEED + i)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(learner.act(obs))
            total += r
            done = term or trunc
        one_by_one.append(total)
    assert batched["returns"] == one_by_one and batched["return"] == np.mean(one_by_one)
    assert 20 < batched["return"] < 500  # a policy that is neither perfect nor useless: the check can fail


def test_expert_level():
    assert tasks.target(500.0) == 475.0 and tasks.target(-100.0) == -105.0 and tasks.target(0.0) == 0.0


def test_the_highway_with_its_features_ahead_is_named_but_not_part_of_all():
    assert "highway-ahead" not in tasks.TASKS and tasks.EXTRA_TASKS["highway-ahead"].highway
    assert [t.name for t in tasks.parse_tasks("all")] == list(tasks.TASKS)
    assert [t.name for t in tasks.parse_tasks("highway-ahead, all")] == [*tasks.TASKS, "highway-ahead"]
    assert [t.name for t in tasks.parse_tasks("highway_ahead,cartpole")] == ["cartpole", "highway-ahead"]
    for bad, message in (("", "no task"), ("all,nope", "unknown task nope")):
        with pytest.raises(ValueError, match=message):
            tasks.parse_tasks(bad)
    assert set(tasks.HIGHWAY_TASKS) == {"highway", "highway-ahead"}
    env = tasks.highway_domain(tasks.EXTRA_TASKS["highway-ahead"]).make_env()
    assert env.unwrapped.config["features"] == "ahead"
    assert tasks.highway_domain().make_env().unwrapped.config["features"] == "nearest"


@pytest.mark.slow
def test_a_quick_run_of_the_highway_with_its_features_ahead():
    out = _run("--quick", "--json", "--tasks", "highway-ahead", "--methods", "cba", "--seeds", "0", "--workers", "1")
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout)
    assert [t["name"] for t in result["tasks"]] == ["highway-ahead"]
    assert result["tasks"][0]["env_kwargs"] == {"features": "ahead"}
    (row,) = result["rows"]
    assert row["task"] == "highway-ahead" and set(row["final"]) == {"collision_percent", "collision_ci95",
                                                                      "lane_preference", "tv_distance"}
    assert result["summary"][0]["collision_percent"] == row["final"]["collision_percent"]


def test_a_highway_policy_judged_over_several_noise_draws():
    from dataclasses import replace

    one = tasks.TASKS["highway"].quick()
    two = replace(one, noise_draws=2)
    expert = tasks.evaluate_expert(one, 0)
    assert tasks.evaluate_expert(two, 0) == expert  # the teacher reads the state: no draws
    a = tasks.run_one(one, "cba", 0, expert)
    b = tasks.run_one(two, "cba", 0, expert)
    assert not a["reached"] and not b["reached"] and a["labels"] == b["labels"]  # the same teaching
    draws = b["final"]["draws"]
    assert b["noise_draws"] == 2 and len(draws) == 2 and "draws" not in a["final"]
    # draw 0 is the benchmark's own evaluation; the return is the mean of the draws'
    assert draws[0]["collision_percent"] == pytest.approx(a["final"]["collision_percent"])
    assert draws[0]["tv_distance"] == pytest.approx(a["final"]["tv_distance"])
    assert b["return"] == pytest.approx(np.mean([d["return"] for d in draws]))
    assert b["final"]["collision_percent"] == pytest.approx(np.mean([d["collision_percent"] for d in draws]))
    for d in draws:
        assert d["return"] == pytest.approx(100 - d["collision_percent"] - 100 * d["tv_distance"])


def test_noise_draws_on_the_command_line_are_checked():
    for args, message in ((("--noise-draws", "0"), "--noise-draws must be >= 1"),
                          (("--tasks", "cartpole", "--noise-draws", "2"), "applies to the highway tasks only")):
        out = _run(*args, timeout=60)
        assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_the_highway_reference_is_the_teachers_rule_on_the_observation():
    task = tasks.TASKS["highway"].quick()
    ref = tasks.highway_reference(task, draws=3)
    assert [r["draw"] for r in ref["rows"]] == [0, 1, 2] and ref["target"] == tasks.target(ref["expert_return"])
    assert ref["passed"] == sum(r["return"] >= ref["target"] for r in ref["rows"])
    for r in ref["rows"]:
        assert r["return"] == pytest.approx(100 - r["collision_percent"] - 100 * r["tv_distance"])
    # draw 0 is what the benchmark would score for a learner acting as the rule does on the observation
    from wrappers.highway import FeatureDriver

    rule = FeatureDriver(0)
    ev = tasks.Evaluator(task)
    ev.teacher_lanes = ref["teacher_lane_preference"]
    assert ev.highway(lambda obs, infos: [rule.rule_action(o) for o in obs], batched=True)["return"] == \
        pytest.approx(ref["rows"][0]["return"])
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="draws must be an integer >= 1"):
            tasks.highway_reference(task, draws=bad)
        with pytest.raises(ValueError, match="samples must be an integer >= 0"):
            tasks.highway_reference(task, draws=1, samples=-1 if bad == 0 else bad)
    with pytest.raises(ValueError, match="'cartpole' is not a highway task"):
        tasks.highway_reference(tasks.TASKS["cartpole"], draws=1)


def test_the_highway_reference_posterior_is_the_rules_most_likely_action():
    from wrappers.highway import EVAL_NOISE_SEED, FeatureDriver, PaperHighwayEnv, evaluate_segments

    task = tasks.TASKS["highway"].quick()
    ref = tasks.highway_reference(task, draws=2, samples=20)
    post = ref["posterior"]
    assert post["samples"] == 20 and [r["draw"] for r in post["rows"]] == [0, 1]
    assert post["passed"] == sum(r["reached"] for r in post["rows"])
    assert tasks.highway_reference(task, draws=2, samples=20)["posterior"] == post  # seeded
    assert tasks.highway_reference(task, draws=1, samples=0)["posterior"] is None
    # draw 1 again, by hand: the posterior's argmax with the same generator, on the same noise
    driver, noise = FeatureDriver(0), PaperHighwayEnv.default_config()["noise_std"]
    rng = np.random.default_rng([1, 20])
    r = evaluate_segments(lambda obs, infos: [int(np.argmax(driver.posterior(o, noise, 20, rng))) for o in obs],
                          segments=task.segments, steps=task.segment_steps,
                          config=dict(tasks.highway_domain(task).env_kwargs), batched=True,
                          noise_seed=EVAL_NOISE_SEED + 1000)
    assert r["collision_percent"] == pytest.approx(post["rows"][1]["collision_percent"])
    assert r["lane_preference"] == pytest.approx(post["rows"][1]["lane_preference"])


def test_reference_on_the_command_line():
    out = _run("--quick", "--tasks", "highway", "--reference", "2", timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "| the rule on the observation | 0 (the evaluation's) |" in out.stdout
    assert "| the rule's most likely action (100 redraws) | 1 |" in out.stdout
    assert "draws" in out.stdout.splitlines()[-1]
    bad = _run("--tasks", "cartpole", "--reference", "2", timeout=60)
    assert bad.returncode == 2 and "--reference needs DRAWS >= 1 and a highway task" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_taxi_is_named_but_not_part_of_all_and_runs_quickly():
    assert "taxi" not in tasks.TASKS and not tasks.EXTRA_TASKS["taxi"].highway
    out = _run("--quick", "--json", "--tasks", "taxi", "--methods", "bc,cba", "--seeds", "0", "--workers", "1")
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout)
    assert [t["name"] for t in result["tasks"]] == ["taxi"]
    rows = {r["method"]: r for r in result["rows"]}
    assert set(rows) == {"bc", "cba"} and rows["bc"]["expert_return"] > 0  # the expert delivers (3 episodes)
    assert all(0 < r["labels"] <= 30 for r in rows.values())  # --quick: a budget of 30 labels
