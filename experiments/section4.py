"""Section 4's evidence on synthetic 2-D data: Table 1 and the failure cases of Figures 3 and 5.

Four data sets shaped like the paper's figures (two action classes each; the paper gives no
numbers for its data, so the shapes follow the text):

- ``table1``: two elongated classes side by side with a thin overlapping region (Figures 4, 6);
- ``fig3a-separable``: two fully separable classes close to each other;
- ``fig3b-overlapping``: two classes that overlap widely in the middle;
- ``fig3c-spreads``: a tight class next to a wide one, still separable.

`evaluate` trains a `CBALearner` on one data set and queries it with the learner's own
``decide`` on a fresh test set from the same distributions. Each test point is **correct**
(autonomous and right), **misclassified** (autonomous and wrong) or **unclassified** (the agent
would ask: low confidence, or unfamiliar by the distance test). ``thresholds_mode`` is
``"single"`` (one fixed value, CE_S: `FIXED_THRESHOLDS`) or ``"multiple"`` (one threshold per
decision boundary from held-out misclassifications, CE_M). Both modes keep the distance test
(factor 3), as Confident Execution does.

Example:
    >>> row = evaluate("fig3a-separable", "gmm", "multiple", n_train=200, n_test=200)
    >>> row["correct"] + row["misclassified"] + row["unclassified"]
    100.0
    >>> row["thresholds"]
    [0.0, 0.0]
"""

from __future__ import annotations

import numpy as np

from cba.classifiers import CLASSIFIER_NAMES
from cba.options import PAPER_CLASSIFIERS, PROBABILITY_POLICIES
from cba.learner import CBALearner

__all__ = [
    "DATASETS",
    "FIXED_THRESHOLDS",
    "PAPER_TABLE1",
    "THRESHOLD_MODES",
    "make_dataset",
    "evaluate",
    "run",
    "format_rows",
]

#: What each data set stands for.
DATASETS = {
    "table1": "two classes with an overlapping region (Table 1, Figures 4 and 6)",
    "fig3a-separable": "Figure 3(a): fully separable classes",
    "fig3b-overlapping": "Figure 3(b): overlapping classes",
    "fig3c-spreads": "Figure 3(c): classes of very different spread",
}

THRESHOLD_MODES = ("single", "multiple")

#: The one fixed confidence threshold of the "single" mode, per classifier: 0.9 (the ce_s
#: preset) for the probabilities of the GMM and the forests; 1.0, the SVM's own margin,
#: for the SVMs, whose confidence is the decision-function margin |f(s)|.
FIXED_THRESHOLDS = {name: 0.9 if name in PROBABILITY_POLICIES else 1.0 for name in CLASSIFIER_NAMES}

#: The paper's Table 1: classifier -> (correct, misclassified, unclassified) in percent, thresholds.
PAPER_TABLE1 = {
    "gmm": ((98.6, 0.4, 1.0), (0, 0, 0.012)),
    "random-forest": ((99.1, 0.1, 0.8), (0.14, -0.355)),
    "svm-quadratic": ((98.5, 0.1, 1.4), (335.33, -68.77)),
    "svm-rbf": ((98.9, 0.1, 1.0), (0.825, -0.268)),
}


def _gaussian(rng, n, mean, sd, keep=None):
    """n points from N(mean, diag(sd^2)), redrawn where ``keep(points)`` is False (truncation)."""
    out = np.empty((0, 2))
    while len(out) < n:
        p = rng.normal(mean, sd, (2 * n, 2))
        if keep is not None:
            p = p[keep(p)]
        out = np.r_[out, p]
    return out[:n]


def make_dataset(name, n, *, seed=0):
    """``n`` labelled 2-D points (half per class) of data set ``name``: states (n, 2), actions (n,).

    Example:
        >>> X, y = make_dataset("fig3c-spreads", 10, seed=1)
        >>> X.shape, np.bincount(y).tolist()
        ((10, 2), [5, 5])
    """
    if name not in DATASETS:
        raise ValueError(f"unknown data set {name!r}; expected one of {tuple(DATASETS)}")
    if not (isinstance(n, (int, np.integer)) and n >= 2):
        raise ValueError(f"a data set needs at least 2 points, got {n!r}")
    rng = np.random.default_rng([seed, list(DATASETS).index(name)])
    n0, n1 = n - n // 2, n // 2
    if name == "table1":
        a = _gaussian(rng, n0, (-1.5, 0.0), (0.6, 1.2))
        b = _gaussian(rng, n1, (1.5, 0.0), (0.6, 1.2))
    elif name == "fig3a-separable":  # a clean gap of 0.3 between the classes
        a = _gaussian(rng, n0, (-1.2, 0.0), (0.4, 1.0), keep=lambda p: p[:, 0] <= -0.15)
        b = _gaussian(rng, n1, (1.2, 0.0), (0.4, 1.0), keep=lambda p: p[:, 0] >= 0.15)
    elif name == "fig3b-overlapping":
        a = _gaussian(rng, n0, (-0.8, 0.0), (0.6, 1.0))
        b = _gaussian(rng, n1, (0.8, 0.0), (0.6, 1.0))
    else:  # fig3c-spreads: tight on the left, wide on the right, a gap between them
        a = _gaussian(rng, n0, (-1.5, 0.0), (0.2, 0.3))
        b = _gaussian(rng, n1, (1.5, 0.0), (0.8, 1.6), keep=lambda p: p[:, 0] >= -0.5)
    return np.r_[a, b], np.r_[np.zeros(n0, int), np.ones(n1, int)]


def _round(x, digits=4):
    return float(round(float(x), digits))


def evaluate(dataset, classifier, thresholds_mode, *, n_train=500, n_test=1000, seed=0, distance=True, fixed=None):
    """Train on ``n_train`` points and classify ``n_test`` fresh ones with ``decide``; one result row.

    Args:
        dataset: a key of `DATASETS`.
        classifier: one of ``cba.CLASSIFIER_NAMES``.
        thresholds_mode: ``"single"`` (one fixed threshold) or ``"multiple"``.
        n_train, n_test: sizes of the training and test sets (half of each per class).
        seed: the data and the learner's seed.
        distance: keep the distance test (factor 3); False counts the confidence test alone.
        fixed: the fixed threshold of the single mode (default: `FIXED_THRESHOLDS`).

    Returns:
        A dict with ``dataset``, ``classifier``, ``thresholds_mode``, ``correct``,
        ``misclassified``, ``unclassified`` (percent of the test set), ``thresholds`` (the learned
        confidence thresholds per decision boundary, or the fixed value), and more detail:
        ``low_confidence`` and ``unfamiliar`` (percent of test points failing each test; a point
        can fail both), ``unclassified_by_class`` (percent of each class's test points),
        ``distance_threshold`` (None with ``distance=False``), ``distance_test``, ``n_train``,
        ``n_test`` and ``seed``.
    """
    if classifier not in CLASSIFIER_NAMES:
        raise ValueError(f"unknown classifier {classifier!r}; expected one of {CLASSIFIER_NAMES}")
    if thresholds_mode not in THRESHOLD_MODES:
        raise ValueError(f"thresholds_mode must be one of {THRESHOLD_MODES}, got {thresholds_mode!r}")
    X, y = make_dataset(dataset, n_train, seed=seed)
    Xt, yt = make_dataset(dataset, n_test, seed=seed + 10_000)
    factor = 3.0 if distance else None
    if thresholds_mode == "single":
        value = FIXED_THRESHOLDS[classifier] if fixed is None else float(fixed)
        learner = CBALearner(classifier, method="ce_s", confidence=value, distance_factor=factor, seed=seed)
    else:
        learner = CBALearner(classifier, method="ce_m", confidence="multiple", distance_factor=factor, seed=seed)
    learner.fit(X, y)
    decisions = [learner.decide(s) for s in Xt]
    auto = np.array([d.autonomous for d in decisions])
    right = np.array([d.action for d in decisions]) == yt
    pct = lambda mask: _round(100.0 * np.mean(mask), 2)  # noqa: E731
    conf = learner.thresholds["confidence"]
    correct, wrong = pct(auto & right), pct(auto & ~right)
    return {
        "dataset": dataset,
        "classifier": classifier,
        "thresholds_mode": thresholds_mode,
        "correct": correct,
        "misclassified": wrong,
        "unclassified": _round(100.0 - correct - wrong, 2),  # so that the three add up after rounding
        "thresholds": [_round(t) for t in conf] if isinstance(conf, list) else _round(conf),
        "low_confidence": pct([not d.confident for d in decisions]),
        "unfamiliar": pct([not d.familiar for d in decisions]),
        "unclassified_by_class": {str(c): pct(~auto[yt == c]) for c in np.unique(yt)},
        "distance_threshold": _round(learner.thresholds["distance"]) if distance else None,
        "distance_test": bool(distance),
        "n_train": int(n_train),
        "n_test": int(n_test),
        "seed": int(seed),
    }


def run(classifiers=PAPER_CLASSIFIERS, datasets=tuple(DATASETS), *, n_train=500, n_test=1000, seed=0, distance=True,
        fixed=None):
    """All rows: Table 1 with multiple thresholds, the Figure 3 cases with both modes (options of `evaluate`).

    Example:
        >>> rows = run(["gmm"], ["table1", "fig3b-overlapping"], n_train=100, n_test=50)
        >>> [(r["dataset"], r["thresholds_mode"]) for r in rows]
        [('table1', 'multiple'), ('fig3b-overlapping', 'single'), ('fig3b-overlapping', 'multiple')]
    """
    rows = []
    for dataset in datasets:
        modes = ("multiple",) if dataset == "table1" else THRESHOLD_MODES
        for mode in modes:
            for clf in classifiers:
                rows.append(evaluate(dataset, clf, mode, n_train=n_train, n_test=n_test, seed=seed,
                                     distance=distance, fixed=fixed))
    return rows


def _fmt_thresholds(t):
    if isinstance(t, list):
        return "(" + ", ".join(f"{x:.3g}" for x in t) + ")"
    return f"{t:.3g} (fixed)"


#: The rows' group headings in `format_rows`, by ``thresholds_mode``.
_MODE_HEADINGS = {"single": "single fixed threshold (CE_S)", "multiple": "multiple thresholds (CE_M)"}


def format_rows(rows) -> str:
    """The rows as plain-text tables, one per data set, with the paper's Table 1 for comparison.

    Every line fits 80 columns: the rows are grouped by threshold mode, the shares are percentages
    of the test points (without a % sign), and the distance threshold, the same for every classifier
    of a data set, is on the data set's second line.

    Example:
        >>> rows = run(["gmm"], ["fig3a-separable"], n_train=100, n_test=40)
        >>> print(format_rows(rows))  # doctest: +NORMALIZE_WHITESPACE
        fig3a-separable: Figure 3(a): fully separable classes
          train 100, test 40, seed 0, distance test on (tau_dist 0.713)
                           correct  wrong unclass.  conf   dist  by class   thresholds
          single fixed threshold (CE_S)
            gmm              100.0    0.0      0.0   0.0    0.0  0.0/0.0    0.9 (fixed)
          multiple thresholds (CE_M)
            gmm              100.0    0.0      0.0   0.0    0.0  0.0/0.0    (0, 0)
        <BLANKLINE>
          % of the test points. unclass.: the agent asks, for low confidence (conf),
          an unfamiliar state (dist) or both; by class: unclass. in class 0 / class 1
    """
    lines = []
    for dataset in dict.fromkeys(r["dataset"] for r in rows):
        sub = [r for r in rows if r["dataset"] == dataset]
        r0 = sub[0]
        dist = r0["distance_threshold"]
        test = "confidence test alone" if not r0["distance_test"] else \
            "distance test on" + ("" if dist is None else f" (tau_dist {dist:.3g})")
        lines.append(f"{dataset}: {DATASETS[dataset]}")
        lines.append(f"  train {r0['n_train']}, test {r0['n_test']}, seed {r0['seed']}, {test}")
        lines.append(f"  {'':<15}{'correct':>7} {'wrong':>5} {'unclass.':>8} {'conf':>5} {'dist':>5}  "
                     f"{'by class':<10} thresholds")
        for mode in dict.fromkeys(r["thresholds_mode"] for r in sub):
            lines.append(f"  {_MODE_HEADINGS.get(mode, mode)}")
            for r in (r for r in sub if r["thresholds_mode"] == mode):
                by_class = "/".join(f"{v:.1f}" for v in r["unclassified_by_class"].values())
                lines.append(f"    {r['classifier']:<13}{r['correct']:>7.1f} {r['misclassified']:>5.1f} "
                             f"{r['unclassified']:>8.1f} {r['low_confidence']:>5.1f} {r['unfamiliar']:>5.1f}  "
                             f"{by_class:<10} {_fmt_thresholds(r['thresholds'])}")
                if dataset == "table1" and r["classifier"] in PAPER_TABLE1:
                    (c, m, u), t = PAPER_TABLE1[r["classifier"]]
                    lines.append(f"      {'paper':<11}{c:>7.1f} {m:>5.1f} {u:>8.1f} {'':>5} {'':>5}  {'':<10} {t}")
        lines.append("")
    lines.append("  % of the test points. unclass.: the agent asks, for low confidence (conf),")
    lines.append("  an unfamiliar state (dist) or both; by class: unclass. in class 0 / class 1")
    return "\n".join(line.rstrip() for line in lines).rstrip() + "\n"
