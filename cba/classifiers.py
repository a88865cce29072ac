"""Confidence-scoring classifiers: the paper's C : s -> (a, c, db).

Every classifier here is a scikit-learn estimator with the same small interface on top:

- ``fit(X, y) -> self`` learns ``classes_`` and ``n_boundaries_``;
- ``classify(X) -> (actions, confidences, boundaries)``, three arrays of length ``len(X)``: the
  paper's C : s -> (a, c, db) (``predict`` gives the actions, ``predict_proba`` the posteriors);
- ``boundaries_for(X, actions)``: for each row, the boundary of the given action that claims it
  most strongly (used to attribute a misclassified held-out point to the boundary that claimed it).

`make_classifier` builds one from a name (``"gmm"``, ``"random-forest"``, ``"extra-trees"``,
``"extra-trees-balanced"``, ``"extra-trees-all"``, ``"extra-trees-hybrid"``, ``"extra-trees-hybrid-balanced"``,
``"svm-quadratic"``, ``"svm-rbf"``) or wraps any scikit-learn classifier instance with ``predict_proba`` or
``decision_function`` (it is cloned, never mutated).
"""

from __future__ import annotations

import numbers

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = [
    "GaussianMixtureClassifier",
    "CellGaussianMixtureClassifier",
    "SklearnConfidenceClassifier",
    "make_classifier",
    "CLASSIFIER_NAMES",
]

from .options import CLASSIFIER_NAMES  # noqa: E402  (the names live where the options are checked)


class _ConfidenceClassifier(ClassifierMixin, BaseEstimator):
    """What the confidence classifiers share: ``predict`` is ``classify``'s actions on checked input."""

    def predict(self, X):
        """The chosen action of each row (the input is checked; `classify` trusts it)."""
        check_is_fitted(self)
        return self.classify(validate_data(self, X, dtype=np.float64, reset=False))[0]


#: `GaussianMixtureClassifier`'s class priors: the training shares (the paper's posterior), or equal.
CLASS_PRIORS = ("empirical", "uniform")


class GaussianMixtureClassifier(_ConfidenceClassifier):
    """One Gaussian mixture per action class (Chernova & Veloso, 2007): the paper's policy.

    Each class k gets a mixture fitted to its states; the number of components is chosen per class
    by BIC (a local search that starts from ``start_components`` or a size-based guess and moves one
    component at a time while BIC improves). States are standardised first. Each mixture is fitted
    by EM with full covariances, started from k-means (`_fit_mixture`: the model of scikit-learn's
    ``GaussianMixture(covariance_type="full")``, written with batched numpy calls for speed).

    **The confidence** of a query s is the posterior probability of the chosen action,
    ``c = p(a | s) = pi_a p(s | a) / sum_k pi_k p(s | k)``, where ``pi_k`` is the share of
    training points with action k and ``p(s | k)`` is class k's mixture density; c lies in
    [1/K, 1]. **The decision boundary** db is the Gaussian component of the chosen class with the
    largest weighted density at s; components are numbered across classes (class order, then
    component order), so there are ``n_boundaries_`` of them. Far from all data c tends to 1,
    which is why Confident Execution pairs it with the distance test.

    Args:
        max_components: upper bound on components per class.
        start_components: ``{action: k}`` to start the BIC search from (the previous choice);
            with ``search=False`` these counts are used as they are.
        search: whether to search the number of components by BIC.
        reg_covar: added to the covariance diagonal (in standardised units).
        min_points_per_component: a class with n points gets at most n // this components.
        random_state: seed for the mixtures' initialisation.
        bic_penalty: the factor on BIC's penalty (parameters x log n) in the search: 1 is BIC;
            more favours fewer components (states along a trajectory are not independent draws,
            so BIC takes them for more evidence than they are).
        class_prior: ``"empirical"`` (the default): ``pi_k`` is class k's share of the training
            points; ``"uniform"``: every class ``1 / K``, so ``p(a | s)`` is proportional to
            ``p(s | a)`` and a rare action (a lane change among "forward"s) is not outvoted by its
            numbers alone (`docs/results.md`, section 4: cloning the highway's teacher).

    Example:
        >>> rng = np.random.default_rng(0)
        >>> X = np.r_[rng.normal(0, 1, (50, 2)), rng.normal(5, 1, (50, 2))]
        >>> y = np.r_[np.zeros(50, int), np.ones(50, int)]
        >>> clf = GaussianMixtureClassifier(random_state=0).fit(X, y)
        >>> actions, conf, db = clf.classify(np.array([[5.0, 5.0]]))
        >>> int(actions[0]), bool(conf[0] > 0.99)
        (1, True)
    """

    def __init__(self, *, max_components=15, start_components=None, search=True, reg_covar=1e-3,
                 min_points_per_component=5, random_state=0, bic_penalty=1.0, class_prior="empirical"):
        self.max_components = max_components
        self.start_components = start_components
        self.search = search
        self.reg_covar = reg_covar
        self.min_points_per_component = min_points_per_component
        self.random_state = random_state
        self.bic_penalty = bic_penalty
        self.class_prior = class_prior

    def fit(self, X, y):
        """Fit one mixture per class on standardised states; returns self."""
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        if isinstance(self.bic_penalty, bool) or not isinstance(self.bic_penalty, numbers.Real) \
                or not 0 < self.bic_penalty < np.inf:
            raise ValueError(f"GaussianMixtureClassifier bic_penalty must be a number > 0, got {self.bic_penalty!r}")
        if not (isinstance(self.class_prior, str) and self.class_prior in CLASS_PRIORS):
            raise ValueError(f"GaussianMixtureClassifier class_prior must be one of {CLASS_PRIORS}, got "
                             f"{self.class_prior!r}")
        self.mean_ = X.mean(axis=0)
        scale = X.std(axis=0)
        self.scale_ = np.where(scale > 1e-12, scale, 1.0)
        Z = (X - self.mean_) / self.scale_
        self.classes_ = np.unique(y)
        rs = np.random.RandomState(self.random_state)
        means, chols, logw, owner, counts = [], [], [], [], {}
        start = self.start_components or {}
        rs_check = self.random_state  # an int seed (or None) is all this classifier takes
        if rs_check is not None and not isinstance(rs_check, numbers.Integral):
            raise ValueError(f"GaussianMixtureClassifier random_state must be an integer or None, got {rs_check!r}")
        for ci, c in enumerate(self.classes_):
            Zc = Z[y == c]
            distinct = len(np.unique(Zc, axis=0))
            cap = max(1, min(self.max_components, len(Zc) // self.min_points_per_component, distinct))
            key = int(c) if isinstance(c, numbers.Integral) else c
            k0 = int(start.get(key, start.get(c, 0)) or 0) or max(1, round(np.sqrt(len(Zc) / 20)))
            k0 = min(max(k0, 1), cap)
            seed = int(rs.randint(2**31 - 1))
            if distinct < 2:
                gm = _single_gaussian(Zc)
            else:
                gm = self._search(Zc, k0, cap, seed) if self.search else self._fit_one(Zc, k0, seed)
            counts[key] = gm.n_components
            prior = np.log(len(Zc) / len(Z)) if self.class_prior == "empirical" else -np.log(len(self.classes_))
            d = Z.shape[1]
            for j in range(gm.n_components):
                pc = gm.precisions_cholesky_[j]
                means.append(gm.means_[j])
                chols.append(pc)
                # log N(z; mu, Sigma) = -d/2 log 2pi + log|P_chol| - |P_chol^T (z - mu)|^2 / 2
                logw.append(prior + np.log(gm.weights_[j]) + np.sum(np.log(np.diag(pc))) - 0.5 * d * np.log(2 * np.pi))
                owner.append(ci)
        self.means_ = np.array(means)
        self.precisions_cholesky_ = np.array(chols)
        self.log_weights_ = np.array(logw)
        self.component_class_ = np.array(owner)
        self.class_starts_ = np.flatnonzero(np.r_[True, np.diff(self.component_class_) != 0])
        self.components_ = counts
        self.n_boundaries_ = len(means)
        return self

    def _fit_one(self, Z, k, seed):
        return _fit_mixture(Z, k, np.random.default_rng(seed), self.reg_covar)

    def _search(self, Z, k0, cap, seed):
        fits = {}

        n, d = Z.shape
        extra = (float(self.bic_penalty) - 1.0) * np.log(n)  # per parameter, on top of BIC's log n

        def bic(k):
            if k not in fits:
                gm = self._fit_one(Z, k, seed)
                fits[k] = (gm.bic_ + extra * (k * d * (d + 1) / 2 + k * d + k - 1), gm)
            return fits[k][0]

        k = k0
        while True:
            best = min((kk for kk in (k - 1, k, k + 1) if 1 <= kk <= cap), key=bic)
            if best == k:
                return fits[k][1]
            k = best

    def _log_joint(self, X):
        Z = (X - self.mean_) / self.scale_
        diff = Z[:, None, :] - self.means_[None, :, :]
        y = np.einsum("nmd,mde->nme", diff, self.precisions_cholesky_)
        return self.log_weights_[None, :] - 0.5 * np.einsum("nme,nme->nm", y, y)

    def _per_class(self, X):
        """Each class's summed component densities, relative to the row's largest: (L, per_class)."""
        L = self._log_joint(X)
        # components are stored class by class, so one reduceat sums each class's densities
        # (relative to the row's largest, which is what keeps exp() in range)
        return L, np.add.reduceat(np.exp(L - L.max(axis=1, keepdims=True)), self.class_starts_, axis=1)

    def predict_proba(self, X):
        """The posterior p(a | s) of each class (columns in the order of ``classes_``)."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        per_class = self._per_class(X)[1]
        return per_class / per_class.sum(axis=1, keepdims=True)

    def classify(self, X):
        """Return ``(actions, confidences, boundaries)`` for the rows of X: C(s) -> (a, c, db)."""
        if not hasattr(self, "means_"):
            check_is_fitted(self)
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            X = validate_data(self, X, dtype=np.float64, reset=False)  # the error that names the shape
        L = self._log_joint(X)
        # components are stored class by class, so one reduceat sums each class's densities
        # (relative to the row's largest, which is what keeps exp() in range)
        per_class = np.add.reduceat(np.exp(L - L.max(axis=1, keepdims=True)), self.class_starts_, axis=1)
        best = per_class.argmax(axis=1)
        conf = per_class[np.arange(len(L)), best] / per_class.sum(axis=1)
        masked = np.where(self.component_class_[None, :] == best[:, None], L, -np.inf)
        return self.classes_[best], conf, masked.argmax(axis=1)

    def boundaries_for(self, X, actions):
        L = self._log_joint(np.asarray(X, dtype=np.float64))
        ci = np.searchsorted(self.classes_, np.asarray(actions))
        ci = np.clip(ci, 0, len(self.classes_) - 1)
        masked = np.where(self.component_class_[None, :] == ci[:, None], L, -np.inf)
        return masked.argmax(axis=1)


class CellGaussianMixtureClassifier(_ConfidenceClassifier):
    """Gaussian mixtures that condition on discrete features (the highway's lane): one cell per value.

    The discrete columns (``discrete_features``, e.g. the lane, column 0 of the highway's state)
    select a cell; in each cell, each action has a mixture on the continuous columns, combined
    with ``p(a | cell)``. A cell with few points of an action leans on the pooled model of that
    action (one `GaussianMixtureClassifier` on the continuous columns of all cells):

        p(s, a | cell) = p(a | cell) [w p_cell(s | a) + (1 - w) p_pool(s | a)],
        w = n / (n + cell_prior),  p(a | cell) = (n + cell_prior p(a)) / (n_cell + cell_prior),

    with n the cell's points of action a. The confidence is the posterior p(a | s, cell); the
    boundaries are the components, pooled ones (numbered first) and each cell's. A cell not seen
    in training uses the pooled model. The pooled mixtures' counts are chosen by BIC (and are
    `components_`, what a replay pins); a cell's mixture has ``round(sqrt(n / 20))`` components
    (at most ``n // min_points_per_component``), so it depends only on the data and the seed.

    Args:
        discrete_features: the column indices of the discrete features.
        cell_prior: pseudo-count of the shrinkage towards the pooled model and prior.
        max_components, start_components, search, reg_covar, min_points_per_component,
        random_state: as for `GaussianMixtureClassifier` (the pooled model).

    Example:
        >>> rng = np.random.default_rng(0)
        >>> lane = rng.integers(0, 2, 400)
        >>> X = np.c_[lane, rng.normal(0, 1, 400)]
        >>> y = (X[:, 1] > 0) ^ (lane == 1)          # the right action flips with the lane
        >>> clf = CellGaussianMixtureClassifier(random_state=0).fit(X, y.astype(int))
        >>> clf.classify(np.array([[0, 1.5], [1, 1.5]]))[0].tolist()
        [1, 0]
    """

    def __init__(self, *, discrete_features=(0,), cell_prior=5.0, max_components=15, start_components=None,
                 search=True, reg_covar=1e-3, min_points_per_component=5, random_state=0):
        self.discrete_features = discrete_features
        self.cell_prior = cell_prior
        self.max_components = max_components
        self.start_components = start_components
        self.search = search
        self.reg_covar = reg_covar
        self.min_points_per_component = min_points_per_component
        self.random_state = random_state

    def _columns(self, d):
        disc = tuple(int(j) for j in self.discrete_features)
        if not disc or any(not 0 <= j < d for j in disc) or len(set(disc)) != len(disc):
            raise ValueError(f"CellGaussianMixtureClassifier: discrete_features must be distinct column indices "
                             f"below {d}, got {self.discrete_features!r}")
        if len(disc) >= d:
            raise ValueError("CellGaussianMixtureClassifier needs at least one continuous feature")
        return list(disc), [j for j in range(d) if j not in disc]

    def fit(self, X, y):
        """Fit the pooled mixtures and each cell's; returns self."""
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        if not (isinstance(self.cell_prior, numbers.Real) and self.cell_prior > 0):
            raise ValueError(f"CellGaussianMixtureClassifier: cell_prior must be a number > 0, got {self.cell_prior!r}")
        disc, cont = self._columns(X.shape[1])
        self.discrete_, self.continuous_ = disc, cont
        pooled = GaussianMixtureClassifier(max_components=self.max_components, start_components=self.start_components,
                                           search=self.search, reg_covar=self.reg_covar,
                                           min_points_per_component=self.min_points_per_component,
                                           random_state=self.random_state).fit(X[:, cont], y)
        self.pooled_ = pooled
        self.classes_ = pooled.classes_
        self.components_ = pooled.components_
        K = len(self.classes_)
        Z = (X[:, cont] - pooled.mean_) / pooled.scale_
        ci_of = np.searchsorted(self.classes_, y)
        prior = np.bincount(ci_of, minlength=K) / len(y)
        in_class = pooled.log_weights_ - np.log(prior[pooled.component_class_])  # log pi_j N-normaliser
        keys = [tuple(row) for row in X[:, disc].tolist()]
        kappa = float(self.cell_prior)
        rs = np.random.RandomState(self.random_state)
        next_id = pooled.n_boundaries_
        self.cells_ = {}
        d = Z.shape[1]
        key_arr = np.array(keys, dtype=object) if keys else np.empty(0, dtype=object)
        for cell in sorted(set(keys)):
            mask = np.fromiter((k == cell for k in keys), bool, len(keys))
            n_c = int(mask.sum())
            means, chols, logw, owner, ids = [], [], [], [], []
            for ci in range(K):
                sel = mask & (ci_of == ci)
                n = int(sel.sum())
                p_a = (n + kappa * prior[ci]) / (n_c + kappa)
                w = n / (n + kappa)
                seed = int(rs.randint(2**31 - 1))
                if n >= 2 * self.min_points_per_component and len(np.unique(Z[sel], axis=0)) >= 2:
                    k = min(max(1, round(np.sqrt(n / 20))), max(1, n // self.min_points_per_component),
                            self.max_components)
                    gm = _fit_mixture(Z[sel], k, np.random.default_rng(seed), self.reg_covar)
                    for j in range(gm.n_components):
                        pc = gm.precisions_cholesky_[j]
                        means.append(gm.means_[j])
                        chols.append(pc)
                        logw.append(np.log(p_a * w) + np.log(gm.weights_[j]) + np.sum(np.log(np.diag(pc)))
                                    - 0.5 * d * np.log(2 * np.pi))
                        owner.append(ci)
                        ids.append(next_id)
                        next_id += 1
                else:
                    w = 0.0
                for j in np.flatnonzero(pooled.component_class_ == ci):
                    if w >= 1.0:
                        break
                    means.append(pooled.means_[j])
                    chols.append(pooled.precisions_cholesky_[j])
                    logw.append(np.log(p_a * (1.0 - w)) + in_class[j])
                    owner.append(ci)
                    ids.append(int(j))
            owner = np.array(owner)
            order = np.argsort(owner, kind="stable")
            self.cells_[cell] = (np.array(means)[order], np.array(chols)[order], np.array(logw)[order], owner[order],
                                 np.array(ids)[order], np.flatnonzero(np.r_[True, np.diff(owner[order]) != 0]))
        del key_arr
        self.n_boundaries_ = next_id
        return self

    def _cell_scores(self, cell, Z):
        means, chols, logw, owner, ids, starts = cell
        diff = Z[:, None, :] - means[None, :, :]
        t = np.einsum("nmd,mde->nme", diff, chols)
        return logw[None, :] - 0.5 * np.einsum("nme,nme->nm", t, t), owner, ids, starts

    def _by_cell(self, X):
        X = np.asarray(X, dtype=np.float64)
        groups = {}
        for i, key in enumerate(map(tuple, X[:, self.discrete_].tolist())):
            groups.setdefault(key, []).append(i)
        return X, groups

    def classify(self, X):
        """Return ``(actions, confidences, boundaries)`` for the rows of X."""
        check_is_fitted(self)
        X, groups = self._by_cell(X)
        n = len(X)
        actions = np.empty(n, dtype=self.classes_.dtype)
        conf, bound = np.empty(n), np.empty(n, dtype=int)
        Zall = (X[:, self.continuous_] - self.pooled_.mean_) / self.pooled_.scale_
        K = len(self.classes_)
        for key, rows in groups.items():
            rows = np.asarray(rows)
            cell = self.cells_.get(key)
            if cell is None:
                a, c, b = self.pooled_.classify(X[np.ix_(rows, self.continuous_)])
                actions[rows], conf[rows], bound[rows] = a, c, b
                continue
            L, owner, ids, starts = self._cell_scores(cell, Zall[rows])
            per = np.add.reduceat(np.exp(L - L.max(axis=1, keepdims=True)), starts, axis=1)
            present = owner[starts]
            full = np.zeros((len(rows), K))
            full[:, present] = per
            best = full.argmax(axis=1)
            conf[rows] = full[np.arange(len(rows)), best] / full.sum(axis=1)
            masked = np.where(owner[None, :] == best[:, None], L, -np.inf)
            bound[rows] = ids[masked.argmax(axis=1)]
            actions[rows] = self.classes_[best]
        return actions, conf, bound

    def predict_proba(self, X):
        """The posterior of each class given the row's cell (columns in the order of ``classes_``)."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        X, groups = self._by_cell(X)
        out = np.zeros((len(X), len(self.classes_)))
        Zall = (X[:, self.continuous_] - self.pooled_.mean_) / self.pooled_.scale_
        for key, rows in groups.items():
            rows = np.asarray(rows)
            cell = self.cells_.get(key)
            if cell is None:
                out[rows] = self.pooled_.predict_proba(X[np.ix_(rows, self.continuous_)])
                continue
            L, owner, _, starts = self._cell_scores(cell, Zall[rows])
            per = np.add.reduceat(np.exp(L - L.max(axis=1, keepdims=True)), starts, axis=1)
            out[np.ix_(rows, owner[starts])] = per
            out[rows] /= out[rows].sum(axis=1, keepdims=True)
        return out

    def boundaries_for(self, X, actions):
        X, groups = self._by_cell(X)
        ci = np.clip(np.searchsorted(self.classes_, np.asarray(actions)), 0, len(self.classes_) - 1)
        out = np.empty(len(X), dtype=int)
        Zall = (X[:, self.continuous_] - self.pooled_.mean_) / self.pooled_.scale_
        for key, rows in groups.items():
            rows = np.asarray(rows)
            cell = self.cells_.get(key)
            if cell is None:
                out[rows] = self.pooled_.boundaries_for(X[np.ix_(rows, self.continuous_)], np.asarray(actions)[rows])
                continue
            L, owner, ids, _ = self._cell_scores(cell, Zall[rows])
            masked = np.where(owner[None, :] == ci[rows][:, None], L, -np.inf)
            has = np.isfinite(masked).any(axis=1)
            pooled = self.pooled_.boundaries_for(X[np.ix_(rows, self.continuous_)], np.asarray(actions)[rows])
            out[rows] = np.where(has, ids[masked.argmax(axis=1)], pooled)
        return out


class _single_gaussian:
    """A class with one distinct state: one unit-variance Gaussian (standardised units) at it."""

    def __init__(self, Z):
        d = Z.shape[1]
        self.n_components = 1
        self.means_ = Z.mean(axis=0, keepdims=True)
        self.precisions_cholesky_ = np.eye(d)[None]
        self.weights_ = np.ones(1)


class _Mixture:
    """A Gaussian mixture with full covariances fitted by EM (what `_fit_mixture` returns)."""

    def __init__(self, means, precisions_cholesky, weights, bic, n_iter):
        self.n_components = len(weights)
        self.means_ = means
        self.precisions_cholesky_ = precisions_cholesky
        self.weights_ = weights
        self.bic_ = bic
        self.n_iter_ = n_iter


def _fit_mixture(Z, k, rng, reg_covar, max_iter=100, tol=1e-3):
    """EM for a k-component full-covariance Gaussian mixture, started from k-means (numpy only).

    The same model and stopping rule as scikit-learn's ``GaussianMixture(covariance_type="full",
    init_params="kmeans", tol=1e-3, max_iter=100)``: EM stops when the mean log-likelihood changes
    by less than ``tol``. Each step is a few matrix products over the rows' outer products
    (``z z^T`` flattened), because scikit-learn's version spends its time in per-component SciPy
    calls and in OpenMP k-means, which slows down badly on a busy machine (see docs/core.md).
    """
    n, d = Z.shape
    ZZ = (Z[:, :, None] * Z[:, None, :]).reshape(n, d * d)
    labels = _kmeans(Z, k, rng)
    resp = np.zeros((n, k))
    resp[np.arange(n), labels] = 1.0
    params = _m_step(Z, ZZ, resp, reg_covar)
    lower = -np.inf
    n_iter = 0
    for n_iter in range(1, max_iter + 1):
        previous = lower
        log_prob = _log_gaussians(Z, ZZ, params)
        norm = _logsumexp(log_prob)
        lower = float(norm.mean())
        resp = np.exp(log_prob - norm[:, None])
        params = _m_step(Z, ZZ, resp, reg_covar)
        if abs(lower - previous) < tol:
            break
    loglik = float(_logsumexp(_log_gaussians(Z, ZZ, params)).sum())
    n_params = k * d * (d + 1) / 2 + k * d + k - 1
    means, prec_chol, logw = params[0], params[1], params[2]
    return _Mixture(means, prec_chol, np.exp(logw), -2.0 * loglik + n_params * np.log(n), n_iter)


def _kmeans(Z, k, rng, max_iter=30):
    """Labels from Lloyd's k-means started by greedy k-means++ seeding (as scikit-learn seeds)."""
    n, d = Z.shape
    sq = np.einsum("ij,ij->i", Z, Z)
    centres = np.empty((k, d))
    centres[0] = Z[rng.integers(n)]
    closest = np.maximum(sq - 2.0 * Z @ centres[0] + centres[0] @ centres[0], 0.0)
    trials = 2 + int(np.log(k))
    for c in range(1, k):
        total = closest.sum()
        if total <= 0:
            centres[c] = Z[rng.integers(n)]
            continue
        cand = np.minimum(np.searchsorted(np.cumsum(closest), rng.random(trials) * total), n - 1)
        d2 = np.maximum(sq[None, :] - 2.0 * Z[cand] @ Z.T + sq[cand, None], 0.0)
        pot = np.minimum(closest[None, :], d2)
        best = int(pot.sum(axis=1).argmin())
        centres[c] = Z[cand[best]]
        closest = pot[best]
    labels = None
    for _ in range(max_iter):
        new = (np.einsum("ij,ij->i", centres, centres)[None, :] - 2.0 * Z @ centres.T).argmin(axis=1)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        onehot = np.zeros((n, k))
        onehot[np.arange(n), labels] = 1.0
        counts = onehot.sum(axis=0)
        filled = counts > 0
        centres[filled] = (onehot.T @ Z)[filled] / counts[filled, None]
    return labels


def _m_step(Z, ZZ, resp, reg_covar):
    """Means, precision Cholesky factors, log weights, and the terms `_log_gaussians` needs."""
    n, d = Z.shape
    nk = resp.sum(axis=0) + 10 * np.finfo(float).eps
    means = (resp.T @ Z) / nk[:, None]
    cov = (resp.T @ ZZ).reshape(-1, d, d) / nk[:, None, None] - means[:, :, None] * means[:, None, :]
    cov[:, np.arange(d), np.arange(d)] += reg_covar
    try:
        chol = np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        raise ValueError("fitting a Gaussian mixture failed: a component has an ill-defined covariance; "
                         "increase reg_covar") from None
    prec_chol = np.linalg.inv(chol).transpose(0, 2, 1)
    precision = prec_chol @ prec_chol.transpose(0, 2, 1)
    pm = np.einsum("kde,ke->kd", precision, means)
    logw = np.log(nk / n)
    # log pi_j N(z; mu_j, Sigma_j) = const_j + z.P_j mu_j - z^T P_j z / 2 with P_j = Sigma_j^-1
    const = (logw + np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)
             - 0.5 * (d * np.log(2 * np.pi) + np.einsum("kd,kd->k", pm, means)))
    return means, prec_chol, logw, precision.reshape(-1, d * d).T, pm.T, const


def _log_gaussians(Z, ZZ, params):
    """log pi_j N(z; mu_j, Sigma_j) for every row and component, shape (n, k)."""
    flat_precision, pm, const = params[3], params[4], params[5]
    return const[None, :] + Z @ pm - 0.5 * (ZZ @ flat_precision)


def _logsumexp(a):
    m = a.max(axis=1)
    safe = np.where(np.isfinite(m), m, 0.0)
    return safe + np.log(np.exp(a - safe[:, None]).sum(axis=1))


class SklearnConfidenceClassifier(_ConfidenceClassifier):
    """Any scikit-learn classifier as a confidence classifier; one decision boundary per class.

    The estimator is cloned at ``fit``; the instance you pass is never changed.

    **The confidence** is, with ``predict_proba``, the probability of the chosen class; with only
    ``decision_function``, the margin: ``|f(s)|`` for two classes, and the top score minus the
    runner-up for more. **The boundary** is the index of the chosen class in ``classes_``. With a
    single class seen so far, every query gets that class with confidence 1.

    **Out of bag** (``out_of_bag=True``, the built-in ``"random-forest"`` and ``"extra-trees"``): a
    fully grown tree's leaves are pure on the points it was fitted on, so a forest's vote share is
    high wherever most trees agree, even where the classes overlap. With this option the
    confidence is the chosen class's share among the demonstrations each tree did *not* see (outside its bootstrap
    sample) that reach the query's leaf, with the leaf's own class shares as one prior point,
    ``(n_oob(a) + p_leaf(a)) / (n_oob + 1)``, averaged over the trees. The action stays the
    forest's own (``predict`` and ``predict_proba`` are the forest's vote).

    **Balanced** (``balanced=True``, the built-in ``"extra-trees-balanced"``): each tree's bootstrap
    sample draws a demonstration with probability proportional to one over the number of
    demonstrations of its action, so each action is about equally represented in every tree (a
    balanced random forest, Chen, Liaw & Breiman 2004; the draws of scikit-learn 1.9's
    ``class_weight="balanced"``, made here whatever the installed version). Where a rare action's
    states mix with a common one's, the vote then no longer falls to the common action by its
    numbers alone. The out-of-bag confidence is counted as above: the share of the chosen action
    among the demonstrations a tree did not draw, each counted once. A rare action's
    demonstrations are drawn into nearly every tree (with 9 in 10 demonstrations of one action, a
    rare one is out of bag for about 0.4 % of the trees), so the out-of-bag counts are mostly the
    common action's, and a rare action the trees choose gets a lower confidence than its
    posterior. The trees' samples are in ``in_bag_`` (the fitted forest's ``estimators_samples_``
    would draw them uniformly).

    Args:
        estimator: a scikit-learn classifier with ``predict_proba`` or ``decision_function``.
        out_of_bag: the out-of-bag confidence above; needs a ``RandomForestClassifier`` or
            ``ExtraTreesClassifier`` with ``bootstrap=True``.
        balanced: the balanced bootstrap samples above; needs such a forest, with ``class_weight=None``.
        actions_on_all: with ``out_of_bag=True``, the action is the vote of a second forest, the same
            but with every tree grown on every demonstration (``bootstrap=False``), and the confidence
            the out-of-bag share of that action (the built-in ``"extra-trees-hybrid"``); low where
            the two forests disagree. ``predict_proba`` is then the second forest's vote.
        balanced_actions: as ``actions_on_all``, but the second forest's trees are grown on balanced
            bootstrap samples (as ``balanced=True`` grows them), so a rare action is not outvoted
            where it mixes with a common one; the confidence stays the out-of-bag share, in the
            plain forest, of that action (the built-in ``"extra-trees-hybrid-balanced"``).

    Example:
        >>> from sklearn.svm import SVC
        >>> X = np.array([[0.0], [0.1], [1.0], [1.1]]); y = np.array([0, 0, 1, 1])
        >>> a, c, db = SklearnConfidenceClassifier(SVC(kernel="linear")).fit(X, y).classify(np.array([[1.05]]))
        >>> int(a[0]), int(db[0])
        (1, 1)
        >>> from sklearn.ensemble import RandomForestClassifier
        >>> rng = np.random.default_rng(0)
        >>> X = rng.normal(0, 1, (400, 1)); y = (X[:, 0] + rng.normal(0, 1, 400) > 0).astype(int)
        >>> Q = np.linspace(-0.5, 0.5, 101)[:, None]      # where the two classes overlap
        >>> forest = RandomForestClassifier(50, random_state=0)
        >>> votes = SklearnConfidenceClassifier(forest).fit(X, y).classify(Q)[1]
        >>> oob = SklearnConfidenceClassifier(forest, out_of_bag=True).fit(X, y).classify(Q)[1]
        >>> round(float(votes.mean()), 2), round(float(oob.mean()), 2)   # the true p(a | s) there: 0.60
        (0.78, 0.69)
    """

    # the options added later, for an instance unpickled from before them
    actions_on_all = False
    balanced_actions = False

    def __init__(self, estimator, *, out_of_bag=False, balanced=False, actions_on_all=False, balanced_actions=False):
        self.estimator = estimator
        self.out_of_bag = out_of_bag
        self.balanced = balanced
        self.actions_on_all = actions_on_all
        self.balanced_actions = balanced_actions

    def fit(self, X, y):
        """Clone and fit the wrapped estimator (with one class seen, nothing is fitted); returns self."""
        est = self.estimator
        if not (hasattr(est, "predict_proba") or hasattr(est, "decision_function")):
            raise TypeError(f"a confidence classifier needs predict_proba or decision_function, got "
                            f"{type(est).__name__}")
        if not isinstance(self.out_of_bag, bool):
            raise ValueError(f"SklearnConfidenceClassifier: out_of_bag must be True or False, got {self.out_of_bag!r}")
        if self.out_of_bag and not _is_bootstrap_forest(est):
            raise ValueError(f"SklearnConfidenceClassifier: out_of_bag=True needs a RandomForestClassifier or "
                             f"ExtraTreesClassifier with bootstrap=True, got {est!r}")
        if not isinstance(self.balanced, bool):
            raise ValueError(f"SklearnConfidenceClassifier: balanced must be True or False, got {self.balanced!r}")
        if not isinstance(self.actions_on_all, bool):
            raise ValueError(f"SklearnConfidenceClassifier: actions_on_all must be True or False, got "
                             f"{self.actions_on_all!r}")
        if self.actions_on_all and not self.out_of_bag:
            raise ValueError("SklearnConfidenceClassifier: actions_on_all=True needs out_of_bag=True (the "
                             "confidence is the out-of-bag share of the action)")
        if not isinstance(self.balanced_actions, bool):
            raise ValueError(f"SklearnConfidenceClassifier: balanced_actions must be True or False, got "
                             f"{self.balanced_actions!r}")
        if self.balanced_actions and (not self.out_of_bag or self.actions_on_all or self.balanced):
            raise ValueError("SklearnConfidenceClassifier: balanced_actions=True needs out_of_bag=True (the "
                             "confidence is the out-of-bag share of the action), with actions_on_all and balanced "
                             "False (the actions come from one second forest, the confidence from a plain one)")
        if (self.balanced or self.balanced_actions) and not (
                _is_bootstrap_forest(est) and est.class_weight is None and est.max_samples is None
                and est.warm_start is False and est.oob_score is False):
            which = "balanced" if self.balanced else "balanced_actions"
            raise ValueError(f"SklearnConfidenceClassifier: {which}=True needs a RandomForestClassifier or "
                             f"ExtraTreesClassifier with bootstrap=True and class_weight, max_samples, warm_start and "
                             f"oob_score left at their defaults, got {est!r}")
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        self.classes_ = np.unique(y)
        self.n_boundaries_ = len(self.classes_)
        self.estimator_ = None
        self.oob_tables_ = None
        self.fitted_digest_ = _digest(X, y) if self.out_of_bag else None  # for classify_out_of_bag
        self.in_bag_ = None
        self.vote_estimator_ = None
        self._flat_vote = None  # not a previous fit's
        if len(self.classes_) > 1:
            self.estimator_, in_bag = _fit_forest_balanced(est, X, y) if self.balanced else _fit_estimator(est, X, y)
            if self.balanced:
                self.in_bag_ = in_bag  # the draws cannot be made again from the trees' seeds alone
            self._proba = hasattr(self.estimator_, "predict_proba")
            if not self._proba and len(self.classes_) > 2:
                cols = np.shape(self.estimator_.decision_function(X[:1]))[-1]
                ovo = _one_against_one(self.estimator_)
                if ovo or cols != len(self.classes_):
                    what = "a column per pair of classes (decision_function_shape='ovo')" if ovo else \
                        f"{cols} columns for {len(self.classes_)} classes"
                    raise ValueError(f"SklearnConfidenceClassifier: {type(est).__name__}.decision_function gives "
                                     f"{what}; the confidence needs one per class (for an SVC: "
                                     f"decision_function_shape='ovr')")
            self._forest = _is_single_output_forest(self.estimator_)
            if self.out_of_bag:
                self.oob_tables_ = _oob_tables(self.estimator_, X, y, in_bag)
                self._flat = _FlatForest(self.estimator_, self.oob_tables_)
            if self.actions_on_all:
                self.vote_estimator_ = _fit_estimator(clone(est).set_params(bootstrap=False), X, y)[0]
            elif self.balanced_actions:
                self.vote_estimator_ = _fit_forest_balanced(est, X, y)[0]
            voter = self.vote_estimator_ if self.vote_estimator_ is not None else self.estimator_
            if self.vote_estimator_ is not None or (self._forest and not self.out_of_bag):
                self._flat_vote = _FlatForest(voter, _vote_tables(voter))
        return self

    def classify_out_of_bag(self, X, y):
        """``(actions, confidences, boundaries, used)`` for the demonstrations ``X, y`` the forest was
        fitted on, each classified by the trees that did not see it (``out_of_bag=True`` only).

        A demonstration's action is the vote of those trees (about 37 % of them; with ``balanced=True``
        far fewer for a rare action, and none for some) and its confidence
        their out-of-bag share, counted without the demonstration itself: a held-out evaluation
        with no second fit, which ``CBALearner(holdout="out-of-bag")`` uses to set its thresholds.
        ``used`` is the boolean mask of the demonstrations that are out of bag for at least one
        tree (with 50 trees, all but about one in 10^10); the other three arrays hold those only,
        in order.

        Raises:
            ValueError: without ``out_of_bag=True``, or ``X, y`` are not the data of the last fit.

        Example:
            >>> from sklearn.ensemble import ExtraTreesClassifier
            >>> rng = np.random.default_rng(0)
            >>> X = rng.normal(0, 1, (200, 1)); y = (X[:, 0] + rng.normal(0, 0.5, 200) > 0).astype(int)
            >>> forest = ExtraTreesClassifier(50, bootstrap=True, random_state=0)
            >>> clf = SklearnConfidenceClassifier(forest, out_of_bag=True).fit(X, y)
            >>> a, c, db, used = clf.classify_out_of_bag(X, y)
            >>> int(used.sum()), round(float((a != y[used]).mean()), 2)   # the error on unseen states
            (200, 0.2)
            >>> round(float((clf.classify(X)[0] != y).mean()), 2)        # not what the fitted points say
            0.0
        """
        check_is_fitted(self)
        if not self.out_of_bag:
            raise ValueError("SklearnConfidenceClassifier: classify_out_of_bag needs out_of_bag=True")
        X, y = np.asarray(X, dtype=np.float64), np.asarray(y)
        if getattr(self, "fitted_digest_", None) != _digest(X, y):  # None: fitted before the option was set
            raise ValueError("SklearnConfidenceClassifier: classify_out_of_bag needs the demonstrations of the last "
                             "fit (X and y as given to fit)")
        n = len(X)
        if self.estimator_ is None:  # one class seen: every demonstration is that class, surely
            return np.repeat(self.classes_, n), np.ones(n), np.zeros(n, dtype=int), np.ones(n, dtype=bool)
        P, Q, m = _oob_held_out(self.estimator_, X, y, getattr(self, "in_bag_", None))
        used = m > 0
        P, Q = P[used], Q[used] / m[used, None]
        idx = P.argmax(axis=1)
        actions = np.asarray(self.estimator_.classes_)[idx]
        return actions, Q[np.arange(len(idx)), idx], np.searchsorted(self.classes_, actions), used

    def predict_proba(self, X):
        """The wrapped estimator's probabilities (one class seen: 1 for it)."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        if self.estimator_ is None:
            return np.ones((len(X), 1))
        if getattr(self, "vote_estimator_", None) is not None:
            return self.vote_estimator_.predict_proba(X)
        if hasattr(self.estimator_, "predict_proba"):
            return self.estimator_.predict_proba(X)
        raise AttributeError(f"{type(self.estimator_).__name__} has no predict_proba; use classify() for margins")

    def classify(self, X):
        """Return ``(actions, confidences, boundaries)`` for the rows of X: C(s) -> (a, c, db)."""
        check_is_fitted(self)
        X = np.asarray(X, dtype=float)
        n = len(X)
        if self.estimator_ is None:
            return np.repeat(self.classes_, n), np.ones(n), np.zeros(n, dtype=int)
        if self.oob_tables_ is not None:
            if not np.isfinite(X).all():
                raise ValueError("SklearnConfidenceClassifier: the out-of-bag confidence needs finite states "
                                 "(a NaN or infinity in X)")
            flat = getattr(self, "_flat", None)  # None: unpickled from before it existed
            if flat is not None and n <= _FLAT_ROWS:  # a decision: all trees at once
                P, Q = flat.proba(X)
            else:
                P, Q = _forest_oob_proba(self.estimator_, self.oob_tables_, X)
            if getattr(self, "vote_estimator_", None) is not None:
                P = self._vote_proba(X)
            idx = P.argmax(axis=1)
            conf = Q[np.arange(n), idx]
        elif self._proba:
            P = self._vote_proba(X) if self._forest else self.estimator_.predict_proba(X)
            idx = P.argmax(axis=1)
            conf = P[np.arange(n), idx]
        else:
            D = np.asarray(self.estimator_.decision_function(X), dtype=float)
            if D.ndim == 1:
                idx = (D > 0).astype(int)
                conf = np.abs(D)
            else:
                idx = D.argmax(axis=1)
                part = np.sort(D, axis=1)
                conf = part[:, -1] - part[:, -2]
        est_classes = getattr(self.estimator_, "classes_", self.classes_)
        actions = np.asarray(est_classes)[idx]
        return actions, conf, np.searchsorted(self.classes_, actions)

    def boundaries_for(self, X, actions):
        return np.clip(np.searchsorted(self.classes_, np.asarray(actions)), 0, len(self.classes_) - 1)

    def _vote_proba(self, X):
        """The vote of the forest the actions come from (the second one with ``actions_on_all`` or
        ``balanced_actions``)."""
        forest = getattr(self, "vote_estimator_", None)
        forest = self.estimator_ if forest is None else forest
        flat = getattr(self, "_flat_vote", None)  # None: unpickled from before it existed
        if flat is not None and len(X) <= _FLAT_ROWS:
            if not np.isfinite(X).all():
                raise ValueError("SklearnConfidenceClassifier: the forest's vote needs finite states "
                                 "(a NaN or infinity in X)")
            return flat.proba(X)[0]
        return _forest_proba(forest, X)


# -- a bootstrap forest fitted with less overhead, tree for tree the same as scikit-learn's --------

#: Fit plain bootstrap forests with `_fit_forest_fast` and grow their trees (and the balanced
#: forests' trees) with `_build_tree` (the same forests as scikit-learn's own fit, in less time:
#: `docs/core.md`, speed), and draw their bootstrap samples again the same way; ``False`` uses
#: scikit-learn's fit, each tree's own ``fit`` and ``estimators_samples_`` throughout.
FAST_FOREST_FIT = True

#: scikit-learn's bound for the seeds it draws for each tree (``sklearn.ensemble._base``).
_MAX_INT = np.iinfo(np.int32).max


def _fast_forest_applies(est):
    """Whether `_fit_forest_fast` reproduces ``clone(est).fit(X, y)`` for this forest: a plain
    forest (bootstrap samples or every tree on every row) with an integer seed and none of the
    options that change the sampling."""
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    return (type(est) in (ExtraTreesClassifier, RandomForestClassifier) and est.bootstrap in (True, False)
            and est.max_samples is None and est.class_weight is None and est.oob_score is False
            and est.warm_start is False and est.n_estimators >= 2
            and isinstance(est.random_state, numbers.Integral) and not isinstance(est.random_state, bool))


def _bootstrap_draw(rs, seed, n):
    """A tree's bootstrap draw as scikit-learn makes it (``RandomState(seed).randint(0, n, n)``),
    on a reused RandomState: building one costs more than the draw (0.25 ms on numpy 2.4)."""
    rs.seed(seed)
    return rs.randint(0, n, n).astype(np.int32)


def _fit_forest_fast(est, X, y):
    """``(forest, in_bag)``: ``clone(est).fit(X, y)`` for a forest that `_fast_forest_applies` to,
    and each tree's bootstrap sample (its ``estimators_samples_``; None without bootstrap samples).

    scikit-learn fits a forest tree by tree, and at the sizes of interactive teaching its own
    work per tree (cloning the tree, checking the targets, four new RandomStates) costs about
    twice the tree's growth. Here scikit-learn fits the first tree, which sets every fitted
    attribute of the forest; the others are grown from the same seeds (drawn in the same order),
    on the same bootstrap samples and the same encoded labels, by `_grow_trees`.
    `_fast_forest_works` checks once per process, class and settings that the result is the same
    to the bit as scikit-learn's; if it is not (another scikit-learn), forests are fitted as before.
    """
    forest = clone(est).set_params(n_estimators=1).fit(X, y)
    seeds = np.random.RandomState(est.random_state).randint(_MAX_INT, size=est.n_estimators)
    first = forest.estimators_[0]
    if int(first.random_state) != int(seeds[0]):
        raise RuntimeError("the forest's first tree was not grown from the expected seed")
    if not est.bootstrap:
        _grow_trees(forest, first, seeds[1:], X, y, None)
        forest.n_estimators = est.n_estimators
        return forest, None
    in_bag = [_bootstrap_draw(np.random.RandomState(0), int(seeds[0]), len(X))]
    in_bag += _grow_trees(forest, first, seeds[1:], X, y, _bootstrap_draw)
    forest.n_estimators = est.n_estimators
    return forest, in_bag


def _grow_trees(forest, template, seeds, X, y, draw):
    """Grow a tree like ``template`` for each seed, as scikit-learn grows a forest's trees (the
    encoded labels, the sample ``draw(rs, seed, n)`` given as counts, or every row when ``draw`` is
    None, then the tree's own stream ``RandomState(seed)``), append them to ``forest.estimators_``
    and return their samples."""
    from sklearn import config_context

    n = len(X)
    X32 = np.ascontiguousarray(X, dtype=np.float32)
    y_enc = np.ascontiguousarray(np.unique(y, return_inverse=True)[1].reshape(-1, 1), dtype=np.float64)
    grow, params = type(template), template.get_params(deep=False)
    direct = _direct_tree_works(template)
    rs = np.random.RandomState(0)  # reused: building a RandomState costs more than a draw
    in_bag = []
    with config_context(skip_parameter_validation=True):  # the first fit checked these parameters
        for seed in seeds:
            seed = int(seed)
            inbag = draw(rs, seed, n) if draw is not None else None
            weight = None if inbag is None else np.bincount(inbag, minlength=n).astype(np.float64)
            rs.seed(seed)  # the tree's own stream, as RandomState(seed) would give it
            tree = grow(**{**params, "random_state": rs})
            built = direct and _built(tree, template, X32, y_enc, weight, rs)
            if not built:  # not covered, or it failed on these data: the tree's own fit, from the same stream
                rs.seed(seed)
                tree = grow(**{**params, "random_state": rs})
                tree.fit(X32, y_enc, sample_weight=weight, check_input=False)
            tree.random_state = seed  # what scikit-learn leaves there (estimators_samples_ reads it)
            forest.estimators_.append(tree)
            in_bag.append(inbag)
    return in_bag


def _built(tree, template, X32, y_enc, weight, rs):
    """`_build_tree`, and whether it worked (False on any failure: the caller fits the tree instead)."""
    try:
        _build_tree(tree, template, X32, y_enc, weight, rs)
    except Exception:  # noqa: BLE001 - the tree's own fit reports what is wrong, if anything is
        return False
    return True


def _direct_tree_applies(template):
    """Whether `_build_tree` can grow a tree like ``template`` (a fitted forest tree): settings
    whose meaning does not depend on the data beyond what the template already worked out."""
    p = template.get_params(deep=False)
    from sklearn.tree._classes import CRITERIA_CLF, DENSE_SPLITTERS

    def whole(v):
        return isinstance(v, numbers.Integral) and not isinstance(v, bool)

    return (isinstance(p["criterion"], str) and p["criterion"] in CRITERIA_CLF
            and isinstance(p["splitter"], str) and p["splitter"] in DENSE_SPLITTERS
            and (p["max_depth"] is None or whole(p["max_depth"])) and whole(p["min_samples_leaf"])
            and whole(p["min_samples_split"]) and p["min_weight_fraction_leaf"] == 0 and p["max_leaf_nodes"] is None
            and p["class_weight"] is None and p["ccp_alpha"] == 0 and p.get("monotonic_cst") is None
            and int(np.ndim(template.n_classes_)) == 0)


def _build_tree(tree, template, X32, y_enc, weight, rs):
    """Grow ``tree`` (unfitted, its ``random_state`` the stream ``rs``) as its ``fit(X32, y_enc,
    sample_weight=weight, check_input=False)`` would, without that fit's checks of the targets and
    weights (about half a small tree's time; the forest's first fit made them on these data). The
    fitted attributes other than ``tree_`` are the template's: the same data, width and classes."""
    from sklearn.tree._classes import CRITERIA_CLF, DENSE_SPLITTERS
    from sklearn.tree._tree import DepthFirstTreeBuilder, Tree

    p = tree.get_params(deep=False)
    n_classes = np.array([template.n_classes_], dtype=np.intp)
    criterion = CRITERIA_CLF[p["criterion"]](1, n_classes)
    leaf = p["min_samples_leaf"]
    splitter = DENSE_SPLITTERS[p["splitter"]](criterion, template.max_features_, leaf, 0.0, rs, None)
    depth = np.iinfo(np.int32).max if p["max_depth"] is None else p["max_depth"]
    builder = DepthFirstTreeBuilder(splitter, max(p["min_samples_split"], 2 * leaf), leaf, 0.0, depth,
                                    p["min_impurity_decrease"])
    tree.tree_ = Tree(X32.shape[1], n_classes, 1)
    builder.build(tree.tree_, X32, y_enc, weight, None)
    tree.n_features_in_, tree.n_outputs_ = template.n_features_in_, template.n_outputs_
    tree.classes_, tree.n_classes_ = template.classes_.copy(), template.n_classes_
    tree.max_features_ = template.max_features_


_DIRECT_TREE_OK: dict = {}


def _direct_tree_works(template):
    """Whether `_build_tree` grows, for trees like ``template``, what the tree's own ``fit`` grows
    (every node, and the same fitted attributes, types and dtypes), checked once per process for each
    class and settings on small problems: two and three classes, with bootstrap weights (one missing
    a class) and without, each with a template fitted on another sample. If not, or on any failure,
    trees are fitted."""
    if not (FAST_FOREST_FIT and _direct_tree_applies(template)):
        return False
    params = template.get_params(deep=False)
    key = (type(template), repr(sorted((k, v) for k, v in params.items() if k != "random_state")))
    ok = _DIRECT_TREE_OK.get(key)
    if ok is None:
        try:
            ok = all(_direct_tree_same(type(template), params, n_classes, weighted, seed)
                     for seed, (n_classes, weighted) in enumerate([(3, "bootstrap"), (2, None), (3, "missing")]))
        except Exception:  # any failure: the trees' own fit
            ok = False
        _DIRECT_TREE_OK[key] = bool(ok)
    return _DIRECT_TREE_OK[key]


_TREE_ARRAYS = ("children_left", "children_right", "feature", "threshold", "value", "n_node_samples", "impurity",
                "weighted_n_node_samples", "missing_go_to_left")


def _direct_tree_same(grow, params, n_classes, weighted, seed):
    """One check of `_direct_tree_works`: a tree grown by `_build_tree` from a template fitted on
    another sample, against the tree's own fit."""
    from sklearn import config_context

    rng = np.random.default_rng(seed)
    X32 = np.ascontiguousarray(rng.normal(0, 1, (80, 3)), dtype=np.float32)
    y_enc = np.ascontiguousarray((np.arange(80) % n_classes)[rng.permutation(80)].reshape(-1, 1), dtype=np.float64)

    def sample():
        if weighted is None:
            return None
        rows = rng.integers(0, 80, 80)
        if weighted == "missing":  # a bootstrap sample without the last class, as a rare action's can be
            rows = rng.choice(np.flatnonzero(y_enc[:, 0] != n_classes - 1), 80)
        return np.bincount(rows, minlength=80).astype(np.float64)

    weight = sample()
    with config_context(skip_parameter_validation=True):
        template = grow(**{**params, "random_state": 3}).fit(X32, y_enc, sample_weight=sample(), check_input=False)
        ref = grow(**{**params, "random_state": np.random.RandomState(7)})
        ref.fit(X32, y_enc, sample_weight=weight, check_input=False)
        mine = grow(**{**params, "random_state": np.random.RandomState(7)})
        _build_tree(mine, template, X32, y_enc, weight, mine.random_state)

    def same(a, b):
        if type(a) is not type(b):
            return False
        if isinstance(a, np.ndarray):
            return a.dtype == b.dtype and a.shape == b.shape and bool(np.array_equal(a, b))
        return bool(a == b)

    return (sorted(vars(ref)) == sorted(vars(mine))
            and all(same(getattr(ref.tree_, k), getattr(mine.tree_, k)) for k in _TREE_ARRAYS)
            and all(same(getattr(ref, k), getattr(mine, k)) for k in vars(ref) if k not in ("tree_", "random_state"))
            and ref.random_state.randint(_MAX_INT) == mine.random_state.randint(_MAX_INT))


def _estimators_samples(forest, n):
    """The forest's ``estimators_samples_`` (fitted on ``n`` rows), drawn on one reused
    RandomState where `_fast_forest_works` has shown that to be the same."""
    fitted_plain = getattr(forest, "_n_samples_bootstrap", None) == n and getattr(forest, "_sample_weight", 0) is None
    if FAST_FOREST_FIT and fitted_plain and _fast_forest_applies(forest) and _fast_forest_works(forest):
        rs = np.random.RandomState(0)
        return [_bootstrap_draw(rs, int(t.random_state), n) for t in forest.estimators_]
    return forest.estimators_samples_


_FAST_FOREST_OK: dict = {}


def _fast_forest_works(est):
    """Whether `_fit_forest_fast` gives scikit-learn's forest for this forest's class and settings,
    checked once per process for each (on a small problem: every tree's nodes, the bootstrap
    samples, the votes)."""
    key = (type(est), repr(sorted(est.get_params(deep=False).items())))
    ok = _FAST_FOREST_OK.get(key)
    if ok is None:
        try:
            rng = np.random.default_rng(0)
            X = rng.normal(0, 1, (60, 3))
            y = rng.choice([2, 5, 7], 60)
            small = clone(est).set_params(n_estimators=4)
            ref = clone(small).fit(X, y)
            fast, in_bag = _fit_forest_fast(small, X, y)
            ok = len(fast.estimators_) == 4 and np.array_equal(fast.predict_proba(X), ref.predict_proba(X))
            samples = in_bag if in_bag is not None else [None] * 4
            for a, b, s, t in zip(ref.estimators_, fast.estimators_, ref.estimators_samples_, samples):
                ta, tb = a.tree_, b.tree_
                ok = ok and a.random_state == b.random_state and (t is None or np.array_equal(s, t)) and all(
                    np.array_equal(getattr(ta, k), getattr(tb, k))
                    for k in ("children_left", "children_right", "feature", "threshold", "value", "n_node_samples"))
            if in_bag is not None:
                ok = bool(ok) and all(np.array_equal(s, t) for s, t in zip(fast.estimators_samples_, in_bag))
            ok = bool(ok)
        except Exception:  # any failure: scikit-learn's own fit
            ok = False
        _FAST_FOREST_OK[key] = ok
    return ok


def _fit_estimator(est, X, y):
    """``(fitted, in_bag)``: the estimator cloned and fitted (in_bag: the trees' bootstrap samples
    when they came from `_fit_forest_fast`, else None)."""
    if FAST_FOREST_FIT and _fast_forest_applies(est) and _fast_forest_works(est):
        return _fit_forest_fast(est, X, y)
    return clone(est).fit(X, y), None


def balanced_draw_probabilities(y):
    """Each demonstration's probability of being drawn into a balanced bootstrap sample: one over
    its action's count, normalised (scikit-learn's ``"balanced"`` class weights, ``n / (k n_a)``).

    Example:
        >>> balanced_draw_probabilities(np.array([0, 0, 0, 1])).round(3).tolist()
        [0.167, 0.167, 0.167, 0.5]
    """
    _, inverse, counts = np.unique(y, return_inverse=True, return_counts=True)
    w = (len(y) / (len(counts) * counts.astype(np.float64)))[inverse]
    return w / np.sum(w)


def _fit_forest_balanced(est, X, y):
    """``(forest, in_bag)``: ``est`` (a bootstrap forest) fitted with balanced bootstrap samples.

    Tree ``i`` is grown as scikit-learn grows it (the same seeds, drawn in the same order, the same
    encoded labels, its sample given as counts), on ``RandomState(seed_i).choice(n, n, p=p)`` with
    ``p`` from `balanced_draw_probabilities`, which is what scikit-learn 1.9 draws for
    ``class_weight="balanced"``; drawing them here keeps the samples the same on other versions (the
    trees are grown by the installed scikit-learn's tree code). This is the only way these forests
    are fitted; ``FAST_FOREST_FIT = False`` grows each tree through its own ``fit`` (the same trees).
    """
    from sklearn.utils import check_random_state

    forest = clone(est).set_params(n_estimators=1).fit(X, y)  # sets the forest's fitted attributes
    # a clone's copy of a RandomState, as scikit-learn's own fit of a clone would use (the given one is not advanced)
    seeds = check_random_state(clone(est).random_state).randint(_MAX_INT, size=est.n_estimators)
    p = balanced_draw_probabilities(y)

    def draw(rs, seed, n):
        rs.seed(seed)
        return rs.choice(n, n, replace=True, p=p).astype(np.int32)

    template, forest.estimators_ = forest.estimators_[0], []  # its first tree is grown again, balanced
    in_bag = _grow_trees(forest, template, seeds, X, y, draw)
    forest.n_estimators = est.n_estimators
    return forest, in_bag


def _one_against_one(estimator):
    """Whether the estimator (or a part of it, e.g. a pipeline's SVC) has
    ``decision_function_shape="ovo"``: a margin per pair of classes, not one per class."""
    params = estimator.get_params(deep=True) if hasattr(estimator, "get_params") else {}
    return any(k.endswith("decision_function_shape") and v == "ovo" for k, v in params.items())


def _is_single_output_forest(estimator):
    if not type(estimator).__module__.startswith("sklearn.ensemble"):
        return False
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    return isinstance(estimator, (RandomForestClassifier, ExtraTreesClassifier)) and estimator.n_outputs_ == 1


def _forest_proba(forest, X):
    """A forest's ``predict_proba`` without joblib's per-tree set-up, which costs ~0.2 ms a tree.

    The same sum in the same order as scikit-learn's (float64 zeros, each tree's probabilities
    added in turn, divided by the number of trees), so the result is identical; a single query
    is 5-7x faster. The learner has already checked that X is finite and of the right width.
    """
    X32 = np.ascontiguousarray(X, dtype=np.float32)
    out = np.zeros((len(X32), int(forest.n_classes_)))
    for tree in forest.estimators_:
        out += tree.predict_proba(X32, check_input=False)
    out /= len(forest.estimators_)
    return out


def _vote_tables(forest):
    """Per tree, one row per node: ``[the node's class shares | the same]``, the shares normalised as
    the tree's ``predict_proba`` does, so that `_FlatForest` gives exactly the forest's vote."""
    tables = []
    for tree in forest.estimators_:
        share = np.array(tree.tree_.value[:, 0, :], dtype=np.float64)
        normalizer = share.sum(axis=1, keepdims=True)
        normalizer[normalizer == 0.0] = 1.0
        share /= normalizer
        tables.append(np.ascontiguousarray(np.c_[share, share]))
    return tables


def _is_bootstrap_forest(estimator):
    from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier

    return isinstance(estimator, (RandomForestClassifier, ExtraTreesClassifier)) and estimator.bootstrap is True


def _oob_leaves(forest, X, y, in_bag=None):
    """Per tree: which demonstrations are outside its bootstrap sample, the leaves they reach,
    their labels (as indices into ``classes_``), the nodes' class shares, the per-node counts of
    those demonstrations by class, and the shares normalised (one prior point). ``in_bag``: the
    trees' bootstrap samples if known (else ``estimators_samples_`` draws them again)."""
    X32 = np.ascontiguousarray(X, dtype=np.float32)  # what the forest itself fitted and predicts on
    label = np.searchsorted(forest.classes_, y)
    n = len(X32)
    if in_bag is None:
        in_bag = _estimators_samples(forest, n)
    for tree, inbag in zip(forest.estimators_, in_bag):
        oob = np.ones(n, dtype=bool)
        oob[inbag] = False
        share = tree.tree_.value[:, 0, :]
        leaf = tree.tree_.apply(np.ascontiguousarray(X32[oob]))
        counts = np.zeros_like(share)
        np.add.at(counts, (leaf, label[oob]), 1.0)
        yield oob, leaf, label[oob], share, counts, share / share.sum(axis=1, keepdims=True)


def _oob_tables(forest, X, y, in_bag=None):
    """Per tree, one row per node: ``[the node's class shares | their out-of-bag estimate]``.

    The first half is what the tree's ``predict_proba`` returns at a leaf, so the vote computed
    from it is exactly the forest's. The second counts, per class, the demonstrations outside the
    tree's bootstrap sample that reach the node, plus the node's own shares as one prior point.
    """
    return [np.ascontiguousarray(np.c_[share, (counts + prior) / (counts.sum(axis=1, keepdims=True) + 1.0)])
            for _, _, _, share, counts, prior in _oob_leaves(forest, X, y, in_bag)]


def _oob_held_out(forest, X, y, in_bag=None):
    """For each demonstration, the sums over the ``m[i]`` trees that did not see it of the two
    halves of `_oob_tables` at its leaf, the out-of-bag counts without the demonstration itself:
    ``(P, Q, m)``, what `_forest_oob_proba` gives a state that none of those trees was fitted on."""
    n, k = len(X), int(forest.n_classes_)
    P, Q, m = np.zeros((n, k)), np.zeros((n, k)), np.zeros(n, dtype=np.intp)
    for oob, leaf, label, share, counts, prior in _oob_leaves(forest, X, y, in_bag):
        own = counts[leaf]
        own[np.arange(len(leaf)), label] -= 1.0  # the demonstration itself is not counted
        P[oob] += share[leaf]
        Q[oob] += (own + prior[leaf]) / (own.sum(axis=1, keepdims=True) + 1.0)
        m[oob] += 1
    return P, Q, m


def _digest(X, y):
    """A fingerprint of the data a classifier was fitted on."""
    import hashlib

    h = hashlib.blake2b(digest_size=16)
    for arr in (np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(y)):
        h.update(str((arr.shape, arr.dtype.str)).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def _forest_oob_proba(forest, tables, X):
    """The forest's vote (exactly its ``predict_proba``, as in `_forest_proba`) and the out-of-bag shares."""
    X32 = np.ascontiguousarray(X, dtype=np.float32)
    k = int(forest.n_classes_)
    out = np.zeros((len(X32), 2 * k))
    for tree, table in zip(forest.estimators_, tables):
        # the fitted Tree itself: the estimator's apply() first runs check_is_fitted, which costs
        # more than the descent (scikit-learn 1.9.1: 1.3 of a one-row lookup's 1.9 ms, 50 trees)
        out += table[tree.tree_.apply(X32)]
    out /= len(tables)
    return out[:, :k], out[:, k:]


#: Up to this many rows, an out-of-bag forest is descended all trees at once (`_FlatForest`);
#: with more, tree by tree, which is then faster (2000 rows: 12 ms against 37).
_FLAT_ROWS = 16


class _FlatForest:
    """All trees of a fitted forest as one array of nodes, descended together, a level a step.

    A scikit-learn tree's ``apply`` costs about 10 us a call whatever the rows, so one query
    through 50 trees takes ~0.6 ms tree by tree and ~0.3 ms here. Each row reaches the same leaves
    (a leaf is its own two children; a split sends x to the right when x > threshold, as
    scikit-learn does, comparing the float32 row with the float64 threshold), and the tables are
    summed in the same order as `_forest_oob_proba`, so the result is identical.
    """

    def __init__(self, forest, tables):
        trees = [e.tree_ for e in forest.estimators_]
        offsets = np.cumsum([0] + [t.node_count for t in trees])[:-1]
        feature, threshold, children = [], [], []
        for t, o in zip(trees, offsets):
            leaf = t.children_left < 0
            ids = np.arange(t.node_count) + o
            children.append(np.c_[np.where(leaf, ids, t.children_left + o), np.where(leaf, ids, t.children_right + o)])
            feature.append(np.where(leaf, 0, t.feature))
            threshold.append(t.threshold)
        self.roots = offsets.astype(np.intp)
        self.feature = np.concatenate(feature).astype(np.intp)
        self.threshold = np.concatenate(threshold)
        self.children = np.concatenate(children).astype(np.intp)
        self.depth = max(t.max_depth for t in trees)
        self.table = np.concatenate(tables)
        self.k = int(forest.n_classes_)

    def proba(self, X):
        """`_forest_oob_proba`'s two arrays for the rows of X."""
        X32 = np.ascontiguousarray(X, dtype=np.float32)
        node = np.repeat(self.roots[None, :], len(X32), axis=0)
        rows = np.arange(len(X32))[:, None]
        for _ in range(self.depth):
            right = X32[rows, self.feature[node]] > self.threshold[node]
            node = self.children[node, right.astype(np.intp)]
        out = self.table[node].sum(axis=1) / len(self.roots)
        return out[:, :self.k], out[:, self.k:]


#: The extremely randomised trees by name: 50 trees, each split the best of all features at a random
#: cut (their steps average to a smooth boundary, slanted where the rule is; docs/tasks.md, section
#: 5), as ``(bootstrap, SklearnConfidenceClassifier options)``.
_EXTRA_TREES = {
    "extra-trees": (True, {"out_of_bag": True}),
    # each tree grown on a sample with every action about equally represented
    "extra-trees-balanced": (True, {"out_of_bag": True, "balanced": True}),
    # each tree grown on every demonstration (no tree misses one of a rare action's few); the
    # confidence is their vote share
    "extra-trees-all": (False, {}),
    # the actions of trees on every demonstration, the confidence the bootstrap trees' out of bag
    "extra-trees-hybrid": (True, {"out_of_bag": True, "actions_on_all": True}),
    # the actions of the balanced trees, the confidence the bootstrap trees' out of bag
    "extra-trees-hybrid-balanced": (True, {"out_of_bag": True, "balanced_actions": True}),
}


def make_classifier(policy, *, seed=0, start_components=None, discrete_features=None):
    """Build a fresh confidence classifier from a name or an instance.

    Args:
        policy: ``"gmm"``, ``"random-forest"``, ``"extra-trees"``, ``"extra-trees-balanced"``, ``"extra-trees-all"``,
            ``"extra-trees-hybrid"``, ``"extra-trees-hybrid-balanced"``, ``"svm-quadratic"``, ``"svm-rbf"``, a
            `GaussianMixtureClassifier`, or a scikit-learn
            classifier instance.
        seed: random state for the named classifiers, and for every ``random_state`` an instance
            left at None (the instance is cloned, never changed).
        start_components: for ``"gmm"``, where the BIC search starts.
        discrete_features: for ``"gmm"``, column indices that select a cell: the classifier is
            then a `CellGaussianMixtureClassifier`; the other names ignore it.

    Example:
        >>> type(make_classifier("svm-rbf")).__name__
        'SklearnConfidenceClassifier'
    """
    if isinstance(policy, str):
        if policy == "gmm":
            if discrete_features:
                return CellGaussianMixtureClassifier(discrete_features=tuple(discrete_features), random_state=seed,
                                                     start_components=start_components)
            return GaussianMixtureClassifier(random_state=seed, start_components=start_components)
        from sklearn.ensemble import ExtraTreesClassifier, RandomForestClassifier
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC

        if policy == "random-forest":
            return SklearnConfidenceClassifier(RandomForestClassifier(n_estimators=50, random_state=seed, n_jobs=1),
                                               out_of_bag=True)
        if policy in _EXTRA_TREES:
            bootstrap, options = _EXTRA_TREES[policy]
            return SklearnConfidenceClassifier(
                ExtraTreesClassifier(n_estimators=50, max_features=None, bootstrap=bootstrap, random_state=seed, n_jobs=1),
                **options)
        if policy == "svm-quadratic":
            return SklearnConfidenceClassifier(
                make_pipeline(StandardScaler(), SVC(kernel="poly", degree=2, coef0=1.0, gamma="scale",
                                                    random_state=seed)))  # else SVC draws from numpy's global state
        if policy == "svm-rbf":
            return SklearnConfidenceClassifier(make_pipeline(StandardScaler(), SVC(kernel="rbf", gamma="scale",
                                                                                   random_state=seed)))
        raise ValueError(f"unknown policy {policy!r}; expected one of {CLASSIFIER_NAMES} or a classifier instance")
    if isinstance(policy, (GaussianMixtureClassifier, CellGaussianMixtureClassifier)):
        params = policy.get_params()
        params.update(random_state=seed, start_components=start_components or params["start_components"])
        return type(policy)(**params)
    if isinstance(policy, SklearnConfidenceClassifier):
        return SklearnConfidenceClassifier(_seeded(policy.estimator, seed), out_of_bag=policy.out_of_bag,
                                           balanced=policy.balanced, actions_on_all=policy.actions_on_all,
                                           balanced_actions=policy.balanced_actions)
    if isinstance(policy, (numbers.Number, bool, type)) or policy is None:
        raise TypeError(f"policy must be a classifier name or instance, got {policy!r}")
    if not (hasattr(policy, "predict_proba") or hasattr(policy, "decision_function")):
        raise TypeError(f"a confidence classifier needs predict_proba or decision_function, got {type(policy).__name__}")
    return SklearnConfidenceClassifier(_seeded(policy, seed))


def _seeded(estimator, seed):
    """A clone of ``estimator`` whose ``random_state`` parameters left at None (its own and its
    parts', e.g. a pipeline's steps) are ``seed``: else it would draw from numpy's global state,
    and a retrain would not depend only on the learner's seed and demonstrations."""
    params = estimator.get_params(deep=True) if hasattr(estimator, "get_params") else {}
    unset = {k: seed for k, v in params.items() if (k == "random_state" or k.endswith("__random_state")) and v is None}
    return clone(estimator).set_params(**unset) if unset else estimator  # fit() clones it anyway
