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

from wrappers.teachers import as_driver, is_mistake

__all__ = ["ScriptedKeys", "drive", "KEY_FOR_ACTION"]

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


async def drive(app, pilot, keys: ScriptedKeys, frames: int) -> None:
    """Press ``keys``' answer and tick, ``frames`` times (the app must be built with ``ticking=False``).

    A key goes in as a key event (`App.simulate_key`, the binding runs as for a real key press)
    and ``pilot.pause(0)`` lets the app process it before the tick. ``pilot.press`` would also
    wait for the whole process to be idle, which a retrain in its worker thread delays by seconds.
    """
    for _ in range(int(frames)):
        key = keys.key(app)
        if key is not None:
            app.simulate_key(key)
            await pilot.pause(0)
        app.tick()
        await pilot.pause(0)
