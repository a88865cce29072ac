"""Recordings: every sample in ``recordings/`` replays decision for decision, through the app and
headlessly; cut-off, corrupted and foreign files give the documented results."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from wrappers.recording import read_recording
from cbatui.cli import main
from cbatui.scripted import read_road
from cbatui.replay_app import SPEEDS, ReplayApp
from wrappers.replay import FLOAT_TOLERANCE, Replay, check_recording

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = sorted((ROOT / "recordings").glob("sample-*.jsonl"))
MODES = ("tg", "ce_s", "ce_m", "cd", "cba")


def screen_text(app) -> str:
    return app.screen_text()


def test_there_is_one_small_sample_per_method():
    assert sorted(p.stem.removeprefix("sample-") for p in SAMPLES) == sorted(MODES)
    for path in SAMPLES:
        rec = read_recording(path)
        assert path.stat().st_size < 2_000_000
        assert 200 <= len(rec.frames) <= 1000 and not rec.truncated
        assert rec.header["mode"] == path.stem.removeprefix("sample-")
        assert "Pilot" in rec.header["made_by"] and "ScriptedDriver" in rec.header["made_by"]
        assert rec.header["env"]["id"] == "cba/PaperHighway-v0"


def test_samples_exercise_their_method():
    """Each sample holds the kinds of demonstration its method produces, and only those."""
    expected = {"tg": {"initial", "teacher"}, "ce_s": {"initial", "requested"}, "ce_m": {"initial", "requested"},
                "cd": {"initial", "corrective"}, "cba": {"initial", "requested", "corrective"}}
    for path in SAMPLES:
        mode = path.stem.removeprefix("sample-")
        kinds = {f["counted_as"] for f in read_recording(path).frames} & {"initial", "requested", "corrective",
                                                                         "teacher"}
        assert kinds == expected[mode], mode


@pytest.mark.slow
@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
def test_sample_replays_headlessly(path, capsys):
    n = len(read_recording(path).frames)
    assert main(["replay", "--check", str(path)]) == 0
    # bit for bit where the libraries are those that recorded it; elsewhere (numpy, scikit-learn
    # releases) float drift below the replay's tolerance is reported, never hidden
    out = capsys.readouterr().out.strip()
    m = re.fullmatch(rf"{n} frames checked, 0 mismatches(, floats within (\S+) of the recorded ones)?", out)
    assert m, out
    assert m.group(2) is None or float(m.group(2)) <= FLOAT_TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
async def test_sample_replays_through_the_app(path):
    frames = read_recording(path).frames
    app = ReplayApp(Replay(path, render_mode="ansi"), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert app.frames == 0 and f"replay of {path}" in screen_text(app)  # before the first frame
        seen = []
        assert app.step()
        seen.append(app.last_step)
        assert "[@@>" in screen_text(app) or "[**>" in screen_text(app)  # the road, with the agent on it
        while app.step():
            seen.append(app.last_step)
            assert app.last_step.matches, app.last_step.reason
        assert app.finished and app.frames == len(frames) and app.mismatches == 0
        assert [s.record["frame"] for s in seen] == [f["frame"] for f in frames]
        # the replayed decisions are the recorded ones, decision for decision: discrete fields
        # exactly, floats within the replay's tolerance (library releases move the last digits)
        for step, rec in zip(seen, frames):
            got = None if step.decision is None else json.loads(json.dumps(step.decision.to_dict()))
            assert (got is None) == (rec["decision"] is None)
            if got is not None:
                assert got.keys() == rec["decision"].keys()
                for key, value in got.items():
                    if isinstance(value, float) and isinstance(rec["decision"][key], (int, float)):
                        assert value == pytest.approx(rec["decision"][key], rel=FLOAT_TOLERANCE, abs=FLOAT_TOLERANCE), key
                    else:
                        assert value == rec["decision"][key], key
        await pilot.pause()
        assert f"end: {len(frames)} frames, 0 mismatches" in screen_text(app)


def _small_recording(tmp_path, frames=40):
    """A short real session: the app driven by the scripted person (cba, 10 initial demonstrations)."""
    import asyncio

    from cbatui.app import TeachApp
    from cbatui.scripted import ScriptedKeys, drive
    from cbatui.session import make_session
    from wrappers.highway import ScriptedDriver

    path = tmp_path / "small.jsonl"

    async def go():
        wrapper = make_session(mode="cba", seed=1, init_demos=10, record=path, made_by="tests/cbatui/test_replay.py")
        app = TeachApp(wrapper, seed=1, ticking=False)
        async with app.run_test(size=(80, 24)) as pilot:
            await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=1), method="cba"), frames)
            await app.workers.wait_for_complete()

    asyncio.run(go())
    return path


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return _small_recording(tmp_path_factory.mktemp("rec"))


def _lines(path):
    return path.read_bytes().split(b"\n")


def test_truncated_recording_replays_to_its_last_whole_frame(small, tmp_path, capsys):
    data = small.read_bytes()
    cut = tmp_path / "cut.jsonl"
    cut.write_bytes(data[: len(data) - 25])  # the last frame loses its end: a crash mid-line
    k = data[: len(data) - 25].count(b"\n") + 1
    n = len(read_recording(small).frames)
    assert main(["replay", "--check", str(cut)]) == 0
    assert capsys.readouterr().out.strip() == f"{n - 1} frames checked, 0 mismatches, truncated at line {k}"


async def test_truncated_recording_in_the_app_says_so(small, tmp_path):
    data = small.read_bytes()
    cut = tmp_path / "cut.jsonl"
    cut.write_bytes(data[:-10])
    app = ReplayApp(Replay(cut, render_mode="ansi"), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        while app.step():
            pass
        await pilot.pause()
        assert app.frames == len(read_recording(small).frames) - 1 and app.mismatches == 0
        assert "cut off mid-line" in screen_text(app)


@pytest.mark.parametrize("where", ["middle", "header"])
def test_corrupted_line_is_a_one_line_error_naming_file_and_line(small, tmp_path, capsys, where):
    lines = _lines(small)
    i = 5 if where == "middle" else 0
    lines[i] = lines[i][: len(lines[i]) // 2]  # cut a line in half, not the last one
    bad = tmp_path / "bad.jsonl"
    bad.write_bytes(b"\n".join(lines))
    for argv in (["replay", "--check", str(bad)], ["replay", str(bad)], ["teach", "--resume", str(bad)]):
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1
        assert err.startswith(f"cbatui: error: {bad}:{i + 1}: ")


def test_corrupted_line_through_the_real_entry_point(small, tmp_path):
    """The same through ``python -m cbatui``: exit code 2, one line on stderr, no traceback."""
    lines = _lines(small)
    lines[3] = b'{"type": "frame", "frame": 1, "sta'
    bad = tmp_path / "bad.jsonl"
    bad.write_bytes(b"\n".join(lines))
    proc = subprocess.run([sys.executable, "-m", "cbatui", "replay", "--check", str(bad)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2 and proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1
    assert proc.stderr.startswith(f"cbatui: error: {bad}:4: corrupted line (")
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("content, words", [
    (b"hello world\n", "not a recording"),
    (b'{"type": "header", "schema": 99}\n', "unknown schema version 99"),
    (b"", "empty file"),
    (b'{"type": "frame"}\n', "not a recording"),
])
def test_files_that_are_not_recordings(tmp_path, capsys, content, words):
    path = tmp_path / "x.jsonl"
    path.write_bytes(content)
    assert main(["replay", "--check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cbatui: error: {path}:1: ") and words in err and len(err.splitlines()) == 1


def test_missing_file(tmp_path, capsys):
    assert main(["replay", "--check", str(tmp_path / "nope.jsonl")]) == 2
    assert "nope.jsonl" in capsys.readouterr().err


def test_a_changed_decision_is_a_mismatch_and_fails_the_check(small, tmp_path, capsys):
    lines = _lines(small)
    for i, raw in enumerate(lines):
        rec = json.loads(raw) if raw.strip() else {}
        if rec.get("type") == "frame" and rec.get("decision") is not None:
            rec["decision"]["confidence"] = 0.123456
            lines[i] = json.dumps(rec).encode()
            frame = rec["frame"]
            break
    bad = tmp_path / "changed.jsonl"
    bad.write_bytes(b"\n".join(lines))
    assert main(["replay", "--check", str(bad)]) == 1
    out = capsys.readouterr().out.strip()
    assert out.startswith(f"{len(read_recording(small).frames)} frames checked, 1 mismatches")
    assert f"first at frame {frame}" in out
    result = check_recording(bad)
    assert result.first_mismatch == frame


async def test_replay_keys_pause_step_and_speed(small):
    app = ReplayApp(Replay(small, render_mode="ansi"), speed=1.0)  # a real timer: 5 fps x speed
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("space")
        assert app.paused
        shown = app.frames
        await pilot.pause(0.3)
        assert app.frames == shown  # paused: nothing advances
        await pilot.press("n")
        assert app.frames == shown + 1
        await pilot.press("right")
        assert app.frames == shown + 2
        await pilot.press("plus", "plus")
        assert app.speed == 4.0 and app.interval == pytest.approx(1 / 20)
        await pilot.press("minus")
        assert app.speed == 2.0
        for _ in range(10):
            await pilot.press("plus")
        assert app.speed == SPEEDS[-1]
        await pilot.press("space")
        assert not app.paused
        await pilot.pause(1.0)
        assert app.frames > shown + 2 and app.mismatches == 0
        await pilot.press("question_mark")
        await pilot.press("escape")
        await pilot.press("q")


async def test_ctrl_c_quits_the_player_as_q_does(small):
    app = ReplayApp(Replay(small, render_mode="ansi"), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+c")
        await pilot.pause()
    assert app.return_code == 0


async def test_the_player_shows_the_view_the_person_saw_and_v_switches_it(small, tmp_path):
    assert [r["view"] for r in read_recording(small).records if r.get("type") == "view"] == ["sensed"]
    app = ReplayApp(Replay(small, render_mode="ansi"), speed=1.0, ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        for _ in range(3):
            await pilot.press("n")
        assert app.view == "sensed"  # the session opened in the sensed view, so does its replay
        text = screen_text(app)
        assert "sensed: [==] nearest car ahead per lane, noisy" in text  # the app's features
        obs = app.replay.wrapper.last_obs  # what the replayed agent senses after the frame shown
        lane, features, on_lane = read_road(text, "ahead")
        assert lane == int(obs[0]) or not on_lane
        for k in (1, 2, 3):  # each lane's car at the sensed distance, to the view's half unit (none: 25)
            if k == lane and "[**>" in "\n".join(text.splitlines()[:11]):  # contact: read as at the agent
                assert abs(features[k]) <= 2.5
                continue
            assert abs(features[k] - min(float(obs[k]), 25.0)) <= 0.25 + 1e-6, (k, obs, features)
        await pilot.press("v")
        assert app.view == "road" and "[@@> agent  [==] car" in screen_text(app)
        await pilot.press("n")
        assert app.view == "road" and app.mismatches == 0  # until the recording's next view event
    old = tmp_path / "before-the-sensed-view.jsonl"  # a recording made before the sensed view: no view events
    old.write_text("".join(line for line in SAMPLES[0].read_text().splitlines(keepends=True)
                           if '"type":"view"' not in line.replace(" ", "")))
    assert check_recording(old).mismatches == 0  # replays skip events
    sample = ReplayApp(Replay(old, render_mode="ansi"), speed=1.0, ticking=False)
    async with sample.run_test(size=(80, 24)) as pilot:  # such a recording plays on the road
        await pilot.press("n", "n")
        assert sample.view == "road" and "[@@> agent  [==] car" in screen_text(sample)


@pytest.mark.parametrize("speed", ["0", "-1", "1e308", "inf"])
def test_replay_speed_must_be_a_rate_the_timer_can_keep(small, capsys, speed):
    with pytest.raises(SystemExit):
        main(["replay", "--speed", speed, str(small)])
    assert "--speed: expected a number in (0, 1000]" in capsys.readouterr().err


@pytest.mark.parametrize("fps", [-5, 0, "abc", 1e308, True])
def test_a_recorded_frame_rate_the_player_cannot_keep_is_one_line(small, tmp_path, capsys, fps):
    lines = small.read_text().splitlines()
    header = json.loads(lines[0])
    header["fps"] = fps
    bad = tmp_path / "bad fps.jsonl"
    bad.write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    assert main(["replay", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"cbatui: error: {bad}:1: fps must be a number in (0, 1000], got {fps!r}"]


def test_the_check_line_says_when_the_replay_stopped_short():
    from types import SimpleNamespace

    from cbatui.cmd_replay import check_line

    base = dict(truncated=False, line=12, max_drift=0.0)
    first = check_line(SimpleNamespace(frames_checked=54, mismatches=1, first_mismatch=54, detail="replay stopped: x",
                                       stopped="replay stopped: x", frames_total=406, **base), "f")
    assert first == "54 of 406 frames checked, 1 mismatches (first at frame 54, line 12: replay stopped: x)"
    later = check_line(SimpleNamespace(frames_checked=54, mismatches=9, first_mismatch=3, detail="action 1 != 0",
                                       stopped="replay stopped: y", frames_total=406, **base), "f")
    assert later == "54 of 406 frames checked, 9 mismatches (first at frame 3, line 12: action 1 != 0); then replay stopped: y"
    whole = check_line(SimpleNamespace(frames_checked=406, mismatches=0, first_mismatch=None, stopped=None,
                                       frames_total=406, **base), "f")
    assert whole == "406 frames checked, 0 mismatches"


async def test_the_player_counts_the_persons_undos_not_the_reaction_allowances_withdrawals(tmp_path):
    import gymnasium as gym

    from wrappers import ConfidenceBasedAutonomy

    path = tmp_path / "u.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), record=path, initial_demos=20, seed=0)
    env.reaction_frames = 2
    env.reset(seed=1)
    for a in (None, None, None, 1):
        env.step(a)                 # two idle frames taken back by the allowance
    env.step(None)
    env.withdraw()                  # the person's undo
    env.step(1)
    env.close()
    app = ReplayApp(Replay(path, render_mode="rgb_array"), ticking=False)
    shown = []
    async with app.run_test(size=(80, 24)) as pilot:
        while app.step():
            shown.append(app.pressed)
        await pilot.press("q")
    assert shown[3].startswith("→") and "undo" not in shown[3]   # the key, not the allowance's withdrawals
    assert shown[5].startswith("u undo then")                     # the person's undo, once


@pytest.mark.parametrize("name", ["SIGHUP", "SIGTERM"])
async def test_a_closed_terminal_or_a_kill_quits_the_player_as_q_does(name):
    import os
    import signal

    if not hasattr(signal, name):
        pytest.skip(f"no {name} on this platform")
    sig = getattr(signal, name)
    before = signal.getsignal(sig)
    app = ReplayApp(Replay(SAMPLES[0], render_mode="ansi"), speed=1.0, ticking=True)
    try:
        async with app.run_test(size=(80, 24)) as pilot:
            await pilot.pause()
            # checked before sending: without the handler, the signal would end the test run itself
            assert signal.getsignal(sig) not in (signal.SIG_DFL, signal.SIG_IGN, None)
            os.kill(os.getpid(), sig)
            for _ in range(50):
                await pilot.pause(0.02)
                if not app.is_running:
                    break
        assert not app.is_running
    finally:
        signal.signal(sig, before)


async def test_the_player_fits_the_next_model_in_a_worker_while_frames_go_on(tmp_path, monkeypatch):
    """A session whose models came into force frames after their demonstrations (as the app's retrain
    worker makes them): the player fits each one in a worker thread as soon as it can, never on the
    thread that shows the frames, and every frame matches."""
    import threading

    import gymnasium as gym

    import cba.learner
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert

    path = tmp_path / "late.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  initial_demos=10, auto_retrain=False, seed=1, record_header={"fps": 5})
    env.reset(seed=0)
    marks = []
    for i in range(60):
        if i % 5 == 0:  # a model of the demonstrations in 5 frames (1 s at 5 fps) before
            if marks:
                env.learner.retrain(marks[-1])
            marks.append(len(env.learner.demonstrations))
        if any(env.step()[2:4]):
            env.reset()
    env.close()
    fits, build = [], cba.learner.CBAMixin._build

    def logged(self, *args, **kwargs):
        fits.append(threading.current_thread() is threading.main_thread())
        return build(self, *args, **kwargs)

    monkeypatch.setattr(cba.learner.CBAMixin, "_build", logged)
    app = ReplayApp(Replay(path, render_mode="auto"), speed=4.0)  # 20 frames a second: 250 ms between a model's
    async with app.run_test(size=(80, 24)) as pilot:              # last demonstration and its frame
        for _ in range(300):
            await pilot.pause(0.05)
            if app.finished:
                break
        await app.workers.wait_for_complete()
    assert app.finished and app.frames == 60 and app.mismatches == 0
    assert len(fits) >= 5 and not any(fits), fits  # every model fitted, none on the frames' thread
