"""The experiment harness (experiments.section6) on the tiny toy road: protocol, judge, teachers, runner."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from cba import CBALearner
from wrappers import ConfidenceBasedAutonomy
from experiments.section6 import (
    Domain,
    ExperimentConfig,
    Judge,
    METHOD_NAMES,
    BetaSchedule,
    make_teacher,
    parse_methods,
    parse_seeds,
    run_experiment,
    run_method,
    summarize,
    tv_distance,
)
from experiments.section6.teachers import (
    CBATeacher,
    ConfidentExecutionTeacher,
    CorrectiveTeacher,
    HGDAggerTeacher,
    TeacherGuided,
)
from experiments.section6.toy import ToyDriver, ToyRoad, toy_evaluate

TOY = Domain("toy")
SMALL = ExperimentConfig(initial_demos=60, eval_every=20, eval_steps=100, max_demos=120, max_steps=400,
                         quiet_decisions=50, ce_s_thresholds=(0.9,))
SOURCES = ("initial", "requested", "corrective", "teacher")


def _info(lane=2, dl=25.0, dc=25.0, dr=25.0):
    return {"true_features": [float(lane), dl, dc, dr], "lane": lane, "action_complete": True, "collision": False}


# -- protocol ---------------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("0", [0]), ("0-4", [0, 1, 2, 3, 4]), ("3,1,1", [1, 3]), ("0-1,5-6", [0, 1, 5, 6]),
])
def test_parse_seeds(text, expected):
    assert parse_seeds(text) == expected


@pytest.mark.parametrize("text", ["", "a", "3-1", "-2", "1,,x"])
def test_parse_seeds_rejects(text):
    with pytest.raises(ValueError, match="seeds must look like"):
        parse_seeds(text)


@pytest.mark.parametrize("text, expected", [
    ("all", list(METHOD_NAMES)), ("cba", ["cba"]), ("cba,tg", ["tg", "cba"]), ("CE_S", ["ce_s"]),
    ("hg_dagger", ["hg-dagger"]), ("ce-m,ce_m", ["ce_m"]),
])
def test_parse_methods(text, expected):
    assert parse_methods(text) == expected


@pytest.mark.parametrize("text", ["", "cbb", "cba,nope"])
def test_parse_methods_rejects(text):
    with pytest.raises(ValueError, match="unknown method"):
        parse_methods(text)


@pytest.mark.parametrize("kwargs, match", [
    ({"initial_demos": 0}, "initial_demos"),
    ({"eval_steps": 1.5}, "eval_steps"),
    ({"max_demos": 100}, "max_demos .* must be >= initial_demos"),
    ({"ce_s_thresholds": ()}, "ce_s_thresholds"),
    ({"ce_s_thresholds": (float("nan"),)}, "ce_s_thresholds"),
    ({"distance_factor": -1}, "distance_factor"),
    ({"holdout": 0.0}, "holdout must be a number in \\(0, 1\\) or 'out-of-bag'"),
    ({"holdout": "out-of-bag"}, "holdout='out-of-bag' needs a forest"),  # the paper's GMM
    ({"confidence": "multiple-x"}, "confidence must be one of"),
    ({"confidence": 0.8}, "CE_S sweeps its fixed thresholds"),
    ({"confidence_weight": 0}, "confidence_weight must be a finite number > 0"),
    ({"confidence_weight": float("inf")}, "confidence_weight"),
    ({"confidence_weight": 2.0}, "confidence_weight is the weight of confidence 'multiple-net'"),
    ({"dagger_beta_decay": 2.0}, "dagger_beta_decay"),
    ({"lane_patience": -1}, "lane_patience"),
])
def test_config_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ExperimentConfig(**kwargs)


def test_config_rejects_types():
    with pytest.raises(TypeError, match="policy"):
        ExperimentConfig(policy=3)
    with pytest.raises(TypeError, match="env_kwargs"):
        ExperimentConfig(env_kwargs=[("a", 1)])


def test_config_to_dict_is_json_ready():
    import json

    d = ExperimentConfig().to_dict()
    assert json.loads(json.dumps(d))["ce_s_thresholds"] == [0.8, 0.9, 0.95, 0.99]
    assert d["initial_demos"] == 300 and d["retrain_every"] == 10 and d["eval_every"] == 100


@pytest.mark.parametrize("p, q, expected", [
    ([1, 0, 0, 0, 0], [1, 0, 0, 0, 0], 0.0),
    ([1, 0, 0, 0, 0], [0, 1, 0, 0, 0], 1.0),
    ([0.5, 0.5, 0, 0, 0], [0.25, 0.25, 0.5, 0, 0], 0.5),
])
def test_tv_distance(p, q, expected):
    assert tv_distance(p, q) == pytest.approx(expected)


def test_tv_distance_rejects_lengths():
    with pytest.raises(ValueError, match="differ in length"):
        tv_distance([1, 0], [1, 0, 0])


def test_beta_schedule():
    assert [BetaSchedule(0.5)(k) for k in range(3)] == [1.0, 0.5, 0.25]
    assert BetaSchedule(0.0)(1) == 0.0


# -- the judge --------------------------------------------------------------------------------

@pytest.mark.parametrize("info, agent, teacher, expected", [
    (_info(dc=1.0), 0, 1, "collision"),       # forward into the car ahead
    (_info(dc=1.0), 1, 1, None),              # agreeing is never a mistake
    (_info(dl=0.5, dc=4.0), 1, 2, "collision"),  # left into a car alongside
    (_info(), 2, 0, "lane"),                  # a lane change the teacher would not make
    (_info(), 0, 1, "lane"),                  # no patience by default: keeping the lane is wrong at once
])
def test_judge_kinds(info, agent, teacher, expected):
    judge = Judge(ToyDriver())
    assert judge.assess(info, agent, teacher) == expected
    if expected:
        assert judge.counts[expected] == 1


def test_judge_oscillation_within_window_only():
    judge = Judge(ToyDriver(), oscillation_window=2)
    judge.teacher_action(None, _info())
    judge.executed(1)  # the agent changed lane to the left
    judge.teacher_action(None, _info())
    assert judge.assess(_info(), 2, 0) == "oscillation"
    for _ in range(3):
        judge.teacher_action(None, _info())
    assert judge.assess(_info(), 2, 0) == "lane"


class _Tolerant(ToyDriver):
    """A driver that accepts both forward and left everywhere (like ScriptedDriver's tolerance)."""

    def acceptable_actions(self, info):
        return (0, 1)


def test_judge_uses_the_drivers_tolerance():
    judge = Judge(_Tolerant())
    assert judge.assess(_info(), 0, 1) is None
    assert judge.assess(_info(), 2, 1) == "lane"


def test_judge_rejects_drivers_without_helpers():
    with pytest.raises(TypeError, match="callable"):
        Judge(object())
    with pytest.raises(TypeError, match="would_collide"):
        Judge(lambda obs, info: 0)
    with pytest.raises(ValueError, match="lane_patience"):
        Judge(ToyDriver(), lane_patience=-1)


# -- teachers, one decision at a time, through the wrapper the experiment runs -----------------

class _Road(gym.Env):
    """Shows the given (observation, info) pairs in turn; every action completes at once."""

    action_space = gym.spaces.Discrete(3)
    observation_space = gym.spaces.Box(-25.0, 25.0, shape=(4,))

    def __init__(self, frames):
        self.frames, self.i = list(frames), 0

    def reset(self, *, seed=None, options=None):
        self.i = 0
        obs, info = self.frames[0]
        return np.asarray(obs, dtype=np.float32), info

    def step(self, action):
        self.i += 1
        obs, info = self.frames[min(self.i, len(self.frames) - 1)]
        return np.asarray(obs, dtype=np.float32), 0.0, False, False, info


def _drive(teacher, learner, frames):
    """Run the frames through ConfidenceBasedAutonomy as the experiment does: the teacher sees each
    decision point, then the wrapper steps (asking it, or letting it correct). Returns the infos."""
    w = ConfidenceBasedAutonomy(_Road(frames), teacher, learner=learner)
    obs, info = w.reset(seed=0)
    out = []
    for _ in range(len(frames)):
        key = teacher.see(obs, info)
        obs, _, _, _, step_info = w.step(key)
        out.append(step_info["cba"])
        info = step_info
    return out


def _log(learner, since=0):
    return [(d.source, d.state, d.action) for d in learner.demonstrations[since:]]


def _learner(method, **kw):
    # forward everywhere except far left: the agent confidently drives forward into anything
    X = [[2, 25, 25, 25], [2, 25, 20, 25], [1, 25, 25, 25], [3, 25, 25, 25], [2, 25, 24, 25], [2, 24, 25, 25]]
    return CBALearner(method=method, seed=0, retrain_every=100, actions=3, **kw).fit(X, [0] * 6)


CAR_AHEAD = ([2.0, 25.0, 1.0, 25.0], _info(dc=1.0))
CLEAR = ([2.0, 25.0, 25.0, 25.0], _info())


def test_ce_teacher_answers_requests_only():
    learner = CBALearner(method="ce_m", seed=0, actions=3)  # no model: it asks
    t = ConfidentExecutionTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    steps = _drive(t, learner, [CAR_AHEAD])
    assert (steps[0]["source"], steps[0]["action"]) == ("demonstration", 1)
    assert _log(learner) == [("requested", (2.0, 25.0, 1.0, 25.0), 1)]


def test_cd_teacher_lets_the_mistake_run_then_labels_s_c():
    learner = _learner("cd")
    t = CorrectiveTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    steps = _drive(t, learner, [CAR_AHEAD, CLEAR])
    assert steps[0]["action"] == 0 and steps[0]["counted_as"] == "corrective"  # the wrong action ran
    assert _log(learner, 6) == [("corrective", (2.0, 25.0, 1.0, 25.0), 1)]  # then s_c was labelled
    assert steps[1]["counted_as"] is None and len(learner.demonstrations) == 7


def test_cd_teacher_ignores_acceptable_actions():
    learner = _learner("cd")
    t = CorrectiveTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    _drive(t, learner, [CLEAR, CLEAR])
    assert _log(learner, 6) == []


def test_cba_teacher_answers_and_corrects():
    assert issubclass(CBATeacher, CorrectiveTeacher)
    learner = CBALearner(method="cba", seed=0, actions=3)
    t = CBATeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    _drive(t, learner, [CAR_AHEAD])
    assert _log(learner)[0][0] == "requested"
    learner = _learner("cba", autonomy=1.0)  # never asks: a mistake is corrected
    _drive(CBATeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0)), learner, [CAR_AHEAD])
    assert _log(learner, 6) == [("corrective", (2.0, 25.0, 1.0, 25.0), 1)]


def test_tg_teacher_takes_over_after_the_mistake_for_a_stretch():
    cfg = ExperimentConfig(takeover_decisions=2)
    learner = _learner("tg")
    t = TeacherGuided(Judge(ToyDriver()), cfg, np.random.default_rng(0))
    steps = _drive(t, learner, [CAR_AHEAD, CAR_AHEAD, CAR_AHEAD, CLEAR])
    assert steps[0]["action"] == 0 and t.takeovers == 1  # sees the mistake happen; cannot undo it
    assert [s["action"] for s in steps[1:3]] == [1, 1] and [s["source"] for s in steps[1:3]] == ["teacher"] * 2
    assert [d[0] for d in _log(learner, 6)] == ["teacher", "teacher"]
    assert steps[3]["action"] == 0 and len(learner.demonstrations) == 8  # hands back


class _Ctx:
    """The context the baselines' own loop gives its teacher (DAgger, HG-DAgger)."""

    def __init__(self, learner):
        self.learner = learner
        self.log = []

    def demonstrate(self, state, action, source):
        self.learner.demonstrate(state, action, source=source)
        self.log.append((source, tuple(float(x) for x in state), action))

    def note(self, key, n=1):
        pass


def test_hg_dagger_takes_over_before_an_unsafe_action():
    ctx = _Ctx(_learner("tg"))
    t = HGDAggerTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    assert t.decide(ctx, np.array([2.0, 25, 1, 25]), _info(dc=1.0), 1) == 1  # the teacher's action runs
    assert ctx.log[-1][0] == "teacher" and t.takeovers == 1
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 0) == 0  # agent agrees and is safe: hand back
    assert len(ctx.log) == 1 and t.in_control == 0
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 1) == 0  # safe disagreement: no takeover
    assert len(ctx.log) == 1


def test_hg_dagger_can_take_over_before_any_mistake():
    ctx = _Ctx(_learner("tg"))
    t = HGDAggerTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0), takeover="mistake")
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 1) == 1  # a safe disagreement is a mistake here
    assert ctx.log[-1][0] == "teacher" and t.takeovers == 1 and t.judge.counts["lane"] == 1
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 0) == 0  # the agent agrees: hand back
    assert len(ctx.log) == 1 and t.in_control == 0
    assert HGDAggerTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0)).takeover == "collision"
    with pytest.raises(ValueError, match="takeover must be one of"):
        HGDAggerTeacher(Judge(ToyDriver()), SMALL, np.random.default_rng(0), takeover="always")


def test_dagger_labels_every_state_and_mixes_by_beta():
    cfg = ExperimentConfig(initial_demos=6, dagger_beta_decay=0.0)
    ctx = _Ctx(_learner("tg"))
    t = make_teacher("dagger", Judge(ToyDriver()), cfg, np.random.default_rng(0))
    # round 0: beta = 1, the teacher's action runs
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 1) == 1
    for _ in range(cfg.eval_every):
        ctx.learner.demonstrate([2.0, 25, 25, 25], 0, source="teacher")
    # round 1: beta = 0, the agent's action runs, the state is still labelled
    n = len(ctx.learner.demonstrations)
    assert t.decide(ctx, np.array([2.0, 25, 25, 25]), _info(), 1) == 0
    assert len(ctx.learner.demonstrations) == n + 1


def test_make_teacher_rejects_unknown():
    with pytest.raises(ValueError, match="unknown method"):
        make_teacher("tgx", Judge(ToyDriver()), SMALL, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        make_teacher("tg", Judge(ToyDriver()), SMALL, 0)


# -- the toy road itself ----------------------------------------------------------------------

def test_toy_road_shape_and_lane_change():
    road = ToyRoad(density=0.0)
    obs, info = road.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (4,)
    assert {"action_complete", "collision", "lane", "true_features"} <= set(info)
    _, _, _, _, info = road.step(1)
    assert not info["action_complete"] and info["lane"] == 2
    _, _, _, _, info = road.step(2)  # ignored while the lane change runs
    assert info["action_complete"] and info["lane"] == 1


def test_toy_evaluate_is_deterministic():
    a = toy_evaluate(ToyDriver(), steps=300)
    assert a == toy_evaluate(ToyDriver(), steps=300)
    assert sum(a["lane_preference"]) == pytest.approx(1.0)


# -- whole runs on the toy road ---------------------------------------------------------------

@pytest.fixture(scope="module")
def toy_runs():
    return {m: run_method(m, 0, SMALL, domain=TOY, threshold=0.9 if m == "ce_s" else None) for m in METHOD_NAMES}


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_run_counts_add_up(toy_runs, method):
    r = toy_runs[method]
    demos = r["demonstrations"]
    assert sum(demos[k] for k in SOURCES) == demos["total"]
    assert demos["initial"] == SMALL.initial_demos
    tl = r["timeline"]
    for k in SOURCES:
        assert sum(tl[k]) == demos[k], k
    assert sum(tl["collision_events"]) == r["training"]["collisions"] + r["initial"]["collisions"]
    assert sum(tl["collision_steps"]) == r["training"]["collision_steps"] + r["initial"]["collision_steps"]
    assert r["training"]["collision_steps"] >= r["training"]["collisions"]
    assert sum(tl["decisions"]) == r["training"]["decisions"] + SMALL.initial_demos
    assert len(tl["decisions"]) == math.ceil((r["training"]["steps"] + r["initial"]["steps"]) / tl["interval"])
    assert r["training"]["teacher_decisions"] <= r["training"]["decisions"]
    assert r["training"]["context_switches"] <= r["training"]["teacher_decisions"]


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_run_evaluations(toy_runs, method):
    r = toy_runs[method]
    evs = r["evaluations"]
    assert evs[0]["demonstrations"] == SMALL.initial_demos and evs[0]["step"] == 0
    # one evaluation per eval_every new demonstrations, plus the final one
    scheduled = [e["demonstrations"] for e in evs[1:] if (e["demonstrations"] - SMALL.initial_demos) % SMALL.eval_every == 0]
    assert scheduled == list(range(SMALL.initial_demos + SMALL.eval_every,
                                   r["demonstrations"]["total"] + 1, SMALL.eval_every))[:len(scheduled)]
    assert evs[-1]["demonstrations"] == r["demonstrations"]["total"] == r["final"]["demonstrations"]
    assert evs[-1]["trained_on"] == r["demonstrations"]["total"]
    for e in evs:
        assert sum(e["lane_preference"]) == pytest.approx(1.0)
        assert 0.0 <= e["collision_percent"] <= 100.0
        assert e["tv_distance"] == pytest.approx(tv_distance(e["lane_preference"], r["teacher"]["lane_preference"]))
        assert sum(e["counts"].values()) == e["demonstrations"]


@pytest.mark.parametrize("method", METHOD_NAMES)
def test_run_stops_for_a_stated_reason(toy_runs, method):
    r = toy_runs[method]
    assert r["stopped"] in ("quiet", "plateau", "max_demos", "max_steps")
    assert r["cap_hit"] == (r["stopped"] in ("max_demos", "max_steps"))
    if r["stopped"] == "max_demos":
        assert r["demonstrations"]["total"] >= SMALL.max_demos
    if r["stopped"] == "max_steps":
        assert r["training"]["steps"] >= SMALL.max_steps
    assert r["demonstrations"]["total"] <= SMALL.max_demos
    assert r["training"]["steps"] <= SMALL.max_steps


@pytest.mark.parametrize("method, allowed", [
    ("tg", {"teacher"}), ("ce_s", {"requested"}), ("ce_m", {"requested"}), ("cd", {"corrective"}),
    ("cba", {"requested", "corrective"}), ("dagger", {"teacher"}), ("hg-dagger", {"teacher"}),
])
def test_each_method_gets_only_its_own_kind_of_demonstration(toy_runs, method, allowed):
    demos = toy_runs[method]["demonstrations"]
    for k in set(SOURCES) - {"initial"} - allowed:
        assert demos[k] == 0, k


def test_all_methods_share_the_initial_demonstrations(toy_runs):
    first = [e for e in (r["evaluations"][0] for r in toy_runs.values())]
    assert all(e["lane_preference"] == first[0]["lane_preference"] for e in first)
    assert len({r["initial"]["collisions"] for r in toy_runs.values()}) == 1


def test_quiet_stopping_rule():
    cfg = ExperimentConfig(initial_demos=60, eval_every=20, eval_steps=50, max_demos=2000, max_steps=3000,
                           quiet_decisions=5)
    r = run_method("ce_m", 0, cfg, domain=TOY)
    assert r["stopped"] == "quiet"
    # the last 5 decisions asked nothing: the last request came at least 5 decisions before the end
    assert r["training"]["decisions"] >= 5


def test_plateau_stopping_rule():
    cfg = ExperimentConfig(initial_demos=60, eval_every=10, eval_steps=50, max_demos=2000, max_steps=5000, patience=1)
    r = run_method("dagger", 0, cfg, domain=TOY)
    assert r["stopped"] == "plateau"
    scores = [e["score"] for e in r["evaluations"]]
    # stopped at the first evaluation that did not beat the best before it (the final re-evaluation aside)
    stop_at = next(i for i in range(1, len(scores)) if scores[i] >= min(scores[:i]) - 1e-9)
    assert len(r["evaluations"]) in (stop_at + 1, stop_at + 2)


def test_runs_are_deterministic():
    a = run_method("cba", 3, SMALL, domain=TOY)
    b = run_method("cba", 3, SMALL, domain=TOY)
    for r in (a, b):
        r.pop("wall_time_s"), r.pop("eval_time_s"), r.pop("cpu_time_s")
    assert a == b


def test_run_method_rejects():
    with pytest.raises(ValueError, match="unknown method"):
        run_method("nope", 0, SMALL, domain=TOY)
    with pytest.raises(ValueError, match="seed"):
        run_method("cba", -1, SMALL, domain=TOY)
    with pytest.raises(ValueError, match="threshold"):
        run_method("ce_s", 0, SMALL, domain=TOY)
    with pytest.raises(ValueError, match="unknown domain"):
        Domain("moon")


# -- the experiment: parallel processes, summary, figures --------------------------------------

@pytest.fixture(scope="module")
def experiment():
    cfg = ExperimentConfig(initial_demos=60, eval_every=20, eval_steps=60, max_demos=100, max_steps=250,
                           quiet_decisions=50, ce_s_thresholds=(0.8, 0.99))
    return cfg, run_experiment(["ce_s", "cd", "cba"], [0, 1], cfg, domain=TOY, workers=2)


def test_experiment_shape(experiment):
    cfg, result = experiment
    assert result["schema"] == "cba-experiment/1"
    assert result["seeds"] == [0, 1] and result["methods"] == ["ce_s", "cd", "cba"]
    assert len(result["runs"]) == 2 * (2 + 1 + 1)
    assert [t["seed"] for t in result["teacher"]] == [0, 1]
    summ = result["summary"]
    assert set(summ["methods"]) == {"ce_s", "cd", "cba"}
    assert summ["ce_s_best"] in (0.8, 0.99)
    assert len(summ["ce_s_sweep"]) == 2
    for m, row in summ["methods"].items():
        assert row["demonstrations"]["n"] == 2
        runs = [r for r in result["runs"] if r["method"] == m
                and (m != "ce_s" or r["threshold"] == summ["ce_s_best"])]
        assert row["demonstrations"]["mean"] == pytest.approx(np.mean([r["demonstrations"]["total"] for r in runs]))
        assert row["training_collisions"]["std"] == pytest.approx(np.std([r["training"]["collisions"] for r in runs]))


def test_parallel_equals_sequential(experiment):
    cfg, result = experiment
    seq = run_method("cd", 1, cfg, domain=TOY, teacher_eval=result["teacher"][1]["evaluation"])
    par = next(r for r in result["runs"] if r["method"] == "cd" and r["seed"] == 1)
    for k in ("demonstrations", "final", "training", "evaluations", "timeline"):
        assert seq[k] == par[k], k


def test_ce_s_best_is_the_lowest_score():
    def run(th, seed, score, demos):
        return {"method": "ce_s", "threshold": th, "seed": seed, "cap_hit": False, "stopped": "quiet",
                "final": {"score": score, "collision_percent": score, "tv_distance": 0.0},
                "demonstrations": {"total": demos, **{k: 0 for k in SOURCES}},
                "training": {"collisions": 0, "collision_steps": 0, "context_switches": 0, "steps": 0},
                "wall_time_s": 1.0}

    runs = [run(0.8, 0, 5.0, 400), run(0.8, 1, 1.0, 400), run(0.9, 0, 2.0, 900), run(0.9, 1, 2.0, 900),
            run(0.95, 0, 3.0, 300), run(0.95, 1, 1.0, 300)]
    summ = summarize({"runs": runs, "teacher": []})
    assert summ["ce_s_best"] == 0.9 or summ["ce_s_best"] == 0.95
    # 0.9 and 0.95 tie on the mean score (2.0); the tie goes to fewer demonstrations
    assert summ["ce_s_best"] == 0.95
    assert summ["methods"]["ce_s"]["demonstrations"]["mean"] == 300


def test_figures(experiment, tmp_path):
    from experiments.section6.figures import figure8, figure9, make_figures

    _, result = experiment
    paths = make_figures(result, tmp_path / "plots")
    assert sorted(p.rsplit("/", 1)[-1] for p in map(str, paths)) == [
        "figure8_seed0.png", "figure8_seed1.png", "figure9_seed0.png", "figure9_seed1.png"]
    for p in paths:
        data = open(p, "rb").read()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    with pytest.raises(ValueError, match="no runs for seed 7"):
        figure8(result, tmp_path / "x.png", seed=7)
    with pytest.raises(ValueError, match="no tg run"):
        figure9(result, tmp_path / "y.png", method="tg")


def test_figures_module_is_loaded_only_on_demand():
    import subprocess
    import sys

    code = "import sys, experiments.section6; print('experiments.section6.figures' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


def test_markdown_table(experiment):
    from experiments.section6 import format_markdown

    _, result = experiment
    lines = format_markdown(result).splitlines()
    assert len(lines) == 2 + len(result["summary"]["methods"])
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    assert any(line.startswith("| cd |") and "| 547 | 0.0 | 278 |" in line for line in lines)


@pytest.mark.parametrize("module", ["protocol", "teachers", "toy", "domain", "runner", "summary", "figures"])
def test_doctests(module):
    import doctest
    import importlib

    mod = importlib.import_module(f"experiments.section6.{module}")
    failed, _ = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert failed == 0


# --------------------------------------------------------------------------- the teacher's driver
def test_driver_option_reaches_the_teacher(monkeypatch):
    from wrappers.highway import FeatureDriver, ScriptedDriver

    assert type(Domain("highway").make_driver(0)) is FeatureDriver
    driver = Domain("highway", teacher_kwargs={"inconsistency": 0.1}, driver="planner").make_driver(4)
    assert type(driver) is ScriptedDriver and driver.inconsistency == 0.1 and driver.seed == 4
    # a run's judge is built from the driver that ExperimentConfig.driver names
    import experiments.section6.runner as runner

    class Stop(Exception):
        pass

    captured = []

    def spy(driver, **kwargs):
        captured.append(driver)
        raise Stop

    monkeypatch.setattr(runner, "Judge", spy)
    for name, cls in (("feature", FeatureDriver), ("planner", ScriptedDriver)):
        with pytest.raises(Stop):
            run_method("cba", 0, ExperimentConfig(driver=name), teacher_eval={"lane_preference": [0.2] * 5,
                                                                              "collision_percent": 0.0})
        assert type(captured[-1]) is cls


def test_driver_option_is_recorded_and_checked():
    assert ExperimentConfig().to_dict()["driver"] == "feature"
    assert ExperimentConfig(driver="feature").to_dict()["driver"] == "feature"
    with pytest.raises(ValueError, match="driver"):
        ExperimentConfig(driver="person")
    with pytest.raises(ValueError, match="unknown driver"):
        Domain("highway", driver="person")
    with pytest.raises(ValueError, match="toy domain"):
        Domain("toy", driver="feature")
    assert Domain("highway").driver == "feature" and Domain("toy").driver == "toy"
    result = run_experiment(["cd"], [0], ExperimentConfig(initial_demos=20, eval_every=10, eval_steps=20,
                                                          max_demos=30, max_steps=40, quiet_decisions=10),
                            domain=Domain("toy"), workers=1)
    assert result["domain"]["driver"] == "toy" and result["config"]["driver"] == "feature"


def test_env_settings_reach_the_evaluation(monkeypatch):
    import wrappers.highway.evaluation as evaluation

    made = []
    real = evaluation.make_eval_env
    monkeypatch.setattr(evaluation, "make_eval_env", lambda **kw: made.append(kw) or real(**kw))
    Domain("highway", {"noise_std": 0.0}).evaluate(lambda obs, info: 0, 5)
    assert made and made[0]["config"] == {"noise_std": 0.0}
    env = real(steps=5, config={"noise_std": 0.0, "segment": "training"})
    assert env.unwrapped.config["noise_std"] == 0.0 and env.unwrapped.config["segment"] == "evaluation"


def test_the_final_policy_and_the_teacher_are_judged_on_a_set_of_segments():
    from experiments.section6 import format_summary
    from experiments.section6.summary import segment_rows

    cfg = ExperimentConfig(initial_demos=40, eval_every=20, eval_steps=50, max_demos=70, max_steps=200,
                           eval_segments=4)
    result = run_experiment(["cd"], [0, 1], cfg, domain=TOY, workers=1)
    for run in result["runs"]:
        fs = run["final_segments"]
        assert fs["segments"] == 4 and len(fs["per_segment"]) == 4
        assert fs["collision_ci95"][0] <= fs["collision_percent"] <= fs["collision_ci95"][1]
    assert all(t["segments"]["segments"] == 4 for t in result["teacher"])
    rows = {r["method"]: r for r in segment_rows(result)}
    assert set(rows) == {"teacher", "cd"} and rows["teacher"]["tv_distance"] == 0.0
    mean = np.mean([r["final_segments"]["collision_percent"] for r in result["runs"]])
    assert rows["cd"]["collision_percent"] == pytest.approx(mean)
    assert "final policy over 4 further segments" in format_summary(result)
    off = run_experiment(["cd"], [0], ExperimentConfig(**{**cfg.to_dict(), "eval_segments": 0}), domain=TOY,
                         workers=1)
    assert off["runs"][0]["final_segments"] is None and "further segments" not in format_summary(off)
    with pytest.raises(ValueError, match="eval_segments"):
        ExperimentConfig(eval_segments=-1)


def test_the_gmm_s_class_prior_reaches_every_learner_and_is_checked():
    from cba.classifiers import GaussianMixtureClassifier
    from experiments.section6.runner import _Run, learner_policy

    assert learner_policy(ExperimentConfig()) == "gmm"
    config = ExperimentConfig(class_prior="uniform")
    assert config.to_dict()["class_prior"] == "uniform"
    policy = learner_policy(config)
    assert isinstance(policy, GaussianMixtureClassifier) and policy.class_prior == "uniform"
    run = _Run("cba", 0, config, Domain("toy"))
    run.learner.fit(np.zeros((6, 4)) + np.arange(6)[:, None], [0, 0, 0, 0, 1, 1])
    assert run.learner.model.classifier.class_prior == "uniform"
    for bad, words in (({"class_prior": "balanced"}, "class_prior must be one of"),
                       ({"class_prior": "uniform", "policy": "extra-trees"}, "the pooled GMM's option"),
                       ({"class_prior": "uniform", "discrete_features": (0,)}, "the pooled GMM's option")):
        with pytest.raises(ValueError, match=words):
            ExperimentConfig(**bad)


def test_discrete_features_reach_every_methods_learner():
    from experiments.section6.runner import learner_options

    config = ExperimentConfig(discrete_features=[0])
    assert config.discrete_features == (0,) and config.to_dict()["discrete_features"] == [0]
    for method in ("tg", "ce_m", "cd", "cba", "dagger"):
        opts = learner_options(method, config)
        # the lane cells are the mixture's; the distance test stays the paper's (over all columns)
        assert opts["discrete_features"] == (0,) and opts["familiar_cells"] is False
    assert "discrete_features" not in learner_options("cba", ExperimentConfig())
    # the paper's cadence: every retrain_every demonstrations, not sooner on a repeated state
    assert all(learner_options(m, ExperimentConfig(), 0.9)["retrain_on_repeat"] is False
               for m in ("tg", "ce_s", "ce_m", "cd", "cba"))
    for bad in ((4,), (0, 0), "0", (0, 1, 2, 3), (True,)):
        with pytest.raises(ValueError, match="discrete_features"):
            ExperimentConfig(discrete_features=bad)
