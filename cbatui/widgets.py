"""Widgets of the teaching and replay apps: the env's view, the status panel, and the modal screens.

The apps own the session; widgets only show what they are given ("attributes down"): the app
calls `Road.show` with ``env.render()`` (the highway's road or another env's ``ansi`` text, or an
``rgb_array`` frame, drawn with half blocks to fit the widget) and sets `StatusPanel.view` (a
frozen `StatusView`), and the widgets re-render.

Example:
    >>> view = StatusView(method="cba", fps=5.0, frame=12, phase="asks")
    >>> "agent asks for help" in status_lines(view)[1]
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.reactive import reactive
from textual.screen import ModalScreen
from textual.widgets import Static

__all__ = ["StatusView", "EpisodeStats", "status_lines", "evaluation_rows", "Road", "StatusPanel", "TooSmall",
           "HelpScreen", "StartScreen", "EvaluationScreen", "knob_words", "ask_reason", "COUNTED_WORDS", "UNDO_WORDS",
           "LANE_LABELS", "LANE_SHORT", "PHASES", "KEY_GLYPHS"]

#: Names of the five lanes of the paper's highway, left to right (lane 0 is the left shoulder).
LANE_LABELS = ("left shoulder", "left", "centre", "right", "right shoulder")
#: Short lane names for the status panel.
LANE_SHORT = ("LS", "L", "C", "R", "RS")
#: Arrow glyphs for the three actions.
KEY_GLYPHS = {"forward": "↑", "left": "←", "right": "→"}

#: phase -> (the words on the state line, style); ``{keys}`` stands for the teaching keys, ``{drive}``
#: for "drive" (the highway) or "act" (any other env)
PHASES = {
    "initial": ("initial demonstrations: you {drive}, every frame is a demonstration", "bold black on cyan"),
    "asks": ("agent asks for help: press {keys} to show it what to do", "bold black on yellow"),
    "acting": ("the agent {drive}s on its own", "green"),
    "answered": ("the agent does what you showed it", "green"),
    "teacher": ("the agent {drive}s; press {keys} to demonstrate", "green"),
    "paused": ("paused ({pause} resumes)", "bold white on blue"),
    "evaluating": ("evaluating the policy alone (the road waits)…", "bold white on magenta"),
    "starting": ("starting…", "dim"),
    "ready": ("ready: press {keys} to start", "bold white on blue"),
    "undoing": ("taking your last demonstration back…", "bold white on magenta"),
    "replay": ("replay", "cyan"),
    "replay-asks": ("the agent asked here; frozen frames pass quickly", "bold black on yellow"),
    "replay-paused": ("replay paused (space plays, n steps one frame)", "bold white on blue"),
    "replay-end": ("end of the recording", "bold white on blue"),
}


@dataclass(frozen=True)
class EpisodeStats:
    """The env's episodes so far, for the panel of an env other than the highway."""

    number: int = 1
    """The episode in progress (1-based)."""
    current_return: float = 0.0
    """Its return so far."""
    returns: tuple = ()
    """The returns of the finished episodes."""
    own_returns: tuple = ()
    """The returns of the finished episodes in which the person chose every action."""
    person_share: float | None = None
    """The share of the finished episodes' actions the person chose (None before one finished)."""

    @property
    def mean_return(self) -> float | None:
        """Mean return of the finished episodes (None before one finished)."""
        return sum(self.returns) / len(self.returns) if self.returns else None

    @property
    def own_mean(self) -> float | None:
        """Mean return of the finished episodes that were all the person's (None: none was)."""
        return sum(self.own_returns) / len(self.own_returns) if self.own_returns else None


@dataclass(frozen=True)
class StatusView:
    """Everything the status panel shows, as one immutable snapshot built by the app."""

    method: str
    """The method: tg, ce_s, ce_m, cd or cba."""
    fps: float
    """Frames per second in force."""
    frame: int
    """Frames shown so far in this session."""
    phase: str = "acting"
    """A key of `PHASES`."""
    counts: dict = field(default_factory=dict)
    """Demonstrations by source (initial, requested, corrective, teacher)."""
    initial_target: int = 0
    """Size of the non-interactive start (0: none)."""
    autonomous_share: float | None = None
    """Share of recent decided steps the agent took on its own (None before any)."""
    recent: int = 0
    """How many recent steps the share is over."""
    confidence: float | None = None
    """The current decision's confidence c."""
    confidence_threshold: float | None = None
    """tau_conf of the decision boundary of the current decision."""
    boundary: int | None = None
    """That decision boundary."""
    distance: float | None = None
    """Distance to the nearest demonstrated state."""
    distance_threshold: float | None = None
    """tau_dist."""
    show_confidence: bool = True
    """False in tg: no confidence feedback."""
    collisions: int = 0
    """Timesteps spent in collision."""
    steps: int = 0
    """Timesteps the road has run (the share of them in collision is shown beside the count)."""
    lanes: tuple | None = None
    """Lane preference so far: one fraction per lane."""
    autonomy: float | None = None
    """The sliding autonomy knob (0.5 = as learned)."""
    trained_on: int = 0
    """Demonstrations the model in force was trained on."""
    retraining: bool = False
    """A retrain runs in the background."""
    message: str = ""
    """The last event in words (what the last key counted as, a mismatch, …)."""
    decision_current: bool = True
    """False when this frame made no decision (a lane change runs): the numbers are the last decision's."""
    keys: str = "← ↑ →"
    """The teaching keys, as the prompts name them."""
    pause_key: str = "space"
    """The key that pauses and resumes (``p`` when space teaches an action)."""
    agent_choice: str | None = None
    """The action the agent chose on its own this frame, in words (``↑ forward``), or None."""
    episodes: EpisodeStats | None = None
    """Episodes and returns, shown instead of collisions and lanes (an env other than the highway)."""
    speed: float | None = None
    """The player's speed, times the recorded frame rate (None: a live session, whose fps is shown)."""
    total: int | None = None
    """The player: how many frames the recording holds."""
    pressed: str | None = None
    """The player: what the person pressed on the frame shown, in words."""


def _num(x, fmt="{:.2f}"):
    if x is None:
        return "—"
    x = float(x)
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return fmt.format(x)


def _method(name):
    from cba import METHODS

    return METHODS.get(name)


def knob_words(autonomy) -> str:
    """The autonomy knob in words: how often the agent asks compared with what it learned.

    Example:
        >>> knob_words(0.5), knob_words(0.65), knob_words(0.0)
        ('asks as learned', 'asks less (knob 0.65)', 'always asks (knob 0.00)')
    """
    a = float(autonomy)
    if a == 0.5:
        return "asks as learned"
    if a >= 1.0:
        return "never asks (knob 1.00)"
    if a <= 0.0:
        return "always asks (knob 0.00)"
    return f"asks {'less' if a > 0.5 else 'more'} (knob {a:.2f})"


def ask_reason(view: StatusView) -> str:
    """Why the agent asks, in words, from the decision's two tests (Algorithm 2, line 9): the
    confidence test failed ("unsure here"), the distance test failed ("nothing like this in what
    you showed me"), or both; "nothing learned yet" before the first model.

    Example:
        >>> ask_reason(StatusView(method="cba", fps=5, frame=1, confidence=0.4, confidence_threshold=0.8,
        ...                       distance=1.0, distance_threshold=5.0, trained_on=300))
        'unsure here'
        >>> ask_reason(StatusView(method="cba", fps=5, frame=1, confidence=0.99, confidence_threshold=0.8,
        ...                       distance=9.0, distance_threshold=5.0, trained_on=300))
        'nothing like this in what you showed me'
    """
    c, tc, d, td = view.confidence, view.confidence_threshold, view.distance, view.distance_threshold
    if not view.trained_on or c is None or math.isnan(c):
        return "nothing learned yet"
    unsure = tc is not None and not c > tc
    unfamiliar = d is not None and td is not None and not d < td
    if unsure and unfamiliar:
        return "unsure, and nothing like this in what you showed me"
    if unfamiliar:
        return "nothing like this in what you showed me"
    if unsure:
        return "unsure here"
    return "the knob says always ask"


#: What an undo took back (a demonstration's source), in words short enough for the panel's line.
UNDO_WORDS = {"initial": "an initial demonstration", "requested": "an answer", "corrective": "a correction",
              "teacher": "a demonstration"}
#: What a key counted as (the recording's ``counted_as``), in words.
COUNTED_WORDS = {"initial": "an initial demonstration", "requested": "your answer",
                 "corrective": "a correction of its last choice", "teacher": "a demonstration",
                 "ignored": "ignored (this mode takes no keys while the agent acts)"}


def _test(value, threshold, above: bool) -> str:
    """``0.42 ✗ (acts above 0.80)``: a number, whether it passes its test, and the test; with as
    many digits as it takes for the two to read differently (``0.664 ✗ (acts above 0.665)``), and
    a threshold below 0.01 in the ``1e-06`` form.

    An infinite distance says what it means: a state unlike any shown (a discrete square never
    demonstrated), for which no threshold is near.

    Example:
        >>> _test(0.6641, 0.6648, True), _test(0.0, 1.4e-06, False)
        ('0.664 ✗ (acts above 0.665)', '0.00 ✓ (acts below 1.4e-06)')
        >>> _test(math.inf, 10.1, False)
        '∞ ✗ (nothing like it shown)'
    """
    if threshold is None or (isinstance(threshold, float) and math.isinf(threshold)):
        return _num(value)
    if not above and value is not None and math.isinf(value) and value > 0:
        return f"{_num(value)} ✗ (nothing like it shown)"
    ok = value is not None and not math.isnan(value) and (value > threshold if above else value < threshold)
    shown_value, shown_threshold = _num(value), _num(threshold)
    if threshold == 0:
        shown_threshold = "0"
    elif threshold is not None and 0 < abs(threshold) < 0.01:
        shown_threshold = f"{threshold:.2g}"
    else:
        for digits in range(3, 7):  # 0.66 against 0.66 reads as a wrong mark
            if shown_value != shown_threshold or value is None or math.isnan(value):
                break
            shown_value, shown_threshold = _num(value, f"{{:.{digits}f}}"), _num(threshold, f"{{:.{digits}f}}")
    return f"{shown_value} {'✓' if ok else '✗'} (acts {'above' if above else 'below'} {shown_threshold})"


def status_lines(view: StatusView) -> list[str]:
    """The status panel as plain lines of at most 80 characters (the panel adds the colours): the
    numbers that apply to the method (no confidence or knob where the agent never asks, cd and
    tg), why the agent asks in words, lanes named as on the road (LS L C R RS).

    Example:
        >>> lines = status_lines(StatusView(method="tg", fps=2.0, frame=3, confidence=0.5, show_confidence=False))
        >>> any("confidence" in line for line in lines)
        False
        >>> any("confidence" in line for line in status_lines(StatusView(method="cd", fps=2.0, frame=3)))
        False
    """
    c = view.counts or {}
    m = _method(view.method)
    asks = m is None or m.asks
    knob = "" if view.autonomy is None or not asks else f" · {knob_words(view.autonomy)}"
    model = f" · model on {view.trained_on} demos" if view.trained_on else " · no model yet"
    if view.retraining:
        model += " (retraining)"
    if view.speed is not None:  # the player: speed as a multiplier, frame N of M
        of = f" of {view.total}" if view.total else ""
        head = f"{view.method.upper()} replay · x{view.speed:g} · frame {view.frame}{of}{knob}{model}"
    else:
        head = f"{view.method.upper()} · {_num(view.fps, '{:g}')} fps · frame {view.frame}{knob}{model}"
    drive = "drive" if view.episodes is None else "act"
    words = PHASES.get(view.phase, (view.phase, ""))[0].format(keys=view.keys, drive=drive, pause=view.pause_key)
    if view.phase == "initial" and view.initial_target:
        words = f"initial demonstrations {c.get('initial', 0)}/{view.initial_target}: you {drive} ({view.keys})"
        if view.episodes is None:
            words += "; a lane change counts once"
    elif view.phase == "asks":
        words = f"agent asks for help: {ask_reason(view)}. Press {view.keys} to show it what to do"
        for cut in (" to show it", ". Press "):  # the footer shows the keys too
            if len(words) > 80:
                words = words[:words.index(cut)]
    elif view.phase == "replay-asks":
        words = f"the agent asked here ({ask_reason(view)}); frozen frames pass quickly"
    elif view.phase == "acting" and view.agent_choice:
        words += f" · chose {view.agent_choice}"
    elif view.phase in ("replay", "replay-paused") and view.agent_choice:
        words += f" · agent chose {view.agent_choice}"
    if view.pressed is not None:
        words = f"pressed: {view.pressed:<12} · {words}"
        for cut in ("; frozen frames", " (space plays, n steps one frame)"):
            if len(words) > 80 and cut in words:
                words = words.replace(cut, "")
    parts = [("initial", "initial")]  # what the method uses, and any other source it has counts of
    if m is None or m.asks or c.get("requested"):  # (cd asks before its first model)
        parts.append(("requested", "answers"))
    if m is None or m.corrections or c.get("corrective"):
        parts.append(("corrective", "corrections"))
    if m is None or m.teacher_initiated or c.get("teacher"):
        parts.append(("teacher", "shown"))
    total = sum(c.get(k, 0) for k in ("initial", "requested", "corrective", "teacher"))
    demos = f"demonstrations {total}: " + " · ".join(f"{name} {c.get(k, 0)}" for k, name in parts)
    if view.phase == "initial" or view.autonomous_share is None:
        share = ""  # nothing decided yet: the start is all yours
    elif asks:
        share = f"the agent acted alone {100 * view.autonomous_share:.0f}% of the last {view.recent} steps"
    else:
        share = {"cd": "a key right after a wrong move corrects it",
                 "tg": f"press {view.keys} any time to show it"}.get(view.method, "")
    ep = view.episodes
    sep = " · " if share else ""
    if ep is None:
        pct = f" ({100 * view.collisions / view.steps:.1f}%)" if view.steps else ""  # as the evaluation counts
        stats = f"{share}{sep}collisions {view.collisions} timesteps{pct}"
        if len(stats) > 80:
            stats = f"{share}{sep}collisions {view.collisions}{pct}"
    else:
        stats = f"{share}{sep}episode {ep.number}: return {_ret(ep.current_return)} so far"
    lines = [head, words, demos, stats]
    if view.show_confidence and asks:  # blank before any decision: the panel keeps its height
        last = "" if view.decision_current else "last decision: "
        tests = (f"confidence {_test(view.confidence, view.confidence_threshold, True)} · "
                 f"distance {_test(view.distance, view.distance_threshold, False)}")
        if len(last) + len(tests) > 80:
            last = "last: " if last else ""
        if len(last) + len(tests) > 80:
            tests = tests.replace("(acts above ", "(above ").replace("(acts below ", "(below ")
        lines.append("" if view.phase == "initial" or not view.trained_on else last + tests)
    if ep is not None:
        lines.append(_episodes_line(ep))
    elif view.lanes:
        lines.append("lanes " + " · ".join(f"{name} {100 * f:.0f}%" for name, f in zip(LANE_SHORT, view.lanes)))
    else:
        lines.append("lanes —")
    lines.append(view.message)
    return [line if len(line) <= 80 else line[:79] + "…" for line in lines]


def _ret(x) -> str:
    return "—" if x is None else f"{float(x):.4g}"


def _episodes_line(ep: EpisodeStats) -> str:
    if not ep.returns:
        return "finished episodes 0"
    line = f"finished episodes {len(ep.returns)}: mean return {_ret(ep.mean_return)} · last {_ret(ep.returns[-1])}"
    if ep.own_returns:
        line += f" · all yours {_ret(ep.own_mean)}"
    return line


def _marks_without_colour(text: Text) -> Text:
    """An ansi render's colours as marks that survive ``NO_COLOR``: a background colour (FrozenLake's
    agent, Taxi's taxi) becomes reverse video, a foreground colour bold."""
    from rich.style import Style

    out = Text(text.plain, no_wrap=True)
    for span in text.spans:
        style = span.style if isinstance(span.style, Style) else Style.parse(str(span.style))
        if style.bgcolor is not None:
            out.stylize("reverse", span.start, span.end)
        elif style.color is not None:
            out.stylize("bold", span.start, span.end)
    return out


class Road(Static):
    """The env's view: text (the ASCII road, an ``ansi`` render) or an ``rgb_array`` frame in half blocks.

    `show` takes what ``env.render()`` returned; a frame is scaled to the widget's size, and drawn
    again when the widget is resized. The highway's road (`show_road`) is styled by the component
    classes `cbatui.road.ROAD_STYLES`, coloured in ``app.tcss``.
    """

    COMPONENT_CLASSES = {"road--agent", "road--contact", "road--car", "road--shoulder", "road--line",
                         "road--divider", "road--edge", "road--label", "road--ruler"}

    text = reactive("", layout=False)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.image = None
        """The rgb frame shown (None while the view is text)."""
        self.caption = None
        """A line under the view (what the task is), or None."""

    def watch_text(self, text: str) -> None:
        out = Text.from_ansi(text) if "\x1b" in text else Text(text)
        if "\x1b" in text and self.app.no_color:  # NO_COLOR drops colours: what they marked stays marked
            out = _marks_without_colour(out)
        if self.caption:
            out.append("\n" + self.caption, style="dim")
        self.update(out)

    def show_road(self, text: str, legend=None) -> None:
        """Show the highway's ASCII road (`cbatui.road.road_text`) in the road's styles, with
        ``legend`` under it (default `cbatui.road.LEGEND`, the whole road's)."""
        from cbatui.road import LEGEND, ROAD_STYLES, road_text

        styles = {name: self.get_component_rich_style(name, partial=True) for name in ROAD_STYLES}
        self.show(road_text(text, styles, legend=LEGEND if legend is None else legend))

    def show_sensed(self, env) -> None:
        """Show the highway ``env``'s road as its agent senses it (``road_view(sensed=True)``,
        `wrappers.highway.sensed_view`), with that view's legend for the env's ``features``
        ("ahead": no car behind is sensed)."""
        from cbatui.road import SENSED_AHEAD_LEGEND, SENSED_LEGEND
        from wrappers.highway import render_road

        env = env.unwrapped
        legend = SENSED_AHEAD_LEGEND if env.config.get("features") == "ahead" else SENSED_LEGEND
        self.show_road("\n".join(render_road(env.road_view(sensed=True))), legend=legend)

    def show(self, rendered, caption=None) -> None:
        """Show ``env.render()``'s result: a string (or None: nothing), an (h, w, 3) array, or a
        styled `rich.text.Text` (the highway's road, `cbatui.road.road_text`), with ``caption`` on a
        line below it."""
        changed = caption != self.caption
        self.caption = caption
        if isinstance(rendered, Text):
            self.image = None
            out = rendered.copy()
            if caption:
                out.append("\n" + caption, style="dim")
            self.update(out)
            return
        if rendered is None or isinstance(rendered, str):
            self.image = None
            if changed and self.text == (rendered or ""):
                self.watch_text(self.text)
            self.text = rendered or ""
            return
        self.image = rendered
        self._draw()

    def _draw(self) -> None:
        from cbatui.halfblock import halfblock_mono, halfblock_text

        width, height = self.content_size
        rows = height - (1 if self.caption else 0)
        if width <= 0 or rows <= 0:
            self.update("")
            return
        if self.app.no_color:  # NO_COLOR: the shapes in half blocks
            out = Text("\n".join(halfblock_mono(self.image, width, rows)), no_wrap=True, overflow="crop")
        else:
            out = halfblock_text(self.image, width, rows)
        if self.caption:
            out.append("\n" + self.caption[:width], style="dim")
        self.update(out)

    def on_resize(self, event) -> None:
        if self.image is not None:
            self._draw()


class StatusPanel(Static):
    """The status panel: set `view` to a `StatusView`."""

    view: reactive[StatusView | None] = reactive(None, layout=False)

    def watch_view(self, view: StatusView | None) -> None:
        if view is None:
            self.update("")
            return
        lines = status_lines(view)
        style = PHASES.get(view.phase, ("", ""))[1]
        out = Text()
        for i, line in enumerate(lines):
            if i:
                out.append("\n")
            out.append(line, style=style if i == 1 else ("bold" if i == 0 else ""))
        self.update(out)


class TooSmall(Static):
    """The message shown instead of the app in a terminal smaller than the app needs."""

    def show_size(self, width: int, height: int, need: tuple[int, int]) -> None:
        self.update(f"This terminal is {width}x{height}; cba-teach needs at least {need[0]}x{need[1]}.\n"
                    f"Please make the window larger (the app waits until then; q quits).")


class HelpScreen(ModalScreen[None]):
    """The keys, shown by ``?``; any of escape, ``?``, ``q`` or enter closes it."""

    BINDINGS = [Binding("escape,question_mark,q,enter", "dismiss", "Close")]

    def __init__(self, text: str) -> None:
        super().__init__()
        self._text = text

    def compose(self) -> ComposeResult:
        with Vertical(id="help-box"):
            yield Static(Text(self._text), id="help-text")  # plain text, e.g. a recording path with [ ]

    def action_dismiss(self) -> None:  # type: ignore[override]
        self.dismiss(None)


class StartScreen(ModalScreen[None]):
    """The card the teaching app opens on: what happens first, the keys, the correction rule and
    where the recording goes. The road waits behind it. A teaching key (``keys``: key -> action)
    or enter starts the road (`cbatui.app.TeachApp.begin`; the teaching key is its first input);
    ``?`` shows the help, ``q`` quits."""

    BINDINGS = [Binding("enter", "begin", "Start"), Binding("q", "app.quit_session", "Quit"),
                Binding("question_mark", "app.help", "Keys")]

    def __init__(self, text: str, keys: dict | None = None) -> None:
        super().__init__()
        self._text = text
        self._keys = dict(keys or {})

    def compose(self) -> ComposeResult:
        with Vertical(id="start-box"):
            yield Static(Text(self._text), id="start-text")
        yield TooSmall(classes="too-small-note")  # instead of the card while the terminal is too small

    def on_mount(self) -> None:
        check = getattr(self.app, "check_size", None)  # the card may open on a terminal already too small
        if check is not None:
            check()

    def on_key(self, event) -> None:
        if event.key in self._keys:
            event.stop()
            self.app.begin(self._keys[event.key])

    def action_begin(self) -> None:
        self.app.begin()


def evaluation_rows(result: dict, *, trained_on: int = 0, steps: int = 0, session: EpisodeStats | None = None):
    """The lines of the evaluation screen: the highway's lane preference and collisions, or (a
    result of `wrappers.envs.evaluate_episodes`) the policy's mean return beside the person's.

    Example:
        >>> rows = evaluation_rows({"mean_return": 9.5, "returns": [9, 10], "seeds": [10000, 10001],
        ...                         "lengths": [9, 10]}, trained_on=20, session=EpisodeStats(returns=(20.0,)))
        >>> [r.split()[:4] for r in rows if "mean return" in r]
        [['policy', 'alone', 'mean', 'return'], ['this', 'session', 'mean', 'return']]
        >>> max(map(len, rows)) <= 74   # the box's width at 80 columns
        True
    """
    if "mean_return" not in result:
        return _road_rows(result, trained_on, steps)
    returns = [float(r) for r in result.get("returns") or []]
    seeds, lengths = result.get("seeds") or [], result.get("lengths") or []
    n = len(returns)
    rows = [f"Evaluation: the policy alone, trained on {trained_on} demonstrations",
            f"{n} episodes" + (f", seeds {seeds[0]}..{seeds[-1]}" if seeds else "")
            + (f", each until it ends (or {steps} steps)" if steps else ""), ""]
    spread = f"  (min {_ret(min(returns))}, max {_ret(max(returns))})" if returns else ""
    rows.append(f"  policy alone   mean return {_ret(result['mean_return'])}{spread}")
    s = session or EpisodeStats()
    if s.returns:
        k = len(s.returns)
        rows.append(f"  this session   mean return {_ret(s.mean_return)} over {k} finished episode{'s' * (k != 1)}")
        if s.person_share is not None:
            rows.append(f"                 (you chose {100 * s.person_share:.0f}% of their actions)")
        if s.own_returns:
            k = len(s.own_returns)
            rows.append(f"  you alone      mean return {_ret(s.own_mean)} over {k} episode{'s' * (k != 1)} "
                        f"all yours")
    else:
        rows.append("  this session   no episode finished yet")
    shown = " ".join(_ret(r) for r in returns[:16]) + (" …" if n > 16 else "")
    rows += ["", f"  returns: {shown}"[:74]]
    if lengths:
        rows.append(f"  steps per episode: mean {sum(lengths) / len(lengths):.1f}, at most {max(lengths)}")
    return rows + ["", "(enter, escape or e closes)"]


def _collisions(r: dict) -> str:
    ci = r.get("collision_ci95")
    text = f"{float(r.get('collision_percent', 0.0)):.2f}%"
    return text + (f" [{float(ci[0]):.2f}, {float(ci[1]):.2f}]" if ci else "")


def _road_rows(result: dict, trained_on: int, steps: int) -> list[str]:
    """The highway's evaluation: collisions (mean and 95% interval over the segments) and lane bars
    of the policy, with the reference's (the teacher's) beside them; lanes as on the road."""
    ref = result.get("reference")
    n = result.get("segments")
    where = (f"{n} road segments of {steps} timesteps (none seen in training)" if n
             else f"the evaluation segment, {steps} timesteps")
    width = 20 if ref else 40
    col = width + 12

    def pct(x):
        return f"{float(x):.2f}%"

    rows = [f"Evaluation on {where}", "",
            f"{'':<11}{'your policy (' + str(trained_on) + ' demos)':<{col}}" + (ref.get("name", "reference") if ref else ""),
            f"{'collisions':<11}{_collisions(result):<{col}}" + (_collisions(ref) if ref else "")]
    if n:
        rows.append(f"{'worst seg.':<11}{pct(result.get('collision_max', 0.0)):<{col}}"
                    + (pct(ref.get("collision_max", 0.0)) if ref else ""))
    rows.append("")

    def bar(f):
        return f"{100 * float(f):5.1f}% {'█' * int(round(width * float(f))):<{width}}"

    mine, theirs = result.get("lane_preference") or [], (ref or {}).get("lane_preference") or []
    for i, name in enumerate(LANE_SHORT):
        if i < len(mine):
            rows.append(f"{'lane ' + name:<11}{bar(mine[i])}     " + (bar(theirs[i]) if i < len(theirs) else ""))
    rows += ["", "collisions: % of timesteps touching a car" + ("; mean [95% interval]" if n else "")]
    return [r.rstrip()[:74] for r in rows] + ["(enter, escape or e closes)"]


class EvaluationScreen(ModalScreen[None]):
    """The result of ``e``: the highway's lane preference and collision share, or another env's mean
    return of the policy alone beside the person's (`evaluation_rows`)."""

    BINDINGS = [Binding("escape,e,q,enter,space", "dismiss", "Close")]

    def __init__(self, result: dict, *, trained_on: int = 0, steps: int = 0, session: EpisodeStats | None = None):
        super().__init__()
        self.result = result
        self._trained_on = trained_on
        self._steps = steps
        self._session = session

    def compose(self) -> ComposeResult:
        rows = evaluation_rows(self.result, trained_on=self._trained_on, steps=self._steps, session=self._session)
        with Vertical(id="eval-box"):
            yield Static(Text("\n".join(rows)), id="eval-text")  # plain text: "[95% interval]" is no markup

    def action_dismiss(self) -> None:  # type: ignore[override]
        self.dismiss(None)
