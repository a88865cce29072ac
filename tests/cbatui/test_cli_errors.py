"""The command line against hostile and broken input: one line `cbatui: error: FILE:LINE: ...`, exit 2,
no traceback, nothing run, nothing lost; unwritable output found before a session or a run starts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

from wrappers.recording import RecordingWriter, read_recording
from cbatui.app import TeachApp
from cbatui.cli import main
from cbatui.cmd_replay import player_report
from cbatui.replay_app import ReplayApp
from cbatui.session import make_session
from wrappers import ConfidenceBasedAutonomy, Replay, ScriptedTeacher, cartpole_expert, check_recording


def cartpole(path, steps=30):
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  initial_demos=6, retrain_every=5, seed=0)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset()
    env.close()
    return path


def edit_line(path, n, edit):
    lines = path.read_bytes().split(b"\n")
    rec = json.loads(lines[n - 1])
    edit(rec)
    lines[n - 1] = json.dumps(rec).encode()
    path.write_bytes(b"\n".join(lines))
    return path


def one_line_error(capsys, prefix):
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cbatui: error: {prefix}"), err
    assert "\n" not in err and "Traceback" not in err
    return err


# -- a file never runs code, through the command line ---------------------------------------------

@pytest.mark.parametrize("argv", [["replay", "--check"], ["replay"], ["teach", "--resume"]])
def test_a_hostile_header_runs_nothing_from_the_command_line(tmp_path, capsys, argv):
    trace = tmp_path / "trace"
    path = edit_line(cartpole(tmp_path / "c.jsonl"), 1, lambda h: h["learner"].update(
        policy={"class": "sklearn.utils._testing.assert_run_python_script_without_output",
                "params": {"source_code": f"open({str(trace)!r}, 'w').write('ran')"}}))
    before = path.read_bytes()
    assert main([*argv, str(path)]) == 2
    one_line_error(capsys, f"{path}:1: learner.policy.class: unknown policy class")
    assert not trace.exists() and path.read_bytes() == before


def test_the_real_entry_point_prints_no_traceback(tmp_path):
    path = edit_line(cartpole(tmp_path / "c.jsonl"), 1, lambda h: h["env"].update(id="NoSuch-v0"))
    run = subprocess.run([sys.executable, "-m", "cbatui.cli", "replay", "--check", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.strip() == f"cbatui: error: {path}:1: env.id 'NoSuch-v0' is not a registered env " \
                                 f"(register it, or pass make_env=)"


@pytest.mark.parametrize("edit, words", [
    (lambda h: h.update(learner_state={"format": "cba-learner", "version": 1, "config": {},
                                       "demonstrations": [{"state": [0.0] * 4, "action": 0}]}),
     "learner_state: demonstrations[0]: missing source, step"),
    (lambda h: h["learner"].update(retrain_every="abc"), "learner: learner configuration: retrain_every"),
    (lambda h: h["learner"].update(autonomy=2), "autonomy must be a number in [0, 1]"),
    (lambda h: h["env"].update(id="evil_module:Env-v0"), "names a module to import"),
])
def test_header_errors_name_file_and_line(tmp_path, capsys, edit, words):
    path = edit_line(cartpole(tmp_path / "c.jsonl"), 1, edit)
    assert main(["replay", "--check", str(path)]) == 2
    assert words in one_line_error(capsys, f"{path}:1: ")


def test_nested_brackets_and_endless_lines(tmp_path, capsys):
    path = cartpole(tmp_path / "c.jsonl")
    with open(path, "ab") as f:
        f.write(b"[" * 100_000 + b"\n{}\n")
    assert main(["replay", "--check", str(path)]) == 2
    assert "nested too deeply" in one_line_error(capsys, f"{path}:")
    assert main(["replay", "--check", "/dev/zero"]) == 2
    one_line_error(capsys, "/dev/zero:1: line longer than 64 MiB")


# -- the player and --check agree; --check says why -------------------------------------------

@pytest.fixture(scope="module")
def bad_key(tmp_path_factory):
    path = cartpole(tmp_path_factory.mktemp("key") / "c.jsonl")
    frames = [i for i, raw in enumerate(path.read_bytes().split(b"\n"), 1)
              if raw and json.loads(raw).get("type") == "frame"]
    line = frames[12]
    edit_line(path, line, lambda r: r.update(key=99, key_from="step"))
    return path, line


def test_check_prints_the_reason_and_the_line(bad_key, capsys):
    path, line = bad_key
    assert main(["replay", "--check", str(path)]) == 1
    out = capsys.readouterr().out.strip()
    total = sum(1 for raw in path.read_bytes().split(b"\n") if raw and json.loads(raw).get("type") == "frame")
    assert out.startswith(f"12 of {total} frames checked, 1 mismatches (first at frame 12, line {line}: replay stopped: "
                          f"{path}:{line}: frame 12: ConfidenceBasedAutonomy: step() action 99 is not an action")


async def test_the_player_agrees_with_check_on_a_broken_file(bad_key):
    path, line = bad_key
    app = ReplayApp(Replay(path, render_mode="auto"), ticking=False)  # as `cbatui replay` makes it
    async with app.run_test(size=(80, 24)):
        while app.step():
            pass
    assert app.finished and app.mismatches == 1 and app.frames == 12
    assert f"{path}:{line}: frame 12" in app.error
    lines, code = player_report(app)
    assert code == 1 and lines[-1] == "cbatui: replayed 12 frames, 1 mismatches"
    assert lines[0].startswith("cbatui: replay stopped after 12 frames: ")
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches, code) == (app.frames, app.mismatches, 1)


def test_check_says_first_when_the_file_was_made_with_other_versions(tmp_path, capsys):
    path = edit_line(cartpole(tmp_path / "c.jsonl"), 1, lambda h: h["versions"].update(numpy="1.0.0"))
    assert main(["replay", "--check", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("made with other versions: numpy 1.0.0 (here ")
    assert out[1] == "30 frames checked, 0 mismatches"


# -- teach --resume -------------------------------------------------------------------------------

def highway_recording(path, frames=12):
    w = make_session(mode="cba", seed=0, init_demos=5, record=path)
    w.reset(seed=0)
    for _ in range(frames):
        w.step()
    w.close()
    return path


def test_resume_says_how_to_continue_after_a_mismatch(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    path = highway_recording(tmp_path / "h.jsonl")
    line = len(path.read_bytes().split(b"\n")) - 1
    edit_line(path, line, lambda r: r.update(action=2 if r["action"] != 2 else 1))
    assert main(["teach", "--resume", str(path)]) == 2
    err = one_line_error(capsys, f"{path}:{line}: frame 11 does not replay as recorded")
    assert err.endswith("add --allow-mismatch to continue anyway")
    from cbatui.cmd_teach import build_app
    from cbatui.cli import build_parser

    app, _ = build_app(build_parser().parse_args(["teach", "--resume", str(path), "--allow-mismatch"]),
                       ticking=False)
    assert app.frame == 12 and len(app.wrapper.learner.demonstrations) == 5  # 5 initial, then the agent waits
    app.wrapper.close()
    assert main(["teach", "--allow-mismatch"]) == 2
    one_line_error(capsys, "--allow-mismatch applies to --resume FILE only")


def test_resume_of_a_file_without_final_newline_keeps_every_line(tmp_path):
    path = highway_recording(tmp_path / "h.jsonl", frames=8)
    path.write_bytes(path.read_bytes().rstrip(b"\n"))
    from wrappers.replay import resume

    w = resume(path)
    w.step()
    w.close()
    rec = read_recording(path)
    assert len(rec.frames) == 9 and not rec.truncated
    assert check_recording(path).mismatches == 0


# -- unwritable or full output ----------------------------------------------------------------

@pytest.mark.parametrize("target, words", [
    ("/dev/full", "cannot write the recording to /dev/full: No space left on device"),
    ("/proc/cba-test.jsonl", "cannot write the recording to /proc/cba-test.jsonl"),
    ("FILE/r.jsonl", "cannot write the recording to"),
])
def test_teach_checks_the_recording_path_before_the_app_starts(tmp_path, capsys, monkeypatch, target, words):
    (tmp_path / "FILE").write_text("x")
    started = []
    monkeypatch.setattr(TeachApp, "run", lambda self, *a, **k: started.append(1))
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    path = target if target.startswith("/") else str(tmp_path / target)
    assert main(["teach", "--record", path]) == 2
    assert words in one_line_error(capsys, "")
    assert not started


async def test_a_disk_that_fills_up_stops_the_app_with_one_line(tmp_path, monkeypatch, capsys):
    path = tmp_path / "s.jsonl"
    wrapper = make_session(mode="cba", seed=0, init_demos=20, record=path)
    app = TeachApp(wrapper, seed=0, ticking=False)
    async with app.run_test(size=(80, 24)):
        for _ in range(5):
            app.tick()
        from wrappers.recording import RecordingWriter

        def full(self, record):
            raise OSError(28, f"could not write to the recording {path} (No space left on device); it holds "
                              f"the records before this one")

        monkeypatch.setattr(RecordingWriter, "write", full)
        app.tick()
    assert app.write_error is not None and "No space left on device" in app.write_error
    assert app.return_code == 1 and app.frame == 5
    assert len(read_recording(path).frames) == 5  # what was written is kept


def test_the_teach_command_reports_a_full_disk(tmp_path, monkeypatch, capsys):
    def run(self, *a, **k):
        self.frame = 7
        self.write_error = "could not write to the recording X (No space left on device)"

    monkeypatch.setattr(TeachApp, "run", run)
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    assert main(["teach", "--record", str(tmp_path / "r.jsonl")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == ("cbatui: error: could not write to the recording X (No space left on device); stopped at "
                   "frame 7")


@pytest.mark.parametrize("target, words", [
    (".", "is a folder"),
    ("/dev/full", "No space left on device"),
    ("afile/out.json", "afile is a file, not a folder"),
    ("afile/deeper/out.json", "afile is a file, not a folder"),
])
def test_experiment_checks_json_before_the_run(tmp_path, capsys, monkeypatch, target, words):
    import experiments.section6

    (tmp_path / "afile").write_text("x")
    ran = []
    monkeypatch.setattr(experiments.section6, "run_experiment", lambda *a, **k: ran.append(1))
    path = target if target.startswith("/") else str(tmp_path / target)
    assert main(["experiment", "--domain", "toy", "--method", "cba", "--json", path, "--no-progress"]) == 2
    assert words in one_line_error(capsys, "--json: ")
    assert not ran


# -- bounds and ranges --------------------------------------------------------------------------

@pytest.mark.parametrize("argv, words", [
    (["experiment", "--seeds", "0-300000000"], "at most 1000 seeds"),
    (["experiment", "--seeds", "5000000000"], "at most 1000 seeds, each at most 4294967295"),
    (["table1", "--train", "100000000"], "at most 100000 points"),
    (["table1", "--test", "100000000"], "at most 100000 points"),
    (["table1", "--fixed", "5"], "--fixed for gmm, random-forest is a probability in [0, 1] (their confidence), got 5"),
    (["table1", "--datasets", "table1", "--fixed", "0.8"], "--fixed sets the single-threshold rows of the Figure 3"),
    (["table1", "--classifiers", "svm-rbf", "--fixed", "-3"], "--fixed is a margin >= 0 for the SVMs, got -3"),
    (["teach", "--mode", "ce_s", "--threshold", "2"], "--threshold for policy extra-trees-hybrid-balanced is a probability in [0, 1]"),
    (["teach", "--mode", "ce_s", "--policy", "gmm", "--threshold", "2"], "--threshold for policy gmm is a probability"),
    (["teach", "--mode", "ce_s", "--threshold", "-1"], "is a probability in [0, 1], got -1.0"),
    (["teach", "--mode", "ce_s", "--policy", "svm-rbf", "--threshold", "-1"], "is a margin >= 0"),
])
def test_values_out_of_range_are_one_line_errors(tmp_path, capsys, argv, words):
    if argv[0] == "teach":
        argv = [*argv, "--record", str(tmp_path / "r.jsonl")]
    assert main(argv) == 2
    assert words in one_line_error(capsys, "")


def test_table1_fixed_is_a_finite_number(capsys):
    with pytest.raises(SystemExit):
        main(["table1", "--fixed", "nan"])
    assert "argument --fixed: expected a finite number, got 'nan'" in capsys.readouterr().err


def test_a_large_threshold_is_fine_for_an_svm_margin(tmp_path):
    w = make_session(mode="ce_s", policy="svm-rbf", threshold=2.0, init_demos=0, record=None)
    assert w.learner.cba_config["confidence"] == 2.0
    w.close()


def test_the_writer_keeps_a_full_device_from_starting():
    with pytest.raises(OSError, match="/dev/full"):
        RecordingWriter("/dev/full", {})


# -- bad input found by a new user's tries (2026-12-18) ------------------------------------------

@pytest.mark.parametrize("argv, message", [
    (["teach", "--fps", "1e308"], "argument --fps: expected a number in (0, 1000], got '1e308'"),
    (["teach", "--fps", "0"], "argument --fps: expected a number in (0, 1000], got '0'"),
    (["teach", "--eval-steps", "0"], "argument --eval-steps: expected an integer >= 1, got '0'"),
    (["teach", "--retrain-every", "0"], "argument --retrain-every: expected an integer >= 1, got '0'"),
    (["teach", "--retrain-every", "2.5"], "argument --retrain-every: expected an integer >= 1, got '2.5'"),
])
def test_rates_and_counts_the_app_cannot_use_are_refused_by_the_parser(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_resume_refuses_settings_it_would_ignore(tmp_path, capsys):
    path = cartpole(tmp_path / "c.jsonl")
    before = path.read_bytes()
    assert main(["teach", "--resume", str(path), "--mode", "cd", "--seed", "3"]) == 2
    one_line_error(capsys, "--resume continues the recording's own settings; --mode, --seed cannot be combined")
    assert main(["teach", "--resume", str(path), "--retrain-every", "3"]) == 2
    one_line_error(capsys, "--resume continues the recording's own settings; --retrain-every cannot be combined")
    assert path.read_bytes() == before


def test_a_recording_written_by_one_session_is_refused_to_a_second(tmp_path):
    from wrappers.recording import RecordingError
    from wrappers.replay import resume

    path = cartpole(tmp_path / "c.jsonl")
    first = resume(path)
    first.step()
    with pytest.raises(RecordingError, match="is being written by another session; close that one first"):
        resume(path)
    first.step()
    first.close()
    assert check_recording(path).mismatches == 0
    again = resume(path)  # once the first is closed
    again.close()


def test_experiment_json_replaces_results_but_never_another_file(tmp_path, capsys):
    recording = cartpole(tmp_path / "r.jsonl")
    before = recording.read_bytes()
    argv = ["experiment", "--domain", "toy", "--method", "cd", "--seeds", "0", "--workers", "1", "--no-progress",
            "--max-steps", "200", "--max-demos", "330"]
    assert main([*argv, "--json", str(recording)]) == 2
    one_line_error(capsys, f"--json: {recording} exists and is not the results of a cbatui experiment")
    assert recording.read_bytes() == before
    notes = tmp_path / "notes.txt"
    notes.write_text("mine\n")
    assert main([*argv, "--plots", str(notes)]) == 2
    one_line_error(capsys, f"--plots: {notes} is a file; give a folder for the figures")
    results = tmp_path / "results.json"
    assert main([*argv, "--json", str(results)]) == 0
    assert main([*argv, "--json", str(results)]) == 0  # its own results: replaced
    assert json.loads(results.read_text())["runs"]


def test_cbatui_leaves_sigterm_to_python_when_pygame_runs(tmp_path):
    import os
    import signal

    script = tmp_path / "s.py"
    script.write_text("import time\nfrom cbatui.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n"
                      "    pass\nimport pygame\npygame.init()\npygame.display.set_mode((10, 10))\n"
                      "print('ready', flush=True)\ntime.sleep(60)\n")
    env = {k: v for k, v in os.environ.items() if k != "SDL_NO_SIGNAL_HANDLERS"}
    env["SDL_VIDEODRIVER"] = "offscreen"
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
                         text=True)
    try:
        for line in p.stdout:  # the help text, then ready
            if line.strip() == "ready":
                break
        p.send_signal(signal.SIGTERM)
        assert p.wait(20) == -signal.SIGTERM  # SDL's own handler would swallow it
    finally:
        p.kill()


def test_table1_names_a_negative_seed(capsys):
    with pytest.raises(SystemExit):
        main(["table1", "--seed", "-1"])
    assert "argument --seed: expected an integer >= 0, got '-1'" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--env", "CartPole-v1", "--eval-segments", "5"],
     "--eval-segments is for the highway; CartPole-v1 is judged on --eval-episodes"),
    (["--eval-episodes", "5"], "--eval-episodes is for other envs; the highway is judged on --eval-segments"),
])
def test_an_evaluation_setting_the_env_does_not_use_is_refused(tmp_path, capsys, argv, message):
    path = tmp_path / "never.jsonl"
    assert main(["teach", *argv, "--record", str(path)]) == 2
    one_line_error(capsys, message)
    assert not path.exists()


@pytest.mark.parametrize("argv, line", [
    (["teach", "--fps", "0"], "cbatui teach: error: argument --fps: expected a number in (0, 1000], got '0' "
                              "(see cbatui teach --help)"),
    (["teach", "--mdoe", "cba"], "cbatui teach: error: unrecognized arguments: --mdoe cba; did you mean --mode? "
                                 "(see cbatui teach --help)"),
    (["replay"], "cbatui replay: error: the following arguments are required: FILE (see cbatui replay --help)"),
    (["experiment", "--seeds", "0", "--holdout", "2"],
     "cbatui: error: holdout must be a number in (0, 1) or 'out-of-bag', got 2.0"),
])
def test_a_bad_option_is_one_line_without_the_usage_block(argv, line, capsys):
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    assert code == 2
    assert capsys.readouterr().err.splitlines() == [line]


@pytest.mark.parametrize("argv, words", [
    (["teach"], "cbatui teach needs a terminal: its input or output is not one (bench/teaching.py teaches headless)"),
    (["replay", "SAMPLE"], "cbatui replay needs a terminal: its input or output is not one (cbatui replay --check"),
])
def test_the_apps_need_a_terminal_and_say_so_in_one_line(tmp_path, capsys, monkeypatch, argv, words):
    # pytest's streams are not a terminal: without this check the app ran on unseen, taking a core
    sample = Path(__file__).resolve().parents[2] / "recordings" / "sample-cba.jsonl"
    monkeypatch.chdir(tmp_path)
    argv = [str(sample) if a == "SAMPLE" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "recordings").exists()  # nothing recorded


def test_without_a_terminal_nothing_is_written_or_cut(tmp_path, capsys, monkeypatch):
    """The terminal check comes before anything touches a file: an existing empty --record file
    stays, no folder is made for a new one, and a --resume recording cut off mid-line keeps its bytes
    (the replay that drops that line does not run)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep.jsonl").write_text("")
    sample = Path(__file__).resolve().parents[2] / "recordings" / "sample-cba.jsonl"
    cut = tmp_path / "cut.jsonl"
    cut.write_bytes(sample.read_bytes()[:20000])
    for argv in (["teach", "--record", "keep.jsonl"], ["teach", "--record", "new/a/x.jsonl"],
                 ["teach", "--resume", str(cut)]):
        assert main(argv) == 2
        assert "needs a terminal" in capsys.readouterr().err
    assert (tmp_path / "keep.jsonl").exists() and not (tmp_path / "new").exists()
    assert cut.read_bytes() == sample.read_bytes()[:20000]


@pytest.mark.parametrize("flag", ["--record", "--resume"])
def test_an_empty_path_is_an_error_not_the_default(tmp_path, capsys, monkeypatch, flag):
    monkeypatch.chdir(tmp_path)
    assert main(["teach", flag, ""]) == 2
    assert capsys.readouterr().err.strip() == f"cbatui: error: {flag} needs a file name, got an empty one"
    assert list(tmp_path.iterdir()) == []


def test_require_terminal_passes_with_terminals():
    from cbatui.cli import require_terminal

    class Tty:
        def isatty(self):
            return True

    require_terminal("x", streams=(Tty(), Tty()))
    with pytest.raises(Exception, match="x needs a terminal"):
        require_terminal("x", streams=(Tty(), object()))
