"""A simulated person at the keyboard, for tests, the benchmark and the sample recordings.

`ScriptedKeys` watches what the app shows (the observation, whether the agent waits, what it
just did) and answers with the key a person following a driving policy would press; it knows
nothing of the learner's internals. `drive` presses those keys into a running `TeachApp`
through Textual's Pilot and ticks the frames by hand, so a scripted session is reproducible.

Example (inside ``async with app.run_test() as pilot``)::

    keys = ScriptedKeys(wrappers.highway.ScriptedDriver(seed=0), method="cba")
    await drive(app, pilot, keys, frames=400)
"""

from __future__ import annotations

from cbatui.road import LABEL_COLUMNS
from wrappers import HIGHWAY_FEATURES
from wrappers.teachers import as_driver, is_mistake

__all__ = ["ScriptedKeys", "drive", "KEY_FOR_ACTION", "read_road", "PersonModel", "SimulatedPerson"]

#: action name -> the key that teaches it
KEY_FOR_ACTION = {"forward": "up", "left": "left", "right": "right"}


class ScriptedKeys:
    """Which key a person driving by ``driver`` presses before the next frame.

    Args:
        driver: a `wrappers.teachers.Driver` (``wrappers.highway.ScriptedDriver``), called once
            per frame at which a new action is due (``info["action_complete"]``); it may keep
            state. The person corrects what `wrappers.teachers.is_mistake` calls a mistake: an
            action the driver neither takes nor accepts (a plain ``policy(obs, info)`` is taken
            as a driver that accepts only its own action).
        method: the session's method; it decides when the person speaks up:

            - every method: each frame of the non-interactive start (no key during a lane
              change: the app sends forward), and every request for help;
            - cd, cba: a correction, right after the agent chose an action on its own that the
              driver finds a mistake, with the driver's action for that state;
            - tg: after seeing such a mistake, the person demonstrates at the next
              ``takeover`` decision points.
        action_names: names of the actions, by index.
        takeover: decision points the tg person demonstrates after a mistake.
    """

    def __init__(self, driver, *, method="cba", action_names=("forward", "left", "right"), takeover=3):
        self.driver = as_driver(driver)
        self.method = method
        self.action_names = tuple(action_names)
        self.takeover = int(takeover)
        self._before = None  # (want, info) seen before the last tick, at a decision point
        self._takeover_left = 0
        self.pressed = 0
        self.corrections = 0

    def _mistake(self, info, want, agent) -> bool:
        return is_mistake(self.driver, info, agent, want)

    def key(self, app) -> str | None:
        """The key to press before the app's next tick (None: press nothing)."""
        info = app.info or {}
        due = bool(info.get("action_complete", True))
        want = int(self.driver(app.obs, info)) if due else None
        before, self._before = self._before, ((want, info) if due else None)
        cba = app.last_cba or {}
        agent = _get(cba, "action")
        acted = (before is not None and agent is not None
                 and bool(_get(_get(cba, "decision"), "autonomous")))
        mistake = acted and self._mistake(before[1], before[0], int(agent))
        out = None
        if app.initial_phase or app.waiting:
            out = want
        elif self.method in ("cd", "cba"):
            if mistake:
                out = before[0]
                self.corrections += 1
        elif self.method == "tg":
            if mistake:
                self._takeover_left = self.takeover
            if due and self._takeover_left > 0:
                self._takeover_left -= 1
                out = want
        if out is None:
            return None
        self.pressed += 1
        return KEY_FOR_ACTION[self.action_names[out]]


def _get(obj, name):
    if obj is None:
        return None
    return obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)


async def drive(app, pilot, keys: ScriptedKeys, frames: int, *, wait_retrains: bool = False) -> None:
    """Press ``keys``' answer and tick, ``frames`` times (the app must be built with ``ticking=False``).

    A key goes in as a key event (`App.simulate_key`, the binding runs as for a real key press)
    and ``pilot.pause(0)`` lets the app process it before the tick. ``pilot.press`` would also
    wait for the whole process to be idle, which a retrain in its worker thread delays by seconds.
    Ticked by hand, frames come far faster than 1/fps, so hundreds can pass while one retrain
    runs (with no model yet, the agent asks in every mode); ``wait_retrains=True`` lets each
    retrain finish before the next tick, as a retrain shorter than a frame would in the app.
    """
    for _ in range(int(frames)):
        key = keys.key(app)
        if key is not None:
            app.simulate_key(key)
            await pilot.pause(0)
        app.tick()
        await pilot.pause(0)
        if wait_retrains:
            await app.workers.wait_for_complete()


# -- a simulated person who reads the screen -----------------------------------------------------

_AGENT_GLYPHS = ("[@@>", "[**>")
_UNITS_PER_COL = 0.5      # one column is 1.25 m, half a distance unit
_RANGE = 25.0             # the state's distances are clipped to +-25 units


def read_road(text: str, features: str = "nearest"):
    """What a person reads off the road as the app shows it (`cbatui.road.road_text`'s plain text):
    ``(lane, features, on_lane)``, the agent's lane 0..4, the signed distance [units] to the nearest
    car by absolute distance in each traffic lane (none in sight: 25; the view shows 6 units
    behind to 33 ahead, to half a unit; the sensed view's ``<9.5`` is a car 9.5 units behind, and a
    sensed car it draws over the agent is read from what shows of it), and whether the agent sits on
    a lane (not mid-change: a decision is due). None when no agent is drawn.

    ``features`` is the env's config key of that name: with ``"ahead"`` a car wholly behind the
    agent (centre 2 units or more behind) is not counted, as the env does not count it (on the road
    view; the sensed view already shows the env's choice). The road
    is drawn to half a unit, so a car just inside that line (``-2 < d <= -1.75``: alongside by less
    than 0.6 m, which the env counts) is drawn exactly 2 units behind, where it reads as behind.

    Example:
        >>> from cbatui.road import road_text
        >>> from wrappers.highway import RoadView, render_road
        >>> view = RoadView(ego_lateral=2.0, cars=((2, 12.5), (1, -5.0)))
        >>> lane, features, on_lane = read_road(road_text("\\n".join(render_road(view))).plain)
        >>> lane, features, on_lane
        (2, [2.0, -2.0, 5.0, 25.0], True)
        >>> read_road(road_text("\\n".join(render_road(view))).plain, features="ahead")[1]
        [2.0, 25.0, 5.0, 25.0]
        >>> from wrappers.highway import sensed_view                # the agent's view: one car a lane
        >>> sensed = sensed_view([2.0, -9.5, 25.0, 6.0], ego_lateral=2.0)
        >>> read_road(road_text("\\n".join(render_road(sensed))).plain)[1]
        [2.0, -9.5, 25.0, 6.0]
    """
    import re

    if features not in HIGHWAY_FEATURES:
        raise ValueError(f"read_road: features must be 'nearest' or 'ahead', got {features!r}")
    ahead_only = features == "ahead"

    lines = text.split("\n")
    row = col = None
    for r, line in enumerate(lines[:11]):
        for glyph in _AGENT_GLYPHS:
            i = line.find(glyph)
            if i >= 0:
                row, col = r, i + 2
    if row is None:
        return None
    on_lane = row % 2 == 1  # lane rows are 1, 3, .., 9; mid-change the agent is on a divider
    lane = (row - 1) // 2 if on_lane else row // 2
    read = [float(lane)]
    sensed = any(line.strip().startswith("sensed:") for line in lines[11:])  # the sensed view's legend
    for traffic in (1, 2, 3):
        line = lines[1 + 2 * traffic] if 1 + 2 * traffic < len(lines) else ""
        pieces = r"[\[«][=]*[\]»]|[«»]"
        if traffic == lane and on_lane and "[@@>" in line:
            # the sensed view may draw a car over the agent with no contact ([==[@@> or [@@>=]):
            # what shows of it around the glyph is read as the cars cut by the view's edges are
            line = line[:col - 2] + "    " + line[col + 2:]
            pieces = r"[\[«]=*[\]»]?|=+[\]»]|[\]»]"
        centres = []
        for m in re.finditer(pieces, line):
            a, b = m.start(), m.end()
            piece = m.group()
            if piece[0] == "[":
                centres.append(a + 2)
            if piece[-1] == "]":
                centres.append(b - 2)
        ds = [(c - col) * _UNITS_PER_COL for c in centres]
        marked = re.match(r"<(\d+(?:\.5)?)", line[LABEL_COLUMNS:])  # the sensed view: a car behind the view
        if marked:
            ds.append(-float(marked.group(1)))
        if traffic == lane and on_lane and "[**>" in lines[row] and not any(abs(x) <= 2.5 for x in ds):
            ds.append(0.0)  # touching a car the agent's glyph hides
        if ahead_only and not sensed:  # the sensed view shows the env's own choice, noise included
            ds = [x for x in ds if x > -2.0]  # a car length: wholly behind
        d = min(ds, key=abs) if ds else _RANGE
        read.append(float(max(-_RANGE, min(_RANGE, d))))
    return lane, read, on_lane


class PersonModel:
    """How the simulated person differs from a perfect one; numbers fixed from what people do
    before any result was looked at (issue 12), never tuned to a result.

    - ``reaction_ms``: the time from something appearing on the screen to the key, uniform in this
      range (a choice reaction among three keys takes people 300-500 ms);
    - ``wrong_key``: the share of key presses that are another key than intended (4%);
    - ``missed``: the share of things to react to that the person misses (5%): an agent's mistake
      not corrected, a request answered one reaction later, a lane change in the start not made;
    - ``notices_wrong_key``: the share of its own wrong keys the person notices and undoes with
      ``u`` after a further reaction (an assumption: half);
    - ``start_reaction_ms``: the reaction time while the person drives the start (None: the same
      ``reaction_ms``; only a diagnosis sets it apart).
    """

    def __init__(self, reaction_ms=(300.0, 500.0), wrong_key=0.04, missed=0.05, notices_wrong_key=0.5,
                 start_reaction_ms=None):
        self.reaction_ms = (float(reaction_ms[0]), float(reaction_ms[1]))
        start = self.reaction_ms if start_reaction_ms is None else start_reaction_ms
        self.start_reaction_ms = (float(start[0]), float(start[1]))
        self.wrong_key, self.missed, self.notices_wrong_key = float(wrong_key), float(missed), float(notices_wrong_key)


class SimulatedPerson:
    """A person at the keyboard of a running `cbatui.app.TeachApp` (hand-ticked), who knows only what
    the screen shows: the road (`read_road`) and the panel's words. They drive by
    ``driver.rule_action`` (a `wrappers.highway.FeatureDriver`) on what they read, answer requests,
    correct the agent's visible choices that the rule would not make (``driver.rule_actions``, its
    band of distances judged alike), and make the mistakes of a `PersonModel`; every reaction
    lands ``reaction`` later, at the first frame after it (so a late correction labels whichever
    decision is the latest then, as a person's would).

    Use: ``key = person.key_before_tick()``, press it, ``app.tick()``, ``person.observe(app)``.
    Counts: `pressed`, `wrong`, `undos`, `corrections`, `answers`.

    ``sees="state"`` is a diagnosis, not a person: the distances come from the env's noise-free
    state (``app.info["true_features"]``, what the experiment's scripted teacher reads) instead of
    the screen; the lane, whether a decision is due and the panel are still read off the screen.
    ``sees="observation"`` is the same diagnosis with the agent's noisy observation (``app.obs``, to
    half a unit as the road is drawn): what the sensed view shows, with no view to read.
    ``features`` is the env's config key of that name: which car of a lane the person counts
    (`read_road`), as the env does; None (the default) takes the app's env's own.
    """

    def __init__(self, driver, *, model=None, seed=0, fps=5.0, method="cba", sees="screen", features=None):
        import numpy as np

        from cbatui.keys import HIGHWAY_KEYS

        self.driver = driver
        self.model = model or PersonModel()
        self.rng = np.random.default_rng(seed)
        self.frame_ms = 1000.0 / float(fps)
        self.method = method
        if sees not in ("screen", "state", "observation"):
            raise ValueError(f"SimulatedPerson: sees must be 'screen', 'state' or 'observation', got {sees!r}")
        self.sees = sees
        if features is not None and features not in HIGHWAY_FEATURES:
            raise ValueError(f"SimulatedPerson: features must be 'nearest' or 'ahead', got {features!r}")
        self.features = features  # None: the app's env's own (its config key "features")
        self._keys = HIGHWAY_KEYS
        self.t = 0                 # frames ticked
        self._queue = []           # (due frame, key name, what) the person will press
        self._seen = None          # (lane, features, on_lane) before the last tick
        self.pressed = self.wrong = self.undos = self.corrections = self.answers = 0

    def _delay(self, start=False) -> int:
        import math

        lo, hi = self.model.start_reaction_ms if start else self.model.reaction_ms
        return max(1, math.ceil(float(self.rng.uniform(lo, hi)) / self.frame_ms))

    def _press(self, action, what, extra_delay=0):
        wrong = self.rng.random() < self.model.wrong_key
        if wrong:
            action = int(self.rng.choice([a for a in range(3) if a != action]))
        due = self.t + self._delay(start=what == "drive") + extra_delay
        self._queue.append((due, self._keys.key_for(action), "wrong " + what if wrong else what))

    def key_before_tick(self):
        """The key the person presses before the next frame (None: none)."""
        nxt = self.t + 1
        for i, (due, key, what) in enumerate(self._queue):
            if due <= nxt:
                del self._queue[i]
                self.pressed += 1
                if what.startswith("wrong"):
                    self.wrong += 1
                    if self.rng.random() < self.model.notices_wrong_key:
                        self._queue.append((nxt + self._delay(), "u", "undo"))
                elif what == "undo":
                    self.undos += 1
                elif what == "correction":
                    self.corrections += 1
                elif what == "answer":
                    self.answers += 1
                return key
        return None

    def observe(self, app) -> None:
        """Read the screen after a frame and plan what to press."""
        from cbatui.widgets import status_lines

        self.t += 1
        if self.features is None:
            config = getattr(getattr(app.wrapper.env, "unwrapped", None), "config", None) or {}
            self.features = config.get("features", "nearest")
        road = read_road(app.query_one("#road").render().plain, self.features)
        if road is not None and self.sees == "state":
            true = (getattr(app, "info", None) or {}).get("true_features")
            if true is not None:
                road = (road[0], [float(road[0])] + [float(x) for x in list(true)[1:]], road[2])
        if road is not None and self.sees == "observation" and getattr(app, "obs", None) is not None:
            sensed = [round(2.0 * float(x)) / 2.0 for x in list(app.obs)[1:4]]  # to half a unit, as drawn
            road = (road[0], [float(road[0])] + sensed, road[2])
        panel = status_lines(app.status_view())  # the panel's lines as shown
        words = panel[1]
        seen, self._seen = self._seen, road
        if road is None or self._queue:
            return  # one thing at a time
        lane, features, on_lane = road
        if words.startswith("initial demonstrations"):
            if on_lane:
                want = self.driver.rule_action(features)
                if want != 0 and self.rng.random() >= self.model.missed:
                    self._press(want, "drive")
        elif words.startswith("agent asks for help"):
            late = self._delay() if self.rng.random() < self.model.missed else 0
            self._press(self.driver.rule_action(features), "answer", late)
        elif " · chose " in words and self.method in ("cd", "cba") and seen is not None and seen[2]:
            names = ("forward", "left", "right")
            chose = names.index(words.split()[-1]) if words.split()[-1] in names else None
            before = {"true_features": seen[1], "lane_change_steps": 3}
            if chose is not None and chose not in self.driver.rule_actions(before) \
                    and self.rng.random() >= self.model.missed:
                self._press(self.driver.rule_action(seen[1]), "correction")
