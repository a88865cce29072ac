"""The teaching app as a person meets it (issue 12): the start card, help, the panel's words, undo,
the road's colours and shapes, the evaluation on the set of segments, and the player.

Each test drives a real session through Textual's Pilot (``run_test``, headless) and checks the
state a key must leave: the screen shown, what the screen says, what the learner and the recording
hold.
"""

from __future__ import annotations

import re

import pytest

from cbatui.app import HELP_ROWS, MIN_SIZE, TeachApp
from cbatui.session import make_session
from cbatui.widgets import HelpScreen, StartScreen
from wrappers.recording import read_recording
from wrappers.replay import check_recording

FORWARD, LEFT, RIGHT = 0, 1, 2
BOX_WIDTH = 74  # the modal boxes' text width at 80 columns


def make_app(tmp_path, mode="cba", *, init_demos=0, start_card=False, name=None, view=None, **options):
    path = tmp_path / (name or f"{mode}.jsonl")
    wrapper = make_session(mode=mode, seed=0, init_demos=init_demos, record=path, made_by="tests/cbatui/test_people.py",
                           **options)
    return TeachApp(wrapper, seed=0, ticking=False, start_card=start_card, view=view), path


def fits_unwrapped(widget, text):
    """The text fits its widget: no line longer than the box, and no line wrapped (the widget is
    exactly as tall as the text has lines)."""
    lines = text.splitlines()
    return max(map(len, lines)) <= BOX_WIDTH and widget.size.height == len(lines)


# -- 1. the start card --------------------------------------------------------------------------

async def test_the_app_opens_paused_on_the_start_card_and_the_first_key_starts(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=300, start_card=True)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert isinstance(app.screen, StartScreen) and app.starting
        text = app.screen_text()
        for words in ("First you drive alone for 300 demonstrations", "a lane change takes 3 frames",
                      "asks: press ← ↑ →", "corrects the", "Press ← ↑ → to start"):
            assert words in " ".join(text.split()), words
        assert str(path.resolve()) in text.replace("\n", "")  # where the recording goes, absolute
        assert fits_unwrapped(app.screen.query_one("#start-text"), app.start_text())
        for _ in range(3):  # the road waits for the person
            app.tick()
        assert app.frame == 0 and app.wrapper.learner.demonstrations == ()
        await pilot.press("space", "e")  # neither pauses nor evaluates behind the card
        assert not app.paused and not app._evaluating
        await pilot.press("left")
        assert not isinstance(app.screen, StartScreen) and not app.starting
        app.tick()
        demo = app.wrapper.learner.demonstrations[-1]
        assert (app.frame, demo.source, demo.action) == (1, "initial", LEFT)  # the starting key was the input
    assert check_recording(path).mismatches == 0


async def test_past_the_initial_phase_the_starting_key_only_starts_the_road(tmp_path):
    # as with --init-from or --resume: the agent decides from the first frame, and the person has
    # not seen that frame's road behind the card, so its key must not correct (or answer) anything
    import numpy as np

    app, path = make_app(tmp_path, "cba", init_demos=3, start_card=True)
    rng = np.random.default_rng(0)
    states = np.c_[rng.integers(0, 5, 40), rng.uniform(-25, 25, (40, 3))]
    app.wrapper.learner.fit(states, np.zeros(40, dtype=int))  # the three "initial" ones are in
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert not app.initial_phase and app.starting
        await pilot.press("left")
        assert not app.starting
        app.tick()
        counts = app.wrapper.learner.demonstration_counts()
        assert app.frame == 1 and counts["corrective"] == 0 and counts["requested"] == 0
        assert app.wrapper.learner.demonstrations[-1].source == "initial"  # nothing new from the key
    assert check_recording(path).mismatches == 0


async def test_with_no_model_yet_the_starting_key_answers_the_first_request(tmp_path):
    # --init-demos 0 (every other env's default): the agent has nothing to decide with and asks on
    # the first frame, so the key that starts the road is that answer, not lost
    app, path = make_app(tmp_path, "cba", init_demos=0, start_card=True)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert not app.initial_phase and app.wrapper.learner.trained_on == 0
        await pilot.press("left")
        app.tick()
        demos = app.wrapper.learner.demonstrations
        assert app.frame == 1 and [(d.source, d.action) for d in demos] == [("requested", LEFT)]
    assert check_recording(path).mismatches == 0


async def test_the_wait_counts_seconds_across_a_change_of_frame_rate(tmp_path):
    app, _ = make_app(tmp_path, "ce_m", init_demos=0)  # nothing learned: the agent asks at once
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(10):  # 2 s at 5 fps
            app.tick()
        assert app.waiting and panel(app)[-1] == "the road waits for your answer · 2 s"
        await pilot.press("f")  # 2 fps: the 2 s waited stay 2 s (the frames read as 5 s before)
        for _ in range(2):  # a second more at 2 fps
            app.tick()
        assert app.fps == 2.0 and panel(app)[-1] == "the road waits for your answer · 3 s"
        for _ in range(4):
            app.tick()
        assert panel(app)[-1] == "the road waits for your answer · 5 s"


async def test_a_key_while_paused_says_that_space_resumes_first(tmp_path):
    app, _ = make_app(tmp_path, "ce_m", init_demos=0)  # nothing learned: the agent asks at once
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        assert app.waiting
        await pilot.press("space", "left")
        assert app.paused and panel(app)[-1] == "paused: space resumes, then the key counts"
        await pilot.press("space")
        app.tick()
        assert app.waiting and app.wrapper.learner.demonstrations == ()  # the key was not kept


async def test_enter_starts_without_a_key_and_help_over_the_card_holds_it(tmp_path):
    app, path = make_app(tmp_path, "ce_m", init_demos=5, start_card=True)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert "keys are ignored" in " ".join(app.screen_text().split())  # ce_m takes no corrections
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("left")  # help is open: the key does not start the road
        await pilot.press("escape")
        assert isinstance(app.screen, StartScreen) and app.starting
        await pilot.press("enter")
        assert not app.starting
        app.tick()
        assert app.wrapper.learner.demonstrations[-1].action == FORWARD  # no key: keep the lane


async def test_a_recording_path_with_brackets_shows_as_it_is(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=5, start_card=True, name="[b]run[/b][1].jsonl")
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.pause()
        assert str(path.resolve()) in app.screen_text().replace("\n", "")  # no markup taken from the path
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        assert str(path.resolve()) in "".join(app.screen_text().split())  # help wraps and indents long paths


async def test_q_on_the_start_card_quits_with_an_empty_recording(tmp_path):
    app, path = make_app(tmp_path, "tg", init_demos=5, start_card=True)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert "whenever you want to show it" in " ".join(app.screen_text().split())
        await pilot.press("q")
    assert app.return_code == 0 and app.frame == 0
    assert read_recording(path).frames == []


async def test_a_timed_app_opens_on_the_card_by_default(tmp_path):
    wrapper = make_session(mode="cd", seed=0, init_demos=10, record=tmp_path / "t.jsonl")
    app = TeachApp(wrapper, fps=50.0, seed=0)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause(0.2)
        assert isinstance(app.screen, StartScreen) and app.frame == 0
        await pilot.press("up")
        for _ in range(100):
            await pilot.pause(0.05)
            if app.frame >= 3:
                break
        assert app.frame >= 3


# -- 2. help and the recording's path ----------------------------------------------------------------

@pytest.mark.parametrize("mode", ["cba", "cd", "tg", "ce_s"])
async def test_help_fits_80x24_unwrapped_and_says_what_keys_mean(tmp_path, mode):
    deep = tmp_path / ("a-rather-long-folder-name-for-recordings" * 2)
    app, path = make_app(deep, mode, init_demos=300)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        text = app.help_text()
        lines = text.splitlines()
        assert len(lines) <= HELP_ROWS
        widget = app.screen.query_one("#help-text")
        assert fits_unwrapped(widget, text)
        assert widget.region.bottom <= MIN_SIZE[1] and widget.region.y >= 0  # all of it on the screen
        flat = " ".join(text.split())
        assert "First 300 demonstrations: you drive alone" in flat
        assert "".join(line.strip() for line in lines[lines.index("Recording (every frame, one line at a time):") + 1:]) \
            == str(path.resolve())
        meaning = {"cba": "a key corrects the choice it just made", "cd": "a key corrects the choice it just made",
                   "tg": "a key is a demonstration", "ce_s": "keys are ignored"}[mode]
        assert meaning in flat
        assert ("When the agent asks" in flat) == (mode != "tg" and mode != "cd")
        assert "v      view: what the agent senses (one car a lane, noisy) or the road" in text


def _one_frame(self, *a, **k):
    self.wrapper.step(None)
    self.frame = 1


def test_quit_prints_the_recording_path_absolute_and_how_to_replay_it(tmp_path, monkeypatch, capsys):
    from cbatui.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(TeachApp, "run", _one_frame)
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    assert main(["teach", "--record", "sub/rel.jsonl"]) == 0
    path = (tmp_path / "sub" / "rel.jsonl").resolve()
    first, second, third = capsys.readouterr().out.strip().splitlines()
    assert first == f"cbatui: 1 frame; recording in {path}"
    assert second == f"replay it (--check re-runs it headless): cbatui replay {path}"
    assert third == f"go on teaching: cbatui teach --resume {path}"


def test_the_quit_line_quotes_a_path_a_shell_would_split(tmp_path, monkeypatch, capsys):
    import shlex

    from cbatui.cli import main

    monkeypatch.setattr(TeachApp, "run", _one_frame)
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    path = tmp_path / "my run.jsonl"
    assert main(["teach", "--record", str(path)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert shlex.split(lines[2]) == ["go", "on", "teaching:", "cbatui", "teach", "--resume", str(path.resolve())]


def test_quit_on_the_start_card_leaves_no_recording(tmp_path, monkeypatch, capsys):
    from cbatui.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(TeachApp, "run", lambda self, *a, **k: None)
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    assert main(["teach", "--record", "card.jsonl"]) == 0
    assert capsys.readouterr().out.strip() == "cbatui: quit before the first frame; nothing recorded"
    assert not (tmp_path / "card.jsonl").exists()
    # the default path is free again for the next session (no "-2" for a session that never ran)
    assert main(["teach"]) == 0 and not (tmp_path / "recordings").exists()
    (tmp_path / "recordings").mkdir()
    (tmp_path / "recordings" / "mine.txt").write_text("a file of the person's")
    assert main(["teach"]) == 0 and [p.name for p in (tmp_path / "recordings").iterdir()] == ["mine.txt"]
    # a file that was there before is the person's, even if empty; folders made for a new one go too
    (tmp_path / "empty.jsonl").write_text("")
    assert main(["teach", "--record", "empty.jsonl"]) == 0 and (tmp_path / "empty.jsonl").exists()
    assert main(["teach", "--record", "new/deep/x.jsonl"]) == 0 and not (tmp_path / "new").exists()


def test_an_existing_record_path_names_the_command_that_continues_it(tmp_path, monkeypatch, capsys):
    from cbatui.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(TeachApp, "run", _one_frame)
    monkeypatch.setattr("cbatui.cmd_teach.require_terminal", lambda *a, **k: None)  # as in a terminal
    assert main(["teach", "--record", "s.jsonl"]) == 0
    before = (tmp_path / "s.jsonl").read_bytes()
    capsys.readouterr()
    assert main(["teach", "--record", "s.jsonl"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("cbatui: error: s.jsonl already exists; choose another --record path, or continue that session: "
                   "cbatui teach --resume s.jsonl")
    assert (tmp_path / "s.jsonl").read_bytes() == before  # nothing lost


# -- 3. plain words in the panel ---------------------------------------------------------------------

async def tick_until(app, pilot, predicate, limit=400):
    for _ in range(limit):
        if predicate():
            return True
        app.tick()
        await pilot.pause(0)
    return predicate()


async def finish_initial_phase(app, pilot):
    assert await tick_until(app, pilot, lambda: not app.initial_phase)
    app._maybe_retrain()
    await app.workers.wait_for_complete()
    await pilot.pause()


def panel(app) -> list[str]:
    from cbatui.widgets import status_lines

    return status_lines(app.status_view())


async def test_the_initial_phase_counts_demonstrations_and_a_blocked_move_is_flagged(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=20)
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(2):  # two lane changes left: centre -> L -> LS
            await pilot.press("left")
            app.tick()
            assert await tick_until(app, pilot, lambda: app.info["action_complete"])
        assert app.info["lane"] == 0
        words = panel(app)[1]
        assert app.frame > 2 and words.startswith("initial demonstrations 2/20: you drive (← ↑ →)")
        assert "a lane change counts once" in words
        await pilot.press("left")  # off the road
        app.tick()
        await pilot.pause(0)
        assert app.info["blocked"] and app.info["lane"] == 0
        assert "BLOCKED: your ← left leads off the road (no lane left of LS)" in app.screen_text()
        assert "BLOCKED" in app.screen_text()
        for _ in range(11):  # the flag fades after 2 s of road
            app.tick()
        assert "BLOCKED" not in panel(app)[-1]
        lanes = app.query_one("#road").render().plain.splitlines()
        assert [line[:2] for line in lanes[1:10:2]] == ["LS", "L ", "C ", "R ", "RS"]
        assert panel(app)[5].startswith("lanes LS ") and " · RS " in panel(app)[5]


async def test_an_ask_says_which_test_failed(tmp_path):
    from cbatui.scripted import ScriptedKeys
    from wrappers.highway import FeatureDriver

    app, path = make_app(tmp_path, "cba", init_demos=60)
    keys = ScriptedKeys(FeatureDriver(), method="cba")
    seen = set()
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(400):
            if app.waiting:
                d = app.last_decision
                words = panel(app)[1]
                reason = {(False, True): "unsure here", (True, False): "nothing like this in what you showed me",
                          (False, False): "unsure, and nothing like this"}[(d.confident, d.familiar)]
                assert words.startswith(f"agent asks for help: {reason}"), (words, d)
                seen.add((d.confident, d.familiar))
                line = panel(app)[4]
                assert line.count("✗") == (not d.confident) + (not d.familiar)
            key = keys.key(app)
            if key is not None:
                app.simulate_key(key)
                await pilot.pause(0)
            app.tick()
            await pilot.pause(0)
            if app.retrain_due or app._retraining:
                await app.workers.wait_for_complete()
        assert seen, "the agent never asked"


@pytest.mark.parametrize("mode", ["cd", "tg"])
async def test_modes_that_never_ask_show_no_confidence_numbers_nor_knob(tmp_path, mode):
    app, path = make_app(tmp_path, mode, init_demos=12)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        for _ in range(5):
            app.tick()
        await pilot.pause(0)
        body = "\n".join(panel(app))
        assert "confidence" not in body and "distance" not in body and "knob" not in body
        assert "asks" not in body and "acted alone" not in body
        counts = panel(app)[2]
        assert ("corrections" in counts) == (mode == "cd") and ("shown" in counts) == (mode == "tg")
        assert "answers" not in counts  # nothing is requested in a mode that never asks


async def test_the_knob_in_words(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=3)
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert "asks as learned" in panel(app)[0]
        await pilot.press("plus")
        assert "asks less (knob 0.55)" in panel(app)[0] and "the agent asks less" in panel(app)[-1]
        await pilot.press("minus", "minus")
        assert "asks more (knob 0.45)" in panel(app)[0]


# -- 4. undo -----------------------------------------------------------------------------------------

async def undo(app, pilot, key="u"):
    await pilot.press(key)
    await app.workers.wait_for_complete()
    await pilot.pause()


async def test_undo_takes_back_a_wrong_answer_and_the_recording_replays(tmp_path):
    from cbatui.cli import main

    app, path = make_app(tmp_path, "cba", init_demos=20, retrain_every=1)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await undo(app, pilot)
        assert panel(app)[-1] == "nothing to take back: undo reaches only what you gave since this session began"
        await finish_initial_phase(app, pilot)
        assert await tick_until(app, pilot, lambda: app.waiting)
        await pilot.press("left")  # a wrong answer
        app.tick()
        await app.workers.wait_for_complete()
        before = app.wrapper.learner.demonstrations
        assert before[-1].source == "requested" and app.wrapper.learner.trained_on == len(before)
        await undo(app, pilot, "backspace")
        after = app.wrapper.learner.demonstrations
        assert after == before[:-1] and app.undos == 1
        assert app.wrapper.learner.trained_on == len(after)  # the model no longer holds the wrong label
        assert "took back an answer: ← left" in panel(app)[-1]
        for _ in range(30):  # teaching goes on
            app.tick()
            if app.waiting:
                await pilot.press("up")
            await app.workers.wait_for_complete()
        await undo(app, pilot)
        frames = app.frame
        await pilot.press("q")
    rec = read_recording(path)
    assert [r["type"] for r in rec.records].count("withdraw") == 2
    result = check_recording(path)
    assert (result.frames_checked, result.mismatches) == (frames, 0), result.detail
    assert main(["replay", "--check", str(path)]) == 0


async def test_undo_of_a_correction_and_of_an_initial_demonstration(tmp_path):
    app, path = make_app(tmp_path, "cd", init_demos=8)
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        app.tick()
        await undo(app, pilot)  # in the initial phase: the start needs one more
        assert app.wrapper.learner.demonstration_counts()["initial"] == 1 and app.initial_phase
        await finish_initial_phase(app, pilot)
        assert app.wrapper.learner.demonstration_counts()["initial"] == 8
        assert await tick_until(app, pilot, lambda: app.last_cba.get("source") == "agent" and
                                app.info["action_complete"])
        await pilot.press("right")
        app.tick()
        assert app.last_cba["counted_as"] == "corrective"
        n = len(app.wrapper.learner.demonstrations)
        await undo(app, pilot)
        assert len(app.wrapper.learner.demonstrations) == n - 1
        assert app.wrapper.learner.demonstration_counts()["corrective"] == 0
        assert "took back a correction: → right" in panel(app)[-1]
        app.tick()
    assert check_recording(path).mismatches == 0


async def test_undo_waits_for_a_retrain_in_progress_and_frames_wait_for_it(tmp_path):
    import threading

    app, path = make_app(tmp_path, "cd", init_demos=10)
    gate, started = threading.Event(), threading.Event()
    real = app.wrapper.learner.retrain

    def slow_retrain(*args, **kwargs):
        started.set()
        gate.wait(10)
        return real(*args, **kwargs)

    app.wrapper.learner.retrain = slow_retrain
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert await tick_until(app, pilot, lambda: started.is_set(), limit=60)
        n, frame = len(app.wrapper.learner.demonstrations), app.frame
        await pilot.press("u")
        for _ in range(3):
            app.tick()
        assert app.frame == frame and len(app.wrapper.learner.demonstrations) == n  # waits for the retrain
        assert panel(app)[1].startswith("taking your last demonstration back")
        app.wrapper.learner.retrain = real
        gate.set()
        for _ in range(50):
            await app.workers.wait_for_complete()
            await pilot.pause(0.02)
            if not app._undoing:
                break
        assert len(app.wrapper.learner.demonstrations) == n - 1
        assert app.wrapper.learner.trained_on <= n - 1  # the finished retrain's model was replaced
        app.tick()
        assert app.frame == frame + 1
    assert check_recording(path).mismatches == 0


# -- 5. colour and shapes on the road -----------------------------------------------------------------

def _no_stray_brackets(row: str) -> bool:
    """Every car on a lane row is whole ``[==]`` or marked as cut (``«=]``, ``[=»``); a car under the
    agent (they overlap: contact) shows around the agent's glyph and is left out."""
    import re

    cars = re.sub(r"[\[=\]]*(\[@@>|\[\*\*>)[\[=\]]*", " ", row)
    for joined, apart in (("][", "] ["), ("«[", "« ["), ("]»", "] »")):  # neighbours, one piece each
        cars = cars.replace(joined, apart)
    pieces = re.findall(r"[\[\]=«»]+", cars)
    return all(re.fullmatch(r"(\[|«)=*(\]|»)|«", p) or p == "»" for p in pieces)


def test_cars_cut_by_the_edges_are_marked_never_stray_brackets():
    import numpy as np

    from cbatui.road import road_text
    from wrappers.highway import RoadView, render_road

    rng = np.random.default_rng(0)
    cut = {"«": 0, "»": 0}
    for _ in range(400):
        cars = tuple((int(rng.integers(1, 4)), float(rng.uniform(-22.0, 90.0))) for _ in range(6))
        raw = render_road(RoadView(ego_lateral=float(rng.choice([0.0, 1.0, 2.0, 3.0, 4.0])), cars=cars))
        lines = road_text("\n".join(raw)).plain.splitlines()
        for lane in (1, 2, 3):
            row = lines[1 + 2 * lane][2:]
            assert _no_stray_brackets(row), (raw[1 + 2 * lane], row)
            cut["«"] += row.startswith("«")
            cut["»"] += row.endswith("»")
        assert [line[:2] for line in lines[1:10:2]] == ["LS", "L ", "C ", "R ", "RS"]
    assert cut["«"] > 10 and cut["»"] > 10  # both edges were met


def _marks(style):
    """What of a style survives NO_COLOR: its bold, reverse and underline."""
    return (bool(style.bold), bool(style.reverse), bool(style.underline))


@pytest.mark.parametrize("no_color", [False, True])
async def test_agent_cars_contact_and_shoulders_are_styled_apart_with_and_without_colour(tmp_path, monkeypatch,
                                                                                          no_color):
    from cbatui.road import ROAD_STYLES, road_text
    from wrappers.highway import RoadView, render_road

    if no_color:
        monkeypatch.setenv("NO_COLOR", "1")
    app, path = make_app(tmp_path, "cba", init_demos=20)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert app.no_color == no_color
        road = app.query_one("#road")
        styles = {name: road.get_component_rich_style(name, partial=True) for name in ROAD_STYLES}
        agent, car, contact = styles["road--agent"], styles["road--car"], styles["road--contact"]
        # the shapes alone tell them apart, colour or not: reverse / bold / reverse + underline
        assert len({_marks(agent), _marks(car), _marks(contact), _marks(styles["road--shoulder"])}) == 4
        if not no_color:
            assert len({agent.color, car.color, contact.color}) == 3 and styles["road--shoulder"].bgcolor
        # what the view shows: the agent's glyph in the agent's style, the cars in theirs
        def shown_as(text, glyph, style):
            at = text.plain.index(glyph)
            rich = [getattr(s.style, "rich_style", s.style) for s in text.spans if s.start <= at < s.end]
            return any(r == style for r in rich)

        text = road.render()
        assert shown_as(text, "[@@>", agent) and shown_as(text, "[==]", car)
        hit = road_text("\n".join(render_road(RoadView(ego_lateral=2.0, cars=((2, 1.0),), collision=True))),
                        styles)
        assert shown_as(hit, "[**>", contact)


# -- 6. e: the set of segments, the teacher beside -----------------------------------------------------

async def test_e_evaluates_on_the_segments_in_a_worker_beside_the_teacher(tmp_path):
    import threading
    from functools import partial

    from cbatui.widgets import EvaluationScreen
    from wrappers.highway import FeatureDriver, evaluate_segments

    gate, calls = threading.Event(), []
    driver = FeatureDriver()

    def teacher(obs, info):
        if not calls:
            gate.wait(10)  # the first step of the teacher's run waits: the evaluation is still running
        calls.append(1)
        return driver(obs, info)

    path = tmp_path / "e.jsonl"
    wrapper = make_session(mode="cba", seed=0, init_demos=12, record=path)
    app = TeachApp(wrapper, seed=0, ticking=False, evaluate=partial(evaluate_segments, segments=2), evaluate_steps=40,
                   reference=teacher, reference_name="teacher (FeatureDriver)")
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        await pilot.press("e")
        await pilot.pause(0.05)
        assert app._evaluating and panel(app)[1].startswith("evaluating")
        frame = app.frame
        app.tick()
        assert app.frame == frame  # the road waits
        await pilot.press("plus")  # the UI is not frozen: keys are handled while the worker runs
        assert "asks less" in panel(app)[0]
        gate.set()
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert isinstance(app.screen, EvaluationScreen)
        result = app.screen.result
        assert result["segments"] == 2 and len(result["per_segment"]) == 2
        expect = evaluate_segments(FeatureDriver(), segments=2, steps=40)
        ref = result["reference"]
        assert ref["name"] == "teacher (FeatureDriver)"
        assert ref["collision_percent"] == expect["collision_percent"] and ref["lane_preference"] == \
            expect["lane_preference"]
        text = app.screen_text()
        assert "Evaluation on 2 road segments of 40 timesteps" in text and "teacher (FeatureDriver)" in text
        low, high = result["collision_ci95"]
        assert f"{result['collision_percent']:.2f}% [{low:.2f}, {high:.2f}]" in text
        assert "touching a car; mean [95% interval]" in text  # shown, not taken for markup
        assert all(f"lane {name}" in text for name in ("LS", "L ", "C ", "R ", "RS"))
        assert max(map(len, app.screen.query_one("#eval-text").render().plain.splitlines())) <= BOX_WIDTH
        await pilot.press("escape")
        n = len(calls)
        await pilot.press("e")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert isinstance(app.screen, EvaluationScreen) and len(calls) == n  # the teacher is evaluated once


def test_teach_wires_e_to_the_segments_and_the_feature_driver(tmp_path):
    from cbatui.cli import build_parser
    from cbatui.cmd_teach import build_app
    from wrappers.highway import FeatureDriver

    args = build_parser().parse_args(["teach", "--record", str(tmp_path / "w.jsonl"), "--eval-segments", "3"])
    app, _ = build_app(args, ticking=False)
    assert isinstance(app._reference, FeatureDriver)
    assert app._evaluate.keywords == {"segments": 3, "config": {"features": "ahead"}}  # the app's features
    app.wrapper.close()


async def test_e_judges_on_the_session_s_own_road_settings_also_when_resumed(tmp_path):
    """``--env-kwargs '{"features": "ahead"}'``: the segments of ``e`` (and the teacher beside the
    policy) are driven with the session's features, not the default ones; a resumed session
    takes them from its recording."""
    from cbatui.cli import build_parser
    from cbatui.cmd_teach import build_app

    path = tmp_path / "a.jsonl"
    args = build_parser().parse_args(["teach", "--record", str(path), "--eval-segments", "2",
                                      "--env-kwargs", '{"features": "ahead"}', "--init-demos", "3"])
    app, _ = build_app(args, ticking=False)
    assert app.wrapper.env.unwrapped.config["features"] == "ahead"
    for evaluate in (app._evaluate, app._evaluate_batch):
        assert evaluate.keywords["config"] == {"features": "ahead"}
    from cbatui.scripted import SimulatedPerson
    from wrappers.highway import FeatureDriver

    person = SimulatedPerson(FeatureDriver())  # counts the cars as the app's env does
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(5):
            app.tick()
            person.observe(app)
        await pilot.press("q")
    assert person.features == "ahead"
    assert read_recording(path).header["env"]["kwargs"] == {"features": "ahead"}
    args = build_parser().parse_args(["teach", "--resume", str(path)])
    app, _ = build_app(args, ticking=False)
    async with app.run_test(size=MIN_SIZE) as pilot:
        assert app.wrapper.env.unwrapped.config["features"] == "ahead"
        assert app._evaluate.keywords["config"] == {"features": "ahead"}
        await pilot.press("q")


# -- 7. the player -------------------------------------------------------------------------------------

async def test_the_player_shows_keys_frames_of_total_skips_frozen_frames_and_never_prompts(tmp_path):
    from cbatui.replay_app import FROZEN_SECONDS, ReplayApp
    from wrappers.replay import Replay

    app, path = make_app(tmp_path, "cba", init_demos=10, retrain_every=10)  # asks often enough within 200 frames
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("left")
        app.tick()
        await finish_initial_phase(app, pilot)
        answered = 0
        for _ in range(200):
            app.tick()
            await pilot.pause(0)
            if app.waiting and app.frame % 3 == 0:
                await pilot.press("right")
                answered += 1
                if answered == 2:
                    app.tick()
                    await undo(app, pilot)
            if app.retrain_due:
                await app.workers.wait_for_complete()
            if answered >= 4:
                break
        live = app.wrapper.learner.demonstration_counts()
        await pilot.press("q")
    frames = read_recording(path).frames
    waiting = [f["frame"] for f in frames if f["counted_as"] == "waiting"]
    assert waiting and answered >= 4
    player = ReplayApp(Replay(path, render_mode="ansi"), ticking=False)
    names = {0: "↑ forward", 1: "← left", 2: "→ right"}
    async with player.run_test(size=MIN_SIZE) as pilot:
        seen_undo = seen_wait = seen_choice = False
        while player.step():
            await pilot.pause(0)
            rec = player.last_step.record
            lines = panel(player)
            assert lines[0].startswith(f"CBA replay · x1 · frame {player.frames} of {len(frames)}")
            assert "fps" not in lines[0]
            undone = any(e["type"] == "withdraw" for e in player.last_step.events)
            key = "no key" if rec["key"] is None else names[rec["key"]]
            want = ("u undo then " + key if key != "no key" else "u undo") if undone else key
            assert player.pressed == want and lines[1].startswith(f"pressed: {want}")
            seen_undo |= undone
            if rec["source"] in ("agent", "correction") and rec["action"] is not None:  # what the agent did
                assert lines[1].endswith(f"· agent chose {names[rec['action']]}")
                seen_choice = True
            else:
                assert "agent chose" not in lines[1]
            assert len(lines[1]) <= 80
            assert "Press " not in lines[1] and "to show it" not in lines[1]  # no teaching prompt
            if rec["counted_as"] == "waiting":
                seen_wait = True
                assert "the agent asked here" in lines[1]
            nxt = frames[player.frames] if player.frames < len(frames) else None
            frozen = nxt is not None and nxt["counted_as"] == "waiting"
            assert player.next_delay == (FROZEN_SECONDS if frozen else player.interval)
        assert seen_undo and seen_wait and seen_choice and player.mismatches == 0
        # the counts are the session's, the undone answer taken back (they were counted off the frames)
        counted = sum(1 for f in frames if f["counted_as"] == "requested")
        assert player.status_view().counts == live and live["requested"] == counted - 1
        await pilot.press("plus")
        assert panel(player)[0].startswith("CBA replay · x2 ")


async def test_on_a_correction_frame_the_player_shows_the_key_beside_the_choice_it_corrects():
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    names = {0: "↑ forward", 1: "← left", 2: "→ right"}
    player = ReplayApp(Replay("recordings/sample-cba.jsonl", render_mode="ansi"), ticking=False)
    seen = 0
    async with player.run_test(size=MIN_SIZE) as pilot:
        while player.step() and seen < 3:
            rec = player.last_step.record
            if rec["source"] == "correction":
                await pilot.pause(0)
                line = panel(player)[1]
                assert line.startswith(f"pressed: {names[rec['key']]}") and line.endswith(
                    f"· agent chose {names[rec['action']]}"), line
                seen += 1
    assert seen == 3


def test_the_player_s_phase_line_names_the_agent_s_choice_and_fits_80_columns_paused_too():
    from cbatui.widgets import StatusView, status_lines

    for phase in ("replay", "replay-paused"):
        line = status_lines(StatusView(method="cba", fps=5.0, frame=9, phase=phase, speed=1.0, total=20,
                                       pressed="no key", agent_choice="→ right"))[1]
        assert line.endswith("· agent chose → right") and len(line) <= 80, line
    line = status_lines(StatusView(method="cba", fps=5.0, frame=9, phase="replay-paused", speed=1.0, pressed="no key"))[1]
    assert "space plays" in line and "chose" not in line  # no choice: the hint stays


async def test_the_player_paces_frames_by_deadline_so_the_time_a_frame_takes_does_not_add_up(monkeypatch):
    """Each frame is due one delay after the previous one was due, not after it was drawn; a frame
    that comes more than a whole delay late is shown its whole delay (the lost time is dropped, not
    made up); a pause, the help or a speed change start the pace again from now."""
    import cbatui.replay_app as replay_app
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    clock = [100.0]
    monkeypatch.setattr(replay_app.time, "perf_counter", lambda: clock[0])
    player = ReplayApp(Replay("recordings/sample-cba.jsonl", render_mode="ansi"), speed=4.0, ticking=False)
    async with player.run_test(size=MIN_SIZE):
        asked, drawn = [], []
        monkeypatch.setattr(player, "set_timer", lambda delay, callback, name=None: asked.append(delay))
        monkeypatch.setattr(player, "_next_frozen", lambda: False)  # every frame a moving one
        step_takes = [0.0]

        def step():  # drawing a frame takes step_takes[0] seconds
            drawn.append(clock[0])
            clock[0] += step_takes[0]
            return True

        monkeypatch.setattr(player, "step", step)
        d = player.interval
        assert d == pytest.approx(0.05)
        player._start_timer()                         # due at 100.05
        clock[0] = 100.05
        step_takes[0] = 0.012                         # each frame takes 12 ms to draw
        player._tick()
        assert asked[-1] == pytest.approx(d - 0.012)  # the next is due at 100.10, not 100.112
        clock[0] = 100.10
        step_takes[0] = 0.2                           # a fit: the frame is done 150 ms after the next was due
        player._tick()
        assert asked[-1] == pytest.approx(d)          # so that frame stays a whole delay, from now
        clock[0] += d
        step_takes[0] = 0.0
        player._tick()
        assert asked[-1] == pytest.approx(d) and len(drawn) == 3
        player.paused = True                          # paused: no frame, the pace starts again from now
        clock[0] += 0.5
        player._tick()
        assert len(drawn) == 3 and asked[-1] == pytest.approx(d)
        player.paused = False
        clock[0] += d + 0.003                         # the paused tick's timer, due a delay after it, fires 3 ms late
        player._tick()
        assert len(drawn) == 4 and asked[-1] == pytest.approx(d - 0.003)  # on pace from the paused tick's due time
        player._modal = True                          # the help screen: the same
        player._tick()
        assert len(drawn) == 4 and asked[-1] == pytest.approx(d)


# -- 9. the simulated person of bench/teaching.py ---------------------------------------------------------

def test_the_person_reads_the_distances_off_the_road_to_the_view_s_resolution():
    import gymnasium as gym

    import wrappers  # noqa: F401 - registers the highway
    from cbatui.road import road_text
    from cbatui.scripted import read_road
    from wrappers.highway import FeatureDriver

    env = gym.make("cba/PaperHighway-v0", render_mode="ansi")
    obs, info = env.reset(seed=5)
    driver, checked = FeatureDriver(), 0
    for _ in range(600):
        lane, features, on_lane = read_road(road_text(env.render()).plain)
        assert on_lane == info["action_complete"] or not info["action_complete"]
        if info["action_complete"]:
            true = info["true_features"].tolist()
            assert lane == true[0]
            view = env.unwrapped.road_view()
            for k, d in enumerate(true[1:], start=1):
                others = sorted(abs(dx) / 2.5 for ln, dx in view.cars if ln == k)
                # the nearest car in view (6 units behind to 25 ahead) and not tied with a second one
                if -5.5 <= d <= 24.5 and (len(others) < 2 or others[1] - others[0] > 1.0):
                    assert abs(features[k] - d) <= 0.5 + 1e-6, (k, true, features)
                    checked += 1
        action = driver(obs, info) if info["action_complete"] else 0
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            obs, info = env.reset()
    assert checked > 300


def test_with_the_features_ahead_the_person_reads_the_env_s_ahead_features_off_the_road():
    """``features="ahead"``: the person counts, as the env does, only the cars not wholly behind."""
    import gymnasium as gym

    import wrappers  # noqa: F401 - registers the highway
    from cbatui.road import road_text
    from cbatui.scripted import SimulatedPerson, read_road
    from wrappers.highway import FeatureDriver

    with pytest.raises(ValueError, match="features must be 'nearest' or 'ahead', got 'all'"):
        read_road("", features="all")
    with pytest.raises(ValueError, match="features must be 'nearest' or 'ahead', got 'all'"):
        SimulatedPerson(FeatureDriver(), features="all")
    from wrappers.highway import RoadView, render_road

    def reads(cars):
        return read_road(road_text("\n".join(render_road(RoadView(ego_lateral=2.0, cars=cars)))).plain,
                         features="ahead")[1]

    assert reads(((1, -4.0), (1, 20.0))) == [2.0, -1.5, 25.0, 25.0]  # alongside: counted
    assert reads(((1, -6.0), (1, 20.0)))[1] == 8.0  # wholly behind: the car ahead
    # the view's half unit: a car alongside by less than 0.6 m is drawn 2 units behind and read as
    # behind (the env counts it: -4.7 m is -1.88 units), the band `read_road` documents
    assert reads(((1, -4.7), (1, 20.0)))[1] == 8.0
    env = gym.make("cba/PaperHighway-v0", render_mode="ansi", features="ahead")
    obs, info = env.reset(seed=5)
    driver, checked, behind = FeatureDriver(), 0, 0
    for _ in range(600):
        lane, features, on_lane = read_road(road_text(env.render()).plain, features="ahead")
        if info["action_complete"]:
            true = info["true_features"].tolist()
            view = env.unwrapped.road_view()
            for k, d in enumerate(true[1:], start=1):
                behind += any(dx / 2.5 <= -2.5 and abs(dx) / 2.5 < abs(d) for ln, dx in view.cars if ln == k)
                others = sorted(abs(dx) / 2.5 for ln, dx in view.cars if ln == k and dx / 2.5 > -2.0)
                edge = any(abs(dx / 2.5 + 2.0) <= 0.5 for ln, dx in view.cars if ln == k)  # behind or alongside?
                if d <= 24.5 and not edge and (len(others) < 2 or others[1] - others[0] > 1.0):
                    assert abs(features[k] - d) <= 0.5 + 1e-6, (k, true, features)
                    checked += 1
        obs, _, terminated, truncated, info = env.step(driver(obs, info) if info["action_complete"] else 0)
    assert checked > 300 and behind > 10  # and nearer cars behind were there to be left out


async def test_the_simulated_person_teaches_through_the_screen(tmp_path):
    from cbatui.scripted import PersonModel, SimulatedPerson
    from wrappers.highway import FeatureDriver

    # the road view: the person reads every car (the sensed view's reading has a test of its own)
    app, path = make_app(tmp_path, "cba", init_demos=40, start_card=True, view="road")
    person = SimulatedPerson(FeatureDriver(), model=PersonModel(wrong_key=0.2), seed=1, method="cba")
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        await pilot.press("up")
        waited = []
        for _ in range(500):
            key = person.key_before_tick()
            if key is not None:
                app.simulate_key(key)
                await pilot.pause(0)
            if app._undoing or app._retraining:
                await app.workers.wait_for_complete()
            app.tick()
            await pilot.pause(0)
            if app.retrain_due or app._retraining:
                app._maybe_retrain()
                await app.workers.wait_for_complete()
            person.observe(app)
            waited.append(app.waiting)
        await pilot.press("q")
    assert app.wrapper.learner.demonstration_counts()["initial"] == 40
    assert person.answers > 0 and person.wrong > 0 and person.undos > 0
    assert sum(r["type"] == "withdraw" for r in read_recording(path).records) == person.undos
    # every ask was answered after a reaction: at least 2 frozen frames at 5 fps (300-500 ms)
    runs, run = [], 0
    for w in waited:
        if w:
            run += 1
        elif run:
            runs.append(run)
            run = 0
    assert runs and sum(r >= 2 for r in runs) >= 0.8 * len(runs)
    assert check_recording(path).mismatches == 0


@pytest.mark.parametrize("sees", ["state", "observation"])
async def test_a_person_who_sees_the_state_or_the_observation_answers_by_its_distances(tmp_path, sees):
    """`SimulatedPerson(sees="state" | "observation")`, bench/teaching.py's diagnoses: each answer is
    the rule's action on the env's noise-free state, or on the agent's observation to half a unit, at
    the ask (a perfect person: the key at the next frame), whatever the view shows."""
    from cbatui.scripted import PersonModel, SimulatedPerson
    from wrappers.highway import FeatureDriver

    with pytest.raises(ValueError, match="sees must be 'screen', 'state' or 'observation', got 'eyes'"):
        SimulatedPerson(FeatureDriver(), sees="eyes")
    app, _ = make_app(tmp_path, "ce_m", init_demos=0, retrain_every=10)  # asks often enough within 150 frames
    driver = FeatureDriver()
    person = SimulatedPerson(driver, model=PersonModel(reaction_ms=(0.0, 0.0), wrong_key=0.0, missed=0.0),
                             sees=sees, method="ce_m")
    asks, was_waiting = [], False
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(150):
            key = person.key_before_tick()
            if key is not None:
                app.simulate_key(key)
                await pilot.pause(0)
            app.tick()
            await pilot.pause(0)
            if app.retrain_due:
                app._maybe_retrain()
                await app.workers.wait_for_complete()
            if app.waiting and not was_waiting:  # a new ask: what the rule says on what the person sees
                seen = app.info["true_features"] if sees == "state" else \
                    [app.obs[0], *(round(2.0 * float(x)) / 2.0 for x in app.obs[1:])]
                asks.append(driver.rule_action(seen))
            was_waiting = app.waiting
            person.observe(app)
    got = [d.action for d in app.wrapper.learner.demonstrations if d.source == "requested"]
    assert person.answers >= 5 and got == asks[:len(got)] and len(asks) - len(got) <= 1


async def test_the_undo_message_stays_while_the_agent_waits_again(tmp_path):
    app, path = make_app(tmp_path, "ce_m", init_demos=0)  # nothing learned: the agent asks at once
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        assert app.waiting
        await pilot.press("left")
        app.tick()
        await undo(app, pilot)
        assert app.wrapper.learner.demonstrations == ()
        for _ in range(3):
            app.tick()
        assert app.waiting and panel(app)[-1].startswith("took back an answer: ← left")
        for _ in range(12):  # it fades after 2 s of frames; then the waiting note returns, with the wait
            app.tick()
        assert panel(app)[-1] == "the road waits for your answer · 3 s"  # 16 frames at 5 fps
        await pilot.press("up")  # answered: the next wait counts from 0 (16 frames on, 3 s again, not 6)
        for _ in range(16):
            app.tick()
        assert app.waiting and panel(app)[-1] == "the road waits for your answer · 3 s"


async def test_a_correction_that_agrees_with_the_agents_choice_says_so(tmp_path):
    app, _ = make_app(tmp_path, "cd", init_demos=8)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        assert await tick_until(app, pilot, lambda: app.last_cba.get("source") == "agent" and
                                app.info["action_complete"])
        chose = app.last_cba["action"]
        await pilot.press({FORWARD: "up", LEFT: "left", RIGHT: "right"}[chose])
        app.tick()
        await pilot.pause()
        assert app.last_cba["counted_as"] == "corrective"
        assert panel(app)[-1].endswith("agrees with its last choice (counted as a correction)")


# -- the panel's last event stays readable; no line is cut off -----------------------------------------

async def test_an_event_stays_two_seconds_and_the_agents_choice_is_on_the_phase_line(tmp_path):
    """A correction's message used to give way to "agent chose ..." at the next frame (0.2 s at
    5 fps); it now stays for 2 s of frames, and the agent's own choice is on the phase line."""
    app, _ = make_app(tmp_path, "cd", init_demos=8)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await finish_initial_phase(app, pilot)
        assert await tick_until(app, pilot, lambda: app.last_cba.get("source") == "agent" and
                                app.info["action_complete"])
        assert panel(app)[1].startswith("the agent drives on its own · chose ")
        await pilot.press("right")
        app.tick()
        await pilot.pause()
        assert app.last_cba["counted_as"] == "corrective"
        message = panel(app)[-1]
        assert message.startswith("key → right counted as a correction")
        hold = round(2.0 * app.fps)
        for _ in range(hold - 1):
            app.tick()
            await pilot.pause(0)
            if app.retrain_due:
                await app.workers.wait_for_complete()
            assert panel(app)[-1] == message
        for _ in range(2):
            app.tick()
            await pilot.pause(0)
        assert panel(app)[-1] != message


@pytest.mark.parametrize("view, must", [
    (dict(method="cba", phase="asks", confidence=0.3, confidence_threshold=0.8, distance=9.0, distance_threshold=1.0,
          trained_on=40, keys="← ↑ ↓ →"), "agent asks for help: unsure, and nothing like this in what you showed me"),
    (dict(method="cba", phase="acting", confidence=0.94, confidence_threshold=0.60, distance=17.74,
          distance_threshold=110.52, trained_on=40, decision_current=False),
     "last: confidence 0.94 ✓ (acts above 0.60) · distance 17.74 ✓ (acts below 110.52)"),
    (dict(method="cba", phase="acting", confidence=0.94, confidence_threshold=0.60, distance=1117.74,
          distance_threshold=1110.52, trained_on=40, decision_current=False),
     "last: confidence 0.94 ✓ (above 0.60) · distance 1117.74 ✗ (below 1110.52)"),
    (dict(method="cd", phase="acting", collisions=1234, autonomous_share=0.5, recent=100),
     "a key right after a wrong move corrects it · collisions 1234 timesteps"),
    (dict(method="cd", phase="acting", collisions=1234, steps=10000, autonomous_share=0.5, recent=100),
     "a key right after a wrong move corrects it · collisions 1234 timesteps (12.3%)"),
    (dict(method="cba", phase="acting", collisions=1234, steps=10000, autonomous_share=1.0, recent=100),
     "the agent acted alone 100% of the last 100 steps · collisions 1234 (12.3%)"),
    (dict(method="cba", phase="replay-asks", confidence=0.3, confidence_threshold=0.8, distance=0.5,
          distance_threshold=1.0, trained_on=40, pressed="no key", speed=1.0, total=300),
     "pressed: no key       · the agent asked here (unsure here)"),
])
def test_no_panel_line_is_cut_off_at_80_columns(view, must):
    """Lines the QA pass found cut mid-word at 80 columns (the keys of a request, a threshold,
    "timesteps", "quickly") now give up words, never the end of a number."""
    from cbatui.widgets import StatusView, status_lines

    lines = status_lines(StatusView(fps=5.0, frame=12, **view))
    assert all(len(line) <= 80 for line in lines), lines
    assert any(line.startswith(must) or line.endswith(must) or must in line for line in lines), lines
    assert not any(line.endswith("…") for line in lines), lines


def test_the_panel_counts_every_demonstration_the_session_has():
    """cd asks before its first model: those answers were in the total but on no count."""
    from cbatui.widgets import StatusView, status_lines

    counts = {"initial": 0, "requested": 10, "corrective": 4, "teacher": 0}
    lines = status_lines(StatusView(method="cd", fps=5.0, frame=30, phase="acting", counts=counts, trained_on=12))
    assert "demonstrations 14: initial 0 · answers 10 · corrections 4" in lines
    counts = {"initial": 0, "requested": 0, "corrective": 4, "teacher": 0}
    lines = status_lines(StatusView(method="cd", fps=5.0, frame=30, phase="acting", counts=counts, trained_on=12))
    assert "demonstrations 4: initial 0 · corrections 4" in lines


# -- the sensed view (key v) ------------------------------------------------------------------------

def _lane_rows(text):
    return [line for line in text.splitlines()[:11] if line[:2] in ("L ", "C ", "R ")]


async def test_the_highway_opens_in_the_sensed_view_v_shows_the_road_and_the_recording_says_so(tmp_path):
    app, path = make_app(tmp_path, "cba", init_demos=300, env_kwargs={"features": "nearest"})  # the paper's
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(30):
            app.tick()
            await pilot.pause(0)
        assert app.view == "sensed" and "View" in app.screen_text()
        text = app.screen_text()
        assert "sensed: [==] nearest car per lane, noisy" in text
        from cbatui.scripted import read_road

        for _ in range(6):  # it follows the road frame by frame: each lane's sensed car, and only it
            rows = _lane_rows(app.screen_text())
            assert len(rows) == 3 and all(len(re.findall(r"\[=+\]|<\d|«", row)) <= 1 for row in rows)
            lane, features, on_lane = read_road(app.screen_text())
            assert lane == int(app.obs[0]) or not on_lane
            for k in (1, 2, 3):  # to the view's half unit; none sensed: 25
                if k == lane and "[**>" in "\n".join(app.screen_text().splitlines()[:11]):
                    assert abs(features[k]) <= 2.5  # in contact: the car is read as at the agent
                    continue
                assert abs(features[k] - min(float(app.obs[k]), 25.0)) <= 0.25 + 1e-6, (k, app.obs, features)
            app.tick()
            await pilot.pause(0)
        await pilot.press("v")
        assert app.view == "road" and "[@@> agent  [==] car" in app.screen_text()
        for _ in range(3):
            app.tick()
            await pilot.pause(0)
        await pilot.press("v")
        assert app.view == "sensed" and "sensed: [==]" in app.screen_text()
    events = [(r["frame"], r["view"]) for r in read_recording(path).records if r.get("type") == "view"]
    assert [v for _, v in events] == ["sensed", "road", "sensed"]  # the first: what the person saw from the start
    assert check_recording(path).mismatches == 0  # replays skip the events
    # the player shows each switch where the person made it: with the frame before the event's on screen
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    player = ReplayApp(Replay(path, render_mode="ansi"), ticking=False)
    async with player.run_test(size=MIN_SIZE) as pilot:
        seen = {}
        while player.step():
            seen[player._last.record["frame"]] = player.view
            await pilot.pause(0)
    for frame, view in events[1:]:
        assert seen[frame - 1] == view and seen[frame - 2] != view


def test_features_are_the_env_s_config_key_and_the_app_s_default_is_ahead(tmp_path):
    """``cbatui teach --features F`` is ``--env-kwargs '{"features": F}'``; without either the app's
    `HIGHWAY_DEFAULT_FEATURES` (ahead). The env, the recording's header (so ``--init-from`` and resume
    compare alike) and the evaluation's road all name them."""
    from cbatui.cli import build_parser
    from cbatui.cmd_teach import build_app

    for argv, features in ((["--features", "ahead"], "ahead"), (["--env-kwargs", '{"features": "ahead"}'], "ahead"),
                           (["--features", "nearest"], "nearest"), (["--env-kwargs", '{"noise_std": 0.5}'], "ahead"),
                           ([], "ahead")):
        kwargs = {"features": features, **({"noise_std": 0.5} if "noise_std" in " ".join(argv) else {})}
        path = tmp_path / f"{'-'.join(argv) or 'none'}.jsonl".replace('"', "").replace(" ", "").replace(":", "")
        app, _ = build_app(build_parser().parse_args(["teach", "--record", str(path), *argv]), ticking=False)
        assert app.wrapper.env.unwrapped.config["features"] == features
        assert app.wrapper.record_header["env"].get("kwargs") == kwargs
        assert app._evaluate.keywords["config"] == kwargs
        app.wrapper.close()


async def test_with_the_features_ahead_the_sensed_view_s_legend_says_ahead_and_so_does_its_replay(tmp_path):
    """The features ahead sense no car behind the agent, so the legend says "nearest car ahead" and
    has no ``<9.5`` marker; the road view's legend is the same for both."""
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    app, path = make_app(tmp_path, "cba", init_demos=300, env_kwargs={"features": "ahead"})
    assert "its nearest car ahead in each lane" in " ".join(app.start_text().split())
    async with app.run_test(size=MIN_SIZE) as pilot:
        for _ in range(10):
            app.tick()
            await pilot.pause(0)
        text = app.screen_text()
        assert "sensed: [==] nearest car ahead per lane, noisy  [**> contact" in text and "<9.5" not in text
        await pilot.press("v")
        assert "[@@> agent  [==] car" in app.screen_text()
        await pilot.press("q")
    replay = ReplayApp(Replay(path, render_mode="ansi"), speed=1.0, ticking=False)
    async with replay.run_test(size=MIN_SIZE) as pilot:
        for _ in range(3):
            await pilot.press("n")
        assert replay.view == "sensed" and "nearest car ahead per lane" in replay.screen_text()


async def test_a_session_can_open_on_the_road_and_other_envs_have_no_v(tmp_path):
    from cbatui.session import make_session as make

    wrapper = make_session(mode="cba", seed=0, init_demos=300, record=tmp_path / "s.jsonl",
                           made_by="tests/cbatui/test_people.py")
    with pytest.raises(ValueError, match="view must be one of road, sensed, got 'both'"):
        TeachApp(wrapper, seed=0, ticking=False, view="both")
    app = TeachApp(wrapper, seed=0, ticking=False, start_card=False, view="road")
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.pause()
        assert "[@@> agent  [==] car" in app.screen_text()
    assert [r for r in read_recording(tmp_path / "s.jsonl").records if r.get("type") == "view"] == []
    cartpole = make(env_id="CartPole-v1", init_demos=0)
    other = TeachApp(cartpole, seed=0, ticking=False, start_card=False)
    assert other.view == "road"  # another env shows its own view
    async with other.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("v")
        assert other.view == "road" and " View" not in other.screen_text()


def test_the_person_reads_the_sensed_view_as_the_observation_to_half_a_unit():
    import gymnasium as gym

    import wrappers  # noqa: F401 - registers the highway
    from cbatui.road import SENSED_LEGEND, road_text
    from cbatui.scripted import read_road
    from wrappers.highway import FeatureDriver, render_road

    env = gym.make("cba/PaperHighway-v0")
    obs, info = env.reset(seed=5)
    driver, checked, behind = FeatureDriver(), 0, 0
    for _ in range(600):
        text = road_text("\n".join(render_road(env.unwrapped.road_view(sensed=True))), legend=SENSED_LEGEND).plain
        lane, features, on_lane = read_road(text)
        if info["action_complete"]:
            assert lane == int(obs[0])
            for k in (1, 2, 3):
                d = float(obs[k])
                if d < 25.0:  # what the agent senses, to the view's half unit (none sensed: 25)
                    assert abs(features[k] - d) <= 0.25 + 1e-6, (k, obs, features)
                    behind += d < -6.0
                else:
                    assert features[k] == 25.0
                checked += 1
        obs, _, terminated, truncated, info = env.step(driver(obs, info) if info["action_complete"] else 0)
        if terminated or truncated:
            obs, info = env.reset()
    assert checked > 900 and behind > 20  # cars behind the view were read off their markers


@pytest.mark.parametrize("d", [1.0, -1.0, 1.5, -1.5, 0.5])
def test_the_person_reads_a_sensed_car_drawn_over_the_agent_from_what_shows_of_it(d):
    """The sensed view may draw the agent's own lane's car over the agent with no contact (noise):
    what shows of it around the glyph is read, as a car cut by an edge is."""
    from cbatui.road import SENSED_LEGEND, road_text
    from cbatui.scripted import read_road
    from wrappers.highway import render_road, sensed_view

    text = road_text("\n".join(render_road(sensed_view([2.0, 25.0, d, 25.0], ego_lateral=2.0))),
                     legend=SENSED_LEGEND).plain
    assert "[@@>" in text and abs(read_road(text)[1][2] - d) <= 0.5


@pytest.mark.parametrize("collision", [False, True])
@pytest.mark.parametrize("d", [1.0, -1.0])
def test_a_car_drawn_over_the_agent_is_styled_as_a_car_also_in_contact(d, collision):
    from cbatui.road import SENSED_LEGEND, road_text
    from wrappers.highway import render_road, sensed_view

    text = road_text("\n".join(render_road(sensed_view([2.0, 25.0, d, 25.0], ego_lateral=2.0, collision=collision))),
                     {"road--car": "red", "road--agent": "blue", "road--contact": "magenta"}, legend=SENSED_LEGEND)
    row = text.plain.splitlines()[5]
    glyph = "[**>" if collision else "[@@>"
    i = row.index(glyph)
    piece = row[i + 4:].rstrip() if d > 0 else row[:i].split()[-1]  # what shows of the car
    assert piece.strip("=") in ("]", "[") and len(piece) >= 2
    offset = sum(len(line) + 1 for line in text.plain.splitlines()[:5])
    j = offset + (i + 4 if d > 0 else i - len(piece))
    styled = {str(span.style) for span in text.spans if span.start <= j < span.end}
    assert "red" in styled and "blue" not in styled and "magenta" not in styled


def test_with_the_features_ahead_the_sensed_view_is_read_as_it_is_drawn():
    """The env already chose the car of each lane; noise may draw it just behind the agent."""
    from cbatui.road import SENSED_LEGEND, road_text
    from cbatui.scripted import read_road
    from wrappers.highway import RoadView, render_road, sensed_view

    text = road_text("\n".join(render_road(sensed_view([2.0, -2.3, 25.0, 25.0], ego_lateral=2.0))),
                     legend=SENSED_LEGEND).plain
    assert read_road(text, features="ahead")[1][1] == pytest.approx(-2.5)
    road = road_text("\n".join(render_road(RoadView(ego_lateral=2.0, cars=((1, -2.3 * 2.5),))))).plain
    assert read_road(road, features="ahead")[1][1] == 25.0  # on the road a car that far behind is left out


async def test_v_keeps_the_panel_s_message_waits_on_a_too_small_terminal_and_is_in_every_highway_help(tmp_path):
    from cbatui.keys import parse_keys

    app, path = make_app(tmp_path, "cba", init_demos=300)
    async with app.run_test(size=MIN_SIZE) as pilot:
        app.tick()
        await pilot.pause(0)
        await pilot.press("plus")  # an event's message on the panel's last line
        said = app.message
        await pilot.press("v")
        assert app.view == "road" and app.message == said
        await pilot.resize_terminal(60, 20)
        await pilot.pause()
        await pilot.press("v")
        assert app.view == "road"  # nothing shows the switch on a too-small terminal, so none is made
    assert [r["view"] for r in read_recording(path).records if r.get("type") == "view"] == ["sensed", "road"]
    keys = parse_keys("a=1,w=0,d=2", 3, ("forward", "left", "right"))
    wrapper = make_session(mode="cba", seed=0, init_demos=300, record=None)
    other_keys = TeachApp(wrapper, seed=0, ticking=False, keys=keys)
    assert "  v      view: what the agent senses" in other_keys.help_text()  # the highway with other keys
    wrapper.close()


async def test_the_reaction_allowance_follows_the_frame_rate_and_is_checked(tmp_path):
    """``TeachApp(reaction_s=S)`` sets the wrapper's ``reaction_frames`` to the frames S seconds
    span at the current rate (`cbatui.app.REACTION_SECONDS` by default), again when f changes it."""
    from cbatui.app import REACTION_SECONDS

    wrapper = make_session(mode="cba", seed=0, init_demos=30, record=tmp_path / "r.jsonl")
    app = TeachApp(wrapper, seed=0, ticking=False, reaction_s=0.5)
    assert (app.fps, wrapper.reaction_frames) == (5.0, 2)
    async with app.run_test(size=MIN_SIZE) as pilot:
        await pilot.press("f")
        assert (app.fps, wrapper.reaction_frames) == (2.0, 1)
        await pilot.press("q")
    other = make_session(mode="cba", seed=0, init_demos=30)
    assert TeachApp(other, ticking=False).wrapper.reaction_frames == int(REACTION_SECONDS * 5.0 + 1e-9)
    for bad in (-0.1, float("nan"), "0.5", True):
        with pytest.raises(ValueError, match="reaction_s must be a number of seconds >= 0"):
            TeachApp(other, ticking=False, reaction_s=bad)
    other.close()


def test_the_start_can_have_its_own_reaction_time_for_a_diagnosis():
    from cbatui.scripted import PersonModel, SimulatedPerson
    from wrappers.highway import FeatureDriver

    same = PersonModel()
    assert same.start_reaction_ms == same.reaction_ms == (300.0, 500.0)
    person = SimulatedPerson(FeatureDriver(), model=PersonModel(reaction_ms=(1000.0, 1000.0),
                                                                start_reaction_ms=(0.0, 0.0)), seed=0)
    assert person._delay(start=True) == 1 and person._delay() == 5   # at 5 fps: the next frame, 5 frames
    person._press(1, "drive")
    person._press(0, "answer")
    assert [due for due, _, _ in person._queue] == [1, 5]
