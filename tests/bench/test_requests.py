"""bench/requests.py counts, from a recording alone, the requests a live session made and why."""

from __future__ import annotations

import importlib.util
import json
import statistics
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "bench" / "requests.py"


def _module():
    spec = importlib.util.spec_from_file_location("bench_requests", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


requests = _module()


def test_the_counts_are_those_of_the_live_session(tmp_path):
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

    path = tmp_path / "cp.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  policy="gmm", seed=0)
    live = {"requests": 0, "redundant": 0, "low": 0, "unfamiliar": 0}
    by_action = {}  # the agent's own action -> [requests, redundant, thresholds]
    withdrawn = asked = 0
    for episode in range(3):
        env.reset(seed=episode)
        while True:
            _, _, terminated, truncated, info = env.step()
            cba = info["cba"]
            if cba["asked"] and cba["counted_as"] == "requested":
                d = cba["decision"]
                asked += 1
                if asked % 7 == 3:  # now and then the teacher takes its answer back (undo)
                    assert env.withdraw().source == "requested"
                    withdrawn += 1
                else:
                    live["requests"] += 1
                    live["redundant"] += d.action is not None and d.action == cba["action"]
                    live["low"] += not d.confident
                    live["unfamiliar"] += not d.familiar
                    if d.action is not None:
                        mine = by_action.setdefault(str(d.action), [0, 0, []])
                        mine[0] += 1
                        mine[1] += d.action == cba["action"]
                        mine[2].append(d.confidence_threshold)
            if terminated or truncated:
                break
    env.close()
    r = requests.summarize([path])
    assert r["withdrawn"] == withdrawn > 0
    assert r["requests"] == live["requests"] == env.learner.demonstration_counts()["requested"] > 0
    assert round(r["redundant_share"] * r["requests"]) == live["redundant"]
    assert r["low_confidence_only"] + r["both"] == live["low"]
    assert r["unfamiliar_only"] + r["both"] == live["unfamiliar"]
    assert 0 <= r["repeats"] < r["requests"]
    assert set(r["by_action"]) == set(by_action) and len(by_action) >= 2
    for action, (n, same, thresholds) in by_action.items():
        got = r["by_action"][action]
        assert got["requests"] == n and round(got["redundant_share"] * n) == same
        finite = [t for t in thresholds if t != float("inf")]
        assert got["median_threshold"] == (statistics.median(finite) if finite else None)


def test_requests_a_minute_of_road_are_counted_by_the_frame_they_came_on(tmp_path):
    """At 1 frame a second (the header's), a request after f frames of road came at minute f / 60;
    the frames spent waiting for an answer are not road, and withdrawn requests do not count."""
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

    class Slow(ScriptedTeacher):
        """Answers each request on its third call (two frames waiting)."""
        waited = 0

        def __call__(self, obs, info):
            if self.waited < 2:
                self.waited += 1
                return None
            self.waited = 0
            return super().__call__(obs, info)

    path = tmp_path / "cp.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), Slow(cartpole_expert), record=path,
                                  record_header={"fps": 1.0}, policy="gmm", seed=0)
    road, minutes, waiting, withdrawn = 0, [], 0, 0
    for episode in range(6):
        env.reset(seed=episode)
        while True:
            _, _, terminated, truncated, info = env.step()
            cba = info["cba"]
            if cba["source"] == "waiting":
                waiting += 1
                continue
            if cba["asked"] and cba["counted_as"] == "requested":
                if len(minutes) % 5 == 2:
                    env.withdraw()
                    withdrawn += 1
                    minutes.append(None)
                else:
                    minutes.append(road / 60.0)
            road += 1
            if terminated or truncated:
                break
    env.close()
    assert road > 20 * 60 and waiting > 0 and withdrawn > 0, "the session must reach the last window"
    r = requests.summarize([path])
    kept = [m for m in minutes if m is not None]
    assert r["requests_per_minute"]["3-20"] == sum(1 for m in kept if 3 <= m < 20) / 17.0 > 0
    assert r["requests_per_minute"]["20-"] == sum(1 for m in kept if m >= 20) / (road / 60.0 - 20)
    with pytest.raises(ValueError, match="fps must be a number > 0"):
        requests.summarize([path], fps=0)


def test_a_change_of_frame_rate_changes_the_road_minutes(tmp_path):
    """The app's ``fps`` events: frames after one take 1/new-rate seconds each; a bad rate is named."""
    lines = (ROOT / "recordings" / "sample-cba.jsonl").read_text().splitlines()
    header = json.loads(lines[0])
    frames = [i for i, line in enumerate(lines) if json.loads(line).get("type") == "frame"]
    header["fps"] = 1.0
    half = frames[len(frames) // 2]
    slow = [json.dumps(header)] + lines[1:half] + [json.dumps({"type": "fps", "frame": 0, "fps": 0.05})] + lines[half:]
    (tmp_path / "slow.jsonl").write_text("\n".join(slow) + "\n")
    (tmp_path / "same.jsonl").write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    moved = [json.loads(lines[i]).get("source") != "waiting" for i in frames]
    before, after = sum(moved[:len(frames) // 2]), sum(moved[len(frames) // 2:])
    minutes = before / 60.0 + after / 0.05 / 60.0
    assert minutes > 20, "the slowed half must reach the last window"
    r = requests.summarize([tmp_path / "slow.jsonl"])
    kept = r["requests"]
    assert kept > 0 and r["requests_per_minute"]["20-"] is not None
    same = requests.summarize([tmp_path / "same.jsonl"])
    assert same["requests_per_minute"]["20-"] is None                     # 1 fps throughout: under 20 minutes
    bad = [json.dumps(header)] + lines[1:half] + [json.dumps({"type": "fps", "frame": 0, "fps": "fast"})] + lines[half:]
    (tmp_path / "bad.jsonl").write_text("\n".join(bad) + "\n")
    p = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "bad.jsonl")], capture_output=True, text=True)
    assert p.returncode == 2 and "fps event at frame 0 must be a number > 0, got 'fast'" in p.stderr
    assert "Traceback" not in p.stderr
    bare = [json.dumps(header)] + lines[1:half] + [json.dumps({"type": "fps", "frame": 0})] + lines[half:]
    (tmp_path / "bare.jsonl").write_text("\n".join(bare) + "\n")
    p = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "bare.jsonl")], capture_output=True, text=True)
    assert p.returncode == 2 and "fps event at frame 0 has no fps (the new frame rate)" in p.stderr
    assert "Traceback" not in p.stderr


def test_the_command_line_reads_the_sample_recording_and_refuses_a_bad_file(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), str(ROOT / "recordings" / "sample-cba.jsonl")],
                         capture_output=True, text=True, check=True).stdout
    assert "requests" in out and "redundant" in out and "by lane" in out
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not a recording\n")
    p = subprocess.run([sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.startswith("bench/requests.py: ") and "Traceback" not in p.stderr


def test_a_decision_that_is_not_numbers_is_a_one_line_error(tmp_path):
    lines = (ROOT / "recordings" / "sample-cba.jsonl").read_text().splitlines()
    for i, line in enumerate(lines):
        if '"counted_as": "requested"' in line or '"counted_as":"requested"' in line:
            record = json.loads(line)
            record["decision"]["confidence"] = None
            lines[i] = json.dumps(record)
            break
    else:
        raise AssertionError("the sample has a requested frame")
    bad = tmp_path / "bad-decision.jsonl"
    bad.write_text("\n".join(lines) + "\n")
    p = subprocess.run([sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "decision.confidence must be a number, got None" in p.stderr and len(p.stderr.strip().splitlines()) == 1
