"""experiments.section4: the synthetic data of section 4 and the evaluation behind ``cbatui table1``."""

import numpy as np
import pytest

from cba import CBALearner
from experiments.section4 import DATASETS, FIXED_THRESHOLDS, THRESHOLD_MODES, evaluate, format_rows, make_dataset, run


@pytest.mark.parametrize("name", DATASETS)
def test_datasets_have_two_balanced_classes_and_are_reproducible(name):
    X, y = make_dataset(name, 101, seed=4)
    assert X.shape == (101, 2) and np.bincount(y).tolist() == [51, 50]
    X2, _ = make_dataset(name, 101, seed=4)
    np.testing.assert_array_equal(X, X2)
    assert not np.array_equal(X, make_dataset(name, 101, seed=5)[0])


def test_the_separable_data_sets_are_separable():
    X, y = make_dataset("fig3a-separable", 2000)
    assert X[y == 0, 0].max() <= -0.15 and X[y == 1, 0].min() >= 0.15
    X, y = make_dataset("fig3c-spreads", 2000)
    assert X[y == 0, 0].max() < X[y == 1, 0].min()
    assert np.all(X[y == 1].std(axis=0) > 3 * X[y == 0].std(axis=0))  # very different spreads


def test_the_overlapping_data_set_overlaps():
    X, y = make_dataset("fig3b-overlapping", 2000)
    assert np.mean(X[y == 0, 0] > 0) > 0.05 and np.mean(X[y == 1, 0] < 0) > 0.05


@pytest.mark.parametrize("name, n, message", [("fig9", 10, "unknown data set 'fig9'"),
                                              ("table1", 1, "at least 2 points, got 1"),
                                              ("table1", 2.5, "at least 2 points, got 2.5")])
def test_make_dataset_bad_input(name, n, message):
    with pytest.raises(ValueError, match=message):
        make_dataset(name, n)


def test_evaluate_bad_input():
    with pytest.raises(ValueError, match="unknown classifier 'knn'"):
        evaluate("table1", "knn", "multiple")
    with pytest.raises(ValueError, match="thresholds_mode must be one of"):
        evaluate("table1", "gmm", "both")


@pytest.mark.parametrize("mode", THRESHOLD_MODES)
def test_a_row_adds_up_and_carries_its_thresholds(mode):
    row = evaluate("fig3b-overlapping", "gmm", mode, n_train=200, n_test=200, seed=1)
    assert row["correct"] + row["misclassified"] + row["unclassified"] == pytest.approx(100.0)
    assert {"dataset", "classifier", "thresholds_mode", "correct", "misclassified", "unclassified",
            "thresholds"} <= set(row)
    assert max(row["low_confidence"], row["unfamiliar"]) <= row["unclassified"] + 1e-9
    assert row["unclassified"] <= row["low_confidence"] + row["unfamiliar"] + 1e-9
    if mode == "single":
        assert row["thresholds"] == FIXED_THRESHOLDS["gmm"]
    else:
        assert isinstance(row["thresholds"], list) and len(row["thresholds"]) >= 2


def test_the_row_matches_the_learners_own_decisions():
    X, y = make_dataset("fig3b-overlapping", 200, seed=2)
    Xt, yt = make_dataset("fig3b-overlapping", 150, seed=2 + 10_000)
    learner = CBALearner("svm-rbf", method="ce_m", seed=2).fit(X, y)
    d = [learner.decide(s) for s in Xt]
    auto = np.array([x.autonomous for x in d])
    right = np.array([x.action for x in d]) == yt
    row = evaluate("fig3b-overlapping", "svm-rbf", "multiple", n_train=200, n_test=150, seed=2)
    assert row["correct"] == pytest.approx(100 * np.mean(auto & right), abs=0.01)
    assert row["unclassified"] == pytest.approx(100 * np.mean(~auto), abs=0.01)
    assert row["thresholds"] == pytest.approx(learner.thresholds["confidence"], abs=1e-4)


@pytest.mark.parametrize("classifier", ["gmm", "random-forest", "svm-quadratic", "svm-rbf"])
@pytest.mark.parametrize("dataset", ["fig3a-separable", "fig3c-spreads"])
def test_figure_5_multiple_thresholds_classify_all_of_a_and_c(dataset, classifier):
    row = evaluate(dataset, classifier, "multiple", n_train=500, n_test=300, distance=False)  # the CLI's sizes
    assert row["thresholds"] == [0.0, 0.0]
    assert row["unclassified"] == 0.0 and row["misclassified"] <= 0.5


@pytest.mark.parametrize("classifier", ["gmm", "svm-rbf"])
def test_figure_5_multiple_thresholds_leave_the_overlap_of_b_unclassified(classifier):
    X, y = make_dataset("fig3b-overlapping", 300)
    Xt, yt = make_dataset("fig3b-overlapping", 400, seed=10_000)
    ce_m = CBALearner(classifier, method="ce_m", distance_factor=None).fit(X, y)
    none = CBALearner(classifier, method="ce_m", confidence=None, distance_factor=None).fit(X, y)
    d = [ce_m.decide(s) for s in Xt]
    asks = np.array([x.asks for x in d])
    wrong = np.array([x.action for x in d]) != yt
    assert 0.05 < asks.mean() < 0.5
    # what is left unclassified lies in the middle, where the classes overlap ...
    assert np.abs(Xt[asks, 0]).mean() < 0.5 * np.abs(Xt[~asks, 0]).mean()
    # ... and confident mistakes drop well below those of the classifier alone
    wrong_alone = np.mean([none.decide(s).action != a for s, a in zip(Xt, yt)])
    assert np.mean(wrong & ~asks) < 0.6 * wrong_alone


def test_table_1_with_the_distance_test_is_close_to_the_paper():
    row = evaluate("table1", "gmm", "multiple", n_train=500, n_test=1000)
    assert row["correct"] >= 95.0 and row["misclassified"] <= 2.0 and row["unclassified"] <= 5.0


def test_run_and_format():
    rows = run(["gmm"], ["table1", "fig3a-separable"], n_train=100, n_test=40, fixed=0.7, distance=False)
    assert [(r["dataset"], r["thresholds_mode"]) for r in rows] == [
        ("table1", "multiple"), ("fig3a-separable", "single"), ("fig3a-separable", "multiple")]
    assert rows[1]["thresholds"] == 0.7 and all(r["distance_threshold"] is None for r in rows)
    text = format_rows(rows)
    assert "table1: two classes with an overlapping region" in text and "paper" in text
    assert "0.7 (fixed)" in text and "confidence test alone" in text


def test_the_tables_fit_80_columns():
    # the widest cells the four classifiers give: a 13-letter name, 100.0 %, two thresholds of 3
    # digits, the paper's thresholds of the quadratic SVM, a two-class split of 100.0/100.0
    row = {"dataset": "fig3b-overlapping", "classifier": "svm-quadratic", "thresholds_mode": "multiple",
           "correct": 100.0, "misclassified": 100.0, "unclassified": 100.0, "thresholds": [-0.123, 0.999],
           "low_confidence": 100.0, "unfamiliar": 100.0, "unclassified_by_class": {"0": 100.0, "1": 100.0},
           "distance_threshold": 12345.678, "distance_test": True, "n_train": 100000, "n_test": 100000, "seed": 12345}
    rows = [row, {**row, "thresholds_mode": "single", "thresholds": 0.999},
            {**row, "dataset": "table1"}, {**row, "dataset": "table1", "distance_test": False, "distance_threshold": None}]
    text = format_rows(rows)
    assert "(335.33, -68.77)" in text and "tau_dist 1.23e+04" in text
    assert max(len(line) for line in text.splitlines()) <= 80, text
