"""bench/tui.py's player mode on a few frames: it plays the recording and prints its lateness and pace lines.

It checks the output's shape, not the numbers (the machine is shared; the numbers are the bench's).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_replay_mode_plays_the_recording_and_prints_lateness():
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    done = subprocess.run([sys.executable, str(ROOT / "bench" / "tui.py"), "--replay", "recordings/sample-cd.jsonl",
                           "--speed", "16", "--frames", "30"], capture_output=True, text=True, cwd=ROOT, timeout=300,
                          env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.strip().splitlines()
    assert lines[0].startswith("replay recordings/sample-cd.jsonl x16 (recorded at 2 fps) frames=")
    assert 25 <= int(lines[0].rsplit("=", 1)[1]) <= 30  # capped by --frames
    assert re.fullmatch(r"lateness: p50=-?[\d.]+ ms p99=-?[\d.]+ ms max=-?[\d.]+ ms \(frame \d+\)", lines[1])
    played = re.fullmatch(r"played the frames in ([\d.]+) s against ([\d.]+) s of asked delays \(x([\d.]+): .*\)", lines[2])
    assert played and float(played[1]) > 0 and float(played[2]) > 0
    assert abs(float(played[3]) - float(played[1]) / float(played[2])) < 0.02  # each value printed rounded
    assert re.fullmatch(r"target p99 within 30 ms of the asked delay: (met|NOT met) \(p99 -?[\d.]+ ms\)", lines[3])
