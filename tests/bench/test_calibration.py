"""bench/calibration.py: the requests of an agent whose confidence is the posterior, and of the classifiers.

Checks the counting on states whose answer is known; the numbers are in docs/tui.md.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "calibration.py"

_spec = importlib.util.spec_from_file_location("bench_calibration", SCRIPT)
calibration = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(calibration)

FAR = np.array([0.0, 25.0, 25.0, 25.0])         # the left shoulder, every lane free: the rule goes right
EDGE = np.array([2.0, 25.0, 13.54, 25.0])       # the centre, 0.4 units inside the distance where the rule leaves it


@pytest.mark.parametrize("seed", range(5))
def test_the_posterior_asks_where_the_label_is_uncertain_and_only_there(seed):
    # at the edge the rule goes left, and the noise (0.5 units) makes "forward" its answer about one
    # draw in five. Labelled "left", nothing is ever wrong: the thresholds are 0 and nothing is asked
    r = calibration.posterior_requests(decisions=[(FAR, 2), (EDGE, 1)], samples=400, seed=seed)
    assert r["requests"] == 0 and r["thresholds"] == [0.0, 0.0, 0.0] and r["error_share"] == 0.0
    # labelled "forward", the edge is a mistake of the posterior, whose threshold is the edge's own
    # confidence: the edge asks, the far state does not
    r = calibration.posterior_requests(decisions=[(FAR, 2), (EDGE, 0)], samples=400, seed=seed)
    assert r["requests"] == 1 and r["redundant_share"] == 0.0 and r["unasked_mistake_share"] == 0.0
    assert 0.65 <= r["thresholds"][1] < 0.95 and r["thresholds"][0] == r["thresholds"][2] == 0.0
    assert r["error_share"] == 0.5
    assert r["requests_per_minute"] == pytest.approx(0.5 * calibration.DECISIONS_PER_MINUTE)


def test_a_classifiers_requests_add_up_and_repeat_given_its_seed():
    decisions = calibration.evaluation_decisions(segments=1, steps=200)
    train = calibration.training_decisions(300)
    assert len(train) >= 300 and all(a in (0, 1, 2) for _, a in train)
    rows = [calibration.classifier_requests("extra-trees", 150, train, decisions, seed=s) for s in (0, 1)]
    for r in rows:
        assert r["decisions"] == len(decisions) and 0 <= r["requests"] <= r["decisions"]
        assert r["unasked_mistake_share"] <= 1 - r["request_share"] + 1e-12
    assert calibration.classifier_requests("extra-trees", 150, train, decisions, seed=0) == rows[0]
    # its own mistakes, asked about or not, are those of the same learner's decisions counted here
    from cba import CBALearner

    pick = np.random.default_rng(0).permutation(len(train))[:150]
    learner = CBALearner("extra-trees", method="cba", seed=0).fit(
        np.array([train[i][0] for i in pick]), np.array([train[i][1] for i in pick]))
    wrong = sum(learner.decide(obs).action != a for obs, a in decisions)
    assert rows[0]["error_share"] == pytest.approx(wrong / len(decisions))
    assert rows[0]["error_share"] >= rows[0]["unasked_mistake_share"]
    s = calibration.spread(rows)
    assert s["request_share"] == pytest.approx(np.mean([r["request_share"] for r in rows]))
    assert s["request_share_range"] == [min(r["request_share"] for r in rows), max(r["request_share"] for r in rows)]
    with pytest.raises(ValueError, match="400 training decisions asked for"):
        calibration.classifier_requests("extra-trees", 400, train[:300], decisions)


@pytest.mark.parametrize("args, message", [
    (["--policies", "knn"], "unknown classifier 'knn'"),
    (["--sizes", "1"], "--sizes needs numbers from 2 to 20000"),
    (["--samples", "0"], "--samples must be >= 1"),
    (["--seeds", "x"], "seeds must look like"),
    (["--recordings", "nope.jsonl"], "no recording at nope.jsonl"),
    (["--recordings", "pyproject.toml"], "pyproject.toml"),
    (["--sizes", "abc"], "--sizes must be whole numbers"),
    (["--sizes", "99999999"], "--sizes needs numbers from 2 to 20000"),
    (["--option", "holdout"], "--option needs KEY=VALUE"),
    (["--option", "holdout=out-of-bag"], "the value must be JSON"),
    (["--option", "holdout=2"], "holdout must be a number in (0, 1)"),
    (["--option", "colour=1"], "colour"),
    (["--option", "policy=\"gmm\""], "--option cannot set policy or seed"),
])
def test_bad_arguments_are_one_line_errors(args, message):
    out = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_a_recorded_sessions_learner_is_refitted_on_its_demonstrations():
    from wrappers.highway import FeatureDriver
    from wrappers.recording import read_recording

    path = ROOT / "recordings" / "sample-cba.jsonl"
    options, X, y, sources = calibration.recorded_demonstrations(path)
    frames = [r for r in read_recording(path).records if r.get("type") == "frame"]
    made = [r["counted_as"] for r in frames if r.get("counted_as") in ("initial", "requested", "corrective", "teacher")]
    assert len(X) == len(y) == len(made) and options["policy"] == read_recording(path).header["learner"]["policy"]
    assert sorted(set(sources)) == sorted(set(made)) and sources.count("initial") == made.count("initial")
    decisions = calibration.evaluation_decisions(segments=1, steps=100)
    r = calibration.session_requests(path, decisions, seed=1)
    assert r["n"] == len(X) and r["what"] == f"sample-cba.jsonl ({options['policy']})" and r["decisions"] == len(decisions)
    assert r == calibration.session_requests(path, decisions, seed=1)
    # the agreement with the rule, by source, counted here on the same demonstrations
    rule = [FeatureDriver(0).rule_action(x) for x in X]
    for src, share in r["rule_agreement"].items():
        mine = [rule[i] == y[i] for i in range(len(y)) if sources[i] == src]
        assert share == pytest.approx(sum(mine) / len(mine))
        # the others, and those with a sensed car behind further than the road shows (6 units)
        hidden = [any(-25.0 < d < -6.0 for d in X[i][1:]) for i in range(len(y)) if sources[i] == src]
        assert r["out_of_view"][src] == [len(mine) - sum(mine), sum(h and not m for h, m in zip(hidden, mine)),
                                         sum(mine), sum(h and m for h, m in zip(hidden, mine))]
    relabelled = calibration.session_requests(path, decisions, seed=1, labels="rule")
    assert relabelled["what"] == f"sample-cba.jsonl ({options['policy']}, the rule's labels)"
    assert relabelled["rule_agreement"] == r["rule_agreement"]
    # fitted on the rule's labels: the same learner fitted here on them decides as it counted
    from cba import CBALearner

    learner = CBALearner(**{**options, "seed": 1}).fit(X, np.array(rule))
    asked = sum(not learner.decide(obs).autonomous for obs, _ in decisions)
    assert relabelled["requests"] == asked
    with pytest.raises(ValueError, match="labels must be 'session' or 'rule'"):
        calibration.session_requests(path, decisions, labels="teacher")
    # an option given replaces the recorded one
    oob = calibration.session_requests(path, decisions, seed=1, holdout="out-of-bag")
    learner = CBALearner(**{**options, "holdout": "out-of-bag", "seed": 1}).fit(X, y)
    assert oob["requests"] == sum(not learner.decide(obs).autonomous for obs, _ in decisions)
    assert oob["requests"] != r["requests"]  # on this sample the two thresholds differ (37 and 29 requests)


def test_the_posterior_on_a_sessions_own_states():
    from wrappers.recording import read_recording

    path = ROOT / "recordings" / "sample-cba.jsonl"
    frames = [r for r in read_recording(path).records if r.get("type") == "frame"]
    decided = [r for r in frames if r.get("decision") is not None]
    states, asked = calibration.session_decision_states(path)
    # a request's frozen frames ("waiting") repeat its decision: each decision is counted once
    assert len(states) == len(decided) - sum(r.get("counted_as") == "waiting" for r in decided) > 0
    assert asked == sum(not r["decision"]["autonomous"] for r in decided if r.get("counted_as") != "waiting") > 0
    everywhere = calibration.session_posterior_requests(path, [1.0, 1.0, 1.0], samples=20)
    nowhere = calibration.session_posterior_requests(path, [0.0, 0.0, 0.0], samples=20)
    assert everywhere["request_share"] == 1.0 and nowhere["request_share"] == 0.0
    assert everywhere["decisions"] == len(states) and everywhere["session_request_share"] == asked / len(states)
    # only the thresholds of the actions the posterior chooses count: "forward" nearly everywhere
    forward = calibration.session_posterior_requests(path, [1.0, 0.0, 0.0], samples=20)
    assert 0.5 < forward["request_share"] < 1.0
    assert forward["requests_per_minute"] == pytest.approx(forward["request_share"] * calibration.DECISIONS_PER_MINUTE)
