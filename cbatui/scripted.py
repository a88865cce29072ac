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

__all__ = ["ScriptedKeys", "drive", "KEY_FOR_ACTION"]

#: action name -> the key that teaches it
KEY_FOR_ACTION = {"forward": "up", "left": "left", "right": "right"}


class ScriptedKeys:
    """Which key a person driving by ``driver`` presses before the next frame.

    Args:
        driver: ``driver(obs, info) -> action``, called exactly once per frame (it may keep state).
        method: the session's method; it decides when the person speaks up:

            - every method: each frame of the non-interactive start, and every request for help;
            - cd, cba: a correction when the agent's own last decision differs from the driver's;
            - tg: a demonstration whenever the driver wants to change lane or the agent's last
              action differed from the driver's.
        action_names: names of the actions, by index.
    """

    def __init__(self, driver, *, method="cba", action_names=("forward", "left", "right")):
        self.driver = driver
        self.method = method
        self.action_names = tuple(action_names)
        self._prev_want = None
        self.pressed = 0

    def key(self, app) -> str | None:
        """The key to press before the app's next tick (None: press nothing)."""
        want = int(self.driver(app.obs, app.info))
        prev_want, self._prev_want = self._prev_want, want
        out = None
        if app.initial_phase or app.waiting:
            out = want
        else:
            cba = app.last_cba or {}
            decided = _get(cba, "decision") is not None and _get(cba, "source") == "autonomous"
            agent = _get(cba, "action")
            if self.method in ("cd", "cba"):
                if decided and prev_want is not None and agent is not None and int(agent) != prev_want:
                    out = prev_want
            elif self.method == "tg":
                if want != 0 or (prev_want is not None and agent is not None and int(agent) != prev_want):
                    out = want
        if out is None:
            return None
        self.pressed += 1
        return KEY_FOR_ACTION[self.action_names[out]]


def _get(obj, name):
    if obj is None:
        return None
    return obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)


async def drive(app, pilot, keys: ScriptedKeys, frames: int, *, settle_every: int = 1) -> None:
    """Press ``keys``' answer and tick, ``frames`` times (the app must be built with ``ticking=False``).

    Args:
        settle_every: let the event loop run every this many frames (retrain workers finish, the
            screen refreshes).
    """
    for i in range(int(frames)):
        key = keys.key(app)
        if key is not None:
            await pilot.press(key)
        app.tick()
        if settle_every and i % settle_every == 0:
            await pilot.pause()
