"""The confidence gate on overlapping classes, and the forest's out-of-bag confidence.

`test_the_gate_holds_back_most_mistakes_and_acts_on_most_states` is the check of issue 11, item 3.

The toy: two action classes, equally likely, ``N((0, 0), I)`` and ``N((1.7, 0), I)`` in 2-D, so
the Bayes error is ``Phi(-0.85)`` = 19.8 %. For each built-in classifier (the names of
`cba.CLASSIFIER_NAMES`, and `CellGaussianMixtureClassifier`, whose states get a discrete cell
column drawn independently of the class), a `CBALearner` with ``method="ce_m"`` (the paper's
multiple thresholds by the mean rule, and the distance test) is fitted on 500 demonstrations,
then decides 2000 fresh states with its own ``decide``. A mistake is a state where the
learner's action is not the state's label.

The criteria (the issue's "hold back most of the errors while still acting on most states"):

- of the mistakes, the share the gate acts on is below 50 %;
- of all states, the share it acts on is above 50 %.

The toy, the sizes and the two 50 % bounds were fixed before any result was seen. Both shares are
pooled over 5 seeds (fresh data each): that was chosen after seeing that one draw's share of
mistakes acted on moves by about +-0.05 from seed to seed for every classifier, the GMM
included, as each threshold rests on some 25 held-out mistakes. For scale: the true posterior
with the mean rule and unlimited data acts on 46 % of its mistakes and on 73 % of the states
here, so the bound is not loose.

Measured (mistakes acted on / states acted on, pooled): gmm 48.9 / 71.7 %, random-forest 45.0 /
68.2 % (with the vote share as its confidence it was 46.2 / 65.8 %), extra-trees 44.3 / 70.0 %
(extra-trees-balanced 45.1 / 70.8 %, the two classes being equally likely here; extra-trees-all 48.1 / 70.1 %, its confidence the vote share), svm-quadratic 43.1 / 69.3 %,
cell-gmm 49.5 / 69.3 %; svm-rbf fails with 51.3 / 74.1 % (`KNOWN_FAILURES`). With the
thresholds set out of bag (``holdout="out-of-bag"``, no second forest): random-forest 47.5 /
72.4 %, extra-trees 47.0 / 71.6 % (the same run gave 45.8 / 70.7 and 44.3 / 70.0 % with the
default 25 % held out).
"""

import json

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier
from sklearn.svm import SVC
from sklearn.utils.estimator_checks import parametrize_with_checks

from cba import CLASSIFIER_NAMES, CBALearner
from cba.classifiers import CellGaussianMixtureClassifier, SklearnConfidenceClassifier, make_classifier

SEPARATION = 1.7  # Bayes error Phi(-SEPARATION / 2) = 0.198
SEEDS = range(5)
N_TRAIN, N_TEST = 500, 2000
POLICIES = [*CLASSIFIER_NAMES, "cell-gmm"]
#: Measured failures, kept visible (strict: a fix makes the test say so). Not loosened to pass.
KNOWN_FAILURES = {
    "svm-rbf": "the RBF SVM's margin acts on 51.3 % of its mistakes (pooled over the 5 seeds; 0.49-0.52 at "
               "300-3000 demonstrations over 20 seeds): it ranks its mistakes worse than a posterior does",
}


def overlapping(n, rng, cell=False):
    """``n`` states of the two overlapping classes and their labels (with a cell column in front)."""
    y = rng.integers(0, 2, n)
    X = rng.normal(0.0, 1.0, (n, 2))
    X[:, 0] += SEPARATION * y
    if cell:
        X = np.c_[rng.integers(0, 2, n).astype(float), X]
    return X, y


def _policy(name):
    return CellGaussianMixtureClassifier(discrete_features=(0,)) if name == "cell-gmm" else name


def gate(name, seed, **options):
    """(acted on, mistaken) for each fresh state: the learner's own decisions."""
    rng = np.random.default_rng([seed, 11])
    cell = name == "cell-gmm"
    X, y = overlapping(N_TRAIN, rng, cell)
    Xt, yt = overlapping(N_TEST, rng, cell)
    learner = CBALearner(_policy(name), method="ce_m", seed=seed, **options).fit(X, y)
    decisions = [learner.decide(s) for s in Xt]
    acted = np.array([d.autonomous for d in decisions])
    wrong = np.array([d.action for d in decisions]) != yt
    return acted, wrong


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[name]))
                                  if name in KNOWN_FAILURES else name for name in POLICIES])
def test_the_gate_holds_back_most_mistakes_and_acts_on_most_states(name):
    acted, wrong = map(np.concatenate, zip(*(gate(name, seed) for seed in SEEDS)))
    assert 0.15 < wrong.mean() < 0.30  # the classifier itself errs about as often as the overlap makes it
    mistakes_acted_on = acted[wrong].mean()
    assert mistakes_acted_on < 0.5, f"{name}: the gate acts on {mistakes_acted_on:.1%} of the mistakes"
    assert acted.mean() > 0.5, f"{name}: the gate acts on only {acted.mean():.1%} of the states"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
def test_the_gate_holds_with_thresholds_set_out_of_bag(name):
    """The same bounds with ``holdout="out-of-bag"`` (no second forest; every demonstration judged
    by the trees that did not see it)."""
    acted, wrong = map(np.concatenate, zip(*(gate(name, seed, holdout="out-of-bag") for seed in SEEDS)))
    assert 0.15 < wrong.mean() < 0.30
    mistakes_acted_on = acted[wrong].mean()
    assert mistakes_acted_on < 0.5, f"{name}: the gate acts on {mistakes_acted_on:.1%} of the mistakes"
    assert acted.mean() > 0.5, f"{name}: the gate acts on only {acted.mean():.1%} of the states"


# -- the forest's out-of-bag confidence ----------------------------------------------------------


def _true_confidence(X, actions):
    """p(a | s) of the toy for the given actions: a logistic in the first coordinate."""
    p1 = 1.0 / (1.0 + np.exp(-SEPARATION * (X[:, 0] - SEPARATION / 2)))
    return np.where(actions == 1, p1, 1.0 - p1)


def test_the_out_of_bag_confidence_is_closer_to_the_true_posterior_than_the_vote_share():
    """Where the classes overlap the vote share of fully grown trees is too sure of itself; the
    out-of-bag shares of the same trees are nearer p(a | s), and the actions do not change."""
    rng = np.random.default_rng(4)
    X, y = overlapping(1000, rng)
    Q = overlapping(3000, rng)[0]
    vote = SklearnConfidenceClassifier(RandomForestClassifier(50, random_state=0)).fit(X, y)
    oob = make_classifier("random-forest").fit(X, y)
    a, c_oob, b = oob.classify(Q)
    a_vote, c_vote, b_vote = vote.classify(Q)
    np.testing.assert_array_equal(a, a_vote)
    np.testing.assert_array_equal(b, b_vote)
    truth = _true_confidence(Q, a)
    assert np.abs(c_oob - truth).mean() < 0.8 * np.abs(c_vote - truth).mean()
    # graded: hardly any state at the top, where a quarter of the vote shares sit
    assert np.mean(c_oob >= 0.99) < 0.02 and np.mean(c_vote >= 0.99) > 0.1


@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
def test_the_built_in_forests_keep_the_forests_vote_as_their_action_and_probabilities(name):
    rng = np.random.default_rng(5)
    X, y = rng.normal(0, 1, (200, 3)), rng.integers(0, 3, 200)
    clf = make_classifier(name, seed=2).fit(X, y)
    Q = rng.normal(0, 2, (300, 3))
    P = clf.estimator_.predict_proba(Q)
    a, c, _ = clf.classify(Q)
    np.testing.assert_array_equal(a, clf.estimator_.classes_[P.argmax(axis=1)])
    np.testing.assert_array_equal(clf.predict_proba(Q), P)
    assert ((c > 0) & (c < 1)).all()
    np.testing.assert_array_equal(clf.classify(Q[:1])[1], c[:1])  # one row as in a batch


def test_the_out_of_bag_confidence_counts_the_left_out_demonstrations_in_each_leaf():
    """Against a direct count: per tree, the out-of-bag points that share the query's leaf."""
    rng = np.random.default_rng(6)
    X, y = rng.normal(0, 1, (120, 2)), rng.integers(0, 2, 120)
    clf = SklearnConfidenceClassifier(RandomForestClassifier(7, random_state=1), out_of_bag=True).fit(X, y)
    Q = rng.normal(0, 1, (40, 2))
    a, c, _ = clf.classify(Q)
    forest, expected = clf.estimator_, np.zeros(len(Q))
    X32, Q32 = X.astype(np.float32), Q.astype(np.float32)
    for tree, inbag in zip(forest.estimators_, forest.estimators_samples_):
        out = np.setdiff1d(np.arange(len(X)), inbag)
        leaf_out, leaf_q = tree.apply(X32[out]), tree.apply(Q32)
        for i, leaf in enumerate(leaf_q):
            labels = y[out][leaf_out == leaf]
            share = tree.tree_.value[leaf, 0] / tree.tree_.value[leaf, 0].sum()
            expected[i] += (np.sum(labels == a[i]) + share[a[i]]) / (len(labels) + 1)
    np.testing.assert_allclose(c, expected / len(forest.estimators_), rtol=1e-12)


@pytest.mark.parametrize("forest", [RandomForestClassifier(7, random_state=1),
                                    ExtraTreesClassifier(7, bootstrap=True, random_state=2)])
def test_each_demonstration_is_classified_by_the_trees_that_did_not_see_it(forest):
    """`classify_out_of_bag` against a direct count: for demonstration i, only the trees whose
    bootstrap left it out; their vote, and per tree the other out-of-bag points in its leaf."""
    rng = np.random.default_rng(8)
    X, y = rng.normal(0, 1, (90, 2)), rng.integers(0, 3, 90)
    X[60:75] = X[45:60]  # repeated states, some with another label
    X = np.round(X, 1)   # and states that share a value
    clf = SklearnConfidenceClassifier(forest, out_of_bag=True).fit(X, y)
    a, c, db, used = clf.classify_out_of_bag(X, y)
    n = len(X)
    votes, conf, trees = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    X32 = X.astype(np.float32)
    for tree, inbag in zip(clf.estimator_.estimators_, clf.estimator_.estimators_samples_):
        out = np.setdiff1d(np.arange(n), inbag)
        leaves = tree.apply(X32[out])
        for i, leaf in zip(out, leaves):
            value = tree.tree_.value[leaf, 0]
            others = y[out][(leaves == leaf) & (out != i)]
            votes[i] += value
            conf[i] += [(np.sum(others == k) + value[k] / value.sum()) / (len(others) + 1) for k in range(3)]
            trees[i] += 1
    assert used.tolist() == (trees > 0).tolist() and 0 < used.sum() < n  # 7 trees: a few are never out
    expected = votes[used].argmax(axis=1)
    np.testing.assert_array_equal(a, clf.classes_[expected])
    np.testing.assert_allclose(c, conf[used][np.arange(used.sum()), expected] / trees[used], rtol=1e-12)
    np.testing.assert_array_equal(db, expected)


def test_classify_out_of_bag_with_one_class_without_the_option_or_on_other_data():
    one = SklearnConfidenceClassifier(RandomForestClassifier(5), out_of_bag=True).fit(np.zeros((4, 1)), [2, 2, 2, 2])
    a, c, db, used = one.classify_out_of_bag(np.zeros((4, 1)), [2, 2, 2, 2])
    assert a.tolist() == [2] * 4 and c.tolist() == [1.0] * 4 and db.tolist() == [0] * 4 and used.all()
    plain = SklearnConfidenceClassifier(RandomForestClassifier(5)).fit(np.zeros((4, 1)), [0, 1, 0, 1])
    with pytest.raises(ValueError, match="classify_out_of_bag needs out_of_bag=True"):
        plain.classify_out_of_bag(np.zeros((4, 1)), [0, 1, 0, 1])
    X, y = np.arange(8.0)[:, None], np.array([0, 1] * 4)
    fitted = SklearnConfidenceClassifier(RandomForestClassifier(5), out_of_bag=True).fit(X, y)
    for other in ((X + 1, y), (X, 1 - y), (X[:6], y[:6])):
        with pytest.raises(ValueError, match="needs the demonstrations of the last fit"):
            fitted.classify_out_of_bag(*other)


@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
def test_out_of_bag_thresholds_come_from_the_forest_itself_with_no_second_fit(name, monkeypatch):
    """``holdout="out-of-bag"``: one classifier is fitted per retrain, and the thresholds are the
    paper's rule (the mean confidence of the mistakes, per boundary) on its out-of-bag
    classification of every demonstration."""
    from cba import boundary_thresholds

    fits = []
    real_fit = SklearnConfidenceClassifier.fit
    monkeypatch.setattr(SklearnConfidenceClassifier, "fit", lambda self, X, y: fits.append(len(X)) or real_fit(self, X, y))
    X, y = overlapping(300, np.random.default_rng(3))
    learner = CBALearner(name, method="ce_m", seed=4, holdout="out-of-bag").fit(X, y)
    assert fits == [300]
    clf = learner.model.classifier
    a, c, db, used = clf.classify_out_of_bag(X, y)
    assert used.all() and 0.1 < np.mean(a != y) < 0.35  # held-out mistakes, as the overlap makes
    np.testing.assert_allclose(learner.model.thresholds, boundary_thresholds(2, db, c, a != y, "mean"))
    fits.clear()
    CBALearner(name, method="ce_m", seed=4).fit(X, y)
    assert fits == [300, 225]  # the default: a second classifier on 75 % of them


@pytest.mark.parametrize("options, message", [
    (dict(holdout="oob"), "holdout must be a number in \\(0, 1\\) or 'out-of-bag', got 'oob'"),
    (dict(holdout=True), "holdout must be a number"),
    (dict(policy="gmm", holdout="out-of-bag"), "holdout='out-of-bag' needs a forest with out-of-bag confidence"),
    (dict(policy="svm-quadratic", holdout="out-of-bag"), "got policy 'svm-quadratic'"),
    (dict(policy=SklearnConfidenceClassifier(RandomForestClassifier(5)), holdout="out-of-bag"),
     "needs a classifier that classifies its demonstrations out of bag .* got SklearnConfidenceClassifier"),
    (dict(policy=SklearnConfidenceClassifier(SVC()), holdout="out-of-bag"), "out of bag"),
    (dict(policy=SklearnConfidenceClassifier(ExtraTreesClassifier(5), out_of_bag=True), holdout="out-of-bag"),
     "a bootstrap forest"),  # bootstrap=False: no tree leaves any demonstration out
    (dict(policy=RandomForestClassifier(5), holdout="out-of-bag"), "got RandomForestClassifier"),  # wrapped without
])
def test_out_of_bag_thresholds_need_an_out_of_bag_forest(options, message):
    with pytest.raises(ValueError, match=message):
        CBALearner(**options)


def test_a_learner_with_out_of_bag_thresholds_saves_and_loads_to_the_same_model(tmp_path):
    X, y = overlapping(80, np.random.default_rng(13))
    learner = CBALearner(method="cba", seed=2, holdout="out-of-bag").fit(X, y)
    back = CBALearner.load(learner.save(tmp_path / "oob.json"))
    assert back.options.holdout == "out-of-bag"
    np.testing.assert_array_equal(back.model.thresholds, learner.model.thresholds)
    Q = overlapping(50, np.random.default_rng(14))[0]
    assert [back.decide(s) for s in Q] == [learner.decide(s) for s in Q]


@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_few_rows_descend_all_trees_at_once_to_the_same_numbers(name, seed):
    """Up to 16 rows take `_FlatForest` (every tree at once), more the trees one by one: the
    actions, confidences and boundaries are the same to the bit, on driving-shaped data with a
    discrete lane, three actions, repeated states and queries on the split values themselves."""
    from cba.classifiers import _FLAT_ROWS

    rng = np.random.default_rng(seed)
    X = np.c_[rng.integers(0, 5, 400), np.round(rng.uniform(-25, 25, (400, 3)), 1)]
    X[200:220] = X[0]                                   # repeated states
    y = np.where(X[:, 2] < -3 + 2 * X[:, 0], 1 + (X[:, 0] > 2), 0)
    flip = rng.random(400) < 0.1                        # label noise
    y[flip] = rng.integers(0, 3, int(flip.sum()))
    clf = make_classifier(name, seed=seed).fit(X, y)
    Q = np.r_[rng.normal(0, 12, (60, 4)), X[:20]]
    tree = clf.estimator_.estimators_[0].tree_
    Q[0, tree.feature[0]] = tree.threshold[0]           # exactly on the root's split
    batch = clf.classify(Q)
    assert len(Q) > _FLAT_ROWS
    for size in (1, 3, _FLAT_ROWS):
        for lo in range(0, len(Q), size):
            part = clf.classify(Q[lo:lo + size])
            for whole, piece in zip(batch, part):
                np.testing.assert_array_equal(piece, whole[lo:lo + size])


def test_a_non_finite_state_is_refused_whatever_the_rows():
    """The all-at-once descent and the tree-by-tree one would treat a NaN differently: refused."""
    rng = np.random.default_rng(11)
    clf = make_classifier("extra-trees").fit(rng.normal(0, 1, (60, 2)), rng.integers(0, 2, 60))
    for rows in (1, 40):
        Q = rng.normal(0, 1, (rows, 2))
        Q[0, 1] = np.nan
        with pytest.raises(ValueError, match="needs finite states"):
            clf.classify(Q)


@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
def test_the_out_of_bag_confidence_is_deterministic_and_the_wrapper_clones(name):
    rng = np.random.default_rng(7)
    X, y = rng.normal(0, 1, (150, 2)), rng.integers(0, 2, 150)
    Q = rng.normal(0, 1, (50, 2))
    first = make_classifier(name, seed=3)
    twin = clone(first)
    assert twin.get_params()["out_of_bag"] is True
    np.testing.assert_array_equal(first.fit(X, y).classify(Q)[1], twin.fit(X, y).classify(Q)[1])
    assert make_classifier(first).out_of_bag is True


@pytest.mark.parametrize("estimator, out_of_bag, message", [
    (RandomForestClassifier(5), "yes", "out_of_bag must be True or False, got 'yes'"),
    (SVC(), True, r"out_of_bag=True needs a RandomForestClassifier or ExtraTreesClassifier with bootstrap=True, got SVC\(\)"),
    (ExtraTreesClassifier(5), True, r"bootstrap=True, got ExtraTreesClassifier\(n_estimators=5\)"),
    (RandomForestClassifier(5, bootstrap=False), True, "bootstrap=True, got RandomForestClassifier"),
])
def test_bad_out_of_bag_settings_are_refused(estimator, out_of_bag, message):
    with pytest.raises(ValueError, match=message):
        SklearnConfidenceClassifier(estimator, out_of_bag=out_of_bag).fit(np.zeros((4, 1)), [0, 1, 0, 1])


def test_extra_trees_with_bootstrap_take_the_out_of_bag_confidence_too():
    rng = np.random.default_rng(8)
    X, y = rng.normal(0, 1, (100, 2)), rng.integers(0, 2, 100)
    clf = SklearnConfidenceClassifier(ExtraTreesClassifier(10, bootstrap=True, random_state=0), out_of_bag=True)
    a, c, _ = clf.fit(X, y).classify(X)
    np.testing.assert_array_equal(a, clf.estimator_.predict(X))
    assert ((c > 0) & (c <= 1)).all() and not np.allclose(c, clf.estimator_.predict_proba(X).max(axis=1))


@pytest.mark.parametrize("name", ["random-forest", "extra-trees"])
def test_a_learner_with_a_built_in_forest_saves_and_restores(tmp_path, name):
    rng = np.random.default_rng(9)
    X, y = overlapping(300, rng)
    learner = CBALearner(name, seed=4).fit(X, y)
    again = CBALearner.load(learner.save(tmp_path / "forest.json"))
    assert json.loads((tmp_path / "forest.json").read_text())["config"]["policy"] == name
    probe = overlapping(100, rng)[0]
    assert [again.decide(s) for s in probe] == [learner.decide(s) for s in probe]


def test_a_learner_with_an_out_of_bag_wrapper_instance_says_it_cannot_be_saved(tmp_path):
    """A file names only the estimator, so the option would be lost on the way back: refused."""
    policy = SklearnConfidenceClassifier(RandomForestClassifier(5, random_state=0), out_of_bag=True)
    learner = CBALearner(policy).fit(*overlapping(40, np.random.default_rng(10)))
    with pytest.raises(ValueError, match="out_of_bag=True.*use one of the policy names 'random-forest'.*'extra-trees-hybrid-balanced'"):
        learner.save(tmp_path / "l.json")
    assert not (tmp_path / "l.json").exists()
    plain = CBALearner(SklearnConfidenceClassifier(RandomForestClassifier(5, random_state=0)))
    plain.fit(*overlapping(40, np.random.default_rng(10)))
    assert CBALearner.load(plain.save(tmp_path / "plain.json")).trained_on == 40


@parametrize_with_checks([SklearnConfidenceClassifier(RandomForestClassifier(5, random_state=0), out_of_bag=True)])
def test_the_out_of_bag_wrapper_passes_scikit_learns_checks(estimator, check):
    check(estimator)


def test_the_default_policy_is_extra_trees_that_split_on_every_feature_at_random_cuts():
    """`cba.DEFAULT_POLICY`: 50 extremely randomised trees, all features at each split, bootstrap
    samples (for the out-of-bag confidence), with a fixed random state (a learner's classifier is
    a function of its demonstrations)."""
    from cba import DEFAULT_POLICY

    assert DEFAULT_POLICY == "extra-trees"
    clf = CBALearner(seed=5).fit(*overlapping(60, np.random.default_rng(12))).model.classifier
    assert isinstance(clf.estimator_, ExtraTreesClassifier) and clf.out_of_bag is True
    params = clf.estimator_.get_params()
    assert (params["n_estimators"], params["max_features"], params["bootstrap"], params["random_state"]) == \
        (50, None, True, 0)
