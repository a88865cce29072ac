"""The confidence classifiers are scikit-learn estimators, and the GMM's EM is scikit-learn's model.

`parametrize_with_checks` runs every estimator check on both classes. Skipped by scikit-learn
itself: the two array-API checks (``check_array_api_input``), which run only with the environment
variable SCIPY_ARRAY_API set and an array-API library installed. Expected to fail, by us: one
check of `CellGaussianMixtureClassifier`, ``check_fit2d_1feature``, since a model that conditions
on a discrete column needs a continuous one too (it says so in a ValueError).
"""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.mixture import GaussianMixture
from sklearn.utils.estimator_checks import parametrize_with_checks

from cba.classifiers import (CellGaussianMixtureClassifier, GaussianMixtureClassifier, SklearnConfidenceClassifier,
                             _fit_mixture, _kmeans, _m_step)


def _expected_failures(estimator):
    if isinstance(estimator, CellGaussianMixtureClassifier):
        return {"check_fit2d_1feature": "needs a continuous feature besides the discrete one"}
    return {}


@parametrize_with_checks([GaussianMixtureClassifier(), SklearnConfidenceClassifier(LogisticRegression()),
                          CellGaussianMixtureClassifier()], expected_failed_checks=_expected_failures)
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def test_the_cell_model_conditions_on_the_discrete_feature():
    """Two lanes in which the same continuous state calls for opposite actions: the cell model
    learns each lane's rule; a lane never seen falls back to the pooled model."""
    rng = np.random.default_rng(1)
    lane = rng.integers(0, 2, 1000)
    x = rng.normal(0, 1, 1000)
    y = ((x > 0) ^ (lane == 1)).astype(int)
    X = np.c_[lane, x, rng.normal(0, 1, 1000)]
    cell = CellGaussianMixtureClassifier(random_state=0).fit(X, y)
    Xt = np.c_[rng.integers(0, 2, 500), rng.normal(0, 1, 500), rng.normal(0, 1, 500)]
    yt = ((Xt[:, 1] > 0) ^ (Xt[:, 0] == 1)).astype(int)
    assert cell.score(Xt, yt) > 0.9
    a, c, b = cell.classify(Xt)
    np.testing.assert_allclose(cell.predict_proba(Xt).max(axis=1), c, rtol=1e-12)
    assert b.max() < cell.n_boundaries_ and (cell.boundaries_for(Xt, a) == b).all()
    unseen = cell.classify(np.array([[7.0, 0.5, 0.0]]))
    np.testing.assert_array_equal(unseen[0], cell.pooled_.classify(np.array([[0.5, 0.0]]))[0])


def test_the_cell_model_in_a_learner_saves_replays_and_refuses_bad_parameters(tmp_path):
    from cba import CBALearner

    rng = np.random.default_rng(2)
    lane = rng.integers(0, 3, 300)
    X = np.c_[lane, rng.normal(0, 1, (300, 2))]
    y = ((X[:, 1] > 0) ^ (lane == 1)).astype(int)
    learner = CBALearner(CellGaussianMixtureClassifier(discrete_features=(0,)), seed=3).fit(X, y)
    again = CBALearner.load(learner.save(tmp_path / "l.json"))
    probe = X[:20] + [0, 0.1, -0.1]
    assert [again.decide(s) for s in probe] == [learner.decide(s) for s in probe]
    import json

    data = json.loads((tmp_path / "l.json").read_text())
    data["config"]["policy"]["params"]["discrete_features"] = ["lane"]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="discrete_features: must be a non-empty list of column indices"):
        CBALearner.load(tmp_path / "bad.json")


def test_clone_and_the_posterior_is_the_confidence():
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal(0, 1, (60, 2)), rng.normal(2.5, 1, (60, 2))]
    y = np.r_[np.zeros(60, int), np.ones(60, int)]
    gmm = GaussianMixtureClassifier(max_components=3, random_state=2)
    twin = clone(gmm)
    assert twin is not gmm and twin.get_params() == gmm.get_params()
    gmm.fit(X, y)
    actions, conf, _ = gmm.classify(X)
    proba = gmm.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_allclose(proba.max(axis=1), conf, rtol=1e-12)
    np.testing.assert_array_equal(gmm.predict(X), actions)
    assert gmm.score(X, y) == np.mean(actions == y)  # ClassifierMixin's accuracy, as everywhere in scikit-learn
    wrapped = clone(SklearnConfidenceClassifier(LogisticRegression(C=0.5)))
    assert wrapped.get_params()["estimator__C"] == 0.5


@pytest.mark.parametrize("k, seed", [(1, 0), (2, 1), (3, 2), (5, 3)])
def test_the_em_is_scikit_learns_gaussian_mixture(k, seed):
    """Same data, same start (our k-means labels), same stopping rule: the same mixture."""
    rng = np.random.default_rng(seed)
    Z = np.r_[rng.normal(0, 1, (200, 3)), rng.normal(3, 0.5, (150, 3)), rng.normal(-2, 0.7, (100, 3))]
    n, d = Z.shape
    reg = 1e-3
    ZZ = (Z[:, :, None] * Z[:, None, :]).reshape(n, d * d)
    labels = _kmeans(Z, k, np.random.default_rng(seed + 10))
    resp = np.zeros((n, k))
    resp[np.arange(n), labels] = 1.0
    start = _m_step(Z, ZZ, resp, reg)
    ours = _fit_mixture(Z, k, np.random.default_rng(seed + 10), reg)
    weights = np.exp(start[2])
    theirs = GaussianMixture(k, covariance_type="full", reg_covar=reg, tol=1e-3, max_iter=100,
                             weights_init=weights / weights.sum(), means_init=start[0],
                             precisions_init=np.array([p @ p.T for p in start[1]])).fit(Z)
    assert ours.n_iter_ == theirs.n_iter_
    np.testing.assert_allclose(ours.means_, theirs.means_, atol=1e-9)
    np.testing.assert_allclose(ours.weights_, theirs.weights_, atol=1e-9)
    np.testing.assert_allclose(ours.precisions_cholesky_, theirs.precisions_cholesky_, atol=1e-7)
