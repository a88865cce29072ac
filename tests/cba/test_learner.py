"""CBALearner / CBAMixin step by step against Algorithm 2, bad input, persistence and determinism."""

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LogisticRegression, RidgeClassifier
from sklearn.neighbors import KNeighborsClassifier
from sklearn.utils.validation import check_is_fitted

from cba import CLASSIFIER_NAMES, METHODS, Algorithm2, CBALearner, CBAMixin, Decision, SklearnConfidenceClassifier


def two_blobs(n=40, seed=0, gap=6.0, spread=0.5):
    rng = np.random.default_rng(seed)
    X = np.r_[rng.normal((0.0, 0.0), spread, (n, 2)), rng.normal((gap, 0.0), spread, (n, 2))]
    y = np.r_[np.zeros(n, int), np.ones(n, int)]
    return X, y


def overlapping(n=150, seed=0):
    rng = np.random.default_rng(seed)
    X = np.r_[rng.normal((0.0, 0.0), 1.0, (n, 2)), rng.normal((1.5, 0.0), 1.0, (n, 2))]
    y = np.r_[np.zeros(n, int), np.ones(n, int)]
    return X, y


HOME, AWAY, FAR = [0.0, 0.0], [6.0, 0.0], [60.0, 60.0]


def trained(method="cba", **kw):
    X, y = two_blobs()
    return CBALearner("gmm", method=method, **kw).fit(X, y)


# -- before any data (Algorithm 2, lines 1-3) --------------------------------------------------------

def test_a_new_learner_asks_with_infinite_confidence_and_zero_distance_thresholds():
    d = CBALearner().decide([1.0, 2.0])
    assert d == Decision(None, d.confidence, None, math.inf, math.inf, 0.0, False, 0)
    assert math.isnan(d.confidence) and d.asks


@pytest.mark.parametrize("autonomy", [0.0, 0.5, 1.0])
def test_without_a_model_the_autonomy_knob_cannot_make_it_act(autonomy):
    assert CBALearner(autonomy=autonomy).decide([0.0]).asks


def test_act_needs_a_model():
    with pytest.raises(ValueError, match="act\\(\\) needs a trained policy"):
        CBALearner().act([0.0])


@pytest.mark.parametrize("policy", ["gmm", "extra-trees", "random-forest"])
def test_act_batch_gives_each_row_the_action_act_gives_it(policy):
    X, y = overlapping()
    learner = CBALearner(policy).fit(X, y)
    rows = np.random.default_rng(1).normal((0.75, 0.0), 1.5, (60, 2))
    batch = learner.act_batch(rows)
    assert batch.shape == (60,) and batch.dtype.kind == "i"
    assert batch.tolist() == [learner.act(r) for r in rows]
    assert 0 < batch.sum() < 60  # both actions occur, so the comparison means something


def test_act_batch_bad_input():
    with pytest.raises(ValueError, match="act_batch\\(\\) needs a trained policy"):
        CBALearner().act_batch([[0.0]])
    learner = trained()
    with pytest.raises(ValueError, match="non-empty 2-D array"):
        learner.act_batch([0.0, 0.0])
    with pytest.raises(ValueError, match="non-empty 2-D array"):
        learner.act_batch(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        learner.act_batch([[0.0, 0.0], [np.nan, 0.0]])
    with pytest.raises(ValueError, match="expected 2"):
        learner.act_batch([[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="rows of real numbers"):
        learner.act_batch([["a", "b"]])
    with pytest.raises(ValueError, match="rows of real numbers"):  # not read as 2.5 and 1
        learner.act_batch([["2.5", "0"], [True, 0.0]])
    with pytest.raises(ValueError, match="rows of real numbers"):  # not read as NaN
        learner.act_batch([[None, 0.0]])


# -- Confident Execution: requests (lines 7-19) ------------------------------------------------------

def test_step_by_step_requests_demonstrations_then_acts():
    learner = CBALearner("gmm", retrain_every=1, seed=0)
    X, y = two_blobs(n=6)
    for t, (s, a) in enumerate(zip(X, y), start=1):
        d = learner.decide(s)
        if d.asks:
            demo = learner.demonstrate(s, a)  # line 16: T <- T u {(s, a_d)}; lines 17-18: retrain
            assert (demo.source, demo.step, demo.state) == ("requested", t, tuple(s))
            assert learner.trained_on == len(learner.demonstrations)
    assert learner.timestep == len(X)
    assert learner.demonstration_counts()["requested"] == len(learner.demonstrations) >= 2
    d = learner.decide(X[0])
    assert d.autonomous and d.action == y[0]


def test_the_first_decision_asks_and_its_answer_is_requested():
    learner = CBALearner(retrain_every=1)
    assert learner.decide([0.0, 0.0]).asks
    demo = learner.demonstrate([0.0, 0.0], 1)
    assert demo.source == "requested" and learner.trained_on == 1


def test_an_unanswered_request_is_asked_again_next_step():
    # line 14: a_d = NULL ends the step; the next step senses the (new) state and tests again
    learner = trained()
    assert learner.decide(FAR).asks
    d = learner.decide([61.0, 60.0])
    assert d.asks
    demo = learner.demonstrate([61.0, 60.0], 1)
    assert demo.source == "requested" and demo.state == (61.0, 60.0) and demo.step == learner.timestep


def test_a_request_is_dropped_when_the_state_becomes_confident():
    # "changes in the environment can result in the agent attaining a high confidence state"
    learner = trained()
    assert learner.decide(FAR).asks
    assert learner.decide(HOME).autonomous
    assert learner.demonstrate(HOME, 0).source == "teacher"  # no request is pending any more


def test_an_answer_labels_the_most_recent_state():
    learner = trained(retrain_every=100)
    learner.decide(FAR)
    learner.decide([70.0, 70.0])
    demo = learner.teacher_input([70.0, 70.0], 1)
    assert demo.state == (70.0, 70.0) and demo.source == "requested" and demo.step == 2


def test_unfamiliar_states_ask_even_when_the_classifier_is_confident():
    learner = trained()
    d = learner.decide(FAR)
    assert d.confident and not d.familiar and d.asks
    assert d.distance == pytest.approx(np.hypot(*(np.array(FAR) - learner._model.nearest.X).T).min())


def test_ambiguous_states_ask_even_when_familiar():
    X, y = overlapping(seed=1)
    learner = CBALearner("gmm", confidence="multiple", seed=0).fit(X, y)
    d = learner.decide([0.75, 0.0])
    assert d.familiar and not d.confident and d.asks


def test_decision_fields_follow_line_9():
    X, y = overlapping()
    learner = CBALearner("gmm", seed=0).fit(X, y)
    rng = np.random.default_rng(5)
    for s in rng.uniform(-4, 6, (200, 2)):
        d = learner.decide(s)
        assert d.autonomous == (d.confidence > d.confidence_threshold and d.distance < d.distance_threshold)
        assert d.confidence_threshold == learner.thresholds["confidence"][d.boundary]
        assert d.distance_threshold == learner.thresholds["distance"]
        assert d.trained_on == len(X)


# -- Corrective Demonstration: s_c (lines 11, 21-26) -------------------------------------------------

def test_a_correction_labels_s_c_not_the_current_state():
    learner = trained(retrain_every=100)
    s_c = [0.1, -0.2]
    d = learner.decide(s_c)
    assert d.autonomous and d.action == 0
    step = learner.timestep
    demo = learner.correct(1)  # the teacher reacts later; the state has moved on meanwhile
    assert (demo.state, demo.action, demo.source, demo.step) == (tuple(s_c), 1, "corrective", step)
    assert learner.demonstrations[-1] == demo


def test_a_later_autonomous_decision_moves_s_c():
    learner = trained(retrain_every=100)
    learner.decide(HOME)
    learner.decide(AWAY)
    assert learner.correct(0).state == tuple(AWAY)


def test_correct_before_any_autonomous_decision():
    learner = trained()
    with pytest.raises(ValueError, match="needs an autonomous decision to correct"):
        learner.correct(0)
    with pytest.raises(ValueError, match="needs an autonomous decision to correct"):
        CBALearner().correct(0)


def test_correct_after_the_teacher_took_over():
    learner = trained(retrain_every=100)
    learner.decide(HOME)
    learner.decide(FAR)  # asks: the action in progress is not an autonomous one
    with pytest.raises(ValueError, match="the last action was the teacher's"):
        learner.correct(1)
    learner.demonstrate(FAR, 1)
    with pytest.raises(ValueError, match="the last action was the teacher's"):
        learner.correct(1)


def test_a_correction_reaches_the_policy_at_the_next_retrain():
    learner = trained(retrain_every=1, method="cd")
    s = [3.0, 4.0]
    d = learner.decide(s)
    assert d.autonomous
    wrong = d.action
    for _ in range(8):  # a few corrections of the same state outweigh the GMM's extrapolation
        learner.decide(s)
        learner.correct(1 - wrong)
    assert learner.act(s) == 1 - wrong


# -- teacher_input routing per method ---------------------------------------------------------------

ROUTING = [
    # method, situation, expected source (None: the key is ignored)
    ("tg", "asks", "requested"), ("tg", "acts", "teacher"),
    ("ce_s", "asks", "requested"), ("ce_s", "acts", None),
    ("ce_m", "asks", "requested"), ("ce_m", "acts", None),
    ("cd", "asks", "requested"), ("cd", "acts", "corrective"),
    ("cba", "asks", "requested"), ("cba", "acts", "corrective"),
]


@pytest.mark.parametrize("method, situation, expected", ROUTING)
def test_teacher_input_routing(method, situation, expected):
    if situation == "asks":
        learner = CBALearner(method=method)  # no model yet: every method asks
        s_c, s = None, [1.0, 1.0]
        assert learner.decide(s).asks
    else:
        learner = trained(method, retrain_every=100)
        s_c, s = [0.2, 0.1], [0.3, 0.3]
        assert learner.decide(s_c).autonomous
    before = len(learner.demonstrations)
    demo = learner.teacher_input(s, 1)
    if expected is None:
        assert demo is None and len(learner.demonstrations) == before
        return
    assert demo.source == expected and len(learner.demonstrations) == before + 1
    assert demo.state == tuple(s_c if expected == "corrective" else s)


def test_teacher_input_checks_the_action_even_when_ignored():
    learner = trained("ce_m", actions=2)
    learner.decide(HOME)
    with pytest.raises(ValueError, match="not one of the known actions"):
        learner.teacher_input(HOME, 5)


@pytest.mark.parametrize("method", ["tg", "cd"])
def test_methods_without_confident_execution_never_ask_with_a_model(method):
    learner = trained(method)
    assert learner.decide(FAR).autonomous
    assert learner.decide([3.0, 0.0]).autonomous


@pytest.mark.parametrize("name, asks, corrections, teacher", [
    ("tg", False, False, True), ("ce_s", True, False, False), ("ce_m", True, False, False),
    ("cd", False, True, False), ("cba", True, True, False)])
def test_method_presets(name, asks, corrections, teacher):
    m = METHODS[name]
    assert (m.asks, m.corrections, m.teacher_initiated) == (asks, corrections, teacher)


def test_ce_s_uses_its_fixed_threshold_for_every_boundary():
    X, y = overlapping()
    learner = CBALearner("gmm", method="ce_s", confidence=0.8).fit(X, y)
    assert learner.thresholds["confidence"] == 0.8
    d = learner.decide([0.75, 0.0])
    assert d.confidence_threshold == 0.8 and d.autonomous == (d.confidence > 0.8 and d.familiar)


def test_explicit_options_override_the_method_presets():
    learner = trained("tg", confidence="multiple", distance_factor=3.0)
    assert learner.decide(FAR).asks


# -- retrain cadence ---------------------------------------------------------------------------------

def test_retrain_every_n_new_demonstrations():
    X, y = two_blobs(n=10)
    learner = CBALearner(retrain_every=3).fit(X, y)
    assert learner.trained_on == 20 and not learner.retrain_due
    rng = np.random.default_rng(0)
    seen = []
    for i in range(7):
        learner.demonstrate(rng.normal(0, 0.5, 2), 0)
        seen.append(learner.trained_on)
    assert seen == [20, 20, 23, 23, 23, 26, 26]


def test_corrections_count_towards_the_cadence():
    learner = trained(retrain_every=2, method="cba")
    n = learner.trained_on
    learner.decide(HOME)
    learner.correct(0)
    assert learner.trained_on == n
    learner.decide(HOME)
    learner.correct(0)
    assert learner.trained_on == n + 2


def test_without_auto_retrain_the_caller_retrains_when_due():
    learner = trained(retrain_every=2, auto_retrain=False)
    n = learner.trained_on
    learner.demonstrate(HOME, 0)
    assert not learner.retrain_due
    learner.demonstrate(AWAY, 1)
    assert learner.retrain_due and learner.trained_on == n
    learner.retrain()
    assert not learner.retrain_due and learner.trained_on == n + 2


def test_without_warm_start_a_retrain_is_a_fresh_fit():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 8 * np.pi, 400)
    X = np.c_[np.sin(t), np.cos(1.3 * t)] + rng.normal(0, 0.02, (400, 2))
    y = (X[:, 0] > 0).astype(int)
    counts = {}
    for warm in (True, False):
        learner = CBALearner("gmm", seed=0, warm_start=warm, actions=2).fit(X[:40], y[:40])
        for n in range(80, 401, 40):  # grows the data as teaching does, retraining on the way
            learner.fit(X[n - 40:n], y[n - 40:n])
        counts[warm] = learner.model_info["components"]
        fresh = CBALearner("gmm", seed=0, actions=2).fit(X, y)  # one fit, no previous model
        if not warm:  # the same model as a learner that never trained before
            assert counts[warm] == fresh.model_info["components"]
            assert learner.decide(X[5]) == fresh.decide(X[5])
    assert counts[True] != counts[False]  # warm starts drift: the check above is not trivially true


def test_retrain_on_a_prefix_and_sync_model():
    learner = trained(retrain_every=100)
    n = learner.trained_on
    learner.demonstrate(HOME, 0)
    learner.demonstrate(AWAY, 1)
    learner.retrain()
    assert learner.trained_on == n + 2
    learner.sync_model(n, learner.model_info["components"])
    assert learner.trained_on == n
    learner.sync_model(0)
    assert learner.trained_on == 0 and learner.decide(HOME).asks


def test_a_model_fitted_ahead_is_put_in_force_later_and_is_the_model_a_fit_then_gives():
    probes = [HOME, AWAY, [3.0, 0.4], [1.0, -0.8], FAR]
    for policy in ("gmm", "extra-trees-hybrid-balanced"):
        X, y = two_blobs()
        learner = CBALearner(policy, retrain_every=1000).fit(X, y)
        n = learner.trained_on
        learner.demonstrate([3.0, 0.4], 1)
        learner.demonstrate([3.1, 0.3], 0)
        ahead = learner.fit_model(n + 1)
        assert learner.trained_on == n  # fitted, not in force
        learner.demonstrate([2.9, 0.5], 0)  # more come in meanwhile: the first n + 1 stay
        learner.sync_model(n + 1, fitted=ahead)
        assert learner.model is ahead.model and learner.trained_on == n + 1
        plain = CBALearner(policy, retrain_every=1000).fit(X, y)
        for s, a in (([3.0, 0.4], 1), ([3.1, 0.3], 0), ([2.9, 0.5], 0)):
            plain.demonstrate(s, a)
        plain.sync_model(n + 1)
        assert [learner.query(s) for s in probes] == [plain.query(s) for s in probes]


def test_a_model_fitted_ahead_is_not_used_once_it_is_another_model():
    learner = trained(retrain_every=1000)
    n = learner.trained_on
    learner.demonstrate([3.0, 0.4], 1)
    ahead = learner.fit_model(n + 1)
    Algorithm2(learner).withdraw()  # the same label again is another demonstration: fitted anew
    learner.demonstrate([3.0, 0.4], 1)
    learner.sync_model(n + 1, fitted=ahead)
    assert learner.trained_on == n + 1 and learner.model is not ahead.model
    fixed = learner.fit_model(n, components={"0": 1, "1": 1})
    learner.sync_model(n, fitted=fixed)  # fixed counts where the frame searches: not that model
    assert learner.model is not fixed.model
    given = learner.fit_model(n + 1, components={"0": 1, "1": 1})
    learner.sync_model(n + 1, {"0": 1, "1": 1}, fitted=given)  # the counts a model record gives: that model
    assert learner.model is given.model
    assert learner.model_info == {"trained_on": n + 1, "components": {"0": 1, "1": 1}}
    for bad in (0, n + 2, 1.5, True):
        with pytest.raises(ValueError, match=r"fit_model\(upto\) must be an integer in \[1, "):
            learner.fit_model(bad)


def test_a_model_fitted_ahead_from_another_start_or_with_other_options_is_not_used():
    """Each of `FittedModel.fits`' checks on its own: the demonstrations are the same objects every time."""
    X, y = two_blobs()
    learner = CBALearner("gmm", retrain_every=1000).fit(X, y)
    n = learner.trained_on
    learner.demonstrate([3.0, 0.4], 1)
    learner.sync_model(n, {"0": 2, "1": 2})
    searched = learner.fit_model(n + 1)  # a search started at 2 and 2 (warm start)
    learner.sync_model(n, {"0": 1, "1": 1})  # another model in force: a search would start at 1 and 1
    learner.sync_model(n + 1, fitted=searched)
    assert learner.model is not searched.model
    learner.sync_model(n, {"0": 1, "1": 1})
    given = learner.fit_model(n + 1, components={"0": 1, "1": 1})  # given counts, the same as the start now
    learner.sync_model(n + 1, fitted=given)  # a search from 1 and 1 is not a fit with 1 and 1 given
    assert learner.model is not given.model
    learner.sync_model(n, {0: 1, 1: 1})
    ahead = learner.fit_model(n + 1)
    learner._options = learner.options.replace(distance_factor=learner.options.distance_factor + 1)  # as a restore with other options would
    learner.sync_model(n + 1, fitted=ahead)
    assert learner.model is not ahead.model


def test_sync_model_keeps_the_model_in_force_whatever_the_type_of_the_counts_keys():
    learner = trained(retrain_every=1000)
    n = learner.trained_on
    learner.sync_model(n, {0: 1, 1: 1})
    model = learner.model
    learner.sync_model(n, {0: 1, 1: 1})
    learner.sync_model(n, {"0": 1, "1": 1})
    assert learner.model is model


def test_fit_adds_initial_demonstrations_and_retrains_at_once():
    X, y = two_blobs(n=5)
    learner = CBALearner(retrain_every=1000).fit(X, y)
    assert learner.trained_on == 10
    assert {d.source for d in learner.demonstrations} == {"initial"}
    assert learner.demonstration_counts() == {"initial": 10, "requested": 0, "corrective": 0, "teacher": 0}


# -- thresholds as the learner computes them ------------------------------------------------------------

def test_separable_data_gets_zero_confidence_thresholds():
    X, y = two_blobs(n=60)
    learner = CBALearner("gmm").fit(X, y)
    assert learner.thresholds["confidence"] == [0.0] * learner._model.classifier.n_boundaries_


def test_overlapping_data_gets_a_positive_threshold_somewhere():
    X, y = overlapping()
    t = CBALearner("gmm").fit(X, y).thresholds["confidence"]
    assert max(t) > 0.5


def test_distance_threshold_is_three_mean_nn_distances():
    from cba import distance_threshold

    X, y = two_blobs()
    assert trained().thresholds["distance"] == pytest.approx(distance_threshold(X, 3.0))
    assert trained(distance_factor=1.5).thresholds["distance"] == pytest.approx(distance_threshold(X, 1.5))


@pytest.mark.parametrize("variant", ["multiple-max", "multiple-std"])
def test_conservative_variants_are_at_least_the_mean(variant):
    X, y = overlapping(seed=3)
    mean = np.array(CBALearner("gmm", confidence="multiple", seed=4).fit(X, y).thresholds["confidence"])
    other = np.array(CBALearner("gmm", confidence=variant, seed=4).fit(X, y).thresholds["confidence"])
    assert np.all(other >= mean - 1e-12) and np.any(other > mean)


def test_the_median_rule_is_a_learner_option():
    X, y = overlapping(seed=3)
    learner = CBALearner("gmm", confidence="multiple-median", seed=4).fit(X, y)
    mean = np.array(CBALearner("gmm", confidence="multiple", seed=4).fit(X, y).thresholds["confidence"])
    median = np.array(learner.thresholds["confidence"])
    assert median.shape == mean.shape and np.any(median != mean) and np.all((median >= 0) & (median <= 1))


def test_the_net_rule_is_a_learner_option_and_sees_the_right_actions_too():
    X, y = overlapping(seed=3)
    fitted = {rule: np.array(CBALearner("gmm", confidence=rule, seed=4).fit(X, y).thresholds["confidence"])
              for rule in ("multiple", "multiple-max", "multiple-net")}
    net = fitted["multiple-net"]
    assert net.shape == fitted["multiple"].shape and np.any(net != fitted["multiple"])
    # never above the highest mistake; below it somewhere, which it is not if only the mistakes reach it
    assert np.all(net <= fitted["multiple-max"] + 1e-12) and np.any(net < fitted["multiple-max"])


@pytest.mark.parametrize("holdout", ["out-of-bag", 0.25])
def test_the_net_rule_gets_every_held_out_point_and_the_weight_on_both_paths(holdout):
    """Out of bag: the thresholds are the rule on the forest's own out-of-bag classification of every
    demonstration, with the weight. Held out: a weight changes the thresholds."""
    from cba import boundary_thresholds

    X, y = overlapping(seed=3)
    fitted = {w: CBALearner("extra-trees", confidence="multiple-net", confidence_weight=w, holdout=holdout, seed=4)
              .fit(X, y) for w in (1.0, 3.0)}
    got = {w: np.array(learner.thresholds["confidence"]) for w, learner in fitted.items()}
    assert np.any(got[1.0] != got[3.0])
    if holdout == "out-of-bag":
        for w, learner in fitted.items():
            clf = learner.model.classifier
            a_m, c, b, used = clf.classify_out_of_bag(X, y)
            np.testing.assert_array_equal(got[w], boundary_thresholds(clf.n_boundaries_, b, c, a_m != y[used],
                                                                      "net", weight=w))


def test_both_tests_off_always_acts_once_trained():
    learner = trained(confidence=None, distance_factor=None)
    for s in (HOME, FAR, [3.0, 0.0]):
        d = learner.decide(s)
        assert d.autonomous and d.confidence_threshold == -math.inf and d.distance_threshold == math.inf


# -- the autonomy knob -------------------------------------------------------------------------------------

QUERIES = np.random.default_rng(9).uniform(-4, 10, (150, 2))


@pytest.mark.parametrize("policy", ["gmm", "svm-rbf"])
def test_autonomy_zero_always_asks_and_one_never_asks(policy):
    X, y = overlapping()
    learner = CBALearner(policy, autonomy=0.0).fit(X, y)
    assert all(learner.decide(s).asks for s in QUERIES)
    learner.autonomy = 1.0
    assert all(learner.decide(s).autonomous for s in np.r_[QUERIES, [FAR]])


_MONO = CBALearner("gmm", seed=0).fit(*overlapping())


@settings(max_examples=40, deadline=None)
@given(a1=st.floats(0.0, 1.0), a2=st.floats(0.0, 1.0))
def test_autonomy_is_monotone(a1, a2):
    a1, a2 = sorted((a1, a2))
    _MONO.autonomy = a1
    low = np.array([_MONO.decide(s).autonomous for s in QUERIES])
    _MONO.autonomy = a2
    high = np.array([_MONO.decide(s).autonomous for s in QUERIES])
    assert np.all(high >= low)  # whatever acts at lower autonomy still acts at higher


@pytest.mark.parametrize("bad", [-0.01, 1.01, "high", None, True])
def test_autonomy_must_be_in_zero_one(bad):
    with pytest.raises(ValueError, match="autonomy must be a number in \\[0, 1\\]"):
        CBALearner(autonomy=bad)
    learner = CBALearner()
    with pytest.raises(ValueError, match="autonomy must be a number in \\[0, 1\\]"):
        learner.autonomy = bad


# -- bad input -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("state, message", [
    ([0.0, math.nan], "NaN or inf"),
    ([math.inf, 0.0], "NaN or inf"),
    ([0.0, -math.inf], "NaN or inf"),
    ([0.0, 1.0, 2.0], "state has length 3, expected 2"),
    ([0.0], "state has length 1, expected 2"),
    ([[0.0, 1.0]], "flat vector"),
    ([], "flat vector"),
    (["a", "b"], "sequence of real numbers"),
    (None, "sequence of real numbers"),
    ([None, 0.0], "sequence of real numbers"),
    (np.array([None, 0.0], dtype=object), "sequence of real numbers"),
    ([1 + 2j, 0.0], "sequence of real numbers"),
])
@pytest.mark.parametrize("call", ["decide", "demonstrate", "act"])
def test_bad_states(state, message, call):
    learner = trained()
    with pytest.raises(ValueError, match=message):
        if call == "demonstrate":
            learner.demonstrate(state, 0)
        else:
            getattr(learner, call)(state)


def test_the_state_length_is_fixed_by_the_first_decision():
    learner = CBALearner()
    learner.decide([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="state has length 2, expected 3"):
        learner.demonstrate([0.0, 0.0], 0)


def test_n_features_can_be_given_up_front():
    with pytest.raises(ValueError, match="state has length 2, expected 4"):
        CBALearner(n_features=4).decide([0.0, 0.0])


@pytest.mark.parametrize("action, message", [
    (3, "action 3 is not one of the known actions \\[0, 1, 2\\]"),
    (-1, "action -1 is not one of the known actions"),
    (1.5, "action must be an integer, got 1.5"),
    ("left", "action must be an integer, got 'left'"),
    (True, "action must be an integer, got True"),
    (None, "action must be an integer, got None"),
])
def test_bad_actions(action, message):
    learner = trained(actions=3, retrain_every=100)
    with pytest.raises(ValueError, match=message):
        learner.demonstrate(HOME, action)
    learner.decide(HOME)
    with pytest.raises(ValueError, match=message):
        learner.correct(action)
    with pytest.raises(ValueError, match=message):
        CBALearner(actions=3).fit([[0.0], [1.0]], [0, action])


def test_actions_may_be_given_as_a_set():
    learner = CBALearner(actions={2, 5})
    learner.demonstrate([0.0], 5)
    with pytest.raises(ValueError, match="not one of the known actions \\[2, 5\\]"):
        learner.demonstrate([0.0], 3)


def test_numpy_integers_are_actions():
    learner = CBALearner(actions=3)
    assert learner.demonstrate([0.0], np.int64(2)).action == 2


@pytest.mark.parametrize("states, actions, message", [
    ([[0.0], [1.0]], [0], "one action per state"),
    ([[0.0]], [0, 1], "one action per state"),
    ([0.0, 1.0], [0, 1], "2-D array of states"),
    ([[0.0], [math.nan]], [0, 1], r"row 1: state contains NaN or inf"),
    ([["x"], [1.0]], [0, 1], "states must be rows of real numbers"),
    ([[0.0], [1.0]], np.array([0.0, 1.0]), r"row 0: action must be an integer, got np.float64\(0.0\)"),
])
def test_bad_fit(states, actions, message):
    with pytest.raises(ValueError, match=message):
        CBALearner().fit(states, actions)


def test_a_failed_fit_does_not_change_the_learner():
    learner = trained()
    n = len(learner.demonstrations)
    with pytest.raises(ValueError):
        learner.fit([[0.0, 0.0], [0.0, 1.0]], [0])
    assert len(learner.demonstrations) == n


@pytest.mark.parametrize("kw, exc, message", [
    (dict(policy="knn"), ValueError, "unknown policy 'knn'"),
    (dict(policy=42), TypeError, "policy must be a classifier name or an instance"),
    (dict(method="dagger"), ValueError, "unknown method 'dagger'"),
    (dict(confidence="often"), ValueError, "confidence must be one of"),
    (dict(confidence=True), ValueError, "confidence must be one of"),
    (dict(confidence=math.inf), ValueError, "fixed confidence threshold must be finite"),
    (dict(distance_factor=-1.0), ValueError, "distance_factor must be a number >= 0 or None"),
    (dict(distance_factor="3"), ValueError, "distance_factor must be a number >= 0 or None"),
    (dict(retrain_every=0), ValueError, "retrain_every must be an integer >= 1, got 0"),
    (dict(retrain_every=2.5), ValueError, "retrain_every must be an integer >= 1, got 2.5"),
    (dict(holdout=0.0), ValueError, "holdout must be a number in \\(0, 1\\) or .out-of-bag., got 0.0"),
    (dict(holdout=1.0), ValueError, "holdout must be a number in \\(0, 1\\) or .out-of-bag., got 1.0"),
    (dict(warm_start=1), ValueError, "warm_start must be True or False, got 1"),
])
def test_bad_options(kw, exc, message):
    with pytest.raises(exc, match=message):
        CBALearner(**kw)


# -- a single action class ------------------------------------------------------------------------------

@pytest.mark.parametrize("policy", [*CLASSIFIER_NAMES, LogisticRegression()], ids=str)
def test_a_learner_that_has_seen_one_action_class_still_works(policy):
    rng = np.random.default_rng(0)
    X = rng.normal(0, 1, (30, 2))
    learner = CBALearner(policy, seed=0).fit(X, [2] * 30)
    d = learner.decide([0.1, 0.1])
    assert d.action == 2 and d.autonomous and d.confidence_threshold == 0.0
    assert learner.decide(FAR).asks  # the distance test still guards unfamiliar states
    assert learner.act(FAR) == 2
    learner.decide([0.1, 0.1])
    learner.correct(0)  # a second class arrives
    for _ in range(9):
        learner.demonstrate(rng.normal(5, 0.3, 2), 0)
    # the balanced trees follow the lone corrected state (0.1, 0.1), labelled 0, closely: ask them further away
    home = [-0.8, -0.8] if policy in ("extra-trees-balanced", "extra-trees-hybrid-balanced") else [0.0, 0.0]
    assert learner.act([5.0, 5.0]) == 0 and learner.act(home) == 2


def test_a_single_demonstration_is_enough_to_act_nearby():
    learner = CBALearner(retrain_every=1, distance_factor=None)
    learner.decide([1.0, 1.0])
    learner.demonstrate([1.0, 1.0], 2)
    d = learner.decide([1.0, 1.0])
    assert d.action == 2 and d.autonomous


def test_the_distance_test_with_one_state_knows_only_that_state():
    # the mean NN distance is 0 with fewer than two states, so tau_dist is its floor, the distance's
    # resolution: the state itself is familiar, every other query unfamiliar
    from cba.learner import DISTANCE_RESOLUTION

    learner = CBALearner(retrain_every=1)
    learner.decide([1.0, 1.0])
    learner.demonstrate([1.0, 1.0], 2)
    assert learner.thresholds["distance"] == pytest.approx(DISTANCE_RESOLUTION * math.sqrt(2.0))
    assert learner.decide([1.0, 1.001]).asks and not learner.decide([1.0, 1.001]).familiar
    assert learner.decide([1.0, 1.0]).familiar


def test_a_demonstrated_state_is_familiar_when_every_state_has_a_twin():
    """A discrete task (one-hot states) repeats its states: the mean nearest-neighbour distance, and
    the paper's tau_dist with it, is 0, and ``d < tau_dist`` asked "nothing like this" about states
    the teacher had shown over and over (found in the FrozenLake app). tau_dist's floor, the
    distance's resolution, makes them familiar; ``demonstrated_familiar=False`` is the paper's rule."""
    from cba.learner import DISTANCE_RESOLUTION

    X = np.repeat(np.eye(4), 5, axis=0)
    y = np.array([0, 1, 2, 3]).repeat(5)
    learner = CBALearner(seed=0).fit(X, y)
    assert learner.thresholds["distance"] == DISTANCE_RESOLUTION
    for i in range(4):
        d = learner.decide(X[5 * i])
        assert d.familiar and d.autonomous and d.action == y[5 * i], d
    assert not learner.decide([0.5, 0.5, 0.0, 0.0]).familiar
    paper = CBALearner(seed=0, demonstrated_familiar=False).fit(X, y)
    assert paper.thresholds["distance"] == 0.0 and not paper.decide(X[0]).familiar
    # the floor scales with the states, and never lifts a tau_dist above it
    big = CBALearner(seed=0).fit(1000.0 * X, y)
    assert big.thresholds["distance"] == pytest.approx(1000.0 * DISTANCE_RESOLUTION)
    X2, y2 = two_blobs()
    assert CBALearner(seed=0).fit(X2, y2).thresholds["distance"] == \
        CBALearner(seed=0, demonstrated_familiar=False).fit(X2, y2).thresholds["distance"]


def test_a_file_without_demonstrated_familiar_decides_as_it_was_made():
    from cba import CBAMixin

    assert CBAMixin.options_from_config({"method": "cba"})["demonstrated_familiar"] is False
    assert CBAMixin.options_from_config({"method": "cba", "demonstrated_familiar": True})["demonstrated_familiar"]
    learner = CBALearner(seed=0).fit(np.repeat(np.eye(2), 3, axis=0), [0, 0, 0, 1, 1, 1])
    again = CBALearner.load(learner.to_dict())
    assert again.options.demonstrated_familiar and again.decide([1.0, 0.0]).familiar
    old = learner.to_dict()
    del old["config"]["demonstrated_familiar"]  # as a file written before the option
    before = CBALearner.load(old)
    assert not before.options.demonstrated_familiar
    assert before.thresholds["distance"] == 0.0 and before.decide([1.0, 0.0]).asks  # the paper's rule
    with pytest.raises(ValueError, match="demonstrated_familiar must be True or False"):
        CBALearner(demonstrated_familiar=1)


def test_a_state_of_a_cell_no_demonstration_has_is_unfamiliar():
    """With ``discrete_features`` (``familiar_cells``, the default) the distance is to the
    demonstrations with the state's discrete values: inf for a cell none has, even where the
    paper's distance (over all columns) is small; within a cell the other columns count."""
    X = np.eye(5)[[0, 1, 2, 3]]  # four one-hot squares, each once: tau_dist = 10 sqrt(2)
    y = [0, 1, 0, 1]
    paper = CBALearner(seed=0, discrete_features=range(5), familiar_cells=False).fit(X, y)
    cells = CBALearner(seed=0, discrete_features=range(5)).fit(X, y)
    unseen = np.eye(5)[4]
    assert paper.decide(unseen).familiar and paper.decide(unseen).distance == pytest.approx(math.sqrt(2))
    d = cells.decide(unseen)
    assert d.distance == math.inf and not d.familiar and d.asks
    assert all(cells.decide(x).familiar and cells.decide(x).distance == 0.0 for x in X)
    assert cells.thresholds["distance"] == paper.thresholds["distance"]  # tau_dist is the paper's
    # a distance test that is off stays off: cd and tg never ask, nor does the knob at 1
    for off in (CBALearner(method="cd", discrete_features=range(5)), CBALearner(method="tg", discrete_features=range(5)),
                CBALearner(discrete_features=range(5), autonomy=1.0), CBALearner(discrete_features=range(5),
                                                                                 distance_factor=None)):
        d = off.fit(X, y).decide(unseen)
        assert d.familiar and d.distance == pytest.approx(math.sqrt(2)), (off, d)
        assert d.autonomous or off.options.distance_factor is None  # (that one still has a confidence test)
    # mixed: a lane column beside a continuous one; -0.0 is the cell of 0.0
    rng = np.random.default_rng(0)
    lane = rng.integers(0, 3, 300).astype(float)
    Xm = np.c_[lane, rng.normal(size=300)]
    ym = (Xm[:, 1] > 0).astype(int)
    mixed = CBALearner(seed=0, discrete_features=[0]).fit(Xm, ym)
    assert not mixed.decide([3.0, 0.0]).familiar and mixed.decide([3.0, 0.0]).distance == math.inf
    near = Xm[lane == 1][0] + [0.0, 0.01]
    assert mixed.decide(near).distance == pytest.approx(
        np.abs(Xm[lane == 1][:, 1] - near[1]).min())  # the nearest of its own lane
    assert mixed.decide([-0.0, 0.1]).distance == mixed.decide([0.0, 0.1]).distance < math.inf
    # without discrete_features nothing changes; a file without the option keeps the paper's distance
    assert CBALearner(seed=0).fit(X, y).decide(unseen).familiar
    old = cells.to_dict()
    del old["config"]["familiar_cells"]
    before = CBALearner.load(old)
    assert not before.options.familiar_cells and before.decide(unseen).familiar
    assert CBALearner.load(cells.to_dict()).decide(unseen).distance == math.inf
    with pytest.raises(ValueError, match="familiar_cells must be True or False"):
        CBALearner(familiar_cells="yes")


def test_a_state_shown_twice_since_the_last_retrain_retrains_at_once():
    """``retrain_on_repeat`` (the default): the agent asked again where its model did not know the
    answer yet (Taxi: six requests at one square while the answer waited for the tenth
    demonstration); the second demonstration of a state makes the retrain due. Different states
    wait for ``retrain_every``; a file without the option keeps the old rule."""
    X = np.eye(5)[[0, 1, 2, 3] * 3]
    y = [0, 1, 0, 1] * 3
    new_square = np.eye(5)[4]
    learner = CBALearner(seed=0).fit(X, y)
    assert learner.trained_on == 12 and learner.act(new_square) != 2  # it knows no action 2 yet
    learner.demonstrate(new_square, 2)  # a square it was never shown
    assert not learner.retrain_due and learner.trained_on == 12
    learner.demonstrate(np.eye(5)[1], 1)  # another square: still waiting
    assert not learner.retrain_due and learner.trained_on == 12
    learner.demonstrate(new_square, 2)  # asked there again: the answer reaches the model now
    assert learner.trained_on == 15 and learner.act(new_square) == 2
    old = CBALearner(seed=0, retrain_on_repeat=False).fit(X, y)
    for _ in range(3):
        old.demonstrate(new_square, 2)
    assert old.trained_on == 12 and not old.retrain_due and old.act(new_square) != 2
    config = learner.to_dict()["config"]
    del config["retrain_on_repeat"]
    assert CBAMixin.options_from_config(config)["retrain_on_repeat"] is False
    with pytest.raises(ValueError, match="retrain_on_repeat must be True or False"):
        CBALearner(retrain_on_repeat=None)


def test_every_column_discrete_leaves_the_gmm_its_plain_mixture():
    """The cell mixture needs a continuous column: with every column discrete the GMM is the
    pooled one (it failed at the first retrain), and the cells still drive the distance test."""
    from cba.classifiers import GaussianMixtureClassifier

    X = np.repeat(np.eye(3), 10, axis=0)
    learner = CBALearner("gmm", seed=0, discrete_features=[0, 1, 2]).fit(X, np.repeat([0, 1, 2], 10))
    assert type(learner.model.classifier) is GaussianMixtureClassifier
    assert [learner.act(x) for x in np.eye(3)] == [0, 1, 2]


# -- scikit-learn classifiers plugged in by instance -------------------------------------------------------

@pytest.mark.parametrize("estimator", [LogisticRegression(), KNeighborsClassifier(5), RidgeClassifier()],
                         ids=lambda e: type(e).__name__)
def test_a_plugged_in_instance_drives_the_learner_and_stays_unfitted(estimator):
    X, y = overlapping()
    learner = CBALearner(estimator, seed=0, retrain_every=2).fit(X, y)
    assert learner.decide([-2.0, 0.0]).action == 0 and learner.decide([3.5, 0.0]).action == 1
    learner.demonstrate([0.0, 0.0], 0)
    learner.demonstrate([1.0, 0.0], 1)  # a retrain: clones again
    assert learner._model.classifier.estimator_ is not estimator
    with pytest.raises(NotFittedError):
        check_is_fitted(estimator)
    assert len(learner.thresholds["confidence"]) == 2


def test_a_policy_without_scores_is_rejected():
    from sklearn.cluster import KMeans

    with pytest.raises(TypeError, match="got KMeans"):
        CBALearner(KMeans())


# -- save / load -------------------------------------------------------------------------------------------

POLICIES = [*CLASSIFIER_NAMES, LogisticRegression(C=0.5), KNeighborsClassifier(7)]


@pytest.mark.parametrize("policy", POLICIES, ids=str)
def test_save_and_load_give_the_same_decisions(policy, tmp_path):
    X, y = overlapping(n=60)
    learner = CBALearner(policy, method="cba", seed=3, retrain_every=4, autonomy=0.6).fit(X, y)
    for s, a in zip(X[:6] + 0.05, y[:6]):  # some interaction: one retrain, two pending demonstrations
        if learner.decide(s).asks:
            learner.demonstrate(s, a)
        else:
            learner.correct(a)
    path = learner.save(tmp_path / "learner.json")
    data = json.loads(path.read_text())  # plain JSON, no pickle
    assert data["format"] == "cba-learner" and len(data["demonstrations"]) == len(learner.demonstrations)
    loaded = CBALearner.load(path)
    a, b = loaded.cba_config, learner.cba_config
    pa, pb = a.pop("policy"), b.pop("policy")
    assert a == b and loaded.autonomy == learner.autonomy
    assert pa == pb if isinstance(pb, str) else (type(pa), pa.get_params()) == (type(pb), pb.get_params())
    assert loaded.demonstrations == learner.demonstrations
    assert loaded.trained_on == learner.trained_on and loaded.model_info == learner.model_info
    assert loaded.thresholds == learner.thresholds
    for s in QUERIES[:60]:
        assert loaded.decide(s) == learner.decide(s)
    # and both continue identically
    for s in QUERIES[60:70]:
        learner.demonstrate(s, 0)
        loaded.demonstrate(s, 0)
        assert loaded.decide(s) == learner.decide(s)


def test_load_from_a_dict_and_restore():
    learner = trained(seed=2)
    other = CBALearner("gmm", seed=2).restore(learner.to_dict())
    assert all(other.decide(s) == learner.decide(s) for s in QUERIES[:30])


@pytest.mark.parametrize("content, message", [
    ("not json", "not a saved learner"),
    ('{"format": "something"}', "missing format 'cba-learner'"),
    ('{"format": "cba-learner", "version": 99}', "version 99"),
    ('{"format": "cba-learner", "version": 1, "config": {"policy": {"class": "os.system", "params": {}}}, '
     '"demonstrations": []}', "unknown policy class 'os.system'"),
])
def test_load_rejects_files_that_are_not_saved_learners(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        CBALearner.load(path)


def test_save_refuses_policies_it_cannot_write_as_json(tmp_path):
    from sklearn.ensemble import BaggingClassifier

    learner = trained()
    learner._options = learner.options.replace(policy=BaggingClassifier(LogisticRegression()))
    with pytest.raises(ValueError, match="cannot save a policy of class sklearn.ensemble._bagging.BaggingClassifier"):
        learner.save(tmp_path / "x.json")


def test_save_refuses_a_balanced_instance_and_keeps_the_balanced_name(tmp_path):
    from sklearn.ensemble import ExtraTreesClassifier

    X, y = overlapping(n=60, seed=2)
    balanced = SklearnConfidenceClassifier(ExtraTreesClassifier(10, bootstrap=True), balanced=True)
    with pytest.raises(ValueError, match="cannot save a SklearnConfidenceClassifier with balanced=True.*"
                                         "'extra-trees-balanced'"):
        CBALearner(balanced).fit(X, y).save(tmp_path / "x.json")  # saved plain, it would load unbalanced
    learner = CBALearner("extra-trees-balanced").fit(X, y)
    learner.save(tmp_path / "y.json")
    again = CBALearner.load(tmp_path / "y.json")
    assert again.options.policy == "extra-trees-balanced"
    Q = np.random.default_rng(3).normal(0, 2, (30, 2))
    assert [learner.decide(s).to_dict() for s in Q] == [again.decide(s).to_dict() for s in Q]


# -- determinism ----------------------------------------------------------------------------------------

def run_session(policy, seed):
    X, y = overlapping(n=80, seed=11)
    learner = CBALearner(policy, seed=seed, retrain_every=5).fit(X[:60], y[:60])
    out = []
    for s, a in zip(X[60:], y[60:]):
        d = learner.decide(s)
        out.append(d)
        if d.asks:
            learner.demonstrate(s, a)
        elif d.action != a:
            learner.correct(a)
    out += [learner.decide(s) for s in QUERIES[:40]]
    return out, learner.thresholds, learner.model_info


@pytest.mark.parametrize("policy", CLASSIFIER_NAMES)
def test_a_session_is_deterministic_for_a_seed(policy):
    assert run_session(policy, 7) == run_session(policy, 7)


def test_the_seed_changes_the_held_out_split():
    X, y = overlapping(seed=2)
    ts = {tuple(CBALearner("gmm", seed=s).fit(X, y).thresholds["confidence"]) for s in range(4)}
    assert len(ts) > 1


# -- the mixin ---------------------------------------------------------------------------------------------

class Agent(CBAMixin):
    """Any class can carry Algorithm 2."""

    def __init__(self, name):
        self.name = name
        self._cba_setup("gmm", method="cba", retrain_every=1, actions=2)


def test_the_mixin_gives_any_class_the_algorithm():
    agent = Agent("car")
    assert agent.decide([0.0, 0.0]).asks
    agent.demonstrate([0.0, 0.0], 0)
    agent.decide([5.0, 0.0])
    agent.demonstrate([5.0, 0.0], 1)
    agent.demonstrate([0.2, 0.0], 0)
    agent.demonstrate([5.2, 0.0], 1)
    assert agent.act([5.1, 0.0]) == 1 and agent.name == "car"
    assert agent.cba_config["actions"] == [0, 1]


# --------------------------------------------------------------------------- discrete features
def test_discrete_features_make_the_gmm_condition_on_the_cell():
    """With ``discrete_features`` the GMM is one mixture per (cell, action); the action can flip
    with the cell where one pooled mixture on every column cannot tell the cells apart well."""
    from cba import CellGaussianMixtureClassifier

    rng = np.random.default_rng(0)
    lane = rng.integers(0, 2, 400).astype(float)
    x = rng.normal(0, 1, 400)
    X, y = np.c_[lane, x], ((x > 0) ^ (lane == 1)).astype(int)
    learner = CBALearner("gmm", method="tg", discrete_features=[0], seed=0).fit(X, y)
    assert learner.options.discrete_features == (0,)
    assert isinstance(learner.model.classifier, CellGaussianMixtureClassifier)
    assert [learner.act(s) for s in ([0, 1.5], [1, 1.5], [0, -1.5], [1, -1.5])] == [1, 0, 0, 1]
    assert learner.to_dict()["config"]["discrete_features"] == [0]
    again = CBALearner.load(json.loads(json.dumps(learner.to_dict())))
    assert again.options.discrete_features == (0,) and again.act([1, 1.5]) == 0


@pytest.mark.parametrize("bad, fragment", [([], "non-empty"), ([0, 0], "distinct"), ([-1], ">= 0"), ("0", "list"),
                                           ([1.5], "column"), ([4], "state has 4 columns")])
def test_bad_discrete_features_are_refused(bad, fragment):
    with pytest.raises(ValueError, match=fragment):
        CBALearner("gmm", discrete_features=bad, n_features=4)


def test_discrete_features_beyond_the_first_state_are_refused_there():
    learner = CBALearner("gmm", discrete_features=[3])
    with pytest.raises(ValueError, match="discrete_features names column 3"):
        learner.demonstrate([0.0, 1.0], 0)
    assert len(learner.demonstrations) == 0


# -- bad input found by a new user's tries (2026-12-18) ------------------------------------------

def test_a_fit_the_classifier_refuses_adds_nothing():
    from sklearn.base import BaseEstimator, ClassifierMixin

    class Refuses(ClassifierMixin, BaseEstimator):
        def fit(self, X, y):
            raise ValueError("no, thanks")

        def predict_proba(self, X):
            return np.ones((len(X), 1))

    learner = CBALearner(Refuses())
    with pytest.raises(ValueError, match="no, thanks"):
        learner.fit([[0.0], [1.0]], [0, 1])
    assert learner.demonstrations == () and learner.options.n_features is None and learner.trained_on == 0


@pytest.mark.parametrize("call, message", [
    (lambda l: l.fit([[0.0], [1.0]], 0), r"fit\(\) actions must be a sequence with one action per state, got 0"),
    (lambda l: l.fit([[0.0], [1.0]], "01"), r"fit\(\) actions must be a sequence"),
    (lambda l: l.fit([[0.0], [1.0]], [0, 1], source=None), r"fit\(\) source must be one of"),
])
def test_fit_names_a_bad_argument(call, message):
    learner = CBALearner()
    with pytest.raises(ValueError, match=message):
        call(learner)
    assert learner.demonstrations == ()


def test_repeated_actions_and_classes_are_refused():
    from sklearn.ensemble import RandomForestClassifier

    with pytest.raises(ValueError, match=r"actions must not repeat an action, got \[0, 0, 1\]"):
        CBALearner(actions=[0, 0, 1])
    with pytest.raises(TypeError, match=r"got the class RandomForestClassifier \(write RandomForestClassifier\(\)\)"):
        CBALearner(RandomForestClassifier)


def test_an_unseeded_instance_depends_only_on_the_learners_data_not_on_numpys_global_state():
    from sklearn.ensemble import RandomForestClassifier

    rng = np.random.default_rng(0)
    X, y, Q = rng.normal(size=(80, 2)), rng.integers(0, 3, 80), rng.normal(size=(50, 2))
    runs = []
    for g in (1, 2):
        np.random.seed(g)
        learner = CBALearner(RandomForestClassifier(20), seed=3).fit(X, y)
        runs.append([learner.decide(q) for q in Q])
    assert runs[0] == runs[1]
    np.random.seed(7)
    loaded = CBALearner.load(learner.to_dict())  # a saved learner rebuilds the same model
    assert [(d.action, d.confidence) for d in (loaded.decide(q) for q in Q)] == \
        [(d.action, d.confidence) for d in runs[1]]


@pytest.mark.parametrize("policy", ["svm-quadratic", "svm-rbf"])
def test_the_svms_leave_numpys_global_state_alone(policy):
    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(60, 2)), rng.integers(0, 3, 60)
    np.random.seed(0)
    expected = np.random.rand()
    np.random.seed(0)
    CBALearner(policy).fit(X, y)
    assert np.random.rand() == expected


def test_a_one_against_one_svm_is_refused_not_misread():
    from sklearn.svm import SVC

    rng = np.random.default_rng(0)
    X, y = rng.normal(size=(60, 2)), rng.integers(0, 3, 60)
    with pytest.raises(ValueError, match=r"a margin per pair of classes; .*decision_function_shape='ovr'"):
        CBALearner(SVC(decision_function_shape="ovo"))  # refused before any demonstration
    with pytest.raises(ValueError, match=r"a margin per pair of classes"):
        CBALearner(SklearnConfidenceClassifier(SVC(decision_function_shape="ovo")))  # wrapped, too
    with pytest.raises(ValueError, match=r"a column per pair of classes \(decision_function_shape='ovo'\)"):
        SklearnConfidenceClassifier(SVC(decision_function_shape="ovo")).fit(X, y)  # the classifier alone: at fit
    CBALearner(SVC()).fit(X, y)  # one-against-rest: one column per class


def test_a_mixin_without_setup_says_so():
    class Agent(CBAMixin):
        def __init__(self):
            pass

    with pytest.raises(AttributeError, match="call self._cba_setup"):
        Agent().decide([0.0])
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        Agent().nope


@pytest.mark.parametrize("action", [2**63, -2**63 - 1, 10**20])
def test_an_action_beyond_64_bits_is_refused(action):
    with pytest.raises(ValueError, match="action must fit in a 64-bit integer"):
        CBALearner().fit([[0.0], [1.0]], [0, action])


def test_class_weight_and_numpy_parameters_survive_a_save():
    """JSON makes class_weight's integer classes strings, and numpy scalars were "not plain JSON"."""
    from sklearn.neighbors import KNeighborsClassifier

    X = np.array([[0.0], [1.0], [2.0], [5.0], [6.0], [7.0]])
    y = [0, 0, 0, 1, 1, 1]
    for policy in (LogisticRegression(class_weight={0: 1, 1: 3}), KNeighborsClassifier(n_neighbors=np.int64(3))):
        learner = CBALearner(policy, seed=0).fit(X, y)
        again = CBALearner.load(json.loads(json.dumps(learner.to_dict())))
        assert [again.decide(x) for x in X] == [learner.decide(x) for x in X]
    assert again.options.policy.get_params()["n_neighbors"] == 3


def test_save_writes_the_whole_file_or_leaves_the_one_there_as_it_was(tmp_path, monkeypatch):
    """A write that fails half-way (a full disk) must not leave half a learner where a whole one was."""
    X, y = [[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1]
    path = CBALearner().fit(X, y).save(tmp_path / "learner.json")
    before = path.read_text()
    bigger = CBALearner().fit(X * 3, y * 3)

    real_fsync = os.fsync

    def full_disk(fd):  # the text was written, the disk cannot take it: the file there is half of it
        os.ftruncate(fd, os.fstat(fd).st_size // 2)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space left"):
        bigger.save(path)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert path.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == ["learner.json"]
    assert CBALearner.load(path).trained_on == 4
    assert CBALearner.load(bigger.save(path)).trained_on == 12  # and a save that works replaces it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["learner.json"]


@pytest.mark.parametrize("method", ["cba", "ce_m"])
def test_query_is_the_decision_decide_makes_without_making_it(method):
    learner = trained(method)
    for state in (HOME, AWAY, FAR):
        t = learner.timestep
        q = learner.query(state)
        assert learner.timestep == t
        assert q == learner.decide(state) and learner.timestep == t + 1
    # a query after an autonomous decision leaves s_c (the state correct() labels) as it was
    assert learner.decide(HOME).autonomous
    learner.query(AWAY)
    learner.query(FAR)
    if method == "cba":
        assert learner.correct(1).state == tuple(HOME)
    fresh = CBALearner()
    assert fresh.query([0.0, 1.0]).action is None and fresh.timestep == 0
    with pytest.raises(ValueError, match="correct"):
        fresh.correct(0)
    with pytest.raises(ValueError, match="NaN or inf"):
        learner.query([math.nan, 0.0])


def test_a_restore_ends_the_decision_in_progress():
    """After a restore the old session's s_c is gone: a correction has nothing to label."""
    learner = CBALearner(method="cd", actions=2).fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
    learner.decide([0.4])
    learner.restore(CBALearner(actions=2).fit([[0.0], [5.0]], [0, 1]).to_dict())
    assert learner.last_decision is None
    with pytest.raises(ValueError, match="needs an autonomous decision to correct"):
        learner.correct(1)


def test_a_learner_with_64_bit_actions_saves_and_loads():
    a = 2**31
    learner = CBALearner(seed=0).fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, a, a])
    again = CBALearner.load(learner.to_dict())
    assert [d.action for d in again.demonstrations] == [0, 0, a, a] and again.act([5.5]) == a


@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_the_distance_test_does_not_depend_on_where_the_states_lie(offset):
    """States far from 0 for their spread (raw coordinates) are measured from the first state: the
    uncentred |x|^2 - 2 x.s + |s|^2 rounds off about 1e-8 |x|, which at 1e6 is the spread itself, and
    tau_dist's floor, 1e-6 of the largest norm, would make a state 85 tau_dist away familiar."""
    rng = np.random.default_rng(0)
    Z = rng.normal(0.0, 0.01, (200, 3))
    learner = CBALearner(seed=0).fit(offset + Z, (Z[:, 0] > 0).astype(int))
    tau = learner.thresholds["distance"]
    assert tau == pytest.approx(CBALearner(seed=0).fit(Z, (Z[:, 0] > 0).astype(int)).thresholds["distance"], rel=1e-6)
    far = learner.query(offset + np.array([1.0, 0.0, 0.0]))
    assert not far.familiar and far.distance == pytest.approx(np.min(np.linalg.norm(Z - [1.0, 0, 0], axis=1)), rel=1e-6)
    assert learner.query(offset + Z[5]).familiar and learner.query(offset + Z[5]).distance < 1e-6


def test_fit_refuses_what_a_single_state_refuses():
    with pytest.raises(ValueError, match=r"fit\(\) states must be rows of real numbers"):
        CBALearner().fit([[None], [1.0]], [0, 1])
    with pytest.raises(ValueError, match=r"fit\(\) states must be rows of real numbers"):
        CBALearner().fit([["0"], ["1"]], [0, 1])


def test_a_decision_read_back_equals_the_one_written():
    from cba import Decision

    for d in (CBALearner().decide([0.0, 1.0]),  # no model: confidence NaN
              CBALearner(seed=0).fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1]).decide([5.5])):
        assert Decision.from_dict(json.loads(json.dumps(d.to_dict()))) == d
