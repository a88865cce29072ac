"""Confidence classifiers C : s -> (a, c, db): what the confidence is, boundaries, named and plugged-in classifiers."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.cluster import KMeans
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LogisticRegression, RidgeClassifier
from sklearn.neighbors import KNeighborsClassifier
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils.validation import check_is_fitted

from cba import CLASSIFIER_NAMES, GaussianMixtureClassifier, SklearnConfidenceClassifier, make_classifier


def blobs(centres, n=60, spread=0.5, seed=0):
    rng = np.random.default_rng(seed)
    X = np.concatenate([rng.normal(c, spread, (n, len(c))) for c in centres])
    y = np.repeat(np.arange(len(centres)), n)
    return X, y


THREE = [(0.0, 0.0), (6.0, 0.0), (0.0, 6.0)]


# -- the GMM policy -------------------------------------------------------------------------------

def test_gmm_confidence_is_the_posterior_of_the_chosen_class():
    # one Gaussian per class (search off): the posterior can be written down with scipy
    X, y = blobs([(0.0, 0.0), (2.0, 1.0)], n=80, spread=1.0, seed=3)
    y[:20] = 1  # unequal priors: 100 vs 60 points
    clf = GaussianMixtureClassifier(search=False, start_components={0: 1, 1: 1}, reg_covar=1e-3).fit(X, y)
    mu, sd = X.mean(0), X.std(0)
    Z = (X - mu) / sd
    queries = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 1.0], [-1.0, 3.0], [4.0, -2.0]])
    Q = (queries - mu) / sd
    joint = []
    for c in (0, 1):
        Zc = Z[y == c]
        cov = np.cov(Zc, rowvar=False, bias=True) + 1e-3 * np.eye(2)
        joint.append(len(Zc) / len(Z) * multivariate_normal(Zc.mean(0), cov).pdf(Q))
    joint = np.array(joint).T
    post = joint / joint.sum(axis=1, keepdims=True)
    actions, conf, _ = clf.classify(queries)
    np.testing.assert_array_equal(actions, post.argmax(axis=1))
    np.testing.assert_allclose(conf, post.max(axis=1), rtol=1e-6)


def test_gmm_confidence_is_one_half_midway_between_mirrored_classes():
    rng = np.random.default_rng(1)
    X0 = rng.normal((3.0, 0.0), 1.0, (50, 2))
    X = np.r_[X0, -X0]
    y = np.r_[np.zeros(50, int), np.ones(50, int)]
    clf = GaussianMixtureClassifier(search=False, start_components={0: 1, 1: 1}).fit(X, y)
    _, conf, _ = clf.classify(np.zeros((1, 2)))
    assert conf[0] == pytest.approx(0.5, abs=1e-9)


def test_gmm_confidences_lie_between_one_over_k_and_one():
    X, y = blobs(THREE, spread=2.0)
    clf = GaussianMixtureClassifier().fit(X, y)
    grid = np.stack(np.meshgrid(np.linspace(-10, 15, 30), np.linspace(-10, 15, 30)), -1).reshape(-1, 2)
    _, conf, _ = clf.classify(grid)
    assert np.all(conf >= 1 / 3 - 1e-12) and np.all(conf <= 1 + 1e-12)


def test_gmm_boundary_is_a_component_of_the_chosen_class():
    X, y = blobs(THREE, n=80, spread=1.0)
    clf = GaussianMixtureClassifier().fit(X, y)
    assert clf.n_boundaries_ == sum(clf.components_.values()) == len(clf.component_class_)
    actions, _, db = clf.classify(X)
    assert np.all((0 <= db) & (db < clf.n_boundaries_))
    np.testing.assert_array_equal(clf.classes_[clf.component_class_[db]], actions)
    # boundaries_for attributes a row to the strongest component of the *given* action
    wrong = (actions + 1) % 3
    np.testing.assert_array_equal(clf.classes_[clf.component_class_[clf.boundaries_for(X, wrong)]], wrong)


def test_gmm_picks_more_components_for_a_class_made_of_separate_clusters():
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal((0, 0), 0.3, (60, 2)), rng.normal((5, 0), 0.3, (60, 2)), rng.normal((0, 5), 0.3, (60, 2)),
              rng.normal((10, 10), 0.5, (60, 2))]
    y = np.r_[np.zeros(180, int), np.ones(60, int)]
    clf = GaussianMixtureClassifier(random_state=0).fit(X, y)
    assert clf.components_[0] >= 3
    assert clf.components_[1] == 1


def test_gmm_without_search_uses_the_given_component_counts():
    X, y = blobs(THREE, n=60)
    clf = GaussianMixtureClassifier(search=False, start_components={0: 2, 1: 3, 2: 1}).fit(X, y)
    assert clf.components_ == {0: 2, 1: 3, 2: 1}
    assert clf.n_boundaries_ == 6


@pytest.mark.parametrize("n, per, cap", [(12, 5, 2), (4, 5, 1), (60, 5, 3)])
def test_gmm_respects_the_component_caps(n, per, cap):
    rng = np.random.default_rng(0)
    X = rng.normal(0, 1, (n, 2))
    y = np.zeros(n, int)
    clf = GaussianMixtureClassifier(max_components=3, min_points_per_component=per,
                                    start_components={0: 10}).fit(X, y)
    assert 1 <= clf.components_[0] <= cap


def _trajectory(n=300, seed=0):
    """States along a smooth noisy path, labelled by the side of a plane (as an expert's would be)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 6 * np.pi, n)
    X = np.c_[np.sin(t), np.cos(1.3 * t), 0.3 * np.sin(2.1 * t)] + rng.normal(0, 0.02, (n, 3))
    return X, (X[:, 0] + 0.5 * X[:, 1] > 0).astype(int)


def test_gmm_bic_penalty_one_is_bic():
    X, y = _trajectory()
    a = GaussianMixtureClassifier(random_state=3).fit(X, y)
    b = GaussianMixtureClassifier(random_state=3, bic_penalty=1.0).fit(X, y)
    assert a.components_ == b.components_
    np.testing.assert_array_equal(a.classify(X)[1], b.classify(X)[1])


def test_gmm_a_larger_bic_penalty_chooses_fewer_components():
    X, y = _trajectory()
    counts = [GaussianMixtureClassifier(random_state=0, bic_penalty=f).fit(X, y).components_ for f in (1.0, 3.0, 30.0)]
    assert counts[0][0] > 1 and counts[0][1] > 1  # the path looks like many clusters to BIC
    assert all(counts[1][a] <= counts[0][a] and counts[2][a] <= counts[1][a] for a in (0, 1))
    assert counts[2] == {0: 1, 1: 1}


def test_gmm_uniform_class_prior_is_the_likelihood_ratio():
    # 95 points of class 0 around 0, 5 of class 1 around 1.5: halfway, the empirical prior outvotes
    # class 1, equal priors do not; the component densities themselves are the same
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal(0, 1, (95, 1)), rng.normal(1.5, 0.3, (5, 1))]
    y = np.r_[np.zeros(95, int), np.ones(5, int)]
    emp = GaussianMixtureClassifier(random_state=0, search=False, start_components={0: 1, 1: 1}).fit(X, y)
    uni = GaussianMixtureClassifier(random_state=0, search=False, start_components={0: 1, 1: 1},
                                    class_prior="uniform").fit(X, y)
    np.testing.assert_allclose(uni.log_weights_ - emp.log_weights_,
                               np.log(0.5) - np.log(np.array([0.95, 0.05]))[emp.component_class_])
    Q = np.array([[1.4]])
    assert emp.classify(Q)[0][0] == 0 and uni.classify(Q)[0][0] == 1
    p = uni.predict_proba(Q)[0]
    assert p[1] > p[0] and p.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="class_prior must be one of"):
        GaussianMixtureClassifier(class_prior="balanced").fit(X, y)


@pytest.mark.parametrize("bad", [0, -1.0, float("inf"), float("nan"), "2", True])
def test_gmm_rejects_a_bad_bic_penalty(bad):
    X, y = blobs(THREE)
    with pytest.raises(ValueError, match="bic_penalty must be a number > 0"):
        GaussianMixtureClassifier(bic_penalty=bad).fit(X, y)


def test_gmm_handles_a_class_with_a_single_distinct_state():
    X = np.array([[0.0, 0.0]] * 5 + [[5.0, 5.0], [5.5, 5.0], [5.0, 5.5], [5.5, 5.5], [5.2, 5.1]])
    y = np.array([0] * 5 + [1] * 5)
    clf = GaussianMixtureClassifier().fit(X, y)
    actions, conf, _ = clf.classify(np.array([[0.0, 0.0], [5.2, 5.2]]))
    np.testing.assert_array_equal(actions, [0, 1])
    assert np.all(np.isfinite(conf))


def test_gmm_keeps_arbitrary_action_labels():
    X, y = blobs([(0.0, 0.0), (5.0, 5.0)])
    labels = np.array([7, 2])[y]
    clf = GaussianMixtureClassifier().fit(X, labels)
    np.testing.assert_array_equal(clf.classes_, [2, 7])
    np.testing.assert_array_equal(clf.classify(np.array([[0.0, 0.0], [5.0, 5.0]]))[0], [7, 2])


def test_gmm_fit_rejects_mismatched_lengths():
    with pytest.raises(ValueError, match="inconsistent numbers of samples: \\[3, 2\\]"):
        GaussianMixtureClassifier().fit(np.zeros((3, 2)), [0, 1])


def test_gmm_is_deterministic_for_a_random_state():
    X, y = blobs(THREE, spread=1.5, seed=4)
    a = GaussianMixtureClassifier(random_state=5).fit(X, y)
    b = GaussianMixtureClassifier(random_state=5).fit(X, y)
    assert a.components_ == b.components_
    np.testing.assert_array_equal(a.classify(X)[1], b.classify(X)[1])


# -- named classifiers -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", CLASSIFIER_NAMES)
def test_each_named_classifier_learns_three_separated_classes(name):
    X, y = blobs(THREE, n=40)
    clf = make_classifier(name, seed=0).fit(X, y)
    actions, conf, db = clf.classify(np.array(THREE))
    np.testing.assert_array_equal(actions, [0, 1, 2])
    assert conf.shape == db.shape == (3,)
    assert np.all((0 <= db) & (db < clf.n_boundaries_))
    assert np.mean(clf.classify(X)[0] == y) == 1.0


@pytest.mark.parametrize("name", CLASSIFIER_NAMES)
def test_each_named_classifier_is_less_confident_in_the_overlap(name):
    X, y = blobs([(0.0, 0.0), (3.0, 0.0)], n=150, spread=1.0, seed=2)
    clf = make_classifier(name, seed=0).fit(X, y)
    _, conf, _ = clf.classify(np.array([[1.5, 0.0], [-2.0, 0.0], [5.0, 0.0]]))
    assert conf[0] < conf[1] and conf[0] < conf[2]


def test_named_svms_score_with_the_margin():
    X, y = blobs([(0.0, 0.0), (3.0, 0.0)], n=50)
    for name in ("svm-quadratic", "svm-rbf"):
        clf = make_classifier(name).fit(X, y)
        assert not clf._proba
        f = clf.estimator_.decision_function(X[:5])
        np.testing.assert_allclose(clf.classify(X[:5])[1], np.abs(f))


def test_unknown_classifier_name():
    with pytest.raises(ValueError, match="unknown policy 'knn'"):
        make_classifier("knn")


@pytest.mark.parametrize("bad", [3, 2.5, None, True])
def test_make_classifier_rejects_non_classifiers(bad):
    with pytest.raises(TypeError, match="policy must be a classifier name or instance"):
        make_classifier(bad)


def test_an_estimator_without_scores_is_rejected():
    with pytest.raises(TypeError, match="needs predict_proba or decision_function, got KMeans"):
        make_classifier(KMeans(n_clusters=2))


def test_make_classifier_returns_a_fresh_gmm_with_the_seed():
    template = GaussianMixtureClassifier(max_components=4, random_state=99)
    clf = make_classifier(template, seed=3, start_components={0: 2})
    assert clf is not template
    assert (clf.max_components, clf.random_state, clf.start_components) == (4, 3, {0: 2})
    assert template.random_state == 99


# -- scikit-learn classifiers plugged in by instance ------------------------------------------------

@pytest.mark.parametrize("estimator", [LogisticRegression(), DecisionTreeClassifier(random_state=0),
                                       KNeighborsClassifier(3), RidgeClassifier()],
                         ids=lambda e: type(e).__name__)
def test_a_plugged_in_instance_is_cloned_not_fitted(estimator):
    X, y = blobs(THREE, n=30)
    params = estimator.get_params()
    clf = make_classifier(estimator, seed=5).fit(X, y)
    assert clf.estimator_ is not estimator and estimator.get_params() == params
    if params.get("random_state", 0) is None:  # an unseeded one gets the seed, on a copy
        assert clf.estimator is not estimator and clf.estimator.random_state == 5
    else:
        assert clf.estimator is estimator
    with pytest.raises(NotFittedError):
        check_is_fitted(estimator)
    np.testing.assert_array_equal(clf.classify(np.array(THREE))[0], [0, 1, 2])


def test_predict_proba_confidence_is_the_top_probability():
    X, y = blobs(THREE, n=30, spread=2.0)
    clf = SklearnConfidenceClassifier(LogisticRegression()).fit(X, y)
    P = clf.estimator_.predict_proba(X)
    a, c, db = clf.classify(X)
    np.testing.assert_allclose(c, P.max(axis=1))
    np.testing.assert_array_equal(a, P.argmax(axis=1))
    np.testing.assert_array_equal(db, a)


def test_decision_function_confidence_is_top_minus_runner_up():
    X, y = blobs(THREE, n=30, spread=2.0)
    clf = SklearnConfidenceClassifier(RidgeClassifier()).fit(X, y)
    D = clf.estimator_.decision_function(X)
    s = np.sort(D, axis=1)
    np.testing.assert_allclose(clf.classify(X)[1], s[:, -1] - s[:, -2])


def test_two_class_decision_function_confidence_is_the_absolute_margin():
    X, y = blobs([(0.0, 0.0), (3.0, 0.0)], n=30, spread=1.0)
    labels = np.array([4, 9])[y]
    clf = SklearnConfidenceClassifier(RidgeClassifier()).fit(X, labels)
    f = clf.estimator_.decision_function(X)
    a, c, db = clf.classify(X)
    np.testing.assert_allclose(c, np.abs(f))
    np.testing.assert_array_equal(a, np.where(f > 0, 9, 4))
    np.testing.assert_array_equal(db, (a == 9).astype(int))


def test_a_single_class_gives_that_class_with_confidence_one():
    clf = SklearnConfidenceClassifier(LogisticRegression()).fit(np.zeros((4, 2)), [3, 3, 3, 3])
    a, c, db = clf.classify(np.array([[10.0, 10.0], [0.0, 0.0]]))
    np.testing.assert_array_equal(a, [3, 3])
    np.testing.assert_array_equal(c, [1.0, 1.0])
    np.testing.assert_array_equal(db, [0, 0])
    assert clf.n_boundaries_ == 1


class _Scoreless(ClassifierMixin, BaseEstimator):
    def fit(self, X, y):
        return self

    def predict(self, X):
        return np.zeros(len(X))


def test_a_classifier_with_only_predict_is_rejected():
    with pytest.raises(TypeError, match="got _Scoreless"):  # at fit, as scikit-learn checks parameters
        SklearnConfidenceClassifier(_Scoreless()).fit(np.zeros((2, 1)), [0, 1])
    with pytest.raises(TypeError, match="got _Scoreless"):
        make_classifier(_Scoreless())


@pytest.mark.parametrize("forest", ["random-forest", "extra-trees"])
def test_the_forest_fast_path_gives_exactly_predict_proba(forest):
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    X, y = blobs(THREE, n=40, spread=2.5)
    # the vote share as the confidence (the built-in "random-forest" uses the out-of-bag one)
    policy = RandomForestClassifier(50, random_state=0) if forest == "random-forest" else ExtraTreesClassifier(15, random_state=0)
    clf = make_classifier(policy).fit(X, y)
    assert clf._forest
    Q = np.random.default_rng(3).uniform(-5, 10, (200, 2))
    P = clf.estimator_.predict_proba(Q)
    a, c, _ = clf.classify(Q)
    np.testing.assert_array_equal(c, P.max(axis=1))
    np.testing.assert_array_equal(a, clf.estimator_.classes_[P.argmax(axis=1)])
    np.testing.assert_array_equal(clf.classify(Q[:1])[1], P[:1].max(axis=1))


def test_gmm_confidence_is_the_posterior_with_several_components_per_class():
    from scipy.special import logsumexp

    X, y = blobs(THREE, n=80, spread=2.0, seed=6)
    clf = GaussianMixtureClassifier(search=False, start_components={0: 3, 1: 2, 2: 4}).fit(X, y)
    Q = np.random.default_rng(2).uniform(-30, 40, (500, 2))
    L = clf._log_joint(Q)
    per_class = np.stack([logsumexp(L[:, clf.component_class_ == c], axis=1) for c in range(3)], axis=1)
    post = np.exp(per_class - logsumexp(per_class, axis=1, keepdims=True))
    a, c, db = clf.classify(Q)
    np.testing.assert_array_equal(a, post.argmax(axis=1))
    np.testing.assert_allclose(c, post.max(axis=1), rtol=1e-12, atol=1e-15)
    own = np.where(clf.component_class_[None, :] == a[:, None], L, -np.inf)
    np.testing.assert_array_equal(db, own.argmax(axis=1))


# -- the forests' fit: scikit-learn's forest, with less overhead ----------------------------------

def _same_forest(a, b):
    assert len(a.estimators_) == len(b.estimators_) == a.n_estimators == b.n_estimators
    for s, t in zip(a.estimators_, b.estimators_):
        assert s.random_state == t.random_state
        for k in ("children_left", "children_right", "feature", "threshold", "value", "n_node_samples"):
            np.testing.assert_array_equal(getattr(s.tree_, k), getattr(t.tree_, k))
    for s, t in zip(a.estimators_samples_, b.estimators_samples_):
        np.testing.assert_array_equal(s, t)


@pytest.mark.parametrize("kind, params", [
    ("extra", {"max_features": None}),
    ("extra", {"max_features": 2, "min_samples_leaf": 3, "criterion": "entropy"}),
    ("forest", {}),
    ("forest", {"max_depth": 4, "max_leaf_nodes": 9}),
])
@pytest.mark.parametrize("n, labels", [(7, (0, 1)), (400, (0, 1, 2)), (250, (-3, 4, 9, 10))])
def test_fast_forest_fit_is_scikit_learns_to_the_bit(kind, params, n, labels):
    from sklearn.base import clone
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    from cba.classifiers import _estimators_samples, _fit_forest_fast

    rng = np.random.default_rng(n)
    X = rng.normal(0, 1, (n, 4))
    X[:, 0] = rng.integers(0, 5, n)
    y = rng.choice(labels, n)
    y[: len(labels)] = labels
    cls = ExtraTreesClassifier if kind == "extra" else RandomForestClassifier
    est = cls(n_estimators=20, bootstrap=True, random_state=int(rng.integers(1000)), **params)
    ref = clone(est).fit(X, y)
    fast, in_bag = _fit_forest_fast(est, np.asfortranarray(X) if n == 250 else X, y)
    _same_forest(ref, fast)
    np.testing.assert_array_equal(ref.classes_, fast.classes_)
    np.testing.assert_array_equal(ref.predict_proba(X), fast.predict_proba(X))
    for s, t, u in zip(ref.estimators_samples_, in_bag, _estimators_samples(fast, n)):
        np.testing.assert_array_equal(s, t)
        np.testing.assert_array_equal(s, u)
    assert est.n_estimators == 20 and not hasattr(est, "estimators_")  # the given forest is not touched


def test_the_confidence_classifier_fits_the_same_forest_either_way(monkeypatch):
    from cba import classifiers

    X, y = blobs(THREE, n=80, spread=2.0, seed=4)
    fast = make_classifier("extra-trees", seed=0).fit(X, y)
    assert classifiers._fast_forest_works(fast.estimator) is True  # on this scikit-learn, the fast path ran
    monkeypatch.setattr(classifiers, "FAST_FOREST_FIT", False)
    slow = make_classifier("extra-trees", seed=0).fit(X, y)
    _same_forest(slow.estimator_, fast.estimator_)
    for s, t in zip(slow.oob_tables_, fast.oob_tables_):
        np.testing.assert_array_equal(s, t)
    Q = np.random.default_rng(1).normal(3, 4, (40, 2))
    for s, t in zip(slow.classify(Q), fast.classify(Q)):
        np.testing.assert_array_equal(s, t)
    for s, t in zip(slow.classify_out_of_bag(X, y), fast.classify_out_of_bag(X, y)):
        np.testing.assert_array_equal(s, t)


@pytest.mark.parametrize("policy", ["extra-trees-all", "extra-trees-hybrid"])
def test_trees_on_every_demonstration_are_scikit_learns_either_way(policy, monkeypatch):
    from cba import classifiers

    X, y = _imbalanced(300, seed=6)
    fast = make_classifier(policy, seed=2).fit(X, y)
    forest = fast.vote_estimator_ if policy == "extra-trees-hybrid" else fast.estimator_
    assert forest.bootstrap is False and classifiers._fast_forest_works(forest) is True
    monkeypatch.setattr(classifiers, "FAST_FOREST_FIT", False)
    slow = make_classifier(policy, seed=2).fit(X, y)
    _same_forest(slow.vote_estimator_ if policy == "extra-trees-hybrid" else slow.estimator_, forest)
    Q = np.random.default_rng(1).normal(0, 2, (40, 2))
    for s, t in zip(slow.classify(Q), fast.classify(Q)):
        np.testing.assert_array_equal(s, t)


@pytest.mark.parametrize("change", [
    {"max_samples": 0.5}, {"class_weight": "balanced"}, {"oob_score": True},
    {"warm_start": True}, {"random_state": None}, {"random_state": np.random.RandomState(0)},
    {"n_estimators": 1},
])
def test_fast_forest_fit_only_where_it_is_scikit_learns(change):
    from sklearn.ensemble import ExtraTreesClassifier

    from cba.classifiers import _fast_forest_applies

    assert _fast_forest_applies(ExtraTreesClassifier(10, bootstrap=True, random_state=0))
    assert _fast_forest_applies(ExtraTreesClassifier(10, bootstrap=False, random_state=0))  # every tree on every row
    params = {"n_estimators": 10, "bootstrap": True, "random_state": 0, **change}
    assert not _fast_forest_applies(ExtraTreesClassifier(**params))

    class MyForest(ExtraTreesClassifier):
        pass

    assert not _fast_forest_applies(MyForest(10, bootstrap=True, random_state=0))


def test_a_failing_fast_path_falls_back_to_scikit_learn(monkeypatch):
    from sklearn.ensemble import RandomForestClassifier

    from cba import classifiers

    def broken(est, X, y):
        raise RuntimeError("another scikit-learn")

    monkeypatch.setattr(classifiers, "_FAST_FOREST_OK", {})
    monkeypatch.setattr(classifiers, "_fit_forest_fast", broken)
    assert classifiers._fast_forest_works(RandomForestClassifier(50, random_state=0)) is False
    X, y = blobs(THREE, n=30, seed=2)
    clf = make_classifier("random-forest", seed=0).fit(X, y)  # scikit-learn's own fit
    assert len(clf.estimator_.estimators_) == 50 and (clf.predict(X) == y).mean() > 0.9


def test_the_check_is_made_for_each_forest_setting(monkeypatch):
    from sklearn.ensemble import ExtraTreesClassifier

    from cba import classifiers

    monkeypatch.setattr(classifiers, "_FAST_FOREST_OK", {})
    a = ExtraTreesClassifier(50, bootstrap=True, random_state=0)
    b = ExtraTreesClassifier(50, bootstrap=True, random_state=0, max_leaf_nodes=7, criterion="entropy")
    assert classifiers._fast_forest_works(a) and classifiers._fast_forest_works(b)
    assert len(classifiers._FAST_FOREST_OK) == 2
    assert classifiers._fast_forest_works(ExtraTreesClassifier(50, bootstrap=True, random_state=0))  # a's again
    assert len(classifiers._FAST_FOREST_OK) == 2


# -- each tree grown without its fit's checks (`_build_tree`) ----------------------------------------

_TREE_NODES = ("children_left", "children_right", "feature", "threshold", "value", "n_node_samples", "impurity",
               "weighted_n_node_samples")


@pytest.mark.parametrize("kind, params", [
    ("extra", {}),
    ("extra", {"max_features": 2, "min_samples_leaf": 3, "criterion": "entropy", "max_depth": 5}),
    ("extra", {"min_samples_split": 7, "min_impurity_decrease": 0.01, "criterion": "log_loss"}),
    ("forest", {"max_features": None}),
])
@pytest.mark.parametrize("weighted", [True, False])
def test_a_tree_built_directly_is_the_one_its_fit_grows(kind, params, weighted):
    from sklearn.tree import ExtraTreeClassifier

    from cba.classifiers import _build_tree, _direct_tree_applies

    grow = ExtraTreeClassifier if kind == "extra" else DecisionTreeClassifier
    rng = np.random.default_rng(len(params))
    n = 300
    X32 = np.ascontiguousarray(rng.normal(0, 1, (n, 4)), dtype=np.float32)
    y_enc = np.ascontiguousarray(rng.choice(3, n, p=[0.8, 0.1, 0.1]).reshape(-1, 1), dtype=np.float64)
    weight = np.bincount(rng.integers(0, n, n), minlength=n).astype(np.float64) if weighted else None
    ref = grow(random_state=np.random.RandomState(11), **params).fit(X32, y_enc, sample_weight=weight,
                                                                     check_input=False)
    assert _direct_tree_applies(ref)
    mine = grow(random_state=np.random.RandomState(11), **params)
    _build_tree(mine, ref, X32, y_enc, weight, mine.random_state)
    for k in _TREE_NODES:
        np.testing.assert_array_equal(getattr(ref.tree_, k), getattr(mine.tree_, k))
    assert sorted(vars(ref)) == sorted(vars(mine))
    Q = rng.normal(0, 2, (50, 4)).astype(np.float32)
    np.testing.assert_array_equal(ref.predict_proba(Q), mine.predict_proba(Q))


@pytest.mark.parametrize("change", [
    {"max_leaf_nodes": 9}, {"ccp_alpha": 0.01}, {"class_weight": "balanced"}, {"min_weight_fraction_leaf": 0.1},
    {"min_samples_leaf": 0.05}, {"monotonic_cst": [1, 0]},
])
def test_trees_with_settings_the_direct_build_does_not_cover_are_fitted(change):
    from sklearn.tree import ExtraTreeClassifier

    from cba.classifiers import _direct_tree_applies, _direct_tree_works

    X, y = np.random.default_rng(0).normal(0, 1, (40, 2)), np.arange(40) % 2
    assert _direct_tree_applies(ExtraTreeClassifier(random_state=0).fit(X, y))
    tree = ExtraTreeClassifier(random_state=0, **change).fit(X, y)
    assert not _direct_tree_applies(tree) and not _direct_tree_works(tree)


@pytest.mark.parametrize("policy", ["extra-trees", "random-forest", "extra-trees-balanced", "extra-trees-hybrid-balanced",
                                    "extra-trees-all"])
def test_the_built_in_forests_grow_their_trees_directly(policy, monkeypatch):
    from cba import classifiers

    X, y = _imbalanced(200, seed=1)
    fitted = []
    real = classifiers._build_tree
    monkeypatch.setattr(classifiers, "_build_tree", lambda tree, *a: (fitted.append(tree), real(tree, *a)))
    clf = make_classifier(policy, seed=0).fit(X, y)
    forests = [f for f in (clf.estimator_, clf.vote_estimator_) if f is not None]
    grown = [t for f in forests for t in f.estimators_]
    # on this scikit-learn every tree but each forest's first (scikit-learn's own fit) is built directly
    # (a balanced forest grows its first tree again, balanced)
    first = [f.estimators_[0] for f in forests if not (clf.balanced or f is clf.vote_estimator_ and clf.balanced_actions)]
    built = {id(t) for t in fitted}  # (the checks' own small trees are built too, the first time)
    assert {id(t) for t in grown} - {id(t) for t in first} <= built
    assert not {id(t) for t in first} & built and len(grown) - len(first) >= 49


@pytest.mark.parametrize("kind", ["extra", "forest"])
def test_a_tree_built_directly_on_two_classes_or_a_sample_without_one_is_its_fits(kind):
    from sklearn.tree import ExtraTreeClassifier

    from cba.classifiers import _build_tree

    grow = ExtraTreeClassifier if kind == "extra" else DecisionTreeClassifier
    rng = np.random.default_rng(5)
    n = 200
    X32 = np.ascontiguousarray(rng.normal(0, 1, (n, 3)), dtype=np.float32)
    for classes, rows in [(2, rng.integers(0, n, n)), (3, None)]:
        y_enc = np.ascontiguousarray((np.arange(n) % classes).reshape(-1, 1), dtype=np.float64)
        if rows is None:  # a bootstrap sample with none of class 2
            rows = rng.choice(np.flatnonzero(y_enc[:, 0] != 2), n)
        weight = np.bincount(rows, minlength=n).astype(np.float64)
        template = grow(random_state=1).fit(X32, y_enc, check_input=False)  # fitted on every row
        ref = grow(random_state=np.random.RandomState(4)).fit(X32, y_enc, sample_weight=weight, check_input=False)
        mine = grow(random_state=np.random.RandomState(4))
        _build_tree(mine, template, X32, y_enc, weight, mine.random_state)
        for k in _TREE_NODES + ("missing_go_to_left",):
            np.testing.assert_array_equal(getattr(ref.tree_, k), getattr(mine.tree_, k))
        assert ref.n_classes_ == mine.n_classes_ == classes
        np.testing.assert_array_equal(ref.classes_, mine.classes_)


def test_the_check_catches_a_build_that_differs_on_two_classes_only(monkeypatch):
    from sklearn.tree import ExtraTreeClassifier

    from cba import classifiers

    real = classifiers._build_tree

    def wrong_on_two(tree, template, X32, y_enc, weight, rs):
        if template.n_classes_ == 2:
            rs.randint(2)
        real(tree, template, X32, y_enc, weight, rs)

    monkeypatch.setattr(classifiers, "_DIRECT_TREE_OK", {})
    tree = ExtraTreeClassifier(random_state=0).fit(np.eye(3), [0, 1, 2])
    assert classifiers._direct_tree_works(tree) is True
    monkeypatch.setattr(classifiers, "_DIRECT_TREE_OK", {})
    monkeypatch.setattr(classifiers, "_build_tree", wrong_on_two)
    assert classifiers._direct_tree_works(tree) is False


def test_a_direct_build_that_fails_on_the_data_falls_back_for_that_tree(monkeypatch):
    from cba import classifiers

    X, y = _imbalanced(300, seed=2)
    ref = make_classifier("extra-trees", seed=1).fit(X, y)
    real, calls = classifiers._build_tree, []

    def flaky(tree, *a):  # the check on its small problems passed; every other real tree fails
        calls.append(1)
        if len(calls) % 2 == 0:
            raise MemoryError("as if")
        real(tree, *a)

    classifiers._direct_tree_works(ref.estimator_.estimators_[0])  # the check is made before the patch
    monkeypatch.setattr(classifiers, "_build_tree", flaky)
    again = make_classifier("extra-trees", seed=1).fit(X, y)
    assert len(calls) == 49
    _same_forest(ref.estimator_, again.estimator_)


def test_a_direct_build_that_differs_falls_back_to_the_trees_fit(monkeypatch):
    from cba import classifiers

    X, y = _imbalanced(300, seed=3)
    ref = make_classifier("extra-trees-balanced", seed=4).fit(X, y)
    real = classifiers._build_tree

    def off_by_one(tree, template, X32, y_enc, weight, rs):  # as if another scikit-learn meant another tree
        rs.randint(2)
        real(tree, template, X32, y_enc, weight, rs)

    monkeypatch.setattr(classifiers, "_DIRECT_TREE_OK", {})
    monkeypatch.setattr(classifiers, "_build_tree", off_by_one)
    again = make_classifier("extra-trees-balanced", seed=4).fit(X, y)
    assert list(classifiers._DIRECT_TREE_OK.values()) == [False]
    _same_trees(ref.estimator_, again.estimator_)
    monkeypatch.setattr(classifiers, "_DIRECT_TREE_OK", {})
    monkeypatch.setattr(classifiers, "FAST_FOREST_FIT", False)  # every tree through its own fit
    _same_trees(ref.estimator_, make_classifier("extra-trees-balanced", seed=4).fit(X, y).estimator_)
    assert classifiers._DIRECT_TREE_OK == {}


# -- the balanced bootstrap ("extra-trees-balanced") -------------------------------------------------

def _same_trees(a, b):
    """The same trees node for node (a balanced forest's samples are in ``in_bag_``, not ``estimators_samples_``)."""
    assert len(a.estimators_) == len(b.estimators_)
    for s, t in zip(a.estimators_, b.estimators_):
        assert s.random_state == t.random_state
        for k in ("children_left", "children_right", "feature", "threshold", "value", "n_node_samples"):
            np.testing.assert_array_equal(getattr(s.tree_, k), getattr(t.tree_, k))


def _imbalanced(n=400, seed=0):
    """A common action 0 and two rare ones, 1 and 2, whose states overlap the common one's."""
    rng = np.random.default_rng(seed)
    X = rng.normal(0.0, 1.0, (n, 2))
    y = np.zeros(n, dtype=int)
    y[X[:, 0] + rng.normal(0, 0.7, n) > 1.2] = 1
    y[X[:, 1] + rng.normal(0, 0.7, n) > 1.6] = 2
    return X, y


def test_balanced_draw_probabilities_weigh_each_action_alike():
    from cba.classifiers import balanced_draw_probabilities

    y = np.array([3, 3, 3, 3, 3, 3, 7, 7, 9])
    p = balanced_draw_probabilities(y)
    assert p.sum() == pytest.approx(1.0)
    for a in (3, 7, 9):
        assert p[y == a].sum() == pytest.approx(1 / 3)


@pytest.mark.parametrize("forest", ["ExtraTreesClassifier", "RandomForestClassifier"])
def test_the_balanced_trees_are_scikit_learns_balanced_draws_where_it_makes_them(forest):
    import inspect

    import sklearn.ensemble
    from sklearn.ensemble import _forest

    if "sample_weight" not in inspect.signature(_forest._generate_sample_indices).parameters:
        pytest.skip("this scikit-learn draws bootstrap samples uniformly even with class_weight; the balanced "
                    "trees are then ours alone")
    Est = getattr(sklearn.ensemble, forest)
    X, y = _imbalanced()
    ref = Est(30, max_features=None, bootstrap=True, class_weight="balanced", random_state=3, n_jobs=1).fit(X, y)
    ours = make_classifier(SklearnConfidenceClassifier(Est(30, max_features=None, bootstrap=True), out_of_bag=True,
                                                       balanced=True), seed=3).fit(X, y)
    _same_trees(ref, ours.estimator_)
    for s, t in zip(ref.estimators_samples_, ours.in_bag_):
        np.testing.assert_array_equal(s, t)
    np.testing.assert_array_equal(ref.predict_proba(X), ours.predict_proba(X))


def test_balanced_trees_draw_each_action_about_alike_and_lean_to_the_rare_ones():
    X, y = _imbalanced()
    counts = np.bincount(y)
    assert counts[0] > 4 * counts[1:].max()  # the toy is imbalanced
    plain = make_classifier("extra-trees", seed=0).fit(X, y)
    bal = make_classifier("extra-trees-balanced", seed=0).fit(X, y)
    assert bal.balanced and not plain.balanced
    drawn = np.array([np.bincount(y[inbag], minlength=3) for inbag in bal.in_bag_]) / len(y)
    np.testing.assert_allclose(drawn.mean(axis=0), 1 / 3, atol=0.03)
    Q = np.random.default_rng(5).normal(0.0, 1.0, (2000, 2))
    share_rare = lambda clf: float(np.mean(clf.classify(Q)[0] != 0))
    assert share_rare(bal) > share_rare(plain) + 0.02
    # the confidence is still a share in [0, 1], and the held-out classification uses the same draws: a rare
    # action's demonstrations are drawn into nearly every tree, so a few of them are out of bag for none
    a, c, db, used = bal.classify_out_of_bag(X, y)
    assert 0.9 < used.mean() < 1.0 and used[y == 0].all()
    assert np.all((0 <= c) & (c <= 1)) and np.mean(a != y[used]) < 0.35


def test_balanced_trees_are_deterministic_and_need_a_plain_bootstrap_forest():
    from sklearn.ensemble import ExtraTreesClassifier
    from sklearn.linear_model import LogisticRegression

    X, y = _imbalanced(200)
    a = make_classifier("extra-trees-balanced", seed=4).fit(X, y)
    b = make_classifier("extra-trees-balanced", seed=4).fit(X, y)
    _same_trees(a.estimator_, b.estimator_)
    for s, t in zip(a.in_bag_, b.in_bag_):
        np.testing.assert_array_equal(s, t)
    for bad in (LogisticRegression(), ExtraTreesClassifier(5, bootstrap=False),
                ExtraTreesClassifier(5, bootstrap=True, class_weight="balanced")):
        with pytest.raises(ValueError, match="balanced=True needs a RandomForestClassifier or ExtraTreesClassifier"):
            SklearnConfidenceClassifier(bad, balanced=True).fit(X, y)
    with pytest.raises(ValueError, match="balanced=True needs .* oob_score left at their defaults"):
        SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True, oob_score=True), balanced=True).fit(X, y)
    # a RandomState given as the seed is not advanced: two fits give the same forest, as without balanced=True
    rs = np.random.RandomState(7)
    given = SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True, random_state=rs), balanced=True)
    state = rs.get_state()[1].copy()
    _same_trees(given.fit(X, y).estimator_, SklearnConfidenceClassifier(
        ExtraTreesClassifier(5, bootstrap=True, random_state=rs), balanced=True).fit(X, y).estimator_)
    np.testing.assert_array_equal(rs.get_state()[1], state)
    with pytest.raises(ValueError, match="balanced must be True or False, got 'yes'"):
        SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True), balanced="yes").fit(X, y)
    one = make_classifier("extra-trees-balanced").fit(X, np.zeros(len(X), dtype=int))  # one action: nothing to draw
    assert one.in_bag_ is None and one.classify(X[:3])[0].tolist() == [0, 0, 0]


# -- every tree on every demonstration ("extra-trees-all") ---------------------------------------------

def test_trees_on_every_demonstration_keep_a_rare_actions_states_and_vote_for_their_confidence():
    X, y = _imbalanced()
    full = make_classifier("extra-trees-all", seed=0).fit(X, y)
    boot = make_classifier("extra-trees", seed=0).fit(X, y)
    assert full.estimator_.bootstrap is False and not full.out_of_bag and full.oob_tables_ is None
    # each tree holds every demonstration in a pure leaf: the rare actions' states are all recalled,
    # where a bootstrap tree misses about a third of them and the vote can fall to the common action
    a, conf, _ = full.classify(X)
    np.testing.assert_array_equal(a, y)
    np.testing.assert_allclose(conf, 1.0)
    assert np.mean(boot.classify(X)[0][y != 0] == y[y != 0]) < 1.0
    # between the demonstrations the random cuts disagree: the confidence is the trees' vote share
    Q = np.random.default_rng(5).normal(0.0, 1.0, (500, 2))
    np.testing.assert_allclose(full.classify(Q)[1], full.estimator_.predict_proba(Q).max(axis=1))
    assert 0.5 < full.classify(Q)[1].mean() < 0.95


@pytest.mark.parametrize("forest", ["extra-trees-all", "RandomForestClassifier"])
def test_a_forests_vote_for_one_decision_is_exactly_scikit_learns(forest):
    """A decision (a few rows) descends all trees at once (`_FlatForest`); the vote must be the
    forest's own ``predict_proba`` to the bit, as the many-row path is, so replays do not move."""
    from sklearn.ensemble import RandomForestClassifier

    X, y = _imbalanced(300, seed=3)
    policy = forest if forest == "extra-trees-all" else SklearnConfidenceClassifier(RandomForestClassifier(20))
    clf = make_classifier(policy, seed=1).fit(X, y)
    assert clf._flat_vote is not None
    Q = np.random.default_rng(8).normal(0.0, 1.5, (40, 2))
    for row in Q:
        a, conf, _ = clf.classify(row[None])
        p = clf.estimator_.predict_proba(row[None])[0]
        assert conf[0] == p.max() and a[0] == clf.estimator_.classes_[p.argmax()]
    np.testing.assert_array_equal(clf.classify(Q)[1], clf.estimator_.predict_proba(Q).max(axis=1))
    with pytest.raises(ValueError, match="finite states"):
        clf.classify(np.array([[np.nan, 0.0]]))


@pytest.mark.parametrize("policy, voter", [("extra-trees-hybrid", "extra-trees-all"),
                                           ("extra-trees-hybrid-balanced", "extra-trees-balanced")])
def test_a_hybrid_acts_as_its_second_forest_with_the_default_trees_out_of_bag_share_of_that_action(policy, voter):
    """The hybrid's actions are the vote of the trees on every demonstration, the balanced hybrid's
    that of the balanced trees; the confidence is, for both, the default trees' out-of-bag share of
    that action, and the thresholds come from the default trees' own out-of-bag classification."""
    from cba.classifiers import _forest_oob_proba

    X, y = _imbalanced(300, seed=2)
    hyb = make_classifier(policy, seed=4).fit(X, y)
    second = make_classifier(voter, seed=4).fit(X, y)
    boot = make_classifier("extra-trees", seed=4).fit(X, y)
    Q = np.random.default_rng(9).normal(0.0, 1.5, (200, 2))
    a, conf, db = hyb.classify(Q)
    np.testing.assert_array_equal(a, second.classify(Q)[0])
    _same_forest(hyb.vote_estimator_, second.estimator_)
    _same_forest(hyb.estimator_, boot.estimator_)  # and the default trees beside them
    _, oob = _forest_oob_proba(boot.estimator_, boot.oob_tables_, Q)  # the default's trees and tables
    np.testing.assert_allclose(conf, oob[np.arange(len(Q)), np.searchsorted(boot.classes_, a)])
    apart = a != boot.classify(Q)[0]
    assert apart.any() and conf[apart].mean() < conf[~apart].mean() - 0.2  # where the forests disagree: less sure
    np.testing.assert_array_equal(hyb.predict(Q), a)
    np.testing.assert_allclose(hyb.predict_proba(Q), second.estimator_.predict_proba(Q))
    for got, want in zip(hyb.classify_out_of_bag(X, y), boot.classify_out_of_bag(X, y)):
        np.testing.assert_array_equal(got, want)


def test_the_hybrids_options_are_checked():
    from sklearn.base import clone
    from sklearn.ensemble import ExtraTreesClassifier

    X, y = _imbalanced(300, seed=2)
    with pytest.raises(ValueError, match="actions_on_all=True needs out_of_bag=True"):
        SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True), actions_on_all=True).fit(X, y)
    with pytest.raises(ValueError, match="actions_on_all must be True or False, got 1"):
        SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True), out_of_bag=True, actions_on_all=1).fit(X, y)
    hyb = make_classifier("extra-trees-hybrid-balanced", seed=4).fit(X, y)
    again = clone(hyb)
    assert again.get_params()["balanced_actions"] is True and not hasattr(again, "vote_estimator_")
    et = ExtraTreesClassifier(5, bootstrap=True)
    for kwargs, message in (({"balanced_actions": True}, "balanced_actions=True needs out_of_bag=True"),
                            ({"out_of_bag": True, "balanced_actions": True, "actions_on_all": True}, "with actions_on_all"),
                            ({"out_of_bag": True, "balanced_actions": True, "balanced": True}, "with actions_on_all and balanced"),
                            ({"out_of_bag": True, "balanced_actions": "yes"}, "balanced_actions must be True or False, got 'yes'")):
        with pytest.raises(ValueError, match=message):
            SklearnConfidenceClassifier(et, **kwargs).fit(X, y)
    with pytest.raises(ValueError, match="balanced_actions=True needs a RandomForestClassifier or ExtraTreesClassifier"):
        SklearnConfidenceClassifier(ExtraTreesClassifier(5, bootstrap=True, class_weight="balanced"), out_of_bag=True,
                                    balanced_actions=True).fit(X, y)
