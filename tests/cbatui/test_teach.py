"""`cbatui teach`: options, the default recording path, and --resume continuing a session."""

from __future__ import annotations

from datetime import date

import pytest

from wrappers.recording import read_recording
from cbatui.cli import build_parser, main
from cbatui.cmd_teach import build_app
from cbatui.scripted import ScriptedKeys, drive
from cbatui.session import default_record_path, history_from_recording, make_session
from wrappers.highway import ScriptedDriver
from wrappers.replay import check_recording


def parse(*argv):
    return build_parser().parse_args(["teach", *argv])


def test_defaults_follow_the_issue(tmp_path):
    args = parse()
    assert (args.mode, args.fps, args.init_demos, args.seed, args.record, args.resume) == ("cba", None, None, 0, None,
                                                                                          None)
    # --init-demos left out: the highway's non-interactive start is 300 frames (other envs start with none)
    app, _ = build_app(parse("--record", str(tmp_path / "d.jsonl")), ticking=False)
    assert app.wrapper.initial_demos == 300
    app.wrapper.close()


@pytest.mark.parametrize("argv, words", [
    (["--fps", "0"], "expected a number in (0, 1000]"),
    (["--fps", "-2"], "expected a number in (0, 1000]"),
    (["--fps", "nan"], "expected a number in (0, 1000]"),
    (["--init-demos", "-1"], "expected an integer >= 0"),
    (["--mode", "dagger"], "invalid choice"),
    (["--autonomy", "1.5"], "expected a number in [0, 1]"),
])
def test_bad_options_are_one_line_usage_errors(capsys, argv, words):
    with pytest.raises(SystemExit) as e:
        main(["teach", *argv])
    assert e.value.code == 2
    assert words in capsys.readouterr().err


def test_threshold_only_for_ce_s(tmp_path, capsys):
    assert main(["teach", "--mode", "cba", "--threshold", "0.8", "--record", str(tmp_path / "r.jsonl")]) == 2
    assert "--threshold sets the single fixed threshold of ce_s" in capsys.readouterr().err
    wrapper = make_session(mode="ce_s", threshold=0.8, init_demos=0, record=None)
    assert wrapper.learner.cba_config["confidence"] == 0.8


def test_resume_and_record_do_not_mix(tmp_path, capsys):
    assert main(["teach", "--resume", "a.jsonl", "--record", "b.jsonl"]) == 2
    assert "--record cannot be combined" in capsys.readouterr().err


def test_existing_record_path_is_refused(tmp_path, capsys):
    path = tmp_path / "taken.jsonl"
    path.write_text("x\n")
    assert main(["teach", "--record", str(path)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_default_record_path_is_dated_and_unique(tmp_path):
    day = date(2024, 5, 1)
    first = default_record_path("cd", tmp_path, today=day)
    assert first == tmp_path / "2024-05-01-cd.jsonl"
    first.write_text("")
    second = default_record_path("cd", tmp_path, today=day)
    assert second == tmp_path / "2024-05-01-cd-2.jsonl"
    second.write_text("")
    assert default_record_path("cd", tmp_path, today=day).name == "2024-05-01-cd-3.jsonl"


async def test_new_session_from_the_command_line(tmp_path):
    path = tmp_path / "s.jsonl"
    app, where = build_app(parse("--mode", "cd", "--init-demos", "4", "--seed", "3", "--record", str(path)),
                           ticking=False)
    assert where == str(path)
    async with app.run_test(size=(80, 24)) as pilot:
        assert app.fps == 2.0 and app.method_name == "cd"
        for _ in range(6):
            app.tick()
        await pilot.press("q")
    rec = read_recording(path)
    assert rec.header["mode"] == "cd" and rec.header["seed"] == 3 and rec.header["initial_demos"] == 4
    assert rec.header["fps"] == 2.0 and rec.header["made_by"].startswith("cbatui teach")
    assert len(rec.frames) == 6


async def test_resume_continues_where_the_session_stopped(tmp_path):
    path = tmp_path / "r.jsonl"
    args = parse("--mode", "cba", "--init-demos", "10", "--record", str(path))
    app, _ = build_app(args, ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 40)
        await app.workers.wait_for_complete()
        demos = app.wrapper.learner.demonstrations
        obs = app.obs.copy()
        lanes = dict(app._lanes)
        recent = list(app._recent)
        await pilot.press("q")
    assert len(read_recording(path).frames) == 40 and recent

    resumed, where = build_app(parse("--resume", str(path)), ticking=False)
    assert where == str(path)
    async with resumed.run_test(size=(80, 24)) as pilot:
        w = resumed.wrapper
        assert w.learner.demonstrations == demos  # the same training set ...
        assert (resumed.obs == obs).all()  # ... and the road where it stopped
        assert resumed.frame == 40 and resumed.method_name == "cba" and resumed.fps == 5.0
        assert dict(resumed._lanes) == lanes  # the panel's statistics carry on
        assert list(resumed._recent) == recent  # "acted alone N% of the last M steps" too
        await drive(resumed, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 25)
        await resumed.workers.wait_for_complete()
        await pilot.press("q")
    rec = read_recording(path)
    assert [f["frame"] for f in rec.frames] == list(range(65))
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches, result.truncated) == (65, 0, False)


async def test_the_start_card_of_a_resume_in_the_initial_phase_reads_in_order(tmp_path):
    path = tmp_path / "r.jsonl"
    app, _ = build_app(parse("--init-demos", "10", "--record", str(path)), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 4)
        await pilot.press("q")
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    text = " ".join(resumed.start_text().split())
    resumed.wrapper.close()
    left = 10 - resumed.wrapper.learner.demonstration_counts()["initial"]
    order = ["This session goes on where its recording stopped: frame 4",
             f"First you drive alone for {left} more of the 10 initial demonstrations", "Then the agent drives"]
    assert 0 < left < 10 and all(words in text for words in order), text
    assert [text.index(words) for words in order] == sorted(text.index(words) for words in order)


async def test_resume_starts_at_the_frame_rate_and_knob_the_session_ended_with(tmp_path, capsys):
    path = tmp_path / "k.jsonl"
    app, _ = build_app(parse("--mode", "cba", "--init-demos", "10", "--record", str(path)), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 20)
        await app.workers.wait_for_complete()
        await pilot.press("f", "space", "plus", "plus", "minus")  # 2 fps, paused, the knob to 0.55
        assert app.fps == 2.0 and app.wrapper.learner.autonomy == 0.55
        await pilot.press("q")
    kinds = [r.get("type") for r in read_recording(path).records]
    assert kinds[-4:] == ["fps", "autonomy", "autonomy", "autonomy"]  # all after the last frame
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    async with resumed.run_test(size=(80, 24)) as pilot:
        assert resumed.fps == 2.0 and resumed.wrapper.learner.autonomy == 0.55
        await drive(resumed, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 5)
        await resumed.workers.wait_for_complete()
        await pilot.press("q")
    assert check_recording(path).mismatches == 0
    # --fps still wins; a knob the file gets wrong is a line naming the file
    again, _ = build_app(parse("--resume", str(path), "--fps", "5"), ticking=False)
    assert again.fps == 5.0
    again.wrapper.close()
    bad = tmp_path / "bad.jsonl"
    bad.write_text(path.read_text() + '{"type": "autonomy", "frame": 25, "autonomy": 7}\n')
    assert main(["teach", "--resume", str(bad)]) == 2
    assert f"{bad}: the last autonomy must be a number in [0, 1], got 7" in capsys.readouterr().err
    bad.write_text(path.read_text() + '{"type": "fps", "frame": 25, "fps": "fast"}\n')
    assert main(["teach", "--resume", str(bad)]) == 2
    assert f"{bad}: the last fps event: fps must be a number" in capsys.readouterr().err


async def test_view_option_and_a_resume_starts_in_the_view_the_session_ended_in(tmp_path, capsys):
    path = tmp_path / "v.jsonl"
    app, _ = build_app(parse("--init-demos", "10", "--view", "sensed", "--record", str(path)), ticking=False)
    assert app.view == "sensed"
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 5)
        await pilot.press("v", "v", "v")  # road, sensed, road
        assert app.view == "road"
        await pilot.press("q")
    assert history_from_recording(path)["view"] == "road"
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    assert resumed.view == "road"
    resumed.wrapper.close()
    again, _ = build_app(parse("--resume", str(path), "--view", "sensed"), ticking=False)  # the option wins
    assert again.view == "sensed"
    again.wrapper.close()
    bad = tmp_path / "bad.jsonl"
    bad.write_text(path.read_text() + '{"type": "view", "frame": 5, "view": "x-ray"}\n')
    assert main(["teach", "--resume", str(bad)]) == 2
    assert f"{bad}: the last view must be one of road, sensed, got 'x-ray'" in capsys.readouterr().err
    for value, shown in (('""', "''"), ("0", "0"), ("null", None)):
        bad.write_text(path.read_text() + '{"type": "view", "frame": 5, "view": %s}\n' % value)
        if shown is None:  # a view event without a view: no view was recorded, so the road
            resumed, _ = build_app(parse("--resume", str(bad)), ticking=False)
            assert resumed.view == "road"
            resumed.wrapper.close()
            continue
        assert main(["teach", "--resume", str(bad)]) == 2
        assert f"{bad}: the last view must be one of road, sensed, got {shown}" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["teach", "--view", "both"])
    assert "invalid choice: 'both'" in capsys.readouterr().err


async def test_a_resume_in_another_view_records_it_and_one_in_the_same_view_records_nothing(tmp_path):
    """``--resume --view road`` on a session that ended in the sensed view writes a ``view`` event at
    the start, so the file (and its next resume, and the player) says the person saw the road."""
    from wrappers.recording import read_recording

    def views(p):
        return [r["view"] for r in read_recording(p).records if r.get("type") == "view"]

    path = tmp_path / "s.jsonl"
    app, _ = build_app(parse("--init-demos", "10", "--record", str(path)), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 3)
        await pilot.press("q")
    assert views(path) == ["sensed"]
    for argv, expected in ((("--resume", str(path)), ["sensed"]),  # the same view: nothing new
                           (("--resume", str(path), "--view", "road"), ["sensed", "road"]),
                           (("--resume", str(path)), ["sensed", "road"])):
        resumed, _ = build_app(parse(*argv), ticking=False)
        async with resumed.run_test(size=(80, 24)) as pilot:
            await drive(resumed, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cba"), 2)
            await pilot.press("q")
        assert views(path) == expected and resumed.view == expected[-1]
    assert history_from_recording(path)["view"] == "road"


async def test_resume_after_a_crash_mid_line(tmp_path):
    path = tmp_path / "crash.jsonl"
    app, _ = build_app(parse("--mode", "ce_m", "--init-demos", "10", "--record", str(path)), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="ce_m"), 20)
        await app.workers.wait_for_complete()
        app.close_session()
    data = path.read_bytes()
    path.write_bytes(data[:-15])  # kill -9 while the last frame was being written
    assert history_from_recording(path)["frames"] == 19
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    async with resumed.run_test(size=(80, 24)) as pilot:
        assert resumed.frame == 19
        await drive(resumed, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="ce_m"), 5)
        await resumed.workers.wait_for_complete()
        await pilot.press("q")
    rec = read_recording(path)  # the cut-off frame was dropped, the resumed frames follow it
    assert not rec.truncated and [f["frame"] for f in rec.frames] == list(range(24))
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches, result.truncated) == (24, 0, False)


KILL_SCRIPT = r"""
import asyncio, sys
from cbatui.app import TeachApp
from cbatui.session import make_session

async def main():
    wrapper = make_session(mode="ce_m", seed=0, init_demos=20, record=sys.argv[1], made_by="kill -9 test")
    app = TeachApp(wrapper, fps=40.0, seed=0)  # the real frame timer, opened on the start card
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("up")  # the person starts the road
        while True:
            await pilot.pause(0.05)
            if app.waiting:
                app.simulate_key("up")

asyncio.run(main())
"""


@pytest.mark.slow
def test_kill_9_loses_at_most_the_frame_in_progress(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    path = tmp_path / "killed.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists() and path.read_bytes().count(b"\n") > 60:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    rec = read_recording(path)  # no error: at most the last line is cut off
    assert len(rec.frames) >= 55
    result = check_recording(path)
    assert result.mismatches == 0 and result.frames_checked == len(rec.frames)
    assert [f["frame"] for f in rec.frames] == list(range(len(rec.frames)))


async def test_resume_keeps_a_recorded_key_map_that_leaves_an_action_out(tmp_path):
    """--keys must give every action a key since 2026-12-18; a recording made before with such a
    map (here a=0 on the highway) still resumes on its own map."""
    import json

    path = tmp_path / "r.jsonl"
    app, _ = build_app(parse("--mode", "cd", "--init-demos", "5", "--record", str(path)), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await drive(app, pilot, ScriptedKeys(ScriptedDriver(seed=0), method="cd"), 8)
        await app.workers.wait_for_complete()
        await pilot.press("q")
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header["keys"] = "a=0"
    path.write_text("\n".join([json.dumps(header)] + lines[1:]) + "\n")
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    assert resumed.keys.spec() == "a=0"
    resumed.wrapper.close()
    with pytest.raises(ValueError, match="no key for actions 1 \\(left\\), 2 \\(right\\)"):
        build_app(parse("--resume", str(path), "--keys", "a=0"), ticking=False)
