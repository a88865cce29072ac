"""What teaching a registered Gymnasium env by keyboard needs to know of it, without any UI.

- `action_meanings`: the names of an env's actions: its own ``get_action_meanings()`` or
  ``unwrapped.action_names`` where it publishes them, else `ACTION_MEANINGS` (Gymnasium's
  classic-control and toy-text envs, from their documentation), else None;
- `env_note`: one line for a newcomer, what the task is and what its picture shows
  (`ENV_NOTES`, Gymnasium's own envs), or None;
- `view_mode`: the render mode a terminal shows: ``"ansi"`` where the env has it, else
  ``"rgb_array"``; an env with neither is a ValueError naming what it has;
- `check_teachable`: a one-line TypeError for an action space that is not ``Discrete``;
- `evaluate_episodes`: a policy alone on seeded episodes of a fresh env: the mean return.

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("FrozenLake-v1")
    >>> action_meanings(env), view_mode("FrozenLake-v1"), view_mode("CartPole-v1")
    (('left', 'down', 'right', 'up'), 'ansi', 'rgb_array')
    >>> r = evaluate_episodes("CartPole-v1", lambda obs, info: int(obs[2] > 0), episodes=3)
    >>> r["episodes"], r["seeds"], r["mean_return"] > 20
    (3, [10000, 10001, 10002], True)
"""

from __future__ import annotations

import math

import gymnasium as gym
from gymnasium import spaces

__all__ = ["ACTION_MEANINGS", "ENV_NOTES", "VIEW_MODES", "EVAL_SEED", "action_meanings", "env_note", "view_mode",
           "check_teachable", "evaluate_episodes"]

#: Action names of Gymnasium's own envs (by the env's name, any version), which publish none.
ACTION_MEANINGS = {
    "CartPole": ("push left", "push right"),
    "MountainCar": ("accelerate left", "don't accelerate", "accelerate right"),
    "Acrobot": ("torque -1", "torque 0", "torque +1"),
    "FrozenLake": ("left", "down", "right", "up"),
    "CliffWalking": ("up", "right", "down", "left"),
    "Taxi": ("south", "north", "east", "west", "pickup", "dropoff"),
    "Blackjack": ("stick", "hit"),
    "LunarLander": ("do nothing", "fire left engine", "fire main engine", "fire right engine"),
}
#: What each of Gymnasium's own envs asks for and what its picture shows, in one line (by name).
ENV_NOTES = {
    "CartPole": "keep the pole upright by pushing the cart (+1 a step, at most 500)",
    "MountainCar": "get the car up to the flag on the right: rock back and forth for speed",
    "Acrobot": "swing the tip of the lower link above the bar (-1 a step until it is)",
    "FrozenLake": "walk from S to the goal G, not into a hole H (F is ice); red: the agent",
    "CliffWalking": "walk from x to T along the top, not off the cliff C (-1 a step, -100 a fall)",
    "Taxi": "pick up the passenger (blue), drop them at the magenta stop; yellow: taxi",
    "Blackjack": "beat the dealer: hit for another card, or stick",
    "LunarLander": "land softly between the flags",
}
#: The render modes a terminal can show, in the order they are preferred.
VIEW_MODES = ("ansi", "rgb_array")
#: The first seed of `evaluate_episodes` (episode i has seed ``EVAL_SEED + i``).
EVAL_SEED = 10_000


def _names(value, n):
    try:
        names = tuple(value)
    except TypeError:
        return None
    if len(names) != n or not all(isinstance(x, str) and x.strip() for x in names):
        return None
    return tuple(x.strip() for x in names)


def action_meanings(env) -> tuple | None:
    """The names of ``env``'s actions 0..n-1 (a Discrete action space), or None when it publishes none.

    Looks at ``env.unwrapped.get_action_meanings()`` (Atari), then ``env.unwrapped.action_names``
    (the paper's highway), then `ACTION_MEANINGS` for Gymnasium's own envs; a list of the wrong
    length is not taken.

    Example:
        >>> import gymnasium as gym
        >>> action_meanings(gym.make("CartPole-v1"))
        ('push left', 'push right')
    """
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        return None
    n = int(space.n)
    u = env.unwrapped
    get = getattr(u, "get_action_meanings", None)
    if callable(get):
        names = _names(get(), n)
        if names:
            return names
    names = _names(getattr(u, "action_names", None) or (), n)
    if names:
        return names
    spec = getattr(u, "spec", None) or getattr(env, "spec", None)
    if spec is not None and spec.namespace is None and spec.name in ACTION_MEANINGS:
        return _names(ACTION_MEANINGS[spec.name], n)
    return None


def env_note(env) -> str | None:
    """`ENV_NOTES`' line for ``env`` (one of Gymnasium's own envs), else None.

    Example:
        >>> import gymnasium as gym
        >>> env_note(gym.make("CartPole-v1"))
        'keep the pole upright by pushing the cart (+1 a step, at most 500)'
    """
    spec = getattr(env.unwrapped, "spec", None) or getattr(env, "spec", None)
    if spec is not None and spec.namespace is None:
        return ENV_NOTES.get(spec.name)
    return None


def _render_modes(env_id, env_kwargs):
    spec = gym.spec(env_id)
    creator = spec.entry_point
    if isinstance(creator, str):
        from gymnasium.envs.registration import load_env_creator

        creator = load_env_creator(creator)  # the registered env's own module, never a file's
    modes = (getattr(creator, "metadata", None) or {}).get("render_modes")
    if modes is None:  # a factory function: make one to ask it
        env = gym.make(env_id, **(env_kwargs or {}))
        try:
            modes = env.metadata.get("render_modes") or ()
        finally:
            env.close()
    return tuple(modes)


def view_mode(env_id, env_kwargs=None) -> str:
    """``"ansi"`` when the registered env ``env_id`` renders to text, else ``"rgb_array"``.

    Raises:
        ValueError: it renders to neither (the message names the modes it has).

    Example:
        >>> view_mode("Taxi-v4"), view_mode("Acrobot-v1")
        ('ansi', 'rgb_array')
    """
    modes = _render_modes(env_id, env_kwargs)
    for mode in VIEW_MODES:
        if mode in modes:
            return mode
    has = ", ".join(map(str, modes)) or "none"
    raise ValueError(f"{env_id} cannot render to ansi or rgb_array (its render modes: {has}); the terminal "
                     f"shows one of those")


def check_teachable(env, env_id=None) -> None:
    """A TypeError naming the env and its action space unless the space is ``Discrete``.

    Example:
        >>> import gymnasium as gym
        >>> check_teachable(gym.make("MountainCarContinuous-v0"), "MountainCarContinuous-v0")
        Traceback (most recent call last):
        ...
        TypeError: MountainCarContinuous-v0 has the action space Box(-1.0, 1.0, (1,), float32); teaching by keyboard needs a Discrete one (one key per action)
    """
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        name = env_id or (env.spec.id if env.spec is not None else type(env.unwrapped).__name__)
        raise TypeError(f"{name} has the action space {space}; teaching by keyboard needs a Discrete one "
                        f"(one key per action)")


def evaluate_episodes(env_id, policy, *, episodes=10, seed=EVAL_SEED, env_kwargs=None, max_steps=1000,
                      steps=None) -> dict:
    """Run ``policy(obs, info) -> action`` alone on ``episodes`` seeded episodes of a fresh env.

    Episode i is reset with seed ``seed + i``; it ends when the env says (its own time limit) or
    after ``max_steps`` steps (``steps`` is the same, the name the highway's ``evaluate`` uses).

    Returns:
        ``{"mean_return", "returns", "lengths", "seeds", "episodes", "ended"}`` (``ended``: how
        many episodes ended by the env, not by ``max_steps``).
    """
    if steps is not None:
        max_steps = steps
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(f"max_steps must be an integer >= 1, got {max_steps!r}")
    env = gym.make(env_id, **(env_kwargs or {}))
    returns, lengths, seeds, ended = [], [], [], 0
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=seed + i)
            total, n = 0.0, 0
            while n < max_steps:
                obs, reward, terminated, truncated, info = env.step(policy(obs, info))
                total += float(reward)
                n += 1
                if terminated or truncated:
                    ended += 1
                    break
            returns.append(total)
            lengths.append(n)
            seeds.append(seed + i)
    finally:
        env.close()
    mean = math.fsum(returns) / len(returns)
    return {"mean_return": mean, "returns": returns, "lengths": lengths, "seeds": seeds, "episodes": episodes,
            "ended": ended}
