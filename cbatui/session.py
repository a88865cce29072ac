"""Building a teaching session for the app: the highway (or any registered env with a Discrete action
space) inside a `ConfidenceBasedAutonomy` wrapper.

Kept apart from the app so that the command line, the benchmark and the sample-recording script
make sessions the same way. Imports of gymnasium and the wrappers happen inside the functions.

Example:
    >>> from datetime import date
    >>> default_record_path("cba", folder="/nonexistent", today=date(2024, 5, 1)).name
    '2024-05-01-cba.jsonl'
"""

from __future__ import annotations

import math
from datetime import date as _date
from pathlib import Path

__all__ = ["make_session", "make_env", "session_keys", "default_record_path", "history_from_recording",
           "HIGHWAY_DEFAULT_POLICY", "HIGHWAY_DEFAULT_FEATURES", "highway_kwargs"]

#: The app's classifier on the highway when none is given: the action of extra trees grown on
#: balanced bootstrap samples, the confidence the default trees' out of bag. With the features
#: ahead, `bench/teaching.py`'s simulated person taught a collision-free policy within 20 minutes
#: in 22 of 24 sessions, against 2 of 16 with the paper's features and the library's trees, at about 1.7
#: times the requests (``docs/tui.md``, "The app's highway defaults"). Other envs get `cba.DEFAULT_POLICY`.
HIGHWAY_DEFAULT_POLICY = "extra-trees-hybrid-balanced"

#: The app's highway distance features when none are given: the nearest car not wholly behind
#: the agent (``"ahead"``), so nothing the agent senses hides the car ahead from the person. The
#: paper's ``"nearest"`` (the env's own default, and the paper's reproduction's) is ``--features nearest``.
HIGHWAY_DEFAULT_FEATURES = "ahead"


def highway_kwargs(env_kwargs=None) -> dict:
    """The highway's env kwargs of an app session: ``env_kwargs`` with the app's `HIGHWAY_DEFAULT_FEATURES`
    where they name no features (anything but a dict or None is returned as it is, for `make_env`
    to reject).

    Example:
        >>> highway_kwargs(), highway_kwargs({"features": "nearest", "noise_std": 0.0})
        ({'features': 'ahead'}, {'features': 'nearest', 'noise_std': 0.0})
    """
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        return env_kwargs
    kwargs = dict(env_kwargs or {})
    kwargs.setdefault("features", HIGHWAY_DEFAULT_FEATURES)
    return kwargs


def default_record_path(mode: str, folder="recordings", *, today=None) -> Path:
    """``<folder>/<date>-<mode>.jsonl``, or ``...-2.jsonl``, ``-3``, ... when that exists.

    Args:
        mode: the method name.
        folder: where recordings go (created by the writer).
        today: the date to use (default: today).
    """
    stem = f"{(today or _date.today()).isoformat()}-{mode}"
    folder = Path(folder)
    path = folder / f"{stem}.jsonl"
    n = 2
    while path.exists():
        path = folder / f"{stem}-{n}.jsonl"
        n += 1
    return path


def make_env(env_id=None, env_kwargs=None):
    """``gymnasium.make(env_id, render_mode=..., **env_kwargs)`` for the terminal, checked first.

    ``env_id`` None is the paper's highway (`wrappers.ENV_ID`). The id must be registered (never
    ``module:Env``) and the kwargs plain JSON naming no code (`wrappers.replay.check_env_id`,
    ``check_env_kwargs``: the rules a replay applies, so every session recorded replays); the
    render mode is the env's ``ansi`` where it has one, else ``rgb_array`` (`wrappers.envs.view_mode`).

    Raises:
        ValueError: an unknown id, bad kwargs, an env that cannot be made with them, or one that
            renders to neither mode; TypeError: an action space that is not Discrete. One line each.

    Example:
        >>> env = make_env("FrozenLake-v1", {"is_slippery": False})
        >>> env.render_mode, env.action_space
        ('ansi', Discrete(4))
    """
    import gymnasium

    from wrappers import ENV_ID
    from wrappers.envs import check_teachable, view_mode
    from wrappers.replay import check_env_id, check_env_kwargs

    env_id = ENV_ID if env_id is None else env_id
    check_env_id(env_id, "--env", hint="gymnasium's own include CartPole-v1, MountainCar-v0, Acrobot-v1, "
                                       "FrozenLake-v1, Taxi-v4, CliffWalking-v1, Blackjack-v1")
    env_kwargs = dict(check_env_kwargs(env_kwargs, "--env-kwargs"))
    if "render_mode" in env_kwargs:
        raise ValueError("--env-kwargs: render_mode is the app's to choose (ansi, else rgb_array)")
    try:
        mode = view_mode(env_id, env_kwargs)
        env = gymnasium.make(env_id, render_mode=mode, **env_kwargs)
    except ValueError:
        raise
    except Exception as e:  # noqa: BLE001 - gymnasium's errors (a missing dependency, a bad kwarg) in one line
        raise ValueError(f"--env {env_id}: cannot be made: {type(e).__name__}: {e}") from None
    try:
        check_teachable(env, env_id)
    except TypeError:
        env.close()
        raise
    return env


def session_keys(env, text=None, *, where="--keys", every_action=True):
    """The `cbatui.keys.KeyMap` of a session on ``env``: ``text`` (``--keys``, or a recording's
    ``keys``) read against the env's actions, else the highway's ← ↑ → (`cbatui.keys.HIGHWAY_KEYS`),
    else derived from the env's action names (or digits). ``every_action``: see
    `cbatui.keys.parse_keys` (False for a recording's own map).

    Example:
        >>> import gymnasium as gym
        >>> session_keys(gym.make("CartPole-v1")).spec(), session_keys(gym.make("CartPole-v1"), "a=0,d=1").spec()
        ('left=0,right=1', 'a=0,d=1')
    """
    from cbatui.keys import HIGHWAY_KEYS, default_keys, parse_keys
    from wrappers import ENV_ID
    from wrappers.envs import action_meanings

    names, n = action_meanings(env), int(env.action_space.n)
    spec = env.unwrapped.spec
    highway = spec is not None and spec.id == ENV_ID
    default = HIGHWAY_KEYS if highway else default_keys(names, n)
    if text is None:
        return default
    keys = parse_keys(text, n, names, where=where, every_action=every_action, highway=highway)
    return default if keys.spec() == default.spec() else keys


def make_session(*, mode="cba", seed=0, init_demos=300, threshold=None, policy=None, autonomy=0.5, fps=None,
                 record=None, made_by="cbatui teach", header=None, env_kwargs=None, env_id=None, keys=None,
                 **options):
    """A ``wrappers.ConfidenceBasedAutonomy`` around ``cba/PaperHighway-v0`` (ansi), or around
    ``env_id`` made by `make_env`, ready for `TeachApp`.

    Args:
        mode: tg, ce_s, ce_m, cd or cba.
        seed: the learner's seed (the app resets the env with the same seed).
        init_demos: length of the non-interactive start (0 skips it).
        threshold: the fixed confidence threshold of ce_s (default: the method's).
        policy: the classifier name; None: on the highway `HIGHWAY_DEFAULT_POLICY`, on any other env
            `cba.DEFAULT_POLICY` (extremely randomised trees); ``"gmm"`` for the paper's.
        autonomy: the initial autonomy knob.
        fps: written to the recording's header.
        record: the recording's path (None: no recording).
        made_by: the header's ``made_by`` (how the session was driven).
        header: further header fields (e.g. ``{"code": <git commit>}``).
        env_kwargs: configuration of the env; on the highway `highway_kwargs` adds the app's
            `HIGHWAY_DEFAULT_FEATURES` where they name none (the recording's header names them).
        env_id: a registered env with a Discrete action space (None: the highway).
        keys: ``--keys`` (``KEY=ACTION,...``; None: from the action names, `session_keys`); the
            map is written to the header (``keys``), where a resume reads it back.
        options: further keyword arguments of the wrapper (e.g. ``retrain_every``).
    """
    from cba import DEFAULT_POLICY, get_method
    from cba.options import PROBABILITY_POLICIES
    from wrappers import ENV_ID
    from wrappers.autonomy import ConfidenceBasedAutonomy

    method = get_method(mode)
    highway = env_id is None or env_id == ENV_ID
    if policy is None:
        policy = HIGHWAY_DEFAULT_POLICY if highway else DEFAULT_POLICY
    if highway:
        env_kwargs = highway_kwargs(env_kwargs)
    if not (isinstance(init_demos, int) and init_demos >= 0):
        raise ValueError(f"init_demos must be an integer >= 0, got {init_demos!r}")
    if threshold is not None:
        if method.name != "ce_s":
            raise ValueError(f"--threshold sets the single fixed threshold of ce_s; mode {method.name} does not use one")
        low, high = (0.0, 1.0) if policy in PROBABILITY_POLICIES else (0.0, math.inf)
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not low <= threshold <= high:
            what = "a probability in [0, 1]" if high == 1.0 else "a margin >= 0"
            raise ValueError(f"--threshold for policy {policy} is {what}, got {threshold!r}")
        options["confidence"] = float(threshold)
    env = make_env(env_id, env_kwargs)
    header = {**(header or {}), "made_by": made_by, "fps": float(fps if fps is not None else method.default_fps)}
    try:
        header["keys"] = session_keys(env, keys).spec()
        return ConfidenceBasedAutonomy(
            env, None, record=None if record is None else str(record), record_header=header,
            initial_demos=init_demos, method=method.name, policy=policy, autonomy=autonomy, auto_retrain=False,
            seed=seed, **options)
    except BaseException:
        env.close()
        raise


def history_from_recording(path) -> dict:
    """Frame count, lane counts, collision timesteps and episodes of a recording (for the status panel
    of a resume).

    Frames where the agent waited for help (no time step) count as frames but not as timesteps.
    ``episodes`` holds ``[return, steps, steps whose action the person chose]`` of each finished
    episode, ``episode`` the same for the one in progress (what the file shows, not trusted
    further: a value that is not a number counts as 0). ``recent`` holds 1 (the agent acted) or 0
    (it asked) for the last `cbatui.app.RECENT` decisions after the initial phase, as the panel's
    "acted alone" share counts them. ``fps`` is the frame rate of the last ``fps`` event (None
    without one) and ``autonomy`` where the knob stood last, by the frames or by an ``autonomy``
    event after them (None if the file never says), and ``view`` the highway's view of the last
    ``view`` event (None without one): what a resume starts with, unchecked here.
    """
    from collections import deque

    from cbatui.app import RECENT
    from wrappers.recording import read_recording

    rec = read_recording(path)
    lanes, collisions, frames = {}, 0, 0
    episodes, episode = [], [0.0, 0, 0]
    recent = deque(maxlen=RECENT)
    fps = autonomy = view = None
    for r in rec.records:
        if r.get("type") == "fps":
            fps = r.get("fps")
            continue
        if r.get("type") == "view":
            view = r.get("view")
            continue
        if r.get("type") == "autonomy" or (r.get("type") == "frame" and "autonomy" in r):
            autonomy = r.get("autonomy")
        if r.get("type") == "reset":
            episode = [0.0, 0, 0]
            continue
        if r.get("type") != "frame":
            continue
        frames += 1
        if r.get("counted_as") == "waiting" or r.get("action") is None:
            continue
        if isinstance(r.get("decision"), dict) and r.get("source") != "initial":
            recent.append(1 if r["decision"].get("autonomous") is True else 0)
        info = r.get("info") if isinstance(r.get("info"), dict) else {}
        if isinstance(info.get("lane"), int) and not isinstance(info["lane"], bool):
            lanes[info["lane"]] = lanes.get(info["lane"], 0) + 1
        if info.get("collision"):
            collisions += 1
        reward = r.get("reward")
        ok = isinstance(reward, (int, float)) and not isinstance(reward, bool) and math.isfinite(reward)
        episode[0] += float(reward) if ok else 0.0
        episode[1] += 1
        episode[2] += r.get("source") in ("demonstration", "teacher", "initial")
        if r.get("terminated") is True or r.get("truncated") is True:
            episodes.append(episode)
            episode = [0.0, 0, 0]
    return {"frames": frames, "lanes": lanes, "collisions": collisions, "episodes": episodes, "episode": episode,
            "recent": list(recent), "fps": fps, "autonomy": autonomy, "view": view}
