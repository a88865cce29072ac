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


def test_bad_settings_get_one_line_not_a_traceback(tmp_path):
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    (tmp_path / "notes.txt").write_text("not a recording\n")
    for args, words in ((["--frames", "0"], "argument --frames: expected an integer >= 1, got '0'"),
                        (["--retrain-every", "0"], "argument --retrain-every: expected an integer >= 1"),
                        (["--policy", "nonsense", "--frames", "3"], "tui: unknown policy 'nonsense'"),
                        (["--replay", str(tmp_path / "missing.jsonl")], "tui: [Errno 2] No such file"),
                        (["--replay", str(tmp_path / "notes.txt")], "not a recording")):
        done = subprocess.run([sys.executable, str(ROOT / "bench" / "tui.py"), *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=120, env=env)
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr, (args, done.stderr)


def test_record_keeps_the_sessions_recording_and_refuses_to_overwrite_one(tmp_path):
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    path = tmp_path / "rt.jsonl"
    cmd = [sys.executable, str(ROOT / "bench" / "tui.py"), "--frames", "5", "--record", str(path)]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"recording: {path}" in done.stdout.splitlines()
    from wrappers.replay import check_recording

    result = check_recording(path)
    assert result.frames_checked >= 5 and result.mismatches == 0
    size = path.stat().st_size
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120, env=env)
    assert again.returncode == 2 and "already exists" in again.stderr and "Traceback" not in again.stderr
    assert path.stat().st_size == size  # nothing appended
