"""Play a recorded session back in the terminal: the env's view and the status panel, frame by frame.

The view is what the teaching app showed: the highway's road, another env's ``ansi`` text or its
``rgb_array`` frame in half blocks (build the replay with ``render_mode="auto"``).

`ReplayApp` draws what ``wrappers.replay.Replay`` re-runs from the recording's header and the
teacher's keys; each frame's decision is compared with the recorded one and a mismatch is
shown in words. Keys: space pauses, ``n`` (or →) steps one frame while paused, ``+`` / ``-``
change the speed, ``q`` quits.

Example (headless)::

    app = ReplayApp(wrappers.replay.Replay("recordings/sample-cba.jsonl", render_mode="auto"), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        while not app.finished:
            app.step()
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque

from textual.binding import Binding
from textual.reactive import reactive

from cbatui.app import VIEWS, RoadApp, is_highway
from cbatui.widgets import COUNTED_WORDS, EpisodeStats, HelpScreen, Road, StatusPanel, StatusView

__all__ = ["ReplayApp", "REPLAY_KEYS_HELP", "SPEEDS", "FROZEN_SECONDS"]

#: The speeds ``+`` and ``-`` step through (times the recorded frame rate).
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
#: How long a frozen frame (the agent waited for the person's answer) is shown: they pass quickly.
FROZEN_SECONDS = 0.02

_VIEW_HELP = """\
  v         the highway's view: what the agent sensed, or the road (it
            follows the recording's view, what the person saw)
"""
#: The player's help on the highway (another env's has no ``v``).
REPLAY_KEYS_HELP = """\
Replay keys
  space     pause / play
  n  →      one frame forward (while paused)
  + / -     faster / slower (x0.25 .. x16 the recorded frame rate)
""" + _VIEW_HELP + """\
  q         quit
  ?         this help (escape closes it)

The panel shows the key the person pressed on each frame (u: an undo).
Frames where the agent waited for the person's answer pass quickly.
Each frame's decision is computed again from the header and the person's
keys and compared with the recorded one; a mismatch shows on the last line.
"""


class ReplayApp(RoadApp):
    """Show a `wrappers.replay.Replay` frame by frame.

    Args:
        replay: a ``wrappers.replay.Replay`` built with ``render_mode="auto"`` (or ``"ansi"`` /
            ``"rgb_array"``).
        speed: times the recorded frame rate (one of `SPEEDS` is kept for ``+`` / ``-``).
        ticking: False for tests: no timer, call `step`.

    Public state: `frames` (frames shown), `mismatches`, `first_mismatch`, `finished`.
    """

    TITLE = "cba-teach replay"
    BINDINGS = [
        Binding("space", "pause", "Pause"),
        Binding("n,right", "step", "Step"),
        Binding("plus,equals_sign", "speed(1)", "Faster"),
        Binding("minus", "speed(-1)", "Slower"),
        Binding("v", "toggle_view", "View"),
        Binding("q", "quit", "Quit"),
        Binding("question_mark", "help", "Keys"),
    ]

    paused: reactive[bool] = reactive(False, init=False)

    def __init__(self, replay, *, speed=1.0, ticking=True):
        super().__init__()
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self.replay = replay
        header = dict(getattr(replay, "header", None) or {})
        self.header = header
        self.method_name = str(header.get("mode", "?"))
        self.record_fps = float(header.get("fps") or 5.0)
        self.speed = float(speed)
        self._ticking = bool(ticking)
        self._fitting = False  # a worker fits the next model (`_fit_ahead`)
        self._iter = None
        self._timer = None
        self._due = None  # perf_counter when the next frame is due (pacing by deadline, not by delay)
        self.frames = 0
        self.mismatches = 0
        self.first_mismatch = None
        self.finished = False
        self._lanes = Counter()
        self._recent = deque(maxlen=100)
        self.collisions = 0
        self._last = None
        self._last_decision = None
        self._trained_on = 0
        self._autonomy = None
        self._message = ""
        self._too_small = False
        self._modal = False
        self.view = "road"
        """The highway's view: ``"road"`` or ``"sensed"`` (what the agent sensed). It follows the
        recording's ``view`` events (what the person saw); ``v`` switches until the next one."""
        self.error = None
        """Why the replay stopped early (a frame that cannot be replayed), else None."""
        env = getattr(replay, "env", None)
        self.highway = env is None or is_highway(env)
        self._names, self._keymap = self._env_keys(env)
        self._keys = self._keymap.hint()
        recording = getattr(replay, "recording", None)
        self._frame_records = list(recording.frames) if recording is not None else []
        # the highway's view the person saw, by the recording's view events (a value not a view is not followed)
        records = recording.records if recording is not None and self.highway else []
        self._view_events = [(r.get("frame"), r.get("view")) for r in records
                             if r.get("type") == "view" and r.get("view") in VIEWS and isinstance(r.get("frame"), int)]
        self.total = len(self._frame_records)
        """How many frames the recording holds."""
        self.pressed = None
        """What the person pressed on the frame shown, in words (``← left``, ``no key``, ``u undo``)."""
        from wrappers.envs import env_note

        self._caption = None if self.highway or env is None else env_note(env)
        self._episode = [0.0, 0, 0]  # the episode being replayed: return, steps, the person's steps
        self._episode_index = None
        self._episodes = []

    def _env_keys(self, env):
        """The action names and the keys' hint of the recorded session (its header's ``keys``)."""
        from cbatui.session import session_keys
        from wrappers.envs import action_meanings

        from cbatui.keys import HIGHWAY_KEYS

        if env is None:
            return ("forward", "left", "right"), HIGHWAY_KEYS
        names = action_meanings(env) or tuple(str(a) for a in range(int(env.action_space.n)))
        text = self.header.get("keys")
        try:
            keys = session_keys(env, text if isinstance(text, str) else None, every_action=False)
        except ValueError:  # shown, not needed: a bad map falls back to the derived one
            keys = session_keys(env)
        return names, keys

    def on_mount(self) -> None:
        self._iter = iter(self.replay)
        self._set_view_class()
        self._check_size(self.size.width, self.size.height)
        self._show()
        if self._ticking:
            # the first model fit imports scikit-learn and checks the fast forest once: do that now,
            # off the UI thread, or the first model stalls the player
            self.run_worker(self.replay.warm_up, thread=True, exit_on_error=False)
            self._start_timer()
            self._quit_on_signals(self.exit)  # SIGHUP, SIGTERM: as q, the terminal restored

    @property
    def interval(self) -> float:
        """Seconds between two frames at the current speed (frozen frames pass in `FROZEN_SECONDS`)."""
        return 1.0 / (self.record_fps * self.speed)

    def _next_frozen(self) -> bool:
        """The next frame is one where the agent waited for the person's answer (the road was frozen)."""
        nxt = self._frame_records[self.frames] if self.frames < len(self._frame_records) else None
        return nxt is not None and nxt.get("counted_as") == "waiting"

    @property
    def next_delay(self) -> float:
        """How long the frame shown stays before the next: `interval`, or `FROZEN_SECONDS` when the
        next frame is a frozen one (the agent waited for the person)."""
        return min(self.interval, FROZEN_SECONDS) if self._next_frozen() else self.interval

    def _start_timer(self, *, keep_pace: bool = False) -> None:
        """Schedule the next frame `next_delay` after the previous one was due (``keep_pace``), so
        that the time a frame takes to replay (a retrain) does not add up; after a pause, a speed
        change or a frame that came more than a whole delay late, `next_delay` from now (the late
        frame is shown its whole delay, the lost time is not made up)."""
        if self._timer is not None:
            self._timer.stop()
        now = time.perf_counter()
        due = (self._due if keep_pace and self._due is not None else now) + self.next_delay
        if due < now:  # behind by more than a frame: drop the lost time rather than rush to make it up
            due = now + self.next_delay
        self._due = due
        self._timer = self.set_timer(max(0.001, due - now), self._tick, name="replay-frame")  # Textual: no 0 s timer

    def _tick(self) -> None:
        playing = not (self.paused or self._too_small or self._modal or self.finished)
        if playing:
            self.step()
        if not self.finished:
            self._start_timer(keep_pace=playing)

    # -- one frame ---------------------------------------------------------------------------

    def step(self) -> bool:
        """Show the next frame; False at the end of the recording."""
        if self.finished:
            return False
        try:
            item = next(self._iter)
        except StopIteration:
            return self._end()
        except Exception as e:  # noqa: BLE001 - a frame that cannot be replayed ends it, as --check counts it
            self.mismatches += 1
            if self.first_mismatch is None:
                self.first_mismatch = self.frames
            self.error = " ".join(str(e).split())
            return self._end(f"stopped at frame {self.frames}: {self.error}")
        self._last = item
        self.frames += 1
        record = item.record or {}
        number = record.get("frame", item.index)
        # an event at frame N was made while frame N - 1 was on the screen
        while self._view_events and isinstance(number, int) and self._view_events[0][0] <= number + 1:
            self.view = self._view_events.pop(0)[1]
        if record.get("decision") is not None:
            self._last_decision = record["decision"]
        if record.get("model") is not None:
            self._trained_on = int(record["model"].get("trained_on") or 0)
        if record.get("autonomy") is not None:
            self._autonomy = float(record["autonomy"])
        counted = record.get("counted_as")
        info = record.get("info") if isinstance(record.get("info"), dict) else (item.info or {})
        self._count_episode(item, counted)
        if counted != "waiting" and record.get("action") is not None:
            if isinstance(info.get("lane"), int):  # the file's info is shown, not trusted
                self._lanes[info["lane"]] += 1
            if info.get("collision"):
                self.collisions += 1
            d = record.get("decision")
            if d is not None and counted != "initial":
                self._recent.append(1 if d.get("autonomous") else 0)
        if item.matches:
            self._message = "this frame matches"
        else:
            self.mismatches += 1
            if self.first_mismatch is None:
                self.first_mismatch = record.get("frame", item.index)
            self._message = f"MISMATCH ({item.reason or 'differs'})"
        key = record.get("key")
        undos = sum(1 for e in item.events if e.get("type") == "withdraw" and not e.get("reaction")) \
            if hasattr(item, "events") else 0  # the person's undos, not the frames the wrapper took back
        pressed = [f"{self._key_glyph(key)}{self._action_name(key)}"] if key is not None else []
        if undos:
            pressed.insert(0, "u undo" + (f" x{undos}" if undos > 1 else ""))
        self.pressed = " then ".join(pressed) if pressed else "no key"
        if key is not None and counted:
            self._message += f" · {COUNTED_WORDS.get(counted, counted)}"
        self._show()
        if self._ticking:
            self._fit_ahead()
        return True

    def _fit_ahead(self) -> None:
        """Fit the next model the replay puts in force in a worker thread, as soon as its
        demonstrations are in (`wrappers.replay.Replay.prefetch`): frames go on meanwhile, as they did
        in the session while it retrained, and the frame that needs the model takes that fit (waiting at
        most for the rest of it) instead of fitting it again."""
        if not self._fitting and not self.finished:
            self._fitting = True
            self.run_worker(self._prefetch, thread=True, group="fit-ahead", exit_on_error=False)

    def _prefetch(self) -> None:
        try:
            self.replay.prefetch()
        finally:
            self._fitting = False

    def _key_glyph(self, action) -> str:
        from cbatui.keys import GLYPHS

        k = self._keymap.key_for(action) if isinstance(action, int) and not isinstance(action, bool) else None
        return f"{GLYPHS[k]} " if k in GLYPHS else (f"{k} " if k else "")

    def _count_episode(self, item, counted) -> None:
        """The replayed episode's return (the replay's own rewards, not the file's)."""
        if item.episode != self._episode_index:
            self._episode_index, self._episode = item.episode, [0.0, 0, 0]
        if counted == "waiting" or item.info is None or item.info["cba"]["action"] is None:
            return
        self._episode[0] += float(item.reward)
        self._episode[1] += 1
        self._episode[2] += item.info["cba"]["source"] in ("demonstration", "teacher", "initial")
        if item.terminated or item.truncated:
            self._episodes.append(tuple(self._episode))
            self._episode = [0.0, 0, 0]

    def episode_stats(self) -> EpisodeStats:
        """The episodes replayed so far (what the teaching app's panel showed)."""
        done = self._episodes
        steps = sum(e[1] for e in done)
        return EpisodeStats(number=len(done) + 1, current_return=self._episode[0], returns=tuple(e[0] for e in done),
                            own_returns=tuple(e[0] for e in done if e[1] and e[2] == e[1]),
                            person_share=(sum(e[2] for e in done) / steps) if steps else None)

    @property
    def last_step(self):
        """The `wrappers.replay.ReplayStep` shown last (None before the first frame)."""
        return self._last

    def _end(self, why=None) -> bool:
        self.finished = True
        if self._timer is not None:
            self._timer.stop()
        truncated = getattr(self.replay, "truncated", False)
        self._message = why or (f"end: {self.frames} frames, {self.mismatches} mismatches"
                                + ("; cut off mid-line, replayed to its last whole frame" if truncated else ""))
        self._show()
        return False

    def _action_name(self, a):
        names = self._names
        return names[a] if isinstance(a, int) and not isinstance(a, bool) and 0 <= a < len(names) else str(a)

    def _road_text(self):
        """What the view shows: the env's render (text, or an rgb frame), or the title before the first frame."""
        if self._last is None:  # nothing replayed yet: the env has not been reset
            path = getattr(getattr(self.replay, "recording", None), "path", "")
            return (f"\n  replay of {path}\n  method {self.method_name}, recorded at {self.record_fps:g} fps, "
                    f"made by:\n  {str(self.header.get('made_by', '?'))[:76]}\n\n  space pauses, n steps, + / - speed"
                    + (", v view" if self.highway else ""))
        render = getattr(self.replay, "render", None)
        if callable(render):
            out = render()
        else:
            env = getattr(self.replay, "env", None)
            out = env.render() if env is not None else None
        return "" if out is None else out

    def status_view(self) -> StatusView:
        record = (self._last.record if self._last is not None else None) or {}
        d = self._last_decision or {}
        total = sum(self._lanes.values())
        phase = "replay-end" if self.finished else ("replay-paused" if self.paused else "replay")
        if not self.finished and record.get("counted_as") == "waiting":
            phase = "replay-asks"

        def num(name):
            v = d.get(name)
            try:
                return None if v is None else float(v)
            except (TypeError, ValueError):
                return None

        return StatusView(
            method=self.method_name, fps=self.record_fps * self.speed, frame=self.frames, phase=phase,
            counts=self.replay.wrapper.learner.demonstration_counts(), initial_target=0,
            autonomous_share=(sum(self._recent) / len(self._recent)) if self._recent else None,
            recent=len(self._recent), confidence=num("confidence"), confidence_threshold=num("confidence_threshold"),
            boundary=d.get("boundary"), distance=num("distance"), distance_threshold=num("distance_threshold"),
            show_confidence=self.method_name != "tg", collisions=self.collisions, steps=total,
            lanes=tuple(self._lanes.get(i, 0) / total for i in range(5)) if total else None,
            autonomy=self._autonomy, trained_on=self._trained_on,
            decision_current=record.get("decision") is not None, keys=self._keys,
            episodes=None if self.highway else self.episode_stats(),
            speed=self.speed, total=self.total, pressed=self.pressed,
            agent_choice=f"{self._key_glyph(record['action'])}{self._action_name(record['action'])}"
            if record.get("source") in ("agent", "correction") and record.get("action") is not None else None,
            message=self._message if self.finished else f"{self.mismatches} mismatches · {self._message}")

    def _show(self) -> None:
        if not self.is_running:
            return
        try:
            road, status = self.query_one(Road), self.query_one(StatusPanel)
        except Exception:
            return
        env = getattr(self.replay, "env", None)
        if self.highway and self._last is not None and self.view == "sensed" and env is not None:
            road.show_sensed(env)
        else:
            rendered = self._road_text()
            if self.highway and self._last is not None and isinstance(rendered, str):
                road.show_road(rendered)
            else:
                road.show(rendered, self._caption)
        status.view = self.status_view()

    # -- actions ---------------------------------------------------------------------------

    def watch_paused(self, paused: bool) -> None:
        self._show()

    def action_pause(self) -> None:
        self.paused = not self.paused

    def check_action(self, action: str, parameters) -> bool | None:
        """``v`` is the highway's only: another env's player neither shows nor takes it."""
        return self.highway or action != "toggle_view"

    def action_toggle_view(self) -> None:
        """Switch the highway's view between the road and what the agent sensed (`cbatui.app.VIEWS`)."""
        if self.highway:
            self.view = "sensed" if self.view == "road" else "road"
            self._show()

    def action_step(self) -> None:
        """One frame forward (pauses the playback first)."""
        self.paused = True
        self.step()

    def action_speed(self, direction: int) -> None:
        """Next faster (1) or slower (-1) speed of `SPEEDS`."""
        i = min(range(len(SPEEDS)), key=lambda j: abs(SPEEDS[j] - self.speed))
        self.speed = SPEEDS[max(0, min(len(SPEEDS) - 1, i + int(direction)))]
        if self._ticking and not self.finished:
            self._start_timer()
        self._show()

    def action_help(self) -> None:
        if self._modal:
            return
        self._modal = True
        text = REPLAY_KEYS_HELP if self.highway else REPLAY_KEYS_HELP.replace(_VIEW_HELP, "")
        self.push_screen(HelpScreen(text), self._help_closed)

    async def action_help_quit(self) -> None:
        """ctrl+c quits as ``q`` does (Textual's own ctrl+c only says that ctrl+q quits)."""
        await self.action_quit()

    def _help_closed(self, _=None) -> None:
        self._modal = False

    def on_unmount(self) -> None:
        wrapper = getattr(self.replay, "wrapper", None)
        if wrapper is not None:
            wrapper.close()
