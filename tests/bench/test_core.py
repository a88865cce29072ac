"""bench/core.py on a tiny run: a row per classifier and way of setting the thresholds, targets
named for the default only, bad input as one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "core.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_both_ways_of_setting_the_thresholds_get_a_row_and_only_the_default_is_the_default():
    done = _run("--classifiers", "extra-trees", "--sizes", "1000", "--queries", "20", "--repeats", "1",
                "--holdout", "0.25", "out-of-bag", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout)
    assert [(r["classifier"], r["holdout"], r["demonstrations"]) for r in out["rows"]] == \
        [("extra-trees", 0.25, 1000), ("extra-trees", "out-of-bag", 1000)]
    names = [t["target"] for t in out["targets"]]
    assert sum(n.startswith("extra-trees (the default)") for n in names) == 6
    assert sum(n.startswith("extra-trees with holdout=out-of-bag (an option)") for n in names) == 6


def test_a_holdout_the_classifier_cannot_take_is_one_line():
    done = _run("--classifiers", "gmm", "--holdout", "out-of-bag")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == (
        "core.py: error: --holdout: holdout='out-of-bag' needs a forest with out-of-bag confidence "
        "('random-forest', 'extra-trees', 'extra-trees-balanced', 'extra-trees-hybrid', 'extra-trees-hybrid-balanced'), "
        "got policy 'gmm'")
    done = _run("--holdout", "half")
    assert done.returncode == 2 and "--holdout: holdout must be a number in (0, 1) or 'out-of-bag', got 'half'" \
        in done.stderr and "Traceback" not in done.stderr


def test_both_ways_of_fitting_a_forest_get_a_row_and_leave_the_switch_as_it_was(monkeypatch):
    from cba import classifiers

    done = _run("--classifiers", "random-forest", "--sizes", "300", "--queries", "20", "--repeats", "1",
                "--forest-fit", "fast", "scikit-learn", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads(done.stdout)["rows"]
    assert [(r["classifier"], r["forest_fit"]) for r in rows] == [("random-forest", "fast"),
                                                                 ("random-forest", "scikit-learn")]
    import bench.core as core  # in-process: which fit each row used, and the switch restored after it

    calls = []
    real = classifiers._fit_forest_fast
    monkeypatch.setattr(classifiers, "_fit_forest_fast", lambda *a: calls.append(1) or real(*a))
    assert classifiers.FAST_FOREST_FIT is True
    core.bench_one("random-forest", 40, queries=5, repeats=1, forest_fit="scikit-learn")
    assert classifiers.FAST_FOREST_FIT is True and calls == []
    core.bench_one("random-forest", 40, queries=5, repeats=1, forest_fit="fast")
    assert len(calls) >= 2  # the fit and at least one retrain (each with its probe)
