"""`cbatui table1`: the text tables, the --json rows, the options and bad input."""

import json
import subprocess
import sys

import pytest

from cbatui.cli import main

SMALL = ["--classifiers", "gmm", "svm-rbf", "--datasets", "table1", "fig3b-overlapping", "--train", "120",
         "--test", "60"]


def run_json(capsys, *args):
    assert main(["table1", "--json", *SMALL, *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_rows(capsys):
    rows = run_json(capsys)
    # table1 with multiple thresholds; fig3b with a single fixed and with multiple thresholds
    assert [(r["dataset"], r["thresholds_mode"], r["classifier"]) for r in rows] == [
        ("table1", "multiple", "gmm"), ("table1", "multiple", "svm-rbf"),
        ("fig3b-overlapping", "single", "gmm"), ("fig3b-overlapping", "single", "svm-rbf"),
        ("fig3b-overlapping", "multiple", "gmm"), ("fig3b-overlapping", "multiple", "svm-rbf")]
    for r in rows:
        assert r["correct"] + r["misclassified"] + r["unclassified"] == pytest.approx(100.0)
        assert r["distance_test"] is True and r["distance_threshold"] > 0
        assert (r["n_train"], r["n_test"], r["seed"]) == (120, 60, 0)
    assert rows[2]["thresholds"] == 0.9 and rows[3]["thresholds"] == 1.0
    assert all(isinstance(r["thresholds"], list) for r in rows if r["thresholds_mode"] == "multiple")


def test_text_tables(capsys):
    assert main(["table1", *SMALL]) == 0
    out = capsys.readouterr().out
    assert "table1: two classes with an overlapping region" in out
    assert "fig3b-overlapping: Figure 3(b): overlapping classes" in out
    assert out.count("paper") == 2  # the paper's Table 1 line under each classifier of table1
    assert "correct" in out and "wrong" in out and "unclass." in out
    assert max(map(len, out.splitlines())) <= 80


def test_options_reach_the_rows(capsys):
    rows = run_json(capsys, "--fixed", "0.75", "--no-distance", "--seed", "3")
    single = [r for r in rows if r["thresholds_mode"] == "single"]
    assert single and all(r["thresholds"] == 0.75 for r in single)
    assert all(r["distance_test"] is False and r["distance_threshold"] is None and r["unfamiliar"] == 0.0
               and r["seed"] == 3 for r in rows)


def test_the_same_seed_gives_the_same_rows(capsys):
    assert run_json(capsys) == run_json(capsys)


@pytest.mark.parametrize("args, message", [(["--train", "3"], "--train needs at least 8 points"),
                                           (["--test", "1"], "--test at least 2")])
def test_bad_sizes_are_one_line_errors(capsys, args, message):
    assert main(["table1", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cbatui: error: ") and message in err and "Traceback" not in err


@pytest.mark.parametrize("args, words", [(["--datasets", "fig9"], "invalid choice"),
                                         (["--classifiers", "knn"], "invalid choice"),
                                         (["--fixed", "high"], "expected a finite number, got 'high'")])
def test_bad_choices_are_usage_errors(capsys, args, words):
    with pytest.raises(SystemExit) as e:
        main(["table1", *args])
    assert e.value.code == 2
    assert words in capsys.readouterr().err


def test_the_subcommand_module_imports_no_algorithm():
    code = ("import sys, cbatui.cmd_table1; "
            "print(sorted(m for m in ('numpy', 'sklearn', 'cba', 'experiments.section4', 'textual') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
