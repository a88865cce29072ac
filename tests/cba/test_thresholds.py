"""The threshold rules of section 4 on hand-made data with known answers, plus their invariants."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cba import apply_autonomy, boundary_thresholds, distance_threshold, mean_nearest_neighbour_distance
from cba.thresholds import CONFIDENCE_RULES

# -- distance threshold (section 4.1) --------------------------------------------------------------

NN_CASES = [
    # (states, mean nearest-neighbour distance), worked out by hand
    ([[0.0], [1.0], [3.0]], (1 + 1 + 2) / 3),
    ([[0.0, 0.0], [3.0, 4.0]], 5.0),
    ([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]], (1 + 1 + 2) / 3),
    ([[0.0, 0.0], [0.0, 0.0], [10.0, 0.0]], (0 + 0 + 10) / 3),  # a duplicate is its own nearest other state
    ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [5.0, 5.0, 5.0], [6.0, 6.0, 6.0]], math.sqrt(3)),
    ([[2.0, 2.0]], 0.0),  # fewer than two states
    (np.zeros((0, 2)), 0.0),
]


@pytest.mark.parametrize("states, expected", NN_CASES)
def test_mean_nearest_neighbour_distance_known_answers(states, expected):
    assert mean_nearest_neighbour_distance(states) == pytest.approx(expected)


@pytest.mark.parametrize("factor, expected", [(3.0, 4.0), (1.0, 4.0 / 3), (0.0, 0.0), (2.5, 10.0 / 3)])
def test_distance_threshold_is_factor_times_mean_nn(factor, expected):
    assert distance_threshold([[0.0], [1.0], [3.0]], factor=factor) == pytest.approx(expected)


def test_distance_threshold_default_factor_is_three():
    assert distance_threshold([[0.0, 0.0], [3.0, 4.0]]) == pytest.approx(15.0)


def test_distance_threshold_rejects_a_negative_factor():
    with pytest.raises(ValueError, match="distance_factor must be >= 0, got -1"):
        distance_threshold([[0.0], [1.0]], factor=-1)


def test_distance_threshold_accepts_a_prebuilt_tree():
    from sklearn.neighbors import KDTree

    X = np.array([[0.0], [1.0], [3.0]])
    assert distance_threshold(X, 3.0, tree=KDTree(X)) == pytest.approx(4.0)


points = hnp.arrays(np.float64, st.tuples(st.integers(2, 30), st.integers(1, 4)),
                    elements=st.floats(-100, 100, allow_nan=False, allow_infinity=False))


@settings(max_examples=60, deadline=None)
@given(X=points, k=st.floats(0.01, 100.0), factor=st.floats(0.0, 10.0))
def test_scaling_states_by_k_scales_the_distance_threshold_by_k(X, k, factor):
    base = distance_threshold(X, factor)
    assert distance_threshold(k * X, factor) == pytest.approx(k * base, rel=1e-9, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(X=points, shift=st.floats(-50, 50))
def test_translating_states_leaves_the_distance_threshold_unchanged(X, shift):
    assert distance_threshold(X + shift) == pytest.approx(distance_threshold(X), rel=1e-7, abs=1e-7)


@settings(max_examples=60, deadline=None)
@given(X=points)
def test_mean_nn_distance_matches_brute_force(X):
    D = np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    np.fill_diagonal(D, np.inf)
    assert mean_nearest_neighbour_distance(X) == pytest.approx(D.min(axis=1).mean(), rel=1e-9, abs=1e-9)


# -- multiple adjustable confidence thresholds (section 4.2.2) -------------------------------------

# boundaries, confidences, misclassified -- shared by the rule table below
B = [0, 0, 0, 1, 1, 2, 2, 2]
C = [0.6, 0.8, 0.95, 0.7, 0.9, 0.5, 0.55, 0.99]
M = [True, True, False, True, False, False, False, False]

RULE_CASES = [
    # boundary 0 misclassified 0.6 and 0.8, boundary 1 misclassified 0.7, boundary 2 none
    ("mean", 1.0, [0.7, 0.7, 0.0, 0.0]),
    ("max", 1.0, [0.8, 0.7, 0.0, 0.0]),
    ("mean+std", 1.0, [0.8, 0.7, 0.0, 0.0]),  # std of (0.6, 0.8) is 0.1; of (0.7,) is 0
    ("mean+std", 2.0, [0.9, 0.7, 0.0, 0.0]),
    ("mean+std", 0.0, [0.7, 0.7, 0.0, 0.0]),
    ("median", 1.0, [0.7, 0.7, 0.0, 0.0]),  # the median of two points is their mean
    ("net", 1.0, [0.8, 0.7, 0.0, 0.0]),  # 0: +1 at 0.6, +2 at 0.8, +1 at 0.95; 1: +1 at 0.7, 0 at 0.9
]


@pytest.mark.parametrize("rule, k, expected", RULE_CASES)
def test_boundary_thresholds_known_answers(rule, k, expected):
    out = boundary_thresholds(4, B, C, M, rule=rule, k=k)
    assert out.shape == (4,)
    np.testing.assert_allclose(out, expected)


def test_boundary_thresholds_paper_figure_4_shape():
    # Figure 4: six misclassified points, three on each side of an SVM boundary.
    b = [0, 0, 0, 1, 1, 1, 0, 1]
    c = [0.2, 0.4, 0.6, 0.1, 0.3, 0.5, 0.9, 0.9]
    m = [True, True, True, True, True, True, False, False]
    np.testing.assert_allclose(boundary_thresholds(2, b, c, m), [0.4, 0.3])


def test_no_misclassification_gives_all_zero_thresholds():
    np.testing.assert_array_equal(boundary_thresholds(3, [0, 1, 2], [0.5, 0.6, 0.7], [False] * 3), [0, 0, 0])


def test_no_held_out_points_gives_zero_thresholds():
    np.testing.assert_array_equal(boundary_thresholds(2, [], [], []), [0.0, 0.0])


def test_negative_confidences_are_kept_as_they_are():
    # margins of a decision function can be negative; the rule is still their mean
    np.testing.assert_allclose(boundary_thresholds(1, [0, 0], [-1.0, -3.0], [True, True]), [-2.0])


def test_unknown_rule_is_rejected():
    with pytest.raises(ValueError, match="unknown threshold rule 'mode'"):
        boundary_thresholds(2, [0], [0.5], [True], rule="mode")


def test_mismatched_lengths_are_rejected():
    with pytest.raises(ValueError, match="differ in length: 2, 1, 2"):
        boundary_thresholds(2, [0, 1], [0.5], [True, False])


held_out = st.integers(1, 40).flatmap(lambda n: st.tuples(
    st.integers(1, 6),
    st.lists(st.integers(0, 5), min_size=n, max_size=n),
    st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n),
    st.lists(st.booleans(), min_size=n, max_size=n),
))


@settings(max_examples=100, deadline=None)
@given(case=held_out, rule=st.sampled_from(CONFIDENCE_RULES))
def test_a_boundary_with_no_misclassified_point_gets_zero(case, rule):
    nb, b, c, m = case
    b = [x % nb for x in b]
    out = boundary_thresholds(nb, b, c, m, rule=rule)
    for i in range(nb):
        wrong = [ci for bi, ci, mi in zip(b, c, m) if bi == i and mi]
        if not wrong:
            assert out[i] == 0.0
        elif rule == "mean":
            assert min(wrong) - 1e-12 <= out[i] <= max(wrong) + 1e-12
        elif rule == "max":
            assert out[i] == max(wrong)
        elif rule == "median":
            assert sorted(wrong)[(len(wrong) - 1) // 2] - 1e-12 <= out[i] <= sorted(wrong)[len(wrong) // 2] + 1e-12


def _net_brute_force(c, m, weight=1.0):
    """Every candidate threshold tried: the lowest with the most mistakes net of right actions at or below it."""
    best, best_net = 0.0, 0
    for t in sorted(set(c)):
        net = sum(weight if mi else -1 for ci, mi in zip(c, m) if ci <= t)
        if net > best_net:
            best, best_net = t, net
    return best


@settings(max_examples=200, deadline=None)
@given(case=held_out, weight=st.sampled_from([1.0, 0.5, 2.0, 3.0]))
def test_the_net_cut_is_the_best_of_every_threshold(case, weight):
    nb, b, c, m = case
    b = [x % nb for x in b]
    c = [round(x, 1) for x in c]  # ties, which are asked about together
    out = boundary_thresholds(nb, b, c, m, rule="net", weight=weight)
    for i in range(nb):
        ci = [x for x, bi in zip(c, b) if bi == i]
        mi = [x for x, bi in zip(m, b) if bi == i]
        assert out[i] == (_net_brute_force(ci, mi, weight) if any(mi) else 0.0)


def test_the_net_cut_is_exact_with_a_weight_that_binary_cannot_hold():
    """0.7 x 10 mistakes - 7 right actions is 0, which floating point sums make 1e-15 or so: no cut.
    And two cuts that tie exactly: the lower one."""
    c, m = [0.1] * 7 + [0.2] * 10, [False] * 7 + [True] * 10
    assert boundary_thresholds(1, [0] * 17, c, m, rule="net", weight=0.7)[0] == 0.0
    c, m = [0.1] * 10 + [0.2] * 7 + [0.3] * 10, [True] * 10 + [False] * 7 + [True] * 10
    assert boundary_thresholds(1, [0] * 27, c, m, rule="net", weight=0.7)[0] == 0.1


@pytest.mark.parametrize("weight", [0.0, -1.0, math.inf, math.nan, True, "x"])
def test_the_net_weight_must_be_positive_and_finite(weight):
    with pytest.raises(ValueError, match="weight must be a finite number > 0"):
        boundary_thresholds(1, [0], [0.5], [True], rule="net", weight=weight)


def test_the_net_cut_does_not_ask_where_right_actions_outnumber_the_mistakes():
    """A mistake among three right actions of the same confidence (a region of mixed labels, which
    more questions do not unmix): the mean asks about all four, the net cut about none of them; a
    mistake alone below them is still asked about."""
    c, m = [0.75] * 4, [True, False, False, False]
    assert boundary_thresholds(1, [0] * 4, c, m, rule="mean")[0] == 0.75
    assert boundary_thresholds(1, [0] * 4, c, m, rule="net")[0] == 0.0
    assert boundary_thresholds(1, [0] * 5, [0.6] + c, [True] + m, rule="net")[0] == 0.6
    # a mistake caught worth four needless questions: all four are asked about again
    assert boundary_thresholds(1, [0] * 4, c, m, rule="net", weight=4.0)[0] == 0.75


def test_the_median_is_not_moved_by_one_confident_mistake():
    """Three mistakes near 0.6 and one at 0.99 (say a wrong label in a region the classifier has
    right): the mean rises by 0.1, the median stays with the three."""
    c = [0.58, 0.6, 0.62, 0.99]
    assert boundary_thresholds(1, [0] * 4, c, [True] * 4, rule="mean")[0] == pytest.approx(0.6975)
    assert boundary_thresholds(1, [0] * 4, c, [True] * 4, rule="median")[0] == pytest.approx(0.61)


@settings(max_examples=100, deadline=None)
@given(case=held_out, k=st.floats(0.0, 3.0))
def test_conservative_variants_are_at_least_the_mean(case, k):
    nb, b, c, m = case
    b = [x % nb for x in b]
    mean = boundary_thresholds(nb, b, c, m, rule="mean")
    assert np.all(boundary_thresholds(nb, b, c, m, rule="max") >= mean - 1e-12)
    assert np.all(boundary_thresholds(nb, b, c, m, rule="mean+std", k=k) >= mean - 1e-12)


@settings(max_examples=100, deadline=None)
@given(case=held_out)
def test_correctly_classified_points_do_not_move_thresholds(case):
    nb, b, c, m = case
    b = [x % nb for x in b]
    wrong = [(bi, ci) for bi, ci, mi in zip(b, c, m) if mi]
    only_wrong = boundary_thresholds(nb, [w[0] for w in wrong], [w[1] for w in wrong], [True] * len(wrong))
    np.testing.assert_allclose(boundary_thresholds(nb, b, c, m), only_wrong)


# -- the autonomy knob (section 6.2.5) --------------------------------------------------------------

AUTONOMY_CASES = [
    # (autonomy, tau_conf, tau_dist, bounds) -> applied (tau_conf, tau_dist)
    (0.0, 0.7, 2.0, (0.4, 1.0), (math.inf, 0.0)),
    (1.0, 0.7, 2.0, (0.4, 1.0), (-math.inf, math.inf)),
    (0.5, 0.7, 2.0, (0.4, 1.0), (0.7, 2.0)),
    (0.25, 0.7, 2.0, (0.4, 1.0), (0.85, 1.0)),
    (0.75, 0.7, 2.0, (0.4, 1.0), (0.55, 4.0)),
    (0.9, 0.0, 1.0, (0.4, 1.0), (0.0, 5.0)),  # a threshold already below the lowest confidence stays put
    (0.25, -math.inf, math.inf, (0.4, 1.0), (-math.inf, math.inf)),  # tests that are off stay off
    (0.75, -math.inf, math.inf, (0.4, 1.0), (-math.inf, math.inf)),
    (0.0, -math.inf, math.inf, (0.4, 1.0), (math.inf, 0.0)),  # ... except that 0 always asks
]


@pytest.mark.parametrize("a, tc, td, bounds, expected", AUTONOMY_CASES)
def test_apply_autonomy_known_answers(a, tc, td, bounds, expected):
    got = apply_autonomy(a, tc, td, bounds)
    assert got == pytest.approx(expected)


@pytest.mark.parametrize("a", [-0.1, 1.5, math.nan])
def test_apply_autonomy_rejects_values_outside_zero_one(a):
    with pytest.raises(ValueError, match="autonomy must be in \\[0, 1\\]"):
        apply_autonomy(a, 0.5, 1.0, (0.0, 1.0))


finite_or_off_conf = st.one_of(st.just(-math.inf), st.floats(-5, 5))
finite_or_off_dist = st.one_of(st.just(math.inf), st.floats(0, 50))


@settings(max_examples=200, deadline=None)
@given(a1=st.floats(0, 1), a2=st.floats(0, 1), tc=finite_or_off_conf, td=finite_or_off_dist,
       lo=st.floats(-5, 5), width=st.floats(0, 5))
def test_apply_autonomy_is_monotone(a1, a2, tc, td, lo, width):
    a1, a2 = sorted((a1, a2))
    tc1, td1 = apply_autonomy(a1, tc, td, (lo, lo + width))
    tc2, td2 = apply_autonomy(a2, tc, td, (lo, lo + width))
    assert tc2 <= tc1 + 1e-12  # more autonomy never raises the confidence bar
    assert td2 >= td1 - 1e-12  # ... and never shrinks the familiar region
