"""bench/teaching.py on a tiny budget: the JSON line has its fields, and --wait-retrains repeats exactly.

It checks the output and the two ways of timing retrains, not the numbers (those are in docs/tui.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "teaching.py"

pytestmark = pytest.mark.slow

ARGS = ("--init-demos", "20", "--minutes", "1", "--segments", "2", "--json", "--quiet")


def _run(*args):
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    done = subprocess.run([sys.executable, str(SCRIPT), *ARGS, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=900, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout, json.loads(done.stdout.strip().splitlines()[-1])


def test_a_short_run_reports_its_fields_and_waiting_for_retrains_is_deterministic():
    text, a = _run("--wait-retrains", "--policy", "extra-trees")
    for key in ("minutes_to_collision_free", "requests_per_minute_after_3", "frozen_share",
                "redundant_request_share", "demonstrations", "retrains", "frames_during_retrains",
                "retrain_ms_median", "retrain_ms_max", "evaluations"):
        assert key in a
    assert a["waited_for_retrains"] is True and a["frames_during_retrains"] == 0
    assert a["retrains"] >= 2 and a["demonstrations"] >= 20
    assert [e["minute"] for e in a["evaluations"]] == [1]
    assert "waited for (--wait-retrains)" in text
    _, b = _run("--wait-retrains", "--policy", "extra-trees")
    drop = {"wall_seconds", "record", "retrain_ms_median", "retrain_ms_max"}
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


def test_without_waiting_frames_run_on_the_previous_model_during_a_retrain():
    text, r = _run("--policy", "extra-trees")
    assert r["waited_for_retrains"] is False and r["retrains"] >= 2
    assert r["frames_during_retrains"] >= 1  # fitting 50 trees outlasts one pass of the loop
    assert "frames ran on the previous model meanwhile" in text


def test_the_knob_reaches_the_app_at_one_the_agent_never_asks():
    _, r = _run("--wait-retrains", "--policy", "extra-trees", "--autonomy", "1")
    assert r["learner"]["autonomy"] == 1.0
    assert r["requests"] == 0 and r["counts"]["requested"] == 0
    assert r["counts"]["initial"] == 20


def test_the_net_rule_and_its_weight_reach_the_learner():
    _, r = _run("--wait-retrains", "--policy", "extra-trees", "--confidence", "multiple-net", "--confidence-weight", "2")
    assert (r["learner"]["confidence"], r["learner"]["confidence_weight"]) == ("multiple-net", 2.0)
    _, d = _run("--wait-retrains", "--policy", "extra-trees", "--autonomy", "1")
    assert (d["learner"]["confidence"], d["learner"]["confidence_weight"]) == ("multiple", 1.0)


def test_features_ahead_reach_the_session_the_person_and_both_evaluations(monkeypatch, capsys):
    """In process: every segment evaluation (the teacher's and each minute's policy's) gets the
    features, and so does the simulated person."""
    import importlib.util

    import cbatui.scripted
    import wrappers.highway
    from wrappers.recording import read_recording

    configs, people = [], []
    real_evaluate, real_person = wrappers.highway.evaluate_segments, cbatui.scripted.SimulatedPerson

    def evaluate(*args, **kwargs):
        configs.append(kwargs.get("config"))
        return real_evaluate(*args, **kwargs)

    class Person(real_person):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            people.append(self)

    monkeypatch.setattr(wrappers.highway, "evaluate_segments", evaluate)
    monkeypatch.setattr(cbatui.scripted, "SimulatedPerson", Person)
    spec = importlib.util.spec_from_file_location("bench_teaching", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main([*ARGS, "--wait-retrains", "--policy", "extra-trees", "--features", "ahead"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["features"] == "ahead"
    assert len(configs) == 2 and all(c == {"features": "ahead"} for c in configs)  # the teacher, minute 1
    assert [p.features for p in people] == ["ahead"]

    _, r = _run("--wait-retrains", "--policy", "extra-trees", "--features", "ahead")
    assert r["features"] == "ahead"
    assert read_recording(r["record"]).header["env"]["kwargs"] == {"features": "ahead"}
    _, n = _run("--wait-retrains", "--policy", "extra-trees", "--features", "nearest")
    assert n["features"] == "nearest"
    assert read_recording(n["record"]).header["env"]["kwargs"] == {"features": "nearest"}
    _, d = _run("--wait-retrains")  # the app's highway defaults
    assert (d["features"], d["learner"]["policy"]) == ("ahead", "extra-trees-hybrid-balanced")
    # the teacher beside the policy drives the same segments with the other features: not the same lanes
    assert r["teacher_segments"]["lane_preference"] != n["teacher_segments"]["lane_preference"]


def test_the_view_reaches_the_app_the_person_reads_and_the_recording_says_it():
    from wrappers.recording import read_recording

    _, s = _run("--wait-retrains", "--policy", "extra-trees")
    _, r = _run("--wait-retrains", "--policy", "extra-trees", "--view", "road")
    assert (s["view"], r["view"]) == ("sensed", "road")  # the app's default, then the road
    assert [e["view"] for e in read_recording(s["record"]).records if e.get("type") == "view"] == ["sensed"]
    assert [e for e in read_recording(r["record"]).records if e.get("type") == "view"] == []
    # the person reads another screen, so it teaches other demonstrations
    assert s["counts"] != r["counts"] or s["requests"] != r["requests"] or s["person"] != r["person"]


@pytest.mark.parametrize("args, words", [
    (["--policy", "nonsense"], "teaching: unknown policy 'nonsense'"),
    (["--init-demos", "-1"], "argument --init-demos: expected an integer >= 0, got '-1'"),
    (["--segments", "0"], "argument --segments: expected an integer >= 1, got '0'"),
    (["--retrain-every", "0"], "argument --retrain-every: expected an integer >= 1, got '0'"),
    (["--minutes", "-2"], "argument --minutes"),
    (["--confidence-weight", "0"], "argument --confidence-weight"),
    (["--confidence-weight", "2"], "teaching: confidence_weight is the weight of confidence='multiple-net'"),
])
def test_bad_settings_get_one_line_not_a_traceback(args, words):
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    done = subprocess.run([sys.executable, str(SCRIPT), *args, "--minutes", "0.1"] if "--minutes" not in args else
                          [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT, timeout=120,
                          env=env)
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, done.stderr
