"""`cbatui teach --env ID`: the same app, Algorithm 2 loop and recordings on any registered env with a
Discrete action space. CartPole-v1 (an rgb_array frame in half blocks) and FrozenLake-v1 (its ansi
text) are taught through Textual's Pilot with frames ticked by hand, then quit, replayed in the
player and checked headlessly; bad envs and bad maps are one-line errors."""

from __future__ import annotations

import doctest
import importlib
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from cbatui.cli import build_parser, main
from cbatui.cmd_teach import build_app
from cbatui.replay_app import ReplayApp
from cbatui.widgets import EvaluationScreen, HelpScreen, Road
from wrappers.envs import evaluate_episodes
from wrappers.recording import read_recording
from wrappers.replay import Replay, check_recording

CARTPOLE = "CartPole-v1"
FROZEN = "FrozenLake-v1"
SOLID = json.dumps({"is_slippery": False})  # FrozenLake without slipping: a key goes where it says


def parse(*argv):
    return build_parser().parse_args(["teach", *argv])


def teach(tmp_path, env, *argv, name="s.jsonl"):
    path = tmp_path / name
    app, where = build_app(parse("--env", env, "--record", str(path), *argv), ticking=False)
    assert where == str(path)
    return app, path


async def answer(app, pilot, key):
    """Press ``key`` and tick one frame (what a person does when the agent asks)."""
    await pilot.press(key)
    app.tick()
    await pilot.pause(0)


def road(app) -> Road:
    return app.query_one(Road)


# -- CartPole: an rgb_array frame ------------------------------------------------------------------

async def test_cartpole_keys_asks_and_the_half_block_view(tmp_path):
    app, path = teach(tmp_path, CARTPOLE)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        text = app.screen_text()
        assert "← Push left → Push right" in text and "? Keys" in text and "q Quit" in text
        assert app.wrapper.initial_demos == 0  # no non-interactive start: the agent asks from the start
        # the view: the env's own frame, in half blocks, fitted to what the panel leaves
        view = road(app)
        assert view.image is not None and view.image.shape == (400, 600, 3)
        width, height = view.content_size
        lines = view.render().plain.splitlines()
        assert len(lines) == height and max(map(len, lines)) <= width
        assert "keep the pole upright" in lines[-1]  # the caption says what the task is
        assert any("▀" in line for line in lines)
        # nothing learned: the agent asks, the env waits for the answer
        app.tick()
        await pilot.pause(0)
        obs = app.obs.copy()
        asks = next(line for line in app.screen_text().splitlines() if "agent asks for help" in line)
        assert app.waiting and "← →" in asks and "↑" not in asks  # the prompt names this env's keys
        for _ in range(3):
            app.tick()
            assert app.waiting and (app.obs == obs).all()
        await answer(app, pilot, "right")
        cba = app.last_cba
        assert (cba["source"], cba["counted_as"], cba["action"]) == ("demonstration", "requested", 1)
        demo = app.wrapper.learner.demonstrations[-1]
        assert (demo.action, demo.source, list(demo.state)) == (1, "requested", obs.tolist())
        assert "push right" in app.message  # the last event names the action by its name
        if app.waiting:
            await answer(app, pilot, "left")
            assert app.last_cba["action"] == 0 and app.last_cba["counted_as"] == "requested"
        await pilot.press("q")
    rec = read_recording(path)
    assert rec.header["env"]["id"] == CARTPOLE and rec.header["keys"] == "left=0,right=1"
    assert [f["counted_as"] for f in rec.frames][:5] == ["waiting"] * 4 + ["requested"]
    assert check_recording(path).mismatches == 0


async def test_the_frame_is_scaled_to_the_terminal(tmp_path):
    app, _ = teach(tmp_path, CARTPOLE)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        small = max(map(len, road(app).render().plain.splitlines()[:-1]))
        await pilot.resize_terminal(160, 48)
        await pilot.pause()
        lines = road(app).render().plain.splitlines()[:-1]
        big = max(map(len, lines))
        # 600x400 pixels; the view is 15 rows at 80x24, 39 at 160x48, one of them the caption:
        # 14 rows (28 pixel rows) leave 42 columns, 38 rows leave 114
        assert (small, big) == (42, 114) and len(lines) == road(app).content_size.height - 1
        await pilot.press("q")


async def test_cartpole_episodes_reset_evaluate_quit_and_replay(tmp_path, capsys):
    app, path = teach(tmp_path, CARTPOLE, "--eval-episodes", "3", "--eval-steps", "200")
    async with app.run_test(size=(80, 24)) as pilot:
        # a person who always pushes right: the pole falls, the episode ends, the env resets
        for _ in range(300):
            if app.episode_stats().returns:
                break
            if app.waiting:
                await pilot.press("right")
            app.tick()
            await pilot.pause(0)
        stats = app.episode_stats()
        assert len(stats.returns) == 1 and stats.number == 2 and stats.returns[0] >= 1
        assert "episode 1 ended" in app.message and "finished episodes 1" in app.screen_text()
        # teach a little more, with a model
        for _ in range(40):
            if app.waiting:
                await pilot.press("left" if app.obs[2] < 0 else "right")
            app.tick()
            await pilot.pause(0)
        app._maybe_retrain()
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert app.wrapper.learner.trained_on > 0
        await pilot.press("e")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert isinstance(app.screen, EvaluationScreen)
        result = app.screen.result
        assert result["seeds"] == [10000, 10001, 10002] and result["mean_return"] == pytest.approx(
            sum(result["returns"]) / 3)
        # the same policy, evaluated again outside the app: the same returns
        act = app.wrapper.learner.act
        again = evaluate_episodes(CARTPOLE, lambda obs, info: act(np.asarray(obs, dtype=float)), episodes=3,
                                  max_steps=200)
        assert again["returns"] == result["returns"]
        text = app.screen_text()
        assert "policy alone   mean return" in text and "this session   mean return" in text
        assert "each until it ends (or 200 steps)" in text
        frame = app.frame
        app.tick()
        assert app.frame == frame  # the env waits while the result is shown
        await pilot.press("escape")
        frames = app.frame
        await pilot.press("q")
    rec = read_recording(path)
    assert len(rec.frames) == frames and sum(r["type"] == "reset" for r in rec.records) >= 2
    assert main(["replay", "--check", str(path)]) == 0
    assert capsys.readouterr().out.strip() == f"{frames} frames checked, 0 mismatches"
    # the player shows the same frames, the picture and the episodes
    player = ReplayApp(Replay(path, render_mode="auto"), ticking=False)
    async with player.run_test(size=(80, 24)) as pilot:
        while player.step():
            pass
        await pilot.pause()
        assert (player.frames, player.mismatches) == (frames, 0)
        assert road(player).image is not None
        assert "finished episodes" in player.screen_text()
        assert player.episode_stats().returns[0] == stats.returns[0]


async def test_without_colour_the_frame_is_drawn_in_shapes(tmp_path, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    app, _ = teach(tmp_path, CARTPOLE)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert app.no_color
        lines = road(app).render().plain.splitlines()
        pole = [line.index("█") for line in lines if line.strip() and set(line.strip()) == {"█"}]
        assert len(pole) >= 2 and max(pole) - min(pole) <= 1  # the upright pole, in full blocks
        assert any("▀▀▀▀▀▀▀▀▀▀" in line for line in lines)  # the track
        await pilot.press("q")


async def test_without_colour_the_agent_on_an_ansi_map_stays_marked(tmp_path, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    app, _ = teach(tmp_path, FROZEN, "--env-kwargs", SOLID)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        text = road(app).render()
        marked = [text.plain[s.start:s.end] for s in text.spans if getattr(s.style, "reverse", None)]
        assert marked == ["S"]  # FrozenLake draws the agent with a red background
        await pilot.press("q")


async def test_custom_keys_take_space_and_pause_moves_to_p(tmp_path):
    app, path = teach(tmp_path, CARTPOLE, "--keys", "a=0,d=push right,space=1", "--fps", "3")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert app.fps == 3.0
        await pilot.press("f")
        assert app.fps == 5.0
        await pilot.press("f")
        assert app.fps == 2.0
        text = app.screen_text()
        assert "a Push left" in text and "d Push right" in text and "space Push right" in text
        assert "p Pause" in text
        app.tick()
        await answer(app, pilot, "space")  # space teaches: not a pause
        assert not app.paused and app.last_cba["action"] == 1
        if not app.waiting:
            app.tick()
        await answer(app, pilot, "a")
        assert app.last_cba["action"] == 0
        await pilot.press("p")
        assert app.paused
        await pilot.pause()
        assert "paused (p resumes)" in app.screen_text() and "space resumes" not in app.screen_text()
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        help_text = app.screen_text()
        assert "  a      Push left" in help_text and "  p      pause / resume" in help_text
        assert all(len(line) <= 74 for line in app.help_text().splitlines())
        await pilot.press("escape")
        await pilot.press("q")
    assert read_recording(path).header["keys"] == "a=0,d=1,space=1"


async def test_v_teaches_on_another_env_and_is_the_view_only_on_the_highway(tmp_path, capsys):
    """``v`` switches the highway's view, so it cannot teach there; elsewhere it is free: a
    recording whose map uses it (made before v was the view) resumes, and its player neither shows
    nor takes ``v``."""
    app, path = teach(tmp_path, CARTPOLE, "--keys", "v=0,b=1")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert "v Push left" in app.screen_text() and "View" not in app.screen_text()
        app.tick()
        await answer(app, pilot, "v")
        assert app.last_cba["action"] == 0 and app.view == "road"
        await pilot.press("q")
    resumed, _ = build_app(parse("--resume", str(path)), ticking=False)
    assert resumed.keys.spec() == "v=0,b=1"
    resumed.wrapper.close()
    assert main(["teach", "--resume", str(path), "--view", "road"]) == 2
    assert f"--view is the highway's; {path} is a session of CartPole-v1" in capsys.readouterr().err
    player = ReplayApp(Replay(path, render_mode="auto"), ticking=False)
    async with player.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert "View" not in player.screen_text()
        await pilot.press("v")
        assert player.view == "road"
        await pilot.press("question_mark")
        assert "v  " not in player.screen_text() and "pause / play" in player.screen_text()
    assert main(["teach", "--keys", "left=1,up=0,right=2,v=0", "--record", str(tmp_path / "h.jsonl")]) == 2
    assert "--keys: v is the app's key (view); choose another" in capsys.readouterr().err


# -- FrozenLake: the env's ansi text -----------------------------------------------------------------

async def test_frozenlake_ansi_view_holes_goal_resume_and_replay(tmp_path, capsys):
    # ce_m with the knob at 0: the agent asks at every step, so every key is the step's action
    app, path = teach(tmp_path, FROZEN, "--env-kwargs", SOLID, "--mode", "ce_m", "--autonomy", "0")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        text = app.screen_text()
        assert "← Left ↑ Up ↓ Down → Right" in text
        assert "SFFF\nFHFH\nFFFH\nHFFG" in road(app).render().plain and road(app).image is None
        assert "not into a hole H" in text
        app.tick()
        assert app.waiting and app.obs == 0
        await answer(app, pilot, "down")
        assert (app.last_cba["action"], app.obs) == (1, 4)
        await answer(app, pilot, "right")  # into the hole at 5: the episode ends, the env resets
        assert app.obs == 0 and app.episode_stats().returns == (0.0,)
        assert "episode 1 ended after 2 steps: return 0" in app.screen_text()
        for key in ("down", "down", "right", "down", "right", "right"):  # to the goal
            app.tick()
            await answer(app, pilot, key)
        stats = app.episode_stats()
        assert stats.returns == (0.0, 1.0) and stats.own_returns == (0.0, 1.0) and stats.person_share == 1.0
        assert "finished episodes 2: mean return 0.5 · last 1" in app.screen_text()
        app.tick()
        await answer(app, pilot, "down")
        frames = app.frame
        await pilot.press("q")
    rec = read_recording(path)
    assert rec.header["env"] == {"id": FROZEN, "kwargs": {"map_name": "4x4", "is_slippery": False},
                                 "max_episode_steps": 100}
    assert rec.header["keys"] == "left=0,up=3,down=1,right=2"
    assert check_recording(path).mismatches == 0

    # --resume: the same env, keys, place and episodes
    resumed, where = build_app(parse("--resume", str(path)), ticking=False)
    async with resumed.run_test(size=(80, 24)) as pilot:
        assert where == str(path) and resumed.frame == frames and resumed.obs == 4
        assert resumed.episode_stats().returns == (0.0, 1.0)
        assert "← Left ↑ Up ↓ Down → Right" in resumed.screen_text()
        resumed.tick()
        await answer(resumed, pilot, "down")
        assert resumed.obs == 8
        await pilot.press("q")
    assert main(["replay", "--check", str(path)]) == 0
    assert capsys.readouterr().out.strip().endswith(" 0 mismatches")
    player = ReplayApp(Replay(path, render_mode="auto"), ticking=False)
    async with player.run_test(size=(80, 24)) as pilot:
        while player.step():
            pass
        await pilot.pause()
        assert player.mismatches == 0 and "HFFG" in road(player).render().plain
        assert player.episode_stats().returns == (0.0, 1.0)


async def test_a_taught_frozenlake_session_exports_as_a_dataset(tmp_path, capsys, monkeypatch):
    minari = pytest.importorskip("minari")
    app, path = teach(tmp_path, FROZEN, "--env-kwargs", SOLID, "--mode", "ce_m", "--autonomy", "0")
    async with app.run_test(size=(80, 24)) as pilot:
        for key in ("down", "right", "down", "down", "right"):  # a hole, then three steps of a new episode
            app.tick()
            await answer(app, pilot, key)
        await pilot.press("q")
    assert main(["export", str(path), "--to", str(tmp_path / "ds"), "--dataset-id", "cba/frozenlake-test-v0"]) == 0
    capsys.readouterr()
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "ds"))
    ds = minari.load_dataset("cba/frozenlake-test-v0")
    assert (ds.total_episodes, ds.total_steps) == (2, 5)
    first = next(iter(ds.iterate_episodes()))
    assert first.actions.tolist() == [1, 2] and first.observations.tolist() == [0, 4, 5] and first.terminations[-1]


# -- envs the app cannot teach, maps it cannot take: one line each -----------------------------------

class _NoNames(gym.Env):
    """Three actions, no names, an ansi view: the digits teach."""

    metadata = {"render_modes": ["ansi"]}

    def __init__(self, render_mode=None):
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.Discrete(4)
        self._s = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._s = 0
        return 0, {}

    def step(self, action):
        self._s = (self._s + int(action)) % 4
        return self._s, float(action), self._s == 3, False, {}

    def render(self):
        return f"state {self._s}"


class _HumanOnly(_NoNames):
    metadata = {"render_modes": ["human"]}


for _id, _cls in (("cba-test/NoNames-v0", _NoNames), ("cba-test/HumanOnly-v0", _HumanOnly)):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_cls)


async def test_an_env_without_action_names_is_taught_with_digits(tmp_path):
    app, path = teach(tmp_path, "cba-test/NoNames-v0")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        assert "0 action 0 1 action 1 2 action 2" in app.screen_text()
        app.tick()
        await answer(app, pilot, "2")
        assert app.last_cba["action"] == 2 and app.obs == 2
        await pilot.press("q")


@pytest.mark.parametrize("argv, words", [
    (["--env", "Nope-v0"], "--env 'Nope-v0' is not a registered env (gymnasium's own include CartPole-v1"),
    (["--env", "os:Env-v0"], "names a module to import"),
    (["--env", "MountainCarContinuous-v0"], "MountainCarContinuous-v0 has the action space Box(-1.0, 1.0, (1,), "
                                            "float32); teaching by keyboard needs a Discrete one"),
    (["--env", "cba-test/HumanOnly-v0"], "cannot render to ansi or rgb_array (its render modes: human)"),
    (["--env", FROZEN, "--env-kwargs", '{"nope": 1}'], "--env FrozenLake-v1: cannot be made: TypeError"),
    (["--env", FROZEN, "--env-kwargs", '{"map_name": "os.path.join"}'], "could name Python code"),
    (["--env", FROZEN, "--env-kwargs", '{"render_mode": "human"}'], "render_mode is the app's to choose"),
    (["--env", CARTPOLE, "--keys", "q=0"], "--keys: q is the app's key (quit)"),
    (["--env", CARTPOLE, "--keys", "left=2"], "--keys: action 2 is not an action of this env (it has 0..1)"),
    (["--env", CARTPOLE, "--keys", "left"], "--keys: 'left' is not KEY=ACTION"),
    (["--env", CARTPOLE, "--keys", "left=0,left=1"], "the key ← is given twice"),
    (["--env", CARTPOLE, "--keys", "left=0"], "--keys: no key for action 1 (push right); every action needs one"),
    (["--keys", "a=0"], "--keys: no key for actions 1 (left), 2 (right); every action needs one"),
    (["--env", CARTPOLE, "--view", "sensed"], "--view is the highway's; CartPole-v1 shows its own view"),
    (["--env", CARTPOLE, "--features", "ahead"], "--features is the highway's setting; CartPole-v1 has no such option"),
    (["--features", "ahead", "--env-kwargs", '{"features": "ahead"}'], "--features and --env-kwargs both set the features"),
])
def test_what_the_app_cannot_teach_is_one_line(tmp_path, capsys, argv, words):
    assert main(["teach", *argv, "--record", str(tmp_path / "r.jsonl")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cbatui: error: ") and words in err, err
    assert "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "r.jsonl").exists()


@pytest.mark.parametrize("text", ["[1]", "{", "nope"])
def test_env_kwargs_must_be_a_json_object(capsys, text):
    with pytest.raises(SystemExit) as e:
        main(["teach", "--env", FROZEN, "--env-kwargs", text])
    assert e.value.code == 2 and "expected a JSON object" in capsys.readouterr().err


def test_resume_takes_the_env_from_the_recording(tmp_path, capsys):
    assert main(["teach", "--resume", str(tmp_path / "x.jsonl"), "--env", CARTPOLE]) == 2
    assert "--env, --env-kwargs and --features cannot be combined with it" in capsys.readouterr().err
    assert main(["teach", "--resume", str(tmp_path / "x.jsonl"), "--features", "ahead"]) == 2
    assert "--features cannot be combined with it" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["cbatui.keys", "cbatui.halfblock", "wrappers.envs"])
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


def test_the_default_policy_is_the_apps_on_the_highway_and_the_librarys_elsewhere(tmp_path):
    from cba import DEFAULT_POLICY
    from cbatui.session import HIGHWAY_DEFAULT_FEATURES, HIGHWAY_DEFAULT_POLICY, make_session
    from wrappers.recording import read_recording

    highway = make_session(init_demos=0, record=tmp_path / "h.jsonl")
    paper = make_session(init_demos=0, policy="extra-trees", env_kwargs={"features": "nearest"})
    cartpole = make_session(env_id="CartPole-v1", init_demos=0)
    chosen = make_session(env_id="CartPole-v1", init_demos=0, policy="gmm")
    try:
        assert (HIGHWAY_DEFAULT_POLICY, HIGHWAY_DEFAULT_FEATURES) == ("extra-trees-hybrid-balanced", "ahead")
        assert (highway.learner.options.policy, highway.learner.options.distance_factor) == (HIGHWAY_DEFAULT_POLICY, 10.0)
        assert highway.unwrapped.config["features"] == "ahead"
        highway.reset(seed=0)
        highway.close()
        assert read_recording(tmp_path / "h.jsonl").header["env"]["kwargs"] == {"features": "ahead"}  # replays as made
        assert (paper.learner.options.policy, paper.unwrapped.config["features"]) == ("extra-trees", "nearest")
        assert (cartpole.learner.options.policy, cartpole.learner.options.distance_factor) == (DEFAULT_POLICY, 10.0)
        assert (chosen.learner.options.policy, chosen.learner.options.distance_factor) == ("gmm", 3.0)
    finally:
        for w in (highway, paper, cartpole, chosen):
            w.close()


def test_retrain_every_is_the_librarys_unless_given(tmp_path):
    from cba import CBALearner
    from cbatui.cli import build_parser
    from cbatui.cmd_teach import build_app
    from wrappers.recording import read_recording

    for i, (argv, want) in enumerate(((["teach"], 10), (["teach", "--retrain-every", "1"], 1),
                                      (["teach", "--env", "CartPole-v1"], 10),
                                      (["teach", "--env", "CartPole-v1", "--retrain-every", "2"], 2))):
        path = tmp_path / f"app{i}.jsonl"
        app, _ = build_app(build_parser().parse_args([*argv, "--record", str(path)]), ticking=False)
        try:
            assert app.wrapper.learner.options.retrain_every == want, argv
            app.wrapper.reset(seed=0)
        finally:
            app.wrapper.close()
        assert read_recording(path).header["learner"]["retrain_every"] == want  # a replay retrains so too
    assert CBALearner().options.retrain_every == 10


def test_the_evaluation_names_the_env_s_own_time_limit_and_the_card_its_task(tmp_path):
    app, _ = teach(tmp_path, CARTPOLE)  # --eval-steps 1000 by default; CartPole-v1 ends at 500
    assert app._shown_evaluate_steps() == 500
    assert "Keep the pole upright by pushing the cart" in app.start_text()
    app.wrapper.close()


@pytest.mark.parametrize("env_id", ["CartPole-v1", "MountainCar-v0", "Acrobot-v1", "FrozenLake-v1", "Taxi-v4",
                                    "CliffWalking-v1", "Blackjack-v1"])
@pytest.mark.parametrize("mode", ["cba", "ce_s", "cd", "tg"])
def test_every_gymnasium_env_s_help_fits_the_screen_and_says_what_the_panel_s_tests_mean_where_it_can(env_id, mode):
    from cbatui.app import HELP_ROWS, keys_help
    from cbatui.session import session_keys

    record = "/home/someone/projects/cba-teach/recordings/2026-12-25-cba-" + "x" * 30 + ".jsonl"  # two lines
    text = keys_help(session_keys(gym.make(env_id)), method=mode, record=record)
    lines = text.splitlines()
    assert len(lines) <= HELP_ROWS and all(len(line) <= 74 for line in lines), text
    assert "".join(line.strip() for line in lines[-2:]) == record  # the path is never what gives way
    flat = " ".join(text.split())
    n_keys = int(gym.make(env_id).action_space.n)
    if mode in ("cba", "ce_s") and n_keys <= 4:
        assert "The panel's confidence and distance" in flat
    if mode in ("cd", "tg"):  # they do not ask: nothing to say of the tests
        assert "The panel's confidence" not in flat


@pytest.mark.parametrize("env_id", ["CartPole-v1", "MountainCar-v0", "Acrobot-v1", "FrozenLake-v1", "Taxi-v4",
                                    "CliffWalking-v1"])
async def test_the_footer_shows_every_teaching_key_and_keeps_undo_and_evaluate_in_80_columns(tmp_path, env_id):
    """With many actions (Taxi's six) the arrows' names give way, so that u and e stay."""
    from cbatui.keys import GLYPHS

    app, _ = teach(tmp_path, env_id)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        footer = app.screen_text().splitlines()[-1]
        assert len(footer) <= 80
        for b in app.keys:
            assert GLYPHS.get(b.key, b.key) in footer
            if b.key not in ("left", "up", "down", "right"):
                assert f"{GLYPHS.get(b.key, b.key)} {b.label}" in footer  # a key whose glyph says nothing keeps its name
        assert "u Undo" in footer and "e Eval" in footer and "q Quit" in footer and "? Keys" in footer
        named = all(f"{GLYPHS.get(b.key, b.key)} {b.label}" in footer for b in app.keys)
        # the arrows keep their names wherever u and e fit beside them (MountainCar's are long, Taxi has six keys)
        assert named == (env_id not in ("MountainCar-v0", "Taxi-v4"))
        await pilot.press("q")
