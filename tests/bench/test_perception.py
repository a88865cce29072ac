"""bench/perception.py on a tiny run: both features, counts that agree with each other, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "perception.py"


def _run(*args):
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, env=env)


def test_rows_for_both_features_with_consistent_counts():
    done = _run("--segments", "1", "--steps", "200", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    rows = json.loads(done.stdout.strip().splitlines()[-1])
    assert [r["features"] for r in rows] == ["nearest", "ahead"]
    for r in rows:
        assert 0 < r["decisions"] <= 200
        assert 0 <= r["with_a_sensed_car_behind_out_of_view"] <= r["disagreements"] <= r["decisions"]
        assert abs(r["disagreement_percent"] - 100 * r["disagreements"] / r["decisions"]) < 1e-9
    # with "ahead" no car behind is sensed, so none can be out of the view
    assert rows[1]["with_a_sensed_car_behind_out_of_view"] == 0


def test_bad_sizes_are_a_one_line_error():
    done = _run("--segments", "0")
    assert done.returncode == 2 and "--segments and --steps must be at least 1" in done.stderr
    assert "Traceback" not in done.stderr
