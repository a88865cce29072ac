"""bench/thresholds.py refits a recording's demonstrations with other learner seeds."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "thresholds.py"
SAMPLE = ROOT / "recordings" / "sample-cba.jsonl"


def _module():
    spec = importlib.util.spec_from_file_location("bench_thresholds", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


thresholds = _module()


def test_the_recordings_own_seed_gives_the_replayed_learners_thresholds_and_asks():
    from wrappers.replay import Replay

    r = thresholds.measure(SAMPLE, seeds=[0, 3], at=[1.0])
    replay = Replay(SAMPLE)
    for _ in replay:
        pass
    learner = replay.wrapper.learner
    assert learner.options.seed == 0 and learner.options.holdout == 0.25
    learner.retrain()  # the model on all demonstrations, as the recording's own learner makes it
    own, oob = r["rows"]
    assert (own["holdout"], oob["holdout"]) == (0.25, "out-of-bag")
    assert own["demonstrations"] == oob["demonstrations"] == len(learner.demonstrations) == r["demonstrations"]
    assert np.allclose(own["thresholds"][0], learner.thresholds["confidence"])
    states = [rec["state"] for rec in replay.recording.records if rec.get("type") == "frame"]
    assert r["states"] == len(states)
    asks = np.mean([not learner.decide(s).autonomous for s in states])
    assert own["ask_share"][0] == asks
    replay.wrapper.close()
    # another seed draws another split; the named forest's own seed is fixed, so out of bag no seed differs
    assert own["thresholds"][0] != own["thresholds"][1]
    assert oob["thresholds"][0] == oob["thresholds"][1] and oob["ask_share"][0] == oob["ask_share"][1]


def test_the_command_line_prints_the_rows_and_refuses_bad_input(tmp_path):
    run = lambda *a: subprocess.run([sys.executable, str(SCRIPT), *a], capture_output=True, text=True, cwd=ROOT,
                                    env={"SDL_VIDEODRIVER": "offscreen", "PATH": "/usr/bin:/bin"})
    ok = run(str(SAMPLE), "--seeds", "0,1", "--at", "1", "--json")
    assert ok.returncode == 0, ok.stderr
    assert "holdout 0.25: asks on" in ok.stdout and "holdout out-of-bag" in ok.stdout
    assert len(json.loads(ok.stdout.splitlines()[-1])["rows"]) == 2
    for args, words in (([str(tmp_path / "missing.jsonl")], "missing.jsonl"),
                        ([str(SAMPLE), "--at", "1.5"], "--at"), ([str(SAMPLE), "--at", "half"], "--at")):
        bad = run(*args)
        assert bad.returncode == 2 and words in bad.stderr and "Traceback" not in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
