"""Which key teaches which action: a `KeyMap`, from ``--keys``, from the action names, or digits.

- `parse_keys` reads ``--keys`` (``left=0,right=2,space=1``; an action by number or by name);
- `default_keys` derives a map from the env's action names (`wrappers.envs.action_meanings`):
  a name with a direction in it (left, right, up, down, forward, north, south, east, west) gets
  that arrow key, every other action its digit; without names, the digits ``0..n-1``.

The app's own keys (`APP_KEYS`, and on the highway `HIGHWAY_APP_KEYS`) cannot teach; ``space``
can, and pause is then on ``p``.
Textual-free: the app turns a map into bindings.

Example:
    >>> km = default_keys(("push left", "push right"), 2)
    >>> km.spec(), km.hint()
    ('left=0,right=1', '← →')
    >>> parse_keys("a=0, d=1", 2).spec()
    'a=0,d=1'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["KeyBinding", "KeyMap", "APP_KEYS", "HIGHWAY_APP_KEYS", "NAMED_KEYS", "GLYPHS", "HIGHWAY_KEYS", "parse_keys", "default_keys"]

#: Keys the app itself uses (key -> what it does); none of them can teach an action.
APP_KEYS = {"f": "frame rate", "p": "pause", "e": "evaluate", "q": "quit", "question_mark": "help",
            "plus": "autonomy knob", "equals_sign": "autonomy knob", "minus": "autonomy knob", "escape": "close",
            "u": "undo", "backspace": "undo"}
#: Keys the app uses on the highway only: there they cannot teach; another env's map may use them
#: (a recording made before ``v`` switched the highway's view may have it).
HIGHWAY_APP_KEYS = {"v": "view"}
#: Named keys a map may use besides single lower-case letters and digits.
NAMED_KEYS = ("left", "right", "up", "down", "space", "enter", "tab")
#: How a key is shown in the footer, the panel and the help.
GLYPHS = {"left": "←", "right": "→", "up": "↑", "down": "↓"}
_ALIASES = {"←": "left", "→": "right", "↑": "up", "↓": "down", " ": "space", "return": "enter"}
# a direction in an action's name -> its arrow key
_DIRECTIONS = {"left": "left", "west": "left", "right": "right", "east": "right", "up": "up", "north": "up",
               "forward": "up", "down": "down", "south": "down"}
_ORDER = {"left": 0, "up": 1, "down": 2, "right": 3}


@dataclass(frozen=True)
class KeyBinding:
    """One key that teaches one action."""

    key: str
    """Textual's name of the key (``left``, ``space``, ``a``, ``0``)."""
    action: int
    """The action it teaches."""
    label: str
    """What the footer and the help call the action."""

    @property
    def glyph(self) -> str:
        """How the key is shown (an arrow, or its name)."""
        return GLYPHS.get(self.key, self.key)


class KeyMap(tuple):
    """The bindings of a session, in the order the footer shows them (arrows left, up, down, right first)."""

    def __new__(cls, bindings):
        items = tuple(bindings)
        return super().__new__(cls, sorted(items, key=lambda b: (_ORDER.get(b.key, 4), b.action, b.key)))

    def action_for(self, key):
        """The action ``key`` teaches, or None."""
        return next((b.action for b in self if b.key == key), None)

    def key_for(self, action):
        """The first key that teaches ``action``, or None."""
        return next((b.key for b in self if b.action == action), None)

    def spec(self) -> str:
        """The map as ``--keys`` takes it (written to a recording's header, read back on resume)."""
        return ",".join(f"{b.key}={b.action}" for b in self)

    def hint(self) -> str:
        """The keys in a few characters, for the panel's prompt (``← ↑ →``, ``0 1 2``)."""
        return " ".join(b.glyph for b in self)

    def help_lines(self) -> list[str]:
        """One line per key for the help screen: ``  ←      push left``."""
        return [f"  {b.glyph:<6} {b.label}" for b in self]


#: The highway's keys (its actions are forward, left, right): ← change lane left, ↑ keep the lane,
#: → change lane right.
HIGHWAY_KEYS = KeyMap([KeyBinding("left", 1, "Left"), KeyBinding("up", 0, "Keep"), KeyBinding("right", 2, "Right")])


def _key_name(text, where, reserved=APP_KEYS):
    k = _ALIASES.get(text, text.strip().lower() if len(text.strip()) > 1 else text.strip())
    if k == "?":
        k = "question_mark"
    elif k == "+":
        k = "plus"
    elif k == "-":
        k = "minus"
    elif k == "=":
        k = "equals_sign"
    if k in reserved:
        raise ValueError(f"{where}: {GLYPHS.get(k, text.strip())} is the app's key ({reserved[k]}); choose another")
    if k in NAMED_KEYS or re.fullmatch(r"[a-z0-9]", k):
        return k
    raise ValueError(f"{where}: unknown key {text.strip()!r}; use a lower-case letter, a digit, or one of "
                     f"{', '.join(NAMED_KEYS)}")


def _label(name):
    return name[:1].upper() + name[1:]


def parse_keys(text: str, n: int, names=None, *, where="--keys", every_action=True, highway=False) -> KeyMap:
    """A `KeyMap` from ``KEY=ACTION,...`` for ``n`` actions (ACTION: a number, or one of ``names``).
    ``every_action``: refuse a map that leaves an action without a key (a person could never show
    it); False for a recording's own map, which older versions did not check. ``highway``: the map
    is the highway's, where `HIGHWAY_APP_KEYS` are the app's too.

    Raises:
        ValueError: a pair that is not KEY=ACTION, an unknown key, one of the app's keys, a key given
            twice, an action the env does not have, or an action without a key; the message starts
            with ``where``.

    Example:
        >>> parse_keys("left=0,space=1", 2, ("push left", "push right")).help_lines()
        ['  ←      Push left', '  space  Push right']
        >>> parse_keys("q=0", 2)
        Traceback (most recent call last):
        ...
        ValueError: --keys: q is the app's key (quit); choose another
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{where}: give KEY=ACTION pairs separated by commas, e.g. left=0,right=1")
    names = tuple(names) if names else None
    reserved = {**APP_KEYS, **HIGHWAY_APP_KEYS} if highway else APP_KEYS
    out, seen = [], set()
    for part in text.split(","):
        if part.strip() == "" and "," in text:
            continue
        if part.count("=") != 1:
            raise ValueError(f"{where}: {part.strip()!r} is not KEY=ACTION (e.g. left=0)")
        k, a = part.split("=")
        key = _key_name(k, where, reserved)
        if key in seen:
            raise ValueError(f"{where}: the key {GLYPHS.get(key, key)} is given twice")
        seen.add(key)
        a = a.strip()
        if re.fullmatch(r"\d+", a):
            action = int(a)
            if action >= n:
                raise ValueError(f"{where}: action {action} is not an action of this env (it has 0..{n - 1})")
        elif names and a.lower() in [x.lower() for x in names]:
            action = [x.lower() for x in names].index(a.lower())
        else:
            known = f"0..{n - 1}" + (f" or one of {', '.join(names)}" if names else "")
            raise ValueError(f"{where}: {a!r} is not an action of this env ({known})")
        out.append(KeyBinding(key, action, _label(names[action]) if names else f"action {action}"))
    if not out:
        raise ValueError(f"{where}: give KEY=ACTION pairs separated by commas, e.g. left=0,right=1")
    missing = sorted(set(range(n)) - {b.action for b in out}) if every_action else []
    if missing:  # the person could never show the agent that action
        named = ", ".join(f"{a} ({names[a]})" if names else str(a) for a in missing)
        raise ValueError(f"{where}: no key for action{'s' if len(missing) > 1 else ''} {named}; every action needs one")
    return KeyMap(out)


def default_keys(names, n: int) -> KeyMap:
    """The map for ``n`` actions named ``names`` (or None): arrows for directions, else digits.

    Example:
        >>> default_keys(("left", "down", "right", "up"), 4).spec()
        'left=0,up=3,down=1,right=2'
        >>> default_keys(None, 3).spec(), default_keys(("accelerate left", "don't accelerate", "accelerate right"), 3).spec()
        ('0=0,1=1,2=2', 'left=0,right=2,1=1')
    """
    names = tuple(names) if names else None
    out, taken = [], set()
    spare = [c for c in "0123456789abcdghijklmnorstuvwxyz" if c not in APP_KEYS]
    for a in range(n):
        key = None
        if names:
            for word in re.findall(r"[a-z]+", names[a].lower()):
                arrow = _DIRECTIONS.get(word)
                if arrow is not None and arrow not in taken:
                    key = arrow
                    break
        if key is None:
            digit = str(a) if a < 10 else None
            key = digit if digit is not None and digit not in taken else next(c for c in spare if c not in taken)
        taken.add(key)
        out.append(KeyBinding(key, a, _label(names[a]) if names else f"action {a}"))
    return KeyMap(out)
