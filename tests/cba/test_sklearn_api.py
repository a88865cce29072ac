"""The confidence classifiers are scikit-learn estimators, and the GMM's EM is scikit-learn's model.

`parametrize_with_checks` runs every estimator check on both classes. Skipped by scikit-learn
itself: the two array-API checks (``check_array_api_input``), which run only with the environment
variable SCIPY_ARRAY_API set and an array-API library installed; nothing is skipped or expected to
fail by us.
"""

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.mixture import GaussianMixture
from sklearn.utils.estimator_checks import parametrize_with_checks

from cba.classifiers import GaussianMixtureClassifier, SklearnConfidenceClassifier, _fit_mixture, _kmeans, _m_step


@parametrize_with_checks([GaussianMixtureClassifier(), SklearnConfidenceClassifier(LogisticRegression())])
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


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
