"""bench/teaching_summary.py: docs/tui.md's rows and means from `bench/teaching.py --json` output."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "teaching_summary.py"
_spec = importlib.util.spec_from_file_location("teaching_summary", SCRIPT)
ts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ts)


def _eval(minute, pct, tv, demos, ci=(0.1, 0.5)):
    return {"minute": minute, "collision_percent": pct, "collision_ci95": list(ci), "lane_tv": tv,
            "demonstrations": demos}


def _run(seed, minutes_to, rpm, evals, *, view="sensed", features="nearest", corrective=10, collisions=30):
    return {"seed": seed, "view": view, "features": features, "minutes_to_collision_free": minutes_to,
            "budget_minutes": 20.0, "requests_per_minute_after_3": rpm, "frozen_share": 0.1,
            "redundant_request_share": 0.6, "demonstrations": evals[-1]["demonstrations"],
            "counts": {"initial": 300, "requested": evals[-1]["demonstrations"] - 300 - corrective,
                       "corrective": corrective, "teacher": 0},
            "training_collision_timesteps": collisions, "evaluations": evals}


FREE = _run(1, 5, 12.0, [_eval(3, 1.0, 0.5, 320), _eval(4, 0.5, 0.3, 340), _eval(5, 0.25, 0.1, 360)],
            features="ahead", collisions=40)
NOT = _run(2, None, 6.0, [_eval(3, 2.0, 0.1, 310, ci=(1.0, 3.0)), _eval(4, 0.4, 0.15, 315), _eval(5, 0.9, 0.4, 330),
                          _eval(6, 0.8, 0.5, 345)], corrective=4, collisions=20)


def test_a_row_is_docs_tui_s_and_says_how_the_run_ended():
    assert ts.row(FREE) == ("| sensed, ahead, 1 | **5** (0.25% [0.10, 0.50], TV 0.10) | 12.0 | 10.0% | 60% | "
                            "360 (300 / 50 / 10) | 40 | – | – |")
    # not collision-free: the best minute among those with the teacher's lanes (TV <= 0.2), then the last
    assert ts.row(NOT) == ("| sensed, 2 | never in 20 | 6.0 | 10.0% | 60% | 345 (300 / 41 / 4) | 20 | "
                           "0.40% [0.10, 0.50], TV 0.15 (minute 4) | 0.80%, TV 0.50 |")


def test_the_means_count_the_collision_free_runs_and_take_labels_over_the_minutes_all_reached():
    s = ts.summary([FREE, NOT])
    assert s["runs"] == 2 and s["collision_free"] == 1 and s["minutes"] == [5]
    assert s["requests_per_minute_after_3"] == pytest.approx(9.0) and s["requests_per_minute_range"] == [6.0, 12.0]
    assert s["training_collision_timesteps"] == pytest.approx(30.0) and s["corrections"] == pytest.approx(7.0)
    assert s["last_collision_percent"] == pytest.approx((0.25 + 0.8) / 2)
    assert s["last_lane_tv"] == pytest.approx((0.1 + 0.5) / 2)
    # minute 5 is the earliest every run reached: (360 - 320) / 2 and (330 - 310) / 2
    assert s["labels_minutes"] == [3, 5] and s["labels_per_minute"] == pytest.approx(15.0)
    assert ts.summary([FREE, NOT], labels_until=4)["labels_per_minute"] == pytest.approx((20 + 5) / 2)
    assert ts.summary([FREE, NOT], labels_until=6)["labels_per_minute"] is None  # run 1 stopped at 5
    with pytest.raises(ValueError, match="at least one run"):
        ts.summary([])


def test_the_command_reads_the_last_line_of_each_file_and_refuses_others_in_one_line(tmp_path):
    a, b, bad = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "bad.json"
    a.write_text("minute  3: collisions ...\n" + json.dumps(FREE) + "\n\n")
    b.write_text(json.dumps(NOT) + "\n")
    bad.write_text("minute  3: collisions ...\n")
    done = subprocess.run([sys.executable, str(SCRIPT), str(a), str(b)], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.splitlines()[:2] == [ts.row(FREE), ts.row(NOT)]
    assert "2 runs: 1 collision-free within their budget (at minutes 5)" in done.stdout
    done = subprocess.run([sys.executable, str(SCRIPT), "--json", str(a), str(b)], capture_output=True, text=True)
    assert json.loads(done.stdout)["collision_free"] == 1
    for argv, words in (([str(a), str(bad)], f"{bad}: its last line is not the JSON object"),
                        ([str(tmp_path / "none.json")], "cannot be read"),
                        (["--labels-until", "2", str(a)], "--labels-until must be a minute after 3")):
        done = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True)
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr

