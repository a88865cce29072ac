"""The two thresholds of Confident Execution (section 4 of the paper).

- `distance_threshold`: tau_dist = factor x the mean nearest-neighbour distance among the
  demonstrated states, each state to its nearest *other* state (section 4.1).
- `boundary_thresholds`: one tau_conf per decision boundary from the confidences of the held-out
  points that boundary misclassified (section 4.2.2): their mean (the paper's rule), their max,
  mean + k standard deviations, their median, or the "net" cut (below); 0 for a boundary that
  misclassified none.
- `apply_autonomy`: the sliding control of section 6.2.5, which moves both thresholds between
  "always ask" (autonomy 0) and "never ask" (autonomy 1); 0.5 leaves them as learned.
"""

from __future__ import annotations

import math

import numpy as np

from .records import is_real

__all__ = [
    "mean_nearest_neighbour_distance",
    "distance_threshold",
    "boundary_thresholds",
    "apply_autonomy",
    "CONFIDENCE_RULES",
]

#: Names of the multiple-threshold rules: the paper's mean, its two more conservative variants, the
#: median (less moved than the mean by a few confidently misclassified points, e.g. wrong labels),
#: and "net" (the cut below which the held-out mistakes outnumber the points classified right by
#: the most; it looks at the correct points too, which the other rules ignore).
CONFIDENCE_RULES = ("mean", "max", "mean+std", "median", "net")


def mean_nearest_neighbour_distance(states, tree=None) -> float:
    """Mean distance from each state to its nearest other state (0.0 with fewer than two states).

    Example:
        >>> mean_nearest_neighbour_distance([[0.0], [1.0], [3.0]])
        1.3333333333333333
    """
    X = np.asarray(states, dtype=float)
    if len(X) < 2:
        return 0.0
    if tree is None:
        from sklearn.neighbors import KDTree

        tree = KDTree(X)
    dist, _ = tree.query(X, k=2)
    return float(dist[:, 1].mean())


def distance_threshold(states, factor=3.0, tree=None) -> float:
    """tau_dist = ``factor`` x `mean_nearest_neighbour_distance` (section 4.1).

    Example:
        >>> distance_threshold([[0.0], [1.0], [3.0]], factor=3.0)
        4.0
    """
    if factor < 0:
        raise ValueError(f"distance_factor must be >= 0, got {factor}")
    return factor * mean_nearest_neighbour_distance(states, tree)


def boundary_thresholds(n_boundaries, boundaries, confidences, misclassified, rule="mean", k=1.0, *, weight=1.0):
    """One confidence threshold per decision boundary (section 4.2.2).

    Args:
        n_boundaries: how many boundaries the classifier has.
        boundaries: for each held-out point, the boundary that claimed it.
        confidences: for each held-out point, the classifier's confidence.
        misclassified: for each held-out point, whether the claimed action was wrong.
        rule: ``"mean"`` (the paper's), ``"max"``, ``"mean+std"`` (mean + k standard deviations),
            ``"median"``, or ``"net"``: of the held-out points a boundary claimed, those at or below
            the threshold would have been asked about; ``"net"`` takes the threshold at which the
            mistakes among them outnumber the points it classified right by the most (a request
            that catches a mistake counts +``weight``, one where the action was right -1), the lowest such
            confidence on a tie, and 0 where no threshold catches more mistakes than it asks
            about needlessly. The other rules look at the mistakes alone, so a boundary whose
            mistakes lie among many right actions of the same confidence asks about all of them.
        k: the number of standard deviations for ``"mean+std"``.
        weight: for ``"net"``, what a mistake caught counts against a needless request (> 0).

    Returns:
        An array of ``n_boundaries`` thresholds; 0 where a boundary misclassified no point.

    Example:
        >>> boundary_thresholds(3, [0, 0, 1, 2], [0.6, 0.8, 0.9, 0.7], [True, True, False, True])
        array([0.7, 0. , 0.7])
        >>> boundary_thresholds(1, [0, 0, 0], [0.5, 0.6, 0.99], [True, True, True], "median")  # mean: 0.697
        array([0.6])
        >>> c = [0.5, 0.55, 0.6, 0.7, 0.7, 0.7, 0.9]       # mistakes at 0.5, 0.55 and 0.7; mean: 0.583
        >>> boundary_thresholds(1, [0] * 7, c, [True, True, False, True, False, False, False], "net")
        array([0.55])
    """
    if rule not in CONFIDENCE_RULES:
        raise ValueError(f"unknown threshold rule {rule!r}; expected one of {CONFIDENCE_RULES}")
    b = np.asarray(boundaries, dtype=int)
    c = np.asarray(confidences, dtype=float)
    m = np.asarray(misclassified, dtype=bool)
    if not (len(b) == len(c) == len(m)):
        raise ValueError(f"boundaries, confidences and misclassified differ in length: {len(b)}, {len(c)}, {len(m)}")
    if not (is_real(weight) and weight > 0):
        raise ValueError(f"weight must be a finite number > 0, got {weight!r}")
    out = np.zeros(int(n_boundaries))
    for i in np.unique(b[m]):
        ci = c[m & (b == i)]
        if rule == "net":
            out[i] = _net_cut(c[b == i], m[b == i], float(weight))
        elif rule == "mean":
            out[i] = ci.mean()
        elif rule == "max":
            out[i] = ci.max()
        elif rule == "median":
            out[i] = np.median(ci)
        else:
            out[i] = ci.mean() + k * ci.std()
    return out


def _net_cut(confidences, misclassified, weight) -> float:
    """The confidence at or below which weight x mistakes - right actions is largest (0 if never above 0)."""
    levels, inverse = np.unique(confidences, return_inverse=True)  # ascending; ties asked together
    wrong = np.cumsum(np.bincount(inverse[misclassified], minlength=len(levels)))  # counts: exact
    right = np.cumsum(np.bincount(inverse[~misclassified], minlength=len(levels)))
    net = weight * wrong - right
    tol = 1e-9 * (weight * wrong[-1] + right[-1])  # a weight like 0.7 is not exact in binary
    best = int(np.flatnonzero(net >= net.max() - tol)[0])  # the first maximum: the lowest threshold
    return float(levels[best]) if net[best] > tol else 0.0


def apply_autonomy(autonomy, confidence_threshold, distance_threshold, confidence_bounds):
    """Slide both thresholds by the autonomy knob; returns ``(tau_conf, tau_dist)`` as applied.

    ``autonomy`` 0 always asks (tau_conf = inf, tau_dist = 0), 1 never asks (-inf, inf), 0.5
    leaves the learned values. Below 0.5, tau_conf moves linearly towards the highest confidence
    seen in training (``confidence_bounds[1]``) and tau_dist shrinks by ``2a``; above 0.5, tau_conf
    moves towards the lowest confidence seen and tau_dist grows by ``1 / (2 - 2a)``. A test that is
    off (tau_conf = -inf or tau_dist = inf) stays off, except that autonomy 0 always asks.

    Example:
        >>> apply_autonomy(0.5, 0.7, 2.0, (0.4, 1.0))
        (0.7, 2.0)
        >>> apply_autonomy(0.25, 0.7, 2.0, (0.4, 1.0))
        (0.85, 1.0)
    """
    a = float(autonomy)
    if not 0.0 <= a <= 1.0:
        raise ValueError(f"autonomy must be in [0, 1], got {autonomy}")
    if a == 0.0:
        return np.inf, 0.0
    if a == 1.0:
        return -np.inf, np.inf
    lo, hi = confidence_bounds
    tc, td = float(confidence_threshold), float(distance_threshold)
    if a < 0.5:
        if math.isfinite(tc):
            tc = tc + (1.0 - 2.0 * a) * (max(hi, tc) - tc)
        if math.isfinite(td):
            td = td * 2.0 * a
    elif a > 0.5:
        if math.isfinite(tc):
            tc = tc - (2.0 * a - 1.0) * (tc - min(lo, tc))
        if math.isfinite(td):
            td = td / (2.0 - 2.0 * a)
    return tc, td
