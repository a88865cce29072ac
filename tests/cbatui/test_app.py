"""The teaching app, headless: keys become demonstrations and corrections as each method says.

Every test builds a real session (``cba/PaperHighway-v0`` in ``wrappers.ConfidenceBasedAutonomy``,
recording to ``tmp_path``) and a `TeachApp` with ``ticking=False``: the test presses keys with
Pilot and calls ``app.tick()`` itself, so frames are exact.
"""

from __future__ import annotations

import threading

import pytest

from wrappers.recording import read_recording
from cbatui.app import MIN_SIZE, TeachApp
from cbatui.session import make_session
from cbatui.widgets import EvaluationScreen, HelpScreen
from wrappers.replay import check_recording

FORWARD, LEFT, RIGHT = 0, 1, 2


def make_app(tmp_path, mode="cba", *, init_demos=0, fps=None, **options):
    path = tmp_path / f"{mode}.jsonl"
    wrapper = make_session(mode=mode, seed=0, init_demos=init_demos, record=path, made_by="tests/cbatui/test_app.py",
                           **options)
    return TeachApp(wrapper, fps=fps, seed=0, ticking=False), path


def screen_text(app) -> str:
    return app.screen_text()


async def tick_until(app, pilot, predicate, limit=200):
    for _ in range(limit):
        if predicate():
            return True
        app.tick()
        await pilot.pause(0)
    return predicate()


async def finish_initial_phase(app, pilot):
    """Tick through the non-interactive start (no key: forward), then let the retrain worker finish."""
    assert await tick_until(app, pilot, lambda: not app.initial_phase, limit=400)
    app._maybe_retrain()
    await app.workers.wait_for_complete()
    await pilot.pause()
    assert app.wrapper.learner.trained_on > 0


def decision_frames(path):
    """Frames of the recording that made a decision, oldest first."""
    return [f for f in read_recording(path).frames if f["decision"] is not None]


async def test_initial_phase_every_frame_is_a_demonstration(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=6)
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert "initial demonstrations 0/6" in screen_text(app)
        state = app.wrapper.last_state.tolist()
        await pilot.press("left")
        app.tick()
        demo = app.wrapper.learner.demonstrations[-1]
        assert (demo.action, demo.source, list(demo.state)) == (LEFT, "initial", state)
        assert app.last_cba["counted_as"] == "initial"
        # the lane change runs for a few frames; afterwards no key means forward
        assert await tick_until(app, pilot, lambda: app.info["action_complete"])
        n = len(app.wrapper.learner.demonstrations)
        app.tick()
        assert len(app.wrapper.learner.demonstrations) == n + 1
        assert app.wrapper.learner.demonstrations[-1].action == FORWARD
        await finish_initial_phase(app, pilot)
        assert app.wrapper.learner.demonstration_counts()["initial"] == 6
        steps = sum(app._lanes.values())
        share = 100 * app.collisions / steps  # the panel gives the share of the road's steps, as `e` does
        assert steps >= 6 and f"collisions {app.collisions} timesteps ({share:.1f}%)" in screen_text(app)


async def test_request_freezes_the_road_and_a_key_answers_it(tmp_path):
    app, path = make_app(tmp_path, "ce_m", init_demos=0)  # no data: the agent asks at once
    async with app.run_test(size=MIN_SIZE) as pilot:
        obs_before = app.obs.copy()
        app.tick()
        await pilot.pause()
        assert app.waiting and app.last_cba["source"] == "waiting"
        assert "agent asks for help" in screen_text(app)
        road = app.wrapper.render()
        for _ in range(3):  # frozen: frames tick, the road does not move, the learner re-checks
            app.tick()
            assert app.waiting
            assert (app.obs == obs_before).all() and app.wrapper.render() == road
        await pilot.press("right")
        app.tick()
        await pilot.pause()
        assert not app.waiting
        assert (app.last_cba["source"], app.last_cba["counted_as"], app.last_cba["action"]) == (
            "demonstration", "requested", RIGHT)
        demo = app.wrapper.learner.demonstrations[-1]
        assert (demo.source, demo.action, list(demo.state)) == ("requested", RIGHT, obs_before.tolist())
        assert "agent asks for help" not in screen_text(app)
        # the frame that ran the answer says so (its decision line is still the request's)
        assert "the agent does what you showed it" in screen_text(app) and "on its own" not in screen_text(app)
        frames = read_recording(path).frames
        assert [f["counted_as"] for f in frames] == ["waiting"] * 4 + ["requested"]


async def test_cd_key_while_the_agent_acts_corrects_the_decision_it_saw_run(tmp_path):
    app, path = make_app(tmp_path, "cd", init_demos=12)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        corrections = 0
        for i in range(12):
            app.tick()  # the agent drives: cd never asks
            assert app.last_cba["source"] in ("agent", "correction") and not app.waiting
            await pilot.press(("left", "up", "right")[i % 3])
            n = len(app.wrapper.learner.demonstrations)
            s_c = decision_frames(path)[-1]  # the autonomous decision whose action the key saw run
            app.tick()
            cba = app.last_cba
            assert cba["counted_as"] == "corrective" and cba["source"] == "correction"
            assert len(app.wrapper.learner.demonstrations) == n + 1
            demo = app.wrapper.learner.demonstrations[-1]
            assert (demo.source, demo.action) == ("corrective", (LEFT, FORWARD, RIGHT)[i % 3])
            # s_c: the state of the last autonomous decision before the key (the one whose action
            # ran while it was pressed), never the state of a frame without a decision
            assert s_c["decision"]["autonomous"] and list(demo.state) == s_c["state"]
            # the agent's own action still ran (the correction only labels s_c)
            if cba["decision"] is not None:
                assert cba["action"] == cba["decision"].action
            corrections += 1
        assert app.wrapper.learner.demonstration_counts()["corrective"] == corrections == 12
        assert app.wrapper.learner.demonstration_counts()["requested"] == 0


async def test_tg_key_is_a_teacher_demonstration_that_is_executed(tmp_path):
    app, path = make_app(tmp_path, "tg", init_demos=12)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        assert await tick_until(app, pilot, lambda: app.info["action_complete"])
        assert "confidence" not in screen_text(app)  # no confidence feedback in tg
        state = app.wrapper.last_state.tolist()
        await pilot.press("left")
        app.tick()
        cba = app.last_cba
        assert (cba["source"], cba["counted_as"], cba["action"]) == ("teacher", "teacher", LEFT)
        demo = app.wrapper.learner.demonstrations[-1]
        assert (demo.source, demo.action, list(demo.state)) == ("teacher", LEFT, state)
        assert app.wrapper.learner.demonstration_counts()["requested"] == 0


@pytest.mark.parametrize("mode", ["ce_s", "ce_m"])
async def test_ce_ignores_keys_while_the_agent_acts(tmp_path, mode):
    app, path = make_app(tmp_path, mode, init_demos=12, autonomy=1.0)  # knob at 1: never asks
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        for key in ("left", "right", "up"):
            assert await tick_until(app, pilot, lambda: app.info["action_complete"])
            n = len(app.wrapper.learner.demonstrations)
            await pilot.press(key)
            app.tick()
            assert app.last_cba["counted_as"] == "ignored" and app.last_cba["source"] == "agent"
            assert len(app.wrapper.learner.demonstrations) == n
        await pilot.pause(0)
        assert "counted as ignored" in screen_text(app)


async def test_keys_pressed_while_nothing_advances_are_dropped(tmp_path):
    app, path = make_app(tmp_path, "ce_m", init_demos=0)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("space")
        assert app.paused and "paused" in screen_text(app)
        await pilot.press("left")
        app.tick()
        assert app.frame == 0  # paused: no frame
        await pilot.press("space")
        assert not app.paused
        app.tick()
        assert app.waiting  # the key pressed while paused did not answer the request
        assert app.wrapper.learner.demonstrations == ()


async def test_fps_switching_and_the_timer(tmp_path):
    path = tmp_path / "cd.jsonl"
    wrapper = make_session(mode="cd", seed=0, init_demos=0, record=path)
    app = TeachApp(wrapper, seed=0, start_card=False)  # a real timer; cd defaults to 2 fps as in the paper
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert app.fps == 2.0 and app._timer._interval == pytest.approx(0.5)
        await pilot.press("f")
        assert app.fps == 5.0 and app._timer._interval == pytest.approx(0.2)
        await pilot.press("f")
        assert app.fps == 2.0 and app._timer._interval == pytest.approx(0.5)
        await pilot.press("space")
    # the switches are in the recording as events (replays skip them)
    events = [r for r in read_recording(path).records if r["type"] == "fps"]
    assert [e["fps"] for e in events] == [5.0, 2.0]
    assert check_recording(path).mismatches == 0
    other = TeachApp(make_session(mode="cba", seed=0, init_demos=0, record=tmp_path / "x.jsonl"), fps=12.5,
                     ticking=False)
    async with other.run_test(size=MIN_SIZE) as pilot:
        assert other.fps == 12.5
        await pilot.press("f")
        assert other.fps == 5.0
    with pytest.raises(ValueError, match="fps must be a positive number"):
        TeachApp(make_session(mode="cba", seed=0, record=None), fps=0)


async def test_the_real_timer_ticks_frames(tmp_path):
    wrapper = make_session(mode="ce_m", seed=0, init_demos=3, record=tmp_path / "t.jsonl")
    app = TeachApp(wrapper, fps=50.0, seed=0)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause(0.2)
        assert app.frame == 0 and app.starting  # the start card: the road waits for the person
        await pilot.press("up")
        for _ in range(200):  # no timing assertion: the timer only has to tick, however busy the machine
            await pilot.pause(0.05)
            if app.frame >= 5:
                break
        assert app.frame >= 5
        assert len(app.tick_times) == app.frame


async def test_too_small_terminal_shows_a_message_and_waits(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=5)
    async with app.run_test(size=(60, 20)) as pilot:
        text = screen_text(app)
        assert "60x20" in text and "needs at least 80x24" in text
        await pilot.press("left")
        app.tick()
        assert app.frame == 0
        await pilot.resize_terminal(80, 24)
        assert "needs at least" not in screen_text(app)
        app.tick()
        assert app.frame == 1
        await pilot.resize_terminal(79, 24)
        assert "needs at least 80x24" in screen_text(app)


async def test_autonomy_knob_moves_and_is_recorded(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=3)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("plus")
        assert app.wrapper.learner.autonomy == pytest.approx(0.55)
        await pilot.press("minus", "minus", "minus")
        assert app.wrapper.learner.autonomy == pytest.approx(0.40)
        for _ in range(20):
            await pilot.press("plus")
        assert app.wrapper.learner.autonomy == 1.0
        app.tick()
        await pilot.pause(0)
        assert "never asks (knob 1.00)" in screen_text(app)
    assert read_recording(path).frames[-1]["autonomy"] == 1.0


async def test_help_screen_and_footer(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=3)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        text = screen_text(app)
        for word in ("Left", "Right", "Pause", "Eval", "Quit", "Keys"):
            assert word in text
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("left")
        app.tick()
        assert app.frame == 0  # the road waits behind the help
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)
        app.tick()
        assert app.frame == 1


async def test_retrain_runs_in_a_worker_while_frames_advance(tmp_path):
    app, path = make_app(tmp_path, "cd", init_demos=10)
    gate, started = threading.Event(), threading.Event()
    real = app.wrapper.learner.retrain
    ui_thread = threading.get_ident()

    def slow_retrain(*args, **kwargs):
        assert threading.get_ident() != ui_thread
        started.set()
        gate.wait(10)
        return real(*args, **kwargs)

    app.wrapper.learner.retrain = slow_retrain
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert await tick_until(app, pilot, lambda: started.is_set(), limit=60)
        frame = app.frame
        for _ in range(5):  # the retrain is blocked, yet frames go on
            app.tick()
        assert app.frame == frame + 5
        await pilot.pause(0)
        assert app.status_view().retraining and "(retraining)" in screen_text(app)
        gate.set()
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert app.retrains == 1 and app.wrapper.learner.trained_on >= 10


async def test_evaluate_key_shows_the_result(tmp_path):
    from wrappers.highway import evaluate

    path = tmp_path / "e.jsonl"
    wrapper = make_session(mode="cba", seed=0, init_demos=10, record=path)
    app = TeachApp(wrapper, seed=0, ticking=False, evaluate=evaluate, evaluate_steps=40)
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        await pilot.press("e")  # no policy yet: a notice that says why, no evaluation
        await pilot.pause()
        assert not app._evaluating and not isinstance(app.screen, EvaluationScreen)
        assert [n.message for n in app._notifications] == [
            "no policy to evaluate yet: the first model comes when the 10 initial demonstrations are in (1/10)"]
        await finish_initial_phase(app, pilot)
        await pilot.press("e")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert isinstance(app.screen, EvaluationScreen)
        result = app.screen.result
        assert len(result["lane_preference"]) == 5 and sum(result["lane_preference"]) == pytest.approx(1.0)
        assert "collisions" in screen_text(app)
        frame = app.frame
        app.tick()
        assert app.frame == frame  # the road waits while the result is shown
        await pilot.press("escape")
        app.tick()
        assert app.frame == frame + 1


async def test_evaluate_key_runs_the_segments_in_step_when_it_can(tmp_path):
    from functools import partial

    from wrappers.highway import evaluate_segments

    calls = []

    def batch(policy, steps):
        calls.append(steps)
        return evaluate_segments(policy, segments=2, steps=steps, batched=True)

    wrapper = make_session(mode="cba", seed=0, init_demos=10, record=tmp_path / "b.jsonl")
    app = TeachApp(wrapper, seed=0, ticking=False, evaluate=partial(evaluate_segments, segments=2),
                   evaluate_batch=batch, evaluate_steps=40, reference=lambda obs, info: 0)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        await pilot.press("e")
        await app.workers.wait_for_complete()
        await pilot.pause()
        result = app.screen.result
        learner, one_by_one = app.wrapper.learner, evaluate_segments(lambda o, i: app.wrapper.learner.act(o),
                                                                     segments=2, steps=40)
        assert calls == [40] and learner.trained_on >= 10
        assert {k: result[k] for k in one_by_one} == one_by_one
        # the reference (a plain policy(obs, info)) goes through evaluate, one segment after another
        assert result["reference"]["lane_preference"] == [0.0, 0.0, 1.0, 0.0, 0.0]


async def test_quit_leaves_a_complete_recording_that_replays(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=8)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        for _ in range(15):
            app.tick()
            if app.waiting:
                await pilot.press("up")
        frames = app.frame
        await pilot.press("q")
    rec = read_recording(path)
    assert len(rec.frames) == frames and not rec.truncated
    assert rec.header["mode"] == "cba" and rec.header["made_by"] == "tests/cbatui/test_app.py"
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches) == (frames, 0)


async def test_the_start_card_on_a_too_small_terminal_asks_for_a_larger_one(tmp_path):
    wrapper = make_session(mode="cba", seed=0, init_demos=5, record=tmp_path / "s.jsonl")
    app = TeachApp(wrapper, seed=0, ticking=False, start_card=True)
    async with app.run_test(size=(60, 20)) as pilot:
        text = screen_text(app)
        assert "60x20" in text and "needs at least 80x24" in text and "Press" not in text  # not a cut-off card
        await pilot.press("up", "enter")  # the card is hidden: its keys do not start the road
        assert app.starting and app.frame == 0
        await pilot.resize_terminal(80, 24)
        text = screen_text(app)
        assert "needs at least" not in text and "Press ← ↑ → to start" in text
        await pilot.resize_terminal(70, 24)
        assert "70x24" in screen_text(app)
        await pilot.resize_terminal(80, 24)
        await pilot.press("up")  # the card still starts the road
        assert not app.starting


async def test_ctrl_c_quits_as_q_does(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=5)
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        await pilot.press("ctrl+c")
        await pilot.pause()
    assert app.return_code == 0 and app.return_value == 1 and app._session_closed
    assert check_recording(path).mismatches == 0


@pytest.mark.parametrize("name", ["SIGHUP", "SIGTERM"])
async def test_a_closed_terminal_or_a_kill_quits_as_q_does(tmp_path, name):
    import os
    import signal

    if not hasattr(signal, name):
        pytest.skip(f"no {name} on this platform")
    sig = getattr(signal, name)
    app, path = make_app(tmp_path, "cba", init_demos=5)
    app._ticking = True  # as when run for real: the timer, and the signal handlers
    before = signal.getsignal(sig)
    try:
        async with app.run_test(size=MIN_SIZE) as pilot:
            await pilot.pause()
            # checked before sending: without the handler, the signal would end the test run itself
            assert signal.getsignal(sig) not in (signal.SIG_DFL, signal.SIG_IGN, None)
            os.kill(os.getpid(), sig)
            for _ in range(50):
                await pilot.pause(0.02)
                if app._session_closed:
                    break
        assert app._session_closed and app.return_code == 0
    finally:
        signal.signal(sig, before)
    assert check_recording(path).mismatches == 0
