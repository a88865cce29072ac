"""bench/refit.py: a recording's demonstrations refitted with other classifiers, each judged on the segments."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "refit.py"
SAMPLE = ROOT / "recordings" / "sample-cba.jsonl"
_spec = importlib.util.spec_from_file_location("refit", SCRIPT)
refit = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(refit)


@pytest.mark.slow
def test_each_row_is_the_learner_fitted_on_the_first_n_demonstrations_judged_on_the_segments():
    from cba import CBALearner
    from wrappers.export import recording_demonstrations
    from wrappers.highway import evaluate_segments

    from wrappers.recording import read_recording

    config = read_recording(SAMPLE).header["env"].get("kwargs") or None  # the sample's road, as refit drives it
    rows = list(refit.refit(SAMPLE, [100], ["extra-trees", "extra-trees-all"], segments=1))
    assert [r["policy"] for r in rows] == ["teacher (FeatureDriver)", "extra-trees", "extra-trees-all"]
    teacher, *fitted = rows
    d = recording_demonstrations(SAMPLE)
    for row in fitted:  # the same number made by hand: the first 100 demonstrations, the library's learner
        learner = CBALearner(row["policy"], seed=0).fit(d.states[:100], d.actions[:100])
        r = evaluate_segments(lambda obs, info: learner.act(obs), segments=1, config=config)
        assert row["collision_percent"] == r["collision_percent"]
        assert row["lane_tv"] == pytest.approx(0.5 * np.abs(np.subtract(r["lane_preference"],
                                                                           teacher["lane_preference"])).sum())


def test_bad_input_gets_a_one_line_message(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT)

    from wrappers.export import recording_demonstrations

    n = len(recording_demonstrations(SAMPLE).actions)
    r = run(str(SAMPLE), "--sizes", "100000", "--segments", "1")
    assert r.returncode == 2 and f"holds {n} demonstrations, fewer than --sizes asks (100000)" in r.stderr
    assert r.stderr.startswith("refit: ") and "refit: refit:" not in r.stderr
    assert "Traceback" not in r.stderr
    r = run(str(SAMPLE), "--policies", "extra-trees,forest")
    assert r.returncode == 2 and "--policies: unknown forest" in r.stderr
    r = run(str(SAMPLE), "--sizes", "ten")
    assert r.returncode == 2 and "--sizes: expected integers" in r.stderr
    cartpole = tmp_path / "cartpole.jsonl"
    lines = SAMPLE.read_text().splitlines()
    header = json.loads(lines[0])
    header["env"]["id"] = "CartPole-v1"
    cartpole.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    r = run(str(cartpole))
    assert r.returncode == 2 and "judges the highway" in r.stderr and "Traceback" not in r.stderr
    r = run(str(tmp_path / "missing.jsonl"))
    assert r.returncode == 2 and r.stderr.startswith("refit: ") and "Traceback" not in r.stderr


@pytest.mark.slow
def test_labels_rule_fits_the_same_states_with_the_rules_actions():
    from cba import CBALearner
    from wrappers.export import recording_demonstrations
    from wrappers.highway import FeatureDriver, evaluate_segments
    from wrappers.recording import read_recording

    config = read_recording(SAMPLE).header["env"].get("kwargs") or None
    rule = FeatureDriver()  # the sample's road has the env's own lane-change duration
    d = recording_demonstrations(SAMPLE)
    want = {"rule": [rule.rule_action(s) for s in d.states],
            "rule-initial": [rule.rule_action(s) if src == "initial" else int(a)
                             for s, a, src in zip(d.states, d.actions, d.sources)]}
    n = len(d.actions)  # 100 initial demonstrations, then answers and corrections
    assert len({tuple(y) for y in want.values()} | {tuple(d.actions.tolist())}) == 3  # each is another training set
    for labels, y in want.items():
        row = list(refit.refit(SAMPLE, [n], ["extra-trees"], segments=1, labels=labels))[1]
        learner = CBALearner("extra-trees", seed=0).fit(d.states, y)
        r = evaluate_segments(lambda obs, info: learner.act(obs), segments=1, config=config)
        assert row["labels"] == labels and row["collision_percent"] == r["collision_percent"]
        assert row["lane_preference"] == pytest.approx(r["lane_preference"])


def test_before_contacts_judges_the_decisions_before_each_contact_within_its_segment():
    def log(*rows):
        return [dict(step=s, collision=c, asks=a, rule=r) for s, c, a, r in rows]

    # in contact from a segment's first decision: no contact begins there; the lookback stops at the segment
    g = refit.before_contacts(log((1, True, True, False), (2, False, True, False), (3, True, False, True),
                                  (1, False, True, True), (2, True, False, False)), lookback=3)
    assert g == {"contacts": 2, "decisions": 3, "would_ask": 3, "not_rule": 2, "not_rule_would_ask": 2}
    assert refit.before_contacts([]) == {"contacts": 0, "decisions": 0, "would_ask": 0, "not_rule": 0,
                                         "not_rule_would_ask": 0}


@pytest.mark.slow
def test_gate_drives_the_same_policy_and_counts_within_bounds():
    plain = list(refit.refit(SAMPLE, [100], ["extra-trees"], segments=2))[1]
    gated = list(refit.refit(SAMPLE, [100], ["extra-trees"], segments=2, gate=True))[1]
    g = gated.pop("gate")
    assert gated == plain  # one segment after another, the same drive as in step
    assert g["contacts"] > 0  # 100 demonstrations of the sample do collide
    assert g["not_rule_would_ask"] <= min(g["would_ask"], g["not_rule"]) <= g["decisions"]
    assert g["decisions"] <= refit.GATE_LOOKBACK * g["contacts"]


@pytest.mark.parametrize("bad", ["rules", ""])
def test_refit_refuses_an_unknown_labels_choice(bad):
    with pytest.raises(ValueError, match="labels must be one of person, rule, rule-initial, rule-after-start"):
        list(refit.refit(SAMPLE, [100], ["extra-trees"], segments=1, labels=bad))
