"""Recordings as datasets: their demonstrations as arrays, and Minari datasets other tools load.

- `recording_demonstrations`: the training set a recording holds (states, labels, sources), read
  from the records alone, so it works for a file made by another version of cba-teach;
- `recording_episodes`: the recording's env episodes, re-run (`wrappers.replay.Replay`) so that
  the observations are the env's own, with the executed actions, rewards, ends and per-step infos;
- `export_minari`: one or more recordings of the same env as a Minari dataset (HDF5).

Minari (``pip install -e '.[minari]'`` in the project's folder) is imported only by `export_minari`. Episodes are
built directly as ``minari.data_collector.EpisodeBuffer`` objects, which needs no jax.

Per-step infos (arrays of length steps + 1, the first for the reset; see `INFO_FIELDS`):

============================ ===================================================================
``source``                   who chose the executed action, a code of `SOURCE_CODES` (-1: reset)
``confidence``, ``distance`` the decision's confidence and nearest-neighbour distance (NaN: none)
``confidence_threshold``,    the thresholds that applied (NaN: no decision this step)
``distance_threshold``
``asked``                    the agent requested a demonstration this step
``label``                    the teacher's action where the step was a demonstration or was
                             corrected (-1 otherwise); for a correction it labels the decision it
                             corrects (s_c)
``is_intervention``,         the same as gym-hil names them: whether the teacher gave an action,
``teleop_action``            and which (-1: none)
============================ ===================================================================

Example:
    >>> import gymnasium as gym, os, tempfile
    >>> from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert
    >>> path = os.path.join(tempfile.mkdtemp(), "c.jsonl")
    >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path)
    >>> _ = env.reset(seed=0)
    >>> for _ in range(12):
    ...     _ = env.step()
    >>> env.close()
    >>> data = recording_demonstrations(path)         # asked 10 times; its first model drove steps 11-12
    >>> data.states.shape, sorted(set(data.sources))
    ((10, 4), ['requested'])
    >>> [len(e.actions) for e in recording_episodes(path)], recording_episodes(path)[0].infos["label"]
    ([12], [-1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, -1, -1])
"""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .recording import RecordingError, read_recording

__all__ = ["SOURCE_CODES", "INFO_FIELDS", "RecordedDemonstrations", "Episode", "recording_demonstrations",
           "recording_episodes", "export_minari", "MinariMissing", "DATASET_ID"]

#: ``info["source"]`` codes in an exported dataset (the wrapper's `STEP_SOURCES`, without waiting).
SOURCE_CODES = {"agent": 0, "demonstration": 1, "correction": 2, "teacher": 3, "initial": 4}
#: The per-step info fields of an export.
INFO_FIELDS = ("source", "confidence", "distance", "confidence_threshold", "distance_threshold", "asked", "label",
               "is_intervention", "teleop_action")
#: What a Minari dataset id looks like: ``namespace/name-v0``.
DATASET_ID = re.compile(r"^([A-Za-z0-9_-]+/)?[A-Za-z0-9_-]+-v\d+$")


#: How minari is installed (cba-teach is on no package index: its extra, from the project's folder).
MINARI_INSTALL = "pip install -e '.[minari]' in the cba-teach folder"


class MinariMissing(ImportError):
    """Minari is not installed: ``pip install -e '.[minari]'`` in the project's folder."""


@dataclass(frozen=True)
class RecordedDemonstrations:
    """The demonstrations a recording holds, in the order they were given."""

    states: np.ndarray
    """(n, d) float array: the labelled states (for a correction, s_c)."""
    actions: np.ndarray
    """(n,) int array: the teacher's labels."""
    sources: tuple
    """One of ``initial``, ``requested``, ``corrective``, ``teacher`` per demonstration."""


@dataclass(frozen=True)
class Episode:
    """One env episode of a recording, re-run: what a dataset stores."""

    seed: int | None
    """The reset's seed."""
    observations: list
    """The env's own observations, the reset's first (steps + 1)."""
    actions: list
    """The executed actions."""
    rewards: list
    terminations: list
    truncations: list
    infos: dict
    """`INFO_FIELDS` -> a list of steps + 1 values (the first for the reset)."""


def recording_demonstrations(path) -> RecordedDemonstrations:
    """The training set of a recording: the header's ``learner_state`` demonstrations, then each
    frame's demonstration (its ``counted_as``: the state and the key, or for the initial phase the
    executed action; a correction labels the state of the last autonomous decision before it),
    without those a ``withdraw`` record took back, and with the labels a ``relabel`` record gave.

    Read from the records alone, without a replay: it does not depend on the numerics of the
    version that made the file. Fit a learner with ``CBALearner(...).fit(d.states, d.actions)``.

    Raises:
        RecordingError: not a readable recording, a frame whose fields cannot be used (an unknown
            ``counted_as``, a label not among the header's ``learner.actions``), or a ``withdraw``
            whose count the records before it do not leave.
    """
    rec = read_recording(path)
    states, actions, sources = [], [], []
    state0 = rec.header.get("learner_state")
    if isinstance(state0, dict):
        from cba.saved import check_demonstrations

        try:
            for s, a, source, _ in check_demonstrations(state0.get("demonstrations", []),
                                                        where="learner_state.demonstrations"):
                states.append(list(s))
                actions.append(a)
                sources.append(source)
        except ValueError as e:
            raise RecordingError(f"{rec.path}:1: {e}") from None
    learner = rec.header.get("learner")
    allowed = learner.get("actions") if isinstance(learner, dict) else None
    allowed = set(allowed) if isinstance(allowed, list) and all(_is_label(a) for a in allowed) and allowed else None
    if allowed is not None and any(a not in allowed for a in actions):
        raise RecordingError(f"{rec.path}:1: learner_state labels an action not among learner.actions "
                             f"{sorted(allowed)}")
    last_autonomous = None     # s_c: the state of the last autonomous decision
    running_autonomous = False  # the action that ran last was the agent's own
    for r, line in zip(rec.records, rec.lines):
        kind = r.get("type")
        if kind == "reset":
            running_autonomous = False
            continue
        if kind == "withdraw":  # the teacher took the last demonstration back
            if not states:
                raise RecordingError(f"{rec.path}:{line}: withdraw with no demonstration to take back")
            n = r.get("demonstrations")
            if n != len(states) - 1 or isinstance(n, bool):  # the count it leaves, as the replay checks
                raise RecordingError(f"{rec.path}:{line}: withdraw leaves {n!r} demonstrations; the records "
                                     f"before it leave {len(states) - 1}")
            states.pop(), actions.pop(), sources.pop()
            continue
        if kind == "relabel":  # the last demonstrations got the key's label (the person's reaction time)
            count, label = r.get("count"), r.get("action")
            if r.get("demonstrations") != len(states) or isinstance(r.get("demonstrations"), bool) \
                    or not (_is_label(count) and 1 <= count <= len(states)) or not _is_label(label) \
                    or (allowed is not None and label not in allowed):
                raise RecordingError(f"{rec.path}:{line}: a relabel record that the records before it do not "
                                     f"allow (demonstrations {r.get('demonstrations')!r} of {len(states)}, count "
                                     f"{count!r}, action {label!r})")
            actions[len(actions) - count:] = [label] * count
            continue
        if kind != "frame":
            continue
        at = f"{rec.path}:{line}"
        state, counted, d = r.get("state"), r.get("counted_as"), r.get("decision")
        if counted not in _COUNTED_AS:
            raise RecordingError(f"{at}: counted_as must be one of {', '.join(map(str, _COUNTED_AS))}, "
                                 f"got {counted!r}")
        if counted in ("initial", "requested", "teacher", "corrective"):
            label = r.get("action") if counted == "initial" else r.get("key")
            target = state
            if counted == "corrective":
                # Algorithm2: a key given right after an autonomous step corrects that step (before
                # this frame's decision); otherwise s_c is this frame's decision if it acted on its
                # own, else the autonomous decision whose action is still running
                key_first = r.get("key_from") == "step" and running_autonomous and d is not None
                target = last_autonomous if key_first or not _autonomous(d) else state
            if not _is_label(label) or not _is_state(target):
                raise RecordingError(f"{at}: a {counted} frame without a usable state and action")
            if allowed is not None and label not in allowed:
                raise RecordingError(f"{at}: a {counted} frame labelled {label!r}, which is not one of the "
                                     f"recording's actions {sorted(allowed)} (header learner.actions)")
            states.append(list(target))
            actions.append(int(label))
            sources.append(counted)
        if _autonomous(d) and _is_state(state):
            last_autonomous = state
        source = r.get("source")
        if r.get("action") is not None:
            running_autonomous = source in ("agent", "correction") and (_autonomous(d) or d is None) \
                and (running_autonomous or d is not None)
        elif source == "waiting":
            running_autonomous = False
    n = len(states[0]) if states else 0
    if any(len(s) != n for s in states):
        raise RecordingError(f"{rec.path}: the demonstrations' states differ in length")
    return RecordedDemonstrations(np.asarray(states, dtype=float).reshape(len(states), n),
                                  np.asarray(actions, dtype=np.int64), tuple(sources))


#: A frame's ``counted_as`` (`wrappers.ConfidenceBasedAutonomy`'s ``info["cba"]["counted_as"]``).
_COUNTED_AS = ("initial", "requested", "teacher", "corrective", "ignored", "waiting", None)


def _autonomous(d) -> bool:
    return isinstance(d, dict) and d.get("autonomous") is True


def _is_label(a) -> bool:
    return isinstance(a, int) and not isinstance(a, bool) and -2**31 <= a < 2**31


def _is_state(s) -> bool:
    from cba.records import MAX_ABS_STATE

    return isinstance(s, list) and bool(s) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                   and -MAX_ABS_STATE <= x <= MAX_ABS_STATE for x in s)


def recording_episodes(path, **replay_options) -> list[Episode]:
    """The recording's env episodes, re-run so that observations are the env's own.

    Waiting frames (the agent asked, nothing was executed) are not steps. An episode is cut at
    each ``reset`` record; one without steps is dropped.

    Raises:
        RecordingError: a bad file, or a frame that does not replay as recorded (the export would
            not be the recorded session).
    """
    from .replay import Replay

    replay = Replay(path, **replay_options)
    lines = [n for r, n in zip(replay.recording.records, replay.recording.lines) if r.get("type") == "frame"]
    episodes, current, number = [], None, None
    records = replay.recording.records
    seeds = [r.get("seed") for r in records if r.get("type") == "reset"]
    first = next((r for r in records if r.get("type") in ("frame", "reset")), None)
    if first is not None and first.get("type") == "frame":  # the replay resets with the header's seed first
        seeds.insert(0, replay.header.get("seed"))
    learner = replay.wrapper.learner
    row_of = {}  # learner timestep of a decision -> (episode, info row) of its step
    n_before = len(learner.demonstrations)
    try:
        for step in replay:
            if not step.matches:
                raise RecordingError(f"{path}:{lines[step.index]}: frame {step.index} does not replay as recorded "
                                     f"({step.reason}); a dataset must be the recorded session")
            cba = step.info["cba"]
            if cba["source"] != "waiting":
                if step.episode != number:
                    number = step.episode
                    seed = seeds[number] if 0 <= number < len(seeds) else replay.header.get("seed")
                    current = Episode(seed if isinstance(seed, int) else None, [step.obs_before], [], [], [], [],
                                      {k: [v] for k, v in _reset_info().items()})
                    episodes.append(current)
                current.observations.append(step.obs)
                current.actions.append(int(cba["action"]))
                current.rewards.append(float(step.reward))
                current.terminations.append(bool(step.terminated))
                current.truncations.append(bool(step.truncated))
                for k, v in _step_info(cba).items():
                    current.infos[k].append(v)
                if cba["decision"] is not None:
                    row_of[learner.timestep] = (current, len(current.actions))
            # each demonstration made in this step labels the row of the state it is about
            for demo in learner.demonstrations[n_before:]:
                # a correction labels the decision it corrects (s_c); every other demonstration
                # labels the state of this step
                here = (current, len(current.actions)) if cba["source"] != "waiting" else None
                target = row_of.get(demo.step) if demo.source == "corrective" else here
                if target is not None and target[0] is not None:
                    episode, row = target
                    for k, v in (("label", demo.action), ("teleop_action", demo.action), ("is_intervention", True)):
                        episode.infos[k][row] = v
            n_before = len(learner.demonstrations)
    finally:
        replay.wrapper.close()
    return [e for e in episodes if e.actions]


def _reset_info() -> dict:
    nan = float("nan")
    return {"source": -1, "confidence": nan, "distance": nan, "confidence_threshold": nan,
            "distance_threshold": nan, "asked": False, "label": -1, "is_intervention": False, "teleop_action": -1}


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def _step_info(cba) -> dict:
    """A step's infos; the label fields are filled in by the demonstrations that concern it."""
    return {"source": SOURCE_CODES.get(cba["source"], -1), "confidence": _num(cba["confidence"]),
            "distance": _num(cba["distance"]), "confidence_threshold": _num(cba["confidence_threshold"]),
            "distance_threshold": _num(cba["distance_threshold"]), "asked": bool(cba["asked"]), "label": -1,
            "is_intervention": False, "teleop_action": -1}


def _stack(values, space):
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return {k: _stack([v[k] for v in values], sub) for k, sub in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        return tuple(_stack([v[i] for v in values], sub) for i, sub in enumerate(space.spaces))
    return np.asarray(values, dtype=space.dtype)


def export_minari(paths, dataset_id, *, to, author=None, description=None, overwrite=False):
    """Write recordings of one env as a Minari dataset (HDF5) in the folder ``to``.

    One Minari episode per env episode of each recording (waiting frames are not steps), with the
    env's observations, the executed actions, rewards, terminations, truncations and the infos of
    `INFO_FIELDS`. The dataset's metadata: the env spec, ``algorithm_name="cba-teach <mode>"``,
    ``author``, ``description`` (with the table of `SOURCE_CODES`), and ``cba_teach``: each
    recording's header (method, learner, seed, versions) and file name.

    Returns:
        the dataset's folder (``to/<namespace>/<name-vN>``).

    Raises:
        MinariMissing: minari is not installed.
        ValueError: a bad ``dataset_id``, a recording given twice, recordings of different envs,
            no steps at all, or an existing dataset without ``overwrite``.
        RecordingError: a bad or hostile recording, or one that does not replay (#7's one-line errors).
    """
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    if not paths:
        raise ValueError("export needs at least one recording")
    seen = {}
    for p in paths:  # the same file twice would hold its episodes twice
        key = p.resolve() if p.exists() else p
        if key in seen:
            raise ValueError(f"{p} is given twice (also as {seen[key]}); a dataset holds each recording once")
        seen[key] = p
    if not isinstance(dataset_id, str) or not DATASET_ID.match(dataset_id):
        raise ValueError(f"dataset id must look like NAMESPACE/NAME-vN (e.g. cba/highway-cba-v0), got {dataset_id!r}")
    for p in paths:  # a wrong path is said first, whether minari is installed or not
        if not p.is_file():
            raise FileNotFoundError(f"no recording at {p}" + (" (a folder)" if p.is_dir() else ""))
    try:
        import minari
        from minari.data_collector import EpisodeBuffer
    except ImportError:
        raise MinariMissing(f"exporting to Minari needs minari: {MINARI_INSTALL}") from None
    to = Path(to)
    if to.exists() and not to.is_dir():
        raise ValueError(f"{to} is a file; give a folder for the datasets")
    target = to.joinpath(*dataset_id.split("/"))
    if target.exists():
        if not overwrite:
            raise FileExistsError(f"dataset {dataset_id} already exists in {to}; pass --overwrite to replace it")
    headers, episodes = [], []
    env_spec = None
    for p in paths:
        header = read_recording(p).header
        spec = header.get("env") or {}
        spec = {"id": spec.get("id"), "kwargs": spec.get("kwargs") or {}, "max_episode_steps": spec.get("max_episode_steps")}
        if env_spec is None:
            env_spec = spec
        elif spec != env_spec:
            raise ValueError(f"{p}: records env {spec}, the other recordings {env_spec}; one dataset holds one env "
                             f"with one configuration")
        episodes.extend(recording_episodes(p))
        headers.append({"file": p.name, **{k: v for k, v in header.items() if k != "learner_state"}})
    if not episodes:
        raise ValueError("the recordings hold no env steps to export")
    import gymnasium as gym

    env_id = env_spec["id"]
    kwargs = dict(env_spec["kwargs"])
    if env_spec["max_episode_steps"] is not None:
        kwargs["max_episode_steps"] = env_spec["max_episode_steps"]
    env = gym.make(env_id, **kwargs)
    buffers = [EpisodeBuffer(id=i, seed=e.seed, observations=_stack(e.observations, env.observation_space),
                             actions=np.asarray(e.actions, dtype=np.int64), rewards=e.rewards,
                             terminations=e.terminations, truncations=e.truncations,
                             infos={k: np.asarray(v) for k, v in e.infos.items()})
               for i, e in enumerate(episodes)]
    modes = sorted({str(h.get("mode")) for h in headers})
    table = ", ".join(f"{v} = {k}" for k, v in SOURCE_CODES.items())
    text = (description or f"cba-teach recordings ({', '.join(modes)}) of {env_id}") + \
        f". infos['source']: {table}, -1 = the reset. See cba-teach's docs/export.md."
    if overwrite and target.exists():
        shutil.rmtree(target)
    to.mkdir(parents=True, exist_ok=True)
    import os
    import warnings

    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(to.resolve())
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # minari's advice on optional metadata
            dataset = minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env.spec, algorithm_name=f"cba-teach {'+'.join(modes)}",
                author={author} if author else None, description=text, data_format="hdf5",
                action_space=env.action_space, observation_space=env.observation_space)
        dataset.storage.update_metadata({"cba_teach": json.dumps(headers)})
    finally:
        env.close()
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous
    return target
