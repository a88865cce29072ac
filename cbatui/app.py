"""The terminal teaching app: keyboard demonstrations and corrections on the ASCII highway, or on any
registered Gymnasium env with a Discrete action space (``cbatui teach --env ID``).

`TeachApp` holds no algorithm. Every frame tick it hands the key pressed since the last tick (or
nothing) to `wrappers.ConfidenceBasedAutonomy.step`, which decides, records and steps the env;
the app shows ``env.render()`` (the road, another env's ``ansi`` text, or its ``rgb_array`` frame
in half blocks; the highway opens on the road as the agent senses it, ``road_view(sensed=True)``,
and ``v`` switches to the whole road and back) and a status panel built from ``info["cba"]`` and the wrapper's counts. When the
wrapper says a retrain is due, `TeachApp` runs ``wrapper.learner.retrain()`` in a thread worker,
so the view never waits for it. Which key teaches which action is a `cbatui.keys.KeyMap` (the
highway: ← ↑ →); the highway's panel shows lanes and collisions, another env's its episodes and
returns.

What a key means is the wrapper's business (the method decides): while the agent waits for help
it is the requested demonstration; while the agent acts it is a correction (cd, cba), a teacher
demonstration (tg) or ignored (ce_s, ce_m); during the non-interactive start it is the initial
demonstration (no key: forward).

Example (headless, ticking by hand; see ``tests/cbatui/test_app.py``)::

    app = TeachApp(wrapper, ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("left")
        app.tick()              # the key becomes this frame's input
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque

from textual import work
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import Footer, Static
from textual.worker import Worker, WorkerState

from cbatui.keys import HIGHWAY_KEYS, default_keys
from cbatui.widgets import (COUNTED_WORDS, UNDO_WORDS, EpisodeStats, EvaluationScreen, HelpScreen, Road, StartScreen, StatusPanel,
                            StatusView, TooSmall, knob_words)

__all__ = ["TeachApp", "RoadApp", "MIN_SIZE", "KEYS_HELP", "HELP_ROWS", "VIEWS", "DEFAULT_VIEW", "keys_help", "is_highway",
           "cba_field"]

#: The smallest terminal the app draws in (columns, rows).
MIN_SIZE = (80, 24)
#: Which of the app's keys the footer keeps when not all fit (the first first).
FOOTER_PRIORITY = (("question_mark",), ("q",), ("space",), ("p",), ("u",), ("e",), ("v",), ("f",), ("plus", "minus"))
_FOOTER_KEYS = {"question_mark": "?", "plus": "+", "minus": "-"}
#: The app's keys the footer makes room for by showing the arrow keys without their actions'
#: names (which the help and the start card list) when the names leave no room (Taxi's six actions).
_FOOTER_MUST = {"u", "e"}
_ARROWS = {"left", "up", "down", "right"}
#: The highway's views (`TeachApp.view`): the whole road, or what the agent senses.
VIEWS = ("road", "sensed")
#: The view the highway opens in: what the agent senses. Taught from it, the simulated person of
#: ``bench/teaching.py`` met a third fewer requests, for policies as good (docs/tui.md, 8 seeds).
DEFAULT_VIEW = "sensed"
#: How many recent steps the autonomous share is computed over.
RECENT = 100
#: The allowance for a person's reaction time (s): in the initial phase a lane-change key takes
#: back the idle demonstrations of the frames within this time before it
#: (`ConfidenceBasedAutonomy.reaction_frames`). 0: none. 0.5 s (the upper end of the 300-500 ms a
#: choice among three keys takes people) cut the simulated person's requests by a third but let
#: more mistakes through, so it is an option (docs/tui.md, "An allowance for the reaction time").
REACTION_SECONDS = 0.0
#: The signals that quit the app as ``q`` does: a closed terminal, and a request to stop.
QUIT_SIGNALS = ("SIGHUP", "SIGTERM")
#: How long the panel's last line keeps an event (road seconds).
MESSAGE_SECONDS = 2.0

#: The highway's keys in the help (the lanes' one naming, left to right: LS L C R RS).
_HIGHWAY_KEY_LINES = ("  ← →    change lane left / right (lanes LS L C R RS, left to right)",
                      "  ↑      keep the lane")
_EVALUATE_LINE = "evaluate the policy alone"
_HIGHWAY_EVALUATE_LINE = "evaluate on 10 road segments"
#: The most lines the help box shows at 80x24 (its border takes two of 22 rows).
HELP_ROWS = 20


def keys_help(keys, *, pause="space", evaluate=_EVALUATE_LINE, method="cba", initial=0, idle=None,
              record=None, highway=False, view_key=None) -> str:
    """The help screen's text: the keys (a `cbatui.keys.KeyMap`), then what a key means in the
    session's ``method`` (the ``initial`` phase of that many demonstrations, asks, corrections),
    undo, and where the recording goes; every line fits the help box at 80 columns (74
    characters) and the whole fits 80x24 (`HELP_ROWS`). ``view_key``: list ``v`` (the highway's
    view; None: with the highway's keys).

    Example:
        >>> from cbatui.keys import HIGHWAY_KEYS, default_keys
        >>> print(keys_help(default_keys(("push left", "push right"), 2)).splitlines()[1])
          ←      Push left
        >>> text = keys_help(HIGHWAY_KEYS, highway=True, initial=300, record="/tmp/r.jsonl")
        >>> max(map(len, text.splitlines())) <= 74 and len(text.splitlines()) <= HELP_ROWS
        True
    """
    import textwrap

    from cba import get_method

    m = get_method(method)
    drive = "drive" if highway else "act"
    hint = keys.hint()
    pairs = ((pause, "pause / resume", "f", "5 or 2 frames per second"),
             ("+ / -", "the agent asks less / more", "e", evaluate),
             ("q", "quit (nothing is lost)", "?", "this help (escape closes it)"))
    lines = ["Keys", *(_HIGHWAY_KEY_LINES if highway else keys.help_lines()),
             "  u      undo: take back your last demonstration or correction",
             *(["  v      view: what the agent senses (one car a lane, noisy) or the road"]
               if (highway if view_key is None else view_key) else []),
             *(f"  {a:<6} {x:<28} {b:<6} {y}" for a, x, b, y in pairs), ""]
    words = []
    if initial:
        lane = "; a lane change takes 3 frames and counts once" if highway else ""
        words.append(f"First {initial} demonstrations: you {drive} alone and each decision is one "
                     f"(no key: {idle or ('keep the lane' if highway else 'the first action')}{lane}).")
    if m.asks:
        words.append(f"When the agent asks, everything stops: your key ({hint}) answers, and\u00a0runs.")
        words.append(_PANEL_WORDS)
    if m.corrections:
        words.append(f"While it {drive}s on its own, a key corrects the choice it just made: press it "
                     "right after a wrong move (the move itself still runs).")
    elif m.teacher_initiated:
        words.append(f"While it {drive}s, a key is a demonstration, and\u00a0it\u00a0runs.")
    else:
        words.append(f"While it {drive}s on its own, keys are ignored.")
    tail = ["Recording: none" if record is None else "Recording (every frame, one line at a time):"]
    if record is not None:
        tail += textwrap.wrap(str(record), 74, break_on_hyphens=False, initial_indent="  ", subsequent_indent="  ")
    text = [line for w in words for line in textwrap.wrap(w, 74, break_on_hyphens=False)]
    if len(lines) + len(text) + len(tail) > HELP_ROWS and _PANEL_WORDS in words:  # many keys: the panel's line goes
        text = [line for w in words if w != _PANEL_WORDS for line in textwrap.wrap(w, 74, break_on_hyphens=False)]
    return "\n".join(lines + text + tail)


#: The help's word on the panel's two tests (left out where the keys leave no room for it).
_PANEL_WORDS = ("The panel's confidence and distance: it acts alone while both are \u2713 (sure enough, and near "
                "what you showed it); a \u2717 makes it ask.")


#: The highway's help in cba with the paper's 300 initial demonstrations (the app's own says where
#: its recording goes).
KEYS_HELP = keys_help(HIGHWAY_KEYS, evaluate=_HIGHWAY_EVALUATE_LINE, initial=300, highway=True)
#: What a person's key became, by step source: the person chose the executed action.
_PERSON_SOURCES = ("demonstration", "teacher", "initial")


def is_highway(env) -> bool:
    """True for the paper's highway (`wrappers.ENV_ID`): the road, its lanes and collisions in the panel."""
    from wrappers import ENV_ID

    spec = env.unwrapped.spec
    return spec is not None and spec.id == ENV_ID


def cba_field(obj, name, default=None):
    """``obj[name]`` or ``obj.name`` (info["cba"] entries may be dicts or frozen records).

    Example:
        >>> cba_field({"action": 1}, "action"), cba_field(None, "action", 0)
        (1, 0)
    """
    if obj is None:
        return default
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _finite(x):
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x


class RoadApp(App):
    """What the teaching and the replay app share: the road over the status panel, the keys in the
    footer, and the message asking for a larger terminal below `MIN_SIZE` (``_too_small``)."""

    CSS_PATH = "app.tcss"
    ENABLE_COMMAND_PALETTE = False
    _too_small = False
    highway = True
    """The view is the highway's road (fixed size); else any env's view, which fills the space left
    by the panel (the screen has the class ``any-env``)."""

    def compose(self) -> ComposeResult:
        with Vertical(id="main"):
            yield Road(id="road")
            yield StatusPanel(id="status")
        yield TooSmall(id="too-small")
        yield Footer(compact=True)

    def on_resize(self, event) -> None:
        self._check_size(event.size.width, event.size.height)

    def screen_text(self) -> str:
        """The text the active screen shows: each displayed text widget's content, top to bottom
        (the road, the panel, a modal's text), then the footer's keys; for tests and tools that
        read the screen through Textual's public API."""
        parts = []
        for widget in self.screen.query(Static):
            if all(node.display for node in widget.ancestors_with_self if hasattr(node, "display")):
                content = widget.render()
                parts.append(getattr(content, "plain", None) or str(content))
        if any(footer.display for footer in self.screen.query(Footer)):
            keys = [f"{self.get_key_display(b.binding)} {b.binding.description}"
                    for b in self.active_bindings.values() if b.binding.show and b.binding.description]
            parts.append(" ".join(keys))
        return "\n".join(parts)

    def _set_view_class(self) -> None:
        self.screen.set_class(not self.highway, "any-env")

    def _check_size(self, width, height) -> None:
        small = width < MIN_SIZE[0] or height < MIN_SIZE[1]
        self._too_small = small
        for screen in self.screen_stack:  # the road's screen and a card over it say the same
            screen.set_class(small, "too-small")
            if small:
                for note in screen.query(TooSmall):
                    note.show_size(width, height, MIN_SIZE)

    def check_size(self) -> None:
        """`_check_size` for the terminal's current size (a screen just pushed calls it)."""
        self._check_size(self.size.width, self.size.height)

    def _quit_on_signals(self, quit_) -> None:
        """A closed terminal (SIGHUP) or a request to stop (SIGTERM: ``kill``, ``timeout``) calls
        ``quit_``, the app's ``q``, so the terminal is restored (and the teaching app's recording ends
        as on a quit; a session closed on its start card leaves no file); where the loop cannot, as
        before."""
        import asyncio
        import signal

        for name in QUIT_SIGNALS:
            try:
                asyncio.get_running_loop().add_signal_handler(getattr(signal, name), quit_)
            except (AttributeError, NotImplementedError, RuntimeError, ValueError):  # not here, or not the main thread
                pass


class TeachApp(RoadApp):
    """Teach an agent on the road by keyboard through a `ConfidenceBasedAutonomy` wrapper.

    Args:
        wrapper: a ``wrappers.ConfidenceBasedAutonomy`` (built with ``auto_retrain=False``) around
            an env with a Discrete action space and ``render_mode`` ``"ansi"`` or ``"rgb_array"``.
        keys: the `cbatui.keys.KeyMap` (default: the highway's ← ↑ →, `cbatui.keys.HIGHWAY_KEYS`;
            another env's from its action names, `wrappers.envs.action_meanings`, else the digits).
        fps: frames per second (default: the method's, 2 for cd and 5 otherwise).
        seed: the seed of the first ``reset`` (ignored with ``obs``).
        obs, info: the current observation and info when the wrapper already runs (a resumed
            session); without them the app calls ``wrapper.reset(seed=seed)`` at start.
        ticking: False for tests and scripted sessions: no timer, the caller calls `tick`.
        evaluate: ``evaluate(policy, steps=...)`` for the ``e`` key, ``policy(obs, info) -> action``:
            the highway's set of segments (``wrappers.highway.evaluate_segments``: mean collisions
            with their 95% interval, lane preference), one segment (``wrappers.highway.evaluate``)
            or ``{"mean_return", "returns", ...}`` (``wrappers.envs.evaluate_episodes``); None
            disables the key. It runs in a worker thread: the panel stays live, the road waits.
        reference: a ``policy(obs, info)`` evaluated the same way and shown beside the learned one
            (the highway: the experiment's teacher, ``wrappers.highway.FeatureDriver``); evaluated
            once per session, since it does not learn.
        reference_name: what the evaluation screen calls it.
        evaluate_batch: the same evaluation as ``evaluate`` for a ``policy(observations, infos) ->
            actions`` (e.g. ``evaluate_segments(..., batched=True)``: the segments in step); used for
            the learned policy when given, ``evaluate`` for the reference.
        evaluate_steps: timesteps of the evaluation segment (1000 in the paper); for an episode
            evaluation, the most steps per episode.
        history: statistics of the frames before this run (a resumed session): ``frames``,
            ``lanes`` (lane -> count), ``collisions``, ``episodes`` (``[return, steps, person's
            steps]`` per finished episode), ``episode`` (the same for the one in progress),
            ``view`` (the highway's last recorded view; a new ``view`` event is written at the
            start when ``view`` differs from it).
        reaction_s: the person's reaction time (`REACTION_SECONDS`): the wrapper's
            ``reaction_frames`` is this many seconds of frames at the current rate (0 takes nothing back).

    Public state for tests and scripts: `frame`, `obs`, `info`, `last_cba` (``info["cba"]`` of
    the last frame), `last_decision` (the latest `cba.Decision`; a lane change makes none), `waiting`,
    `tick_times` (perf_counter of every tick), `retrains` (finished retrains), `retrain_spans`
    ((start, end) perf_counter of each retrain).
    """

    TITLE = "cba-teach"
    #: The app's own keys, after the teaching keys (`cbatui.keys.APP_KEYS`); pause is on space
    #: unless space teaches an action, and on p always.
    APP_BINDINGS = [
        Binding("f", "toggle_fps", "5/2fps"),
        Binding("space", "pause", "Pause"),
        Binding("p", "pause", "Pause", show=False),
        Binding("plus", "autonomy(0.05)", "Auto+"),
        Binding("equals_sign", "autonomy(0.05)", "Auto+", show=False),
        Binding("minus", "autonomy(-0.05)", "Auto-"),
        Binding("e", "evaluate", "Eval"),
        Binding("v", "toggle_view", "View"),
        Binding("u", "undo", "Undo"),
        Binding("backspace", "undo", "Undo", show=False),
        Binding("q", "quit_session", "Quit"),
        Binding("question_mark", "help", "Keys"),
    ]

    fps: reactive[float] = reactive(5.0, init=False)
    paused: reactive[bool] = reactive(False, init=False)

    def __init__(self, wrapper, *, fps=None, seed=None, obs=None, info=None, ticking=True, evaluate=None,
                 evaluate_steps=1000, history=None, keys=None, start_card=None, reference=None,
                 reference_name="teacher", evaluate_batch=None, view=None, reaction_s=REACTION_SECONDS):
        super().__init__()
        from wrappers.envs import action_meanings, env_note
        method = wrapper.method
        self.method_name = method.name
        default_fps = float(method.default_fps)
        fps = default_fps if fps is None else fps
        if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (fps > 0 and math.isfinite(fps)):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        self.wrapper = wrapper
        self.highway = is_highway(wrapper)
        n = int(wrapper.action_space.n)
        names = action_meanings(wrapper)
        self.action_names = names or tuple(str(a) for a in range(n))
        self.keys = keys if keys is not None else (HIGHWAY_KEYS if self.highway else default_keys(names, n))
        """The `cbatui.keys.KeyMap`: which key teaches which action."""
        self.caption = None if self.highway else env_note(wrapper)
        """The line under the view: what the task is (`wrappers.envs.env_note`), or None."""
        view = DEFAULT_VIEW if view is None else view
        if view not in VIEWS:
            raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
        self.view = view if self.highway else "road"
        """The highway's view: ``"sensed"`` (what the agent senses, `wrappers.highway.sensed_view`; the
        default, `DEFAULT_VIEW`) or ``"road"`` (every car as it is); ``v`` switches. Other envs show
        their own view."""
        self._bind_keys()
        self._seed = seed
        self.obs, self.info = obs, (info or {})
        self._ticking = bool(ticking)
        self.starting = self._ticking if start_card is None else bool(start_card)
        """True while the start card is shown (the road waits for the person's first key)."""
        self._evaluate, self._evaluate_batch = evaluate, evaluate_batch
        self._evaluate_steps = int(evaluate_steps)
        self._reference, self.reference_name = reference, str(reference_name)
        self._reference_result = None  # the reference's evaluation, once made
        self.set_reactive(TeachApp.fps, float(fps))
        if isinstance(reaction_s, bool) or not isinstance(reaction_s, (int, float)) \
                or not (reaction_s >= 0 and math.isfinite(reaction_s)):
            raise ValueError(f"reaction_s must be a number of seconds >= 0, got {reaction_s!r}")
        self.reaction_s = float(reaction_s)
        self._set_reaction_frames()
        self._waited = 0.0  # seconds the agent has waited for the current answer (frames at their own rate)
        self._timer = None
        self._key = None
        history = history or {}
        self.frame = int(history.get("frames", 0))
        self._lanes = Counter({int(k): int(v) for k, v in (history.get("lanes") or {}).items()})
        self.collisions = int(history.get("collisions", 0))
        self._recorded_view = (history.get("view") or "road") if self.highway else "road"  # the file's last view
        self._episodes = [tuple(e) for e in history.get("episodes") or ()]  # (return, steps, person's steps)
        current = history.get("episode") or (0.0, 0, 0)
        self._episode = [float(current[0]), int(current[1]), int(current[2])]
        self._recent = deque((1 if x == 1 else 0 for x in history.get("recent") or ()), maxlen=RECENT)
        self.last_cba = {}
        self.last_decision = None
        self.message = ""
        self._event = False  # the message is an event's (it stays until it fades), not the wait's
        self.agent_choice = None  # the agent's own choice this frame, in words (the phase line shows it)
        self._agent_action = None  # the action of the agent's last own choice (a correction may agree with it)
        self.tick_times: list[float] = []
        self.retrains = 0
        self.retrain_spans: list[tuple[float, float]] = []
        self._retraining = False
        self._evaluating = False
        self._undoing = False       # a withdrawal runs (or waits for a retrain to finish): frames wait
        self._undo_pending = False  # it waits for the retrain in progress
        self._undo_floor = len(wrapper.learner.demonstrations)  # what this app session may take back
        self.undos = 0
        """Demonstrations taken back with ``u`` in this session."""
        self._too_small = False
        self._modal = False
        self._session_closed = False
        self.write_error = None
        """Why the recording could not be written (a full disk), once that happened; the app then stops."""

    # -- layout ------------------------------------------------------------------------------

    def _bind_keys(self) -> None:
        """The teaching keys first (the footer's order), then the app's own; the footer shows as many
        of the app's as fit in `MIN_SIZE`'s width, by `FOOTER_PRIORITY` (``?`` lists them all)."""
        taught = {b.key for b in self.keys}
        app = [b for b in self.APP_BINDINGS if b.key not in taught and (self.highway or b.key != "v")]
        shown = {b.key for b in app if b.show or (b.key == "p" and "space" in taught)}

        def fitting(labels):
            width = sum(len(b.glyph) + len(labels[b.key]) + 2 for b in self.keys)
            fits = set()
            for group in FOOTER_PRIORITY:
                items = [b for b in app if b.key in group and b.key in shown]
                need = sum(len(_FOOTER_KEYS.get(b.key, b.key)) + len(b.description) + 2 for b in items)
                if items and width + need - 1 <= MIN_SIZE[0]:
                    fits.update(b.key for b in items)
                    width += need
            return fits

        labels = {b.key: b.label for b in self.keys}
        fits = fitting(labels)
        if not _FOOTER_MUST <= fits | (_FOOTER_MUST - shown):  # many actions: the arrows' names give way
            labels = {b.key: " " if b.key in _ARROWS else b.label for b in self.keys}
            fits = fitting(labels)
        for b in self.keys:
            self.bind(b.key, f"teach({b.action})", description=labels[b.key])
        for b in app:
            self.bind(b.key, b.action, description=b.description, show=b.key in fits)

    def on_mount(self) -> None:
        if self.obs is None:
            self.obs, self.info = self.wrapper.reset(seed=self._seed)
        if self.view != self._recorded_view:  # the recording says what the person sees from here on
            try:
                self.wrapper.record_event("view", view=self.view)
            except OSError as e:
                self._recording_failed(e)
        self._set_view_class()
        self._check_size(self.size.width, self.size.height)
        self._show()
        if self.starting:
            self.push_screen(StartScreen(self.start_text(), {b.key: b.action for b in self.keys}))
        if self._ticking:
            self._start_timer()
            self._quit_on_signals(self.action_quit_session)  # the recording ends as on a quit

    def _start_timer(self) -> None:
        if self._timer is not None:
            self._timer.stop()
        self._timer = self.set_interval(1.0 / self.fps, self.tick, name="frame")

    def begin(self, action=None) -> None:
        """Close the start card and start the road; ``action`` (the key that started it) becomes
        the first frame's input in the initial phase, where it is the first demonstration, and
        while the agent has no model yet, when it asks on the first frame and the key is the
        answer (with a model, the key only starts the road: it would correct the agent's first
        choice, unseen). Nothing happens when the card is not shown, help is open over it or the
        terminal is too small (the card is hidden then)."""
        if not self.starting or self._modal or self._too_small:
            return
        self.starting = False
        if isinstance(self.screen, StartScreen):
            self.pop_screen()
        self._key = action if self.initial_phase or self.wrapper.learner.trained_on == 0 else None
        self._show()

    def recording_path(self):
        """The recording's absolute path (a `pathlib.Path`), or None when nothing is recorded."""
        path = self.wrapper.recording_path
        return None if path is None else path.resolve()

    def start_text(self) -> str:
        """What the start card says: the initial phase, when the agent asks, what a key means while
        it acts, the keys and where the recording goes (absolute); each line fits the card's box
        at 80 columns (74 characters)."""
        import textwrap

        m, keys = self.wrapper.method, self.keys.hint()
        drive = "drive" if self.highway else "act"
        idle = "keep the lane" if self.highway else f"{self.action_names[self.wrapper.idle_action]}"
        left = max(0, self.wrapper.initial_demos - self.wrapper.learner.demonstration_counts()["initial"])
        paras = [f"{m.name.upper()}: {m.title}"]
        if self.highway:
            paras.append("You drive on a five-lane road: LS left shoulder, L C R the traffic lanes, "
                         "RS right shoulder. The agent learns to drive from you.")
            if self.view == "sensed":
                ahead = " ahead" if self.wrapper.unwrapped.config["features"] == "ahead" else ""
                paras.append(f"The road shows what the agent senses: its nearest car{ahead} in each lane, "
                             "with its sensors' noise (v: the whole road).")
        elif self.caption:
            paras.append(f"{self.caption[:1].upper()}{self.caption[1:]}. The agent learns from you.")
        if self.frame:  # a resumed session
            n = len(self.wrapper.learner.demonstrations)
            paras.append(f"This session goes on where its recording stopped: frame {self.frame}, {n} "
                         f"demonstration{'s' * (n != 1)} so far.")
        if left:
            how_many = f"{left} more of the {self.wrapper.initial_demos} initial" if self.frame and \
                left < self.wrapper.initial_demos else f"{left}"
            paras.append(f"First you {drive} alone for {how_many} demonstrations: each decision is one "
                         f"(no key: {idle})" + ("; a lane change takes 3 frames and counts once." if self.highway
                                                else "."))
        then = "Then the agent" if left else "The agent"
        if m.asks:
            paras.append(f"{then} {drive}s. When it is unsure, or meets something unlike what you "
                         f"showed it, everything stops and it asks: press {keys}.")
        if m.corrections:
            paras.append(f"When it does something wrong, press the right key at once: it corrects the "
                         f"choice the agent just made.")
        elif m.teacher_initiated:
            paras.append(f"{then} {drive}s; press {keys} whenever you want to show it what to do.")
        else:
            paras.append("While it acts on its own, keys are ignored.")
        pause = self.pause_key
        items = (f"{keys} {drive}", "u undo", f"{pause} pause", "e evaluate",
                 *([f"v {'whole road' if self.view == 'sensed' else 'what the agent senses'}"]
                   if self.highway else []), "? help", "q quit")
        # no-break spaces inside each item: a line breaks between "? help" and "q quit", never in one
        paras.append("Keys: " + " · ".join(item.replace(" ", "\u00a0") for item in items))
        where = self.recording_path()
        paras.append("Recording (line by line, so nothing is lost): "
                     + (str(where) if where is not None else "none"))
        lines = []
        for i, p in enumerate(paras):
            if i in (1, len(paras) - 2):
                lines.append("")
            lines += textwrap.wrap(p, 74, break_on_hyphens=False)
        return "\n".join([*lines, "", f"Press {keys} to start (or enter)."])

    def _set_reaction_frames(self) -> None:
        self.wrapper.reaction_frames = int(self.reaction_s * self.fps + 1e-9)  # the frames a reaction spans

    def watch_fps(self, fps: float) -> None:
        self._set_reaction_frames()
        if not self._session_closed:
            try:
                self.wrapper.record_event("fps", fps=fps)
            except OSError as e:
                self._recording_failed(e)
                return
        if self._ticking and self._timer is not None:
            self._start_timer()
        self._show()

    def watch_paused(self, paused: bool) -> None:
        self._show()

    @property
    def message(self) -> str:
        """The last event in words (what a key counted as, a blocked move, ...); it fades after
        `MESSAGE_SECONDS` of frames unless something new happens."""
        if self.frame - self._message_frame > max(3, round(MESSAGE_SECONDS * self.fps)):
            return ""
        return self._message

    @message.setter
    def message(self, text: str) -> None:
        self._message, self._message_frame = str(text), self.frame

    # -- the frame tick ------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        """True when frames advance (not paused, not evaluating, no modal open, big enough)."""
        return not self.paused and self._unheld

    @property
    def _unheld(self) -> bool:
        """Nothing but the pause keeps frames from advancing."""
        return not (self.starting or self._evaluating or self._undoing or self._modal or self._too_small
                    or self._session_closed)

    @property
    def waiting(self) -> bool:
        """True while the agent asked for help and no key answered yet (the road is frozen)."""
        return cba_field(self.last_cba, "source") == "waiting"

    @property
    def initial_phase(self) -> bool:
        """True during the non-interactive start (the teacher drives, every frame is a demonstration)."""
        return bool(self.wrapper.in_initial_phase)

    def tick(self) -> None:
        """One frame: the buffered key (or none) goes to ``wrapper.step``; the view follows.

        Does nothing while the app is paused, evaluating, showing a modal screen or too small.
        """
        if not self.running:
            return
        self.tick_times.append(time.perf_counter())
        key, self._key = self._key, None  # None: no key (the wrapper drives forward in the initial phase)
        try:
            self.obs, reward, terminated, truncated, self.info = self.wrapper.step(key)
        except OSError as e:
            self._recording_failed(e)
            return
        self.frame += 1
        self.last_cba = self.info.get("cba") or {}
        if cba_field(self.last_cba, "decision") is not None:
            self.last_decision = cba_field(self.last_cba, "decision")
        self._absorb(key, reward)
        if terminated or truncated:
            self._episode_ended(bool(terminated))
            try:
                self.obs, self.info = self.wrapper.reset()
            except OSError as e:
                self._recording_failed(e)
                return
        self._maybe_retrain()
        self._show()

    def _recording_failed(self, error) -> None:
        """The recording cannot be written (the disk is full): stop, keeping what was written."""
        text = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
        self.write_error = " ".join(text.split())
        self.close_session()
        self.exit(self.frame, return_code=1)

    def _episode_ended(self, terminated: bool) -> None:
        ret, steps, person = self._episode
        self._episodes.append((ret, steps, person))
        how = "ended" if terminated else "reached its time limit"
        self._say(f"episode {len(self._episodes)} {how} after {steps} steps: return {ret:.4g}; a new one begins")
        self._episode = [0.0, 0, 0]

    def episode_stats(self) -> EpisodeStats:
        """The episodes of this session (the panel's and the evaluation's "yours")."""
        done = self._episodes
        steps = sum(e[1] for e in done)
        return EpisodeStats(number=len(done) + 1, current_return=self._episode[0],
                            returns=tuple(e[0] for e in done),
                            own_returns=tuple(e[0] for e in done if e[1] and e[2] == e[1]),
                            person_share=(sum(e[2] for e in done) / steps) if steps else None)

    def _absorb(self, key, reward=0.0) -> None:
        cba = self.last_cba
        source = cba_field(cba, "source")
        self.agent_choice = None
        if source == "waiting":
            self._waited += 1.0 / self.fps  # each waiting frame at the rate it ran at (f may change it)
            if not self._held():  # a fresh event (an undo, a blocked move) stays until it fades
                # the frame count is the person's time and runs on; the wait says so
                waited = f" · {self._waited:.0f} s" if self._waited >= 1.0 - 1e-9 else ""
                self.message = (f"the road waits for your answer{waited}" if self.highway
                                else f"waiting for your answer ({self.keys.hint()}){waited}")
                self._event = False
            return
        self._waited = 0.0
        self._episode[0] += float(reward)
        self._episode[1] += 1
        if source in _PERSON_SOURCES:
            self._episode[2] += 1
        lane = self.info.get("lane")
        if lane is not None:
            self._lanes[int(lane)] += 1
        if self.info.get("collision"):
            self.collisions += 1
        decision = cba_field(cba, "decision")
        if decision is not None and source != "initial":
            self._recent.append(1 if cba_field(decision, "autonomous") else 0)
        counted = cba_field(cba, "counted_as")
        chose, self._agent_action = self._agent_action, None
        if key is not None and counted == "corrective" and key == chose:
            self._say(f"key {self._key_name(key)} agrees with its last choice (counted as a correction)")
        elif key is not None and counted:
            self._say(f"key {self._key_name(key)} counted as {COUNTED_WORDS.get(counted, counted)}")
        elif source == "agent" and cba_field(cba, "action") is not None:
            self.agent_choice = self._key_name(cba_field(cba, "action"))
        if source == "agent":
            self._agent_action = cba_field(cba, "action")
        if self.highway and self.info.get("blocked"):
            a = cba_field(cba, "action")
            who = "your" if source in _PERSON_SOURCES else "the agent's"
            side = "left of LS" if a == 1 else "right of RS"
            self._say(f"BLOCKED: {who} {self._key_name(a)} leads off the road (no lane {side}); it kept the lane")

    def _say(self, text: str) -> None:
        """Show an event's message (a key counted, an undo, the knob, a blocked move, an episode's
        end) until it fades after `MESSAGE_SECONDS`, unless a newer event replaces it. It takes the
        agent's choice off the phase line for this frame, as it took the last line before."""
        self.message = text
        self._event = True
        self.agent_choice = None

    def _held(self) -> bool:
        return self._event and bool(self.message)

    def _key_name(self, action) -> str:
        """How the panel names an action: its key's glyph and name (``← left``), or the name alone."""
        from cbatui.keys import GLYPHS

        names = self.action_names
        name = names[action] if isinstance(action, int) and 0 <= action < len(names) else str(action)
        key = self.keys.key_for(action) if isinstance(action, int) else None
        return f"{GLYPHS.get(key, key)} {name}" if key else name

    # -- retraining off the UI thread ---------------------------------------------------------

    @property
    def retrain_due(self) -> bool:
        """The wrapper says a retrain is due (every ``retrain_every`` demonstrations, when a state
        is shown a second time before that, and when the non-interactive start ends)."""
        return self.wrapper.retrain_due

    def _maybe_retrain(self) -> None:
        if not self._retraining and self.retrain_due:
            self._retraining = True
            self._retrain()

    @work(thread=True, group="retrain", exit_on_error=False)
    def _retrain(self) -> int:
        t0 = time.perf_counter()
        self.wrapper.learner.retrain()
        self.retrain_spans.append((t0, time.perf_counter()))
        return self.wrapper.learner.trained_on

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        worker = event.worker
        if worker.group == "retrain" and worker.is_finished:
            self._retraining = False
            if event.state == WorkerState.SUCCESS:
                self.retrains += 1
            elif event.state == WorkerState.ERROR:
                self.notify(f"retrain failed: {worker.error}", severity="error", timeout=10)
            if self._undoing:  # an undo waited for this retrain
                self._withdraw()
            self._show()
        elif worker.group == "undo" and worker.is_finished:
            self._undoing = False
            if event.state == WorkerState.SUCCESS and worker.result is not None:
                self.undos += 1
                demo = worker.result
                self._say(f"took back {UNDO_WORDS.get(demo.source, demo.source)}: {self._key_name(demo.action)}")
            elif event.state == WorkerState.ERROR:
                if isinstance(worker.error, OSError):
                    self._recording_failed(worker.error)
                    return
                self.notify(f"undo failed: {worker.error}", severity="error", timeout=10)
            self._show()
        elif worker.group == "evaluate" and worker.is_finished:
            self._evaluating = False
            if event.state == WorkerState.SUCCESS:
                self._modal = True
                self.push_screen(EvaluationScreen(worker.result, trained_on=self.wrapper.learner.trained_on,
                                                  steps=self._shown_evaluate_steps(), session=self.episode_stats()),
                                 self._modal_closed)
            elif event.state == WorkerState.ERROR:
                self.notify(f"evaluation failed: {worker.error}", severity="error", timeout=10)
            self._show()

    # -- the view ---------------------------------------------------------------------------

    def _phase(self) -> str:
        if self._evaluating:
            return "evaluating"
        if self._undoing:
            return "undoing"
        if self.starting:
            return "ready"
        if self.paused:
            return "paused"
        if self.waiting:
            return "asks"
        if self.initial_phase:
            return "initial"
        if self.frame == 0:
            return "starting"
        if cba_field(self.last_cba, "source") == "demonstration":  # this frame ran the answer to a request
            return "answered"
        return "teacher" if self.method_name == "tg" else "acting"

    def status_view(self) -> StatusView:
        """The status panel's snapshot of the session now."""
        decision = self.last_decision
        total = sum(self._lanes.values())
        lanes = tuple(self._lanes.get(i, 0) / total for i in range(5)) if total else None
        share = sum(self._recent) / len(self._recent) if self._recent else None

        def pick(name):
            return _finite(cba_field(decision, name))

        return StatusView(
            method=self.method_name, fps=self.fps, frame=self.frame, phase=self._phase(),
            counts=self.wrapper.learner.demonstration_counts(),
            initial_target=self.wrapper.initial_demos,
            autonomous_share=share, recent=len(self._recent),
            confidence=pick("confidence"), confidence_threshold=pick("confidence_threshold"),
            boundary=cba_field(decision, "boundary"), distance=pick("distance"),
            distance_threshold=pick("distance_threshold"), show_confidence=self.method_name != "tg",
            collisions=self.collisions, steps=total, lanes=lanes, autonomy=float(self.wrapper.learner.autonomy),
            trained_on=int(self.wrapper.learner.trained_on), retraining=self._retraining, message=self.message,
            decision_current=cba_field(self.last_cba, "decision") is not None, keys=self.keys.hint(),
            pause_key=self.pause_key, agent_choice=self.agent_choice,
            episodes=None if self.highway else self.episode_stats())

    def _show(self) -> None:
        if not self.is_running or self._session_closed:
            return
        try:
            road, status = self.query_one(Road), self.query_one(StatusPanel)
        except Exception:  # not composed yet (a reactive fired during start-up)
            return
        if self.highway and self.view == "sensed":
            road.show_sensed(self.wrapper)
        else:
            rendered = self.wrapper.render()
            if self.highway and isinstance(rendered, str):
                road.show_road(rendered)
            else:
                road.show(rendered, self.caption)
        status.view = self.status_view()

    # -- actions ---------------------------------------------------------------------------

    def action_teach(self, action) -> None:
        """Buffer an action (its number, or its name) for the next frame tick; ignored while frames
        do not advance. On the start card, the key starts the road (`begin`) and is its first input."""
        key = self.action_names.index(action) if isinstance(action, str) else int(action)
        if self.starting:
            self.begin(key)
            return
        if self.paused and self._unheld:
            self._say("paused: space resumes, then the key counts")  # the key itself is not kept
            self._show()
            return
        if not self.running:
            return
        self._key = key

    def action_undo(self) -> None:
        """Take the last demonstration or correction of this session back (``wrapper.withdraw``, in
        a worker: a model trained on it is retrained on the rest first). Frames wait until it is
        done; a retrain in progress is waited for first. Recorded, so replays stay exact."""
        if self.starting or self._too_small or self._modal or self._evaluating or self._undoing \
                or self._session_closed:
            return
        if len(self.wrapper.learner.demonstrations) <= self._undo_floor:
            self._say("nothing to take back: undo reaches only what you gave since this session began")
            self._show()
            return
        self._undoing = self._undo_pending = True
        self._key = None
        if not self._retraining:
            self._withdraw()
        self._show()

    def _withdraw(self) -> None:
        if self._undo_pending:
            self._undo_pending = False
            self._run_withdraw()

    @work(thread=True, group="undo", exit_on_error=False)
    def _run_withdraw(self):
        return self.wrapper.withdraw()

    def action_toggle_fps(self) -> None:
        """Switch between 5 and 2 frames per second."""
        self.fps = 2.0 if self.fps == 5.0 else 5.0

    def action_toggle_view(self) -> None:
        """Switch the highway's view between what the agent senses and the whole road (the legend
        under the road says which is shown; the panel's messages stay)."""
        if not self.highway or self._session_closed or self._too_small:
            return
        self.view = "sensed" if self.view == "road" else "road"
        try:
            self.wrapper.record_event("view", view=self.view)
        except OSError as e:
            self._recording_failed(e)
        self._show()

    def action_pause(self) -> None:
        """Pause or resume the road."""
        if self._too_small or self.starting:
            return
        self.paused = not self.paused
        self._key = None

    def action_autonomy(self, delta: float) -> None:
        """Move the autonomy knob by ``delta`` within [0, 1]."""
        self.wrapper.learner.autonomy = min(1.0, max(0.0, round(float(self.wrapper.learner.autonomy) + float(delta), 2)))
        if not self._session_closed:  # the next frame records it too; this keeps a change made before quitting
            try:
                self.wrapper.record_event("autonomy", autonomy=float(self.wrapper.learner.autonomy))
            except OSError as e:
                self._recording_failed(e)
        self._say(f"knob moved: the agent {knob_words(self.wrapper.learner.autonomy)}")
        self._show()

    def action_evaluate(self) -> None:
        """Run the evaluation segment in a worker; the road pauses until the result is closed."""
        if self._evaluate is None:
            self.notify("no evaluation segment for this environment")
            return
        if self._evaluating or self._too_small or self.starting:
            return
        if self.wrapper.learner.trained_on == 0:
            given, need = self.wrapper.learner.demonstration_counts()["initial"], self.wrapper.initial_demos
            self.notify(f"no policy to evaluate yet: the first model comes when the {need} initial demonstrations "
                        f"are in ({given}/{need})" if given < need else
                        "no policy to evaluate yet: give some demonstrations first")
            return
        self._evaluating = True
        self._key = None
        self._show()
        self._run_evaluation()

    @work(thread=True, group="evaluate", exit_on_error=False)
    def _run_evaluation(self) -> dict:
        from wrappers.autonomy import observation_flattener

        learner, flat = self.wrapper.learner, observation_flattener(self.wrapper.observation_space)
        if self._evaluate_batch is not None:  # the same evaluation, one classifier call a step
            result = dict(self._evaluate_batch(lambda obs, infos: learner.act_batch([flat(o) for o in obs]),
                                               steps=self._evaluate_steps))
        else:
            result = dict(self._evaluate(lambda obs, info: learner.act(flat(obs)), steps=self._evaluate_steps))
        if self._reference is not None:
            if self._reference_result is None:
                self._reference_result = self._evaluate(self._reference, steps=self._evaluate_steps)
            result["reference"] = {"name": self.reference_name, **self._reference_result}
        return result

    def _shown_evaluate_steps(self) -> int:
        """The most steps an evaluation episode runs: ``evaluate_steps``, or the env's own time limit
        when that is shorter (CartPole-v1 ends at 500); the highway's segments are as long as asked."""
        spec = None if self.highway else getattr(self.wrapper.env, "spec", None)
        limit = getattr(spec, "max_episode_steps", None)
        return min(self._evaluate_steps, int(limit)) if limit else self._evaluate_steps

    def action_help(self) -> None:
        """Show the keys."""
        if self._modal:
            return
        self._modal = True
        self._key = None
        self.push_screen(HelpScreen(self.help_text()), self._modal_closed)

    @property
    def pause_key(self) -> str:
        """The key that pauses: space, or p when space teaches an action."""
        return "space" if self.keys.action_for("space") is None else "p"

    def help_text(self) -> str:
        """What ``?`` shows (`keys_help` for this session: its keys, method, initial phase and recording)."""
        pause = self.pause_key
        highway = self.highway and self.keys == HIGHWAY_KEYS
        return keys_help(self.keys, pause=pause, evaluate=_HIGHWAY_EVALUATE_LINE if self.highway else _EVALUATE_LINE,
                         method=self.method_name, initial=self.wrapper.initial_demos,
                         idle=None if self.highway else self.action_names[self.wrapper.idle_action],
                         record=self.recording_path(), highway=highway, view_key=self.highway)

    def _modal_closed(self, _result=None) -> None:
        self._modal = False
        self._show()

    def action_quit_session(self) -> None:
        """Quit; the recording is complete up to the last frame."""
        self.close_session()
        self.exit(self.frame)

    def action_help_quit(self) -> None:
        """ctrl+c quits as ``q`` does (Textual's own ctrl+c only says that ctrl+q quits)."""
        self.action_quit_session()

    def close_session(self) -> None:
        """Close the wrapper (and its recording). Safe to call twice."""
        if not self._session_closed:
            self._session_closed = True
            if self._timer is not None:
                self._timer.stop()
            self.wrapper.close()

    def on_unmount(self) -> None:
        self.close_session()
