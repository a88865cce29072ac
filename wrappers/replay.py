"""The replay engine: re-run a recorded session (`cba.recording`) and check it, or resume it.

A recording's header says which env (``env.id``/``kwargs``) and which learner (``learner``)
were used; each frame says which model was in force (``model``), where the autonomy knob stood
(``autonomy``) and which key the teacher gave (``key``). That is enough to rebuild the session
exactly: the learner's retrains depend only on its seed, the demonstrations and the component
counts, so the model of every frame can be rebuilt even when the live session retrained at odd
moments (in a worker thread, or from outside every few steps).

Inside:

- `Replay`: iterate over a recording, one `ReplayStep` per frame;
- `check_recording`: replay a whole file headlessly -> `ReplayResult`;
- `resume`: replay a file, then keep teaching and appending to it.

It works for any env registered with Gymnasium (CartPole recorded from plain Python, or the
terminal app's ``cba/PaperHighway-v0``).

Example:
    >>> import gymnasium as gym, os, tempfile
    >>> from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert
    >>> path = os.path.join(tempfile.mkdtemp(), "cartpole.jsonl")
    >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path)
    >>> _ = env.reset(seed=3)
    >>> for _ in range(30):
    ...     _ = env.step()
    >>> env.close()
    >>> check_recording(path)
    ReplayResult(frames_checked=30, mismatches=0, truncated=False, first_mismatch=None, detail=None)
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import gymnasium as gym

from cba import CBAMixin
from cba.recording import RecordingWriter, jsonable, read_recording

from .autonomy import ConfidenceBasedAutonomy

__all__ = ["Replay", "ReplayStep", "ReplayResult", "check_recording", "resume"]


@dataclass(frozen=True)
class ReplayStep:
    """One frame of a recording, re-run."""

    index: int
    """Position of the frame among the recording's frames (0-based)."""
    record: dict
    """The frame record as read from the file."""
    decision: object
    """The replayed `cba.Decision` (None when no decision was made)."""
    matches: bool
    """The replayed decision equals the recorded one (exactly, as JSON dicts; None == None), and so
    do the state the learner saw and the executed action."""
    obs: object
    """The observation after the replayed step."""
    info: dict
    """The info of the replayed step (with ``info["cba"]``)."""
    reason: str | None = None
    """What differed, when `matches` is False."""


@dataclass(frozen=True)
class ReplayResult:
    """What `check_recording` found."""

    frames_checked: int
    """How many frames were replayed."""
    mismatches: int
    """How many of them did not match (see `ReplayStep.matches`)."""
    truncated: bool
    """The file's last line was cut off (a crash); the replay stopped at the last whole frame."""
    first_mismatch: int | None
    """Index (= ``frame`` number in the wrapper's recordings) of the first mismatching frame."""
    detail: str | None = None
    """What differed at the first mismatch (or the error that stopped the replay)."""


class _FrameTeacher:
    """Answers with the current frame's key, for frames whose key came from the teacher object."""

    def __init__(self):
        self.key = None

    def __call__(self, obs, info):
        return self.key

    def correct(self, obs, action_taken, next_obs, info):
        return self.key


class Replay:
    """Re-run a recording frame by frame through a `ConfidenceBasedAutonomy` wrapper.

    The env is made with ``gymnasium.make(header["env"]["id"], **kwargs)`` (``env_overrides``
    update the kwargs; ``render_mode`` is added), the wrapper with the header's learner
    configuration, ``auto_retrain=False``, ``initial_demos`` and ``idle_action`` (and the header's
    ``learner_state`` restored, when the learner had demonstrations before recording). Then the records
    are replayed in order: a ``reset`` record resets with its seed (and options); before each
    frame the model is synchronised to the frame's ``model`` record (else to the recorded
    decision's ``trained_on``) and the autonomy knob to its ``autonomy``; the frame is then
    stepped with its key (a key the teacher object gave is given by the teacher again, so that
    ``correct`` answers are replayed after the step as they happened). A recording without a
    ``reset`` record before its first frame is reset with the header's ``seed`` first.

    Args:
        path: the recording.
        render_mode: for the env (e.g. ``"ansi"`` for the terminal replay).
        make_env: optional ``callable() -> env`` instead of ``gymnasium.make`` (for an env that is
            not registered).
        **env_overrides: keyword arguments for ``gymnasium.make`` that replace the recorded ones.

    Raises:
        cba.recording.RecordingError: not a readable recording.
        ValueError: the header has no env id (and no ``make_env`` was given).

    Example:
        See the module docstring; ``for step in Replay(path): assert step.matches``.
    """

    def __init__(self, path, *, render_mode=None, make_env=None, **env_overrides):
        import wrappers  # noqa: F401  (registers the project's envs)

        self.recording = read_recording(path)
        h = self.recording.header
        self.header = h
        env_spec = h.get("env") or {}
        if make_env is not None:
            env = make_env()
        else:
            if not env_spec.get("id"):
                raise ValueError(f"{self.recording.path}: the header names no env (env.id); pass make_env=")
            kwargs = dict(env_spec.get("kwargs") or {})
            kwargs.update(env_overrides)
            if render_mode is not None:
                kwargs["render_mode"] = render_mode
            if env_spec.get("max_episode_steps") is not None and "max_episode_steps" not in kwargs:
                kwargs["max_episode_steps"] = env_spec["max_episode_steps"]
            env = gym.make(env_spec["id"], **kwargs)
        config = CBAMixin.options_from_config(h.get("learner") or {})
        if "mode" in h and "method" not in config:
            config["method"] = h["mode"]
        config["auto_retrain"] = False
        self._auto_retrain = bool((h.get("learner") or {}).get("auto_retrain", True))
        self._teacher = _FrameTeacher()
        self.wrapper = ConfidenceBasedAutonomy(env, self._teacher, initial_demos=int(h.get("initial_demos") or 0),
                                               idle_action=h.get("idle_action"), **config)
        self.wrapper._record_header = {k: v for k, v in h.items() if k not in ("type", "schema")}
        if h.get("learner_state"):  # the learner had demonstrations before the recording began
            self.wrapper.restore(h["learner_state"])
        self.frames_replayed = 0
        self.mismatches = 0
        self.last_frame = None
        self._started = False

    # -- what the terminal replay uses ----------------------------------------------------------

    @property
    def env(self):
        """The wrapper (an env: ``render()``, ``unwrapped``)."""
        return self.wrapper

    @property
    def truncated(self) -> bool:
        """The file's last line was cut off; the replay ends at the last whole frame."""
        return self.recording.truncated

    def render(self):
        """The wrapped env's render (set ``render_mode``)."""
        return self.wrapper.render()

    # -- the replay -----------------------------------------------------------------------------

    def __iter__(self):
        if self._started:
            raise RuntimeError("a Replay can be iterated once; make a new one to replay again")
        self._started = True
        w = self.wrapper
        records = self.recording.records
        first = next((r for r in records if r.get("type") in ("frame", "reset")), None)
        if first is None or first.get("type") == "frame":
            w.reset(seed=self.header.get("seed"))
        index = 0
        self._over = self._recorded_over = False
        for rec in records:
            kind = rec.get("type")
            if kind == "reset":
                w.reset(seed=rec.get("seed"), options=rec.get("options"))
                self._over = self._recorded_over = False
            elif kind == "frame":
                if self._over and not self._recorded_over:
                    # the replayed episode ended where the recorded one went on: stepping on would be
                    # undefined behaviour of the env
                    step = ReplayStep(index, rec, None, False, None, None,
                                      "the replayed episode ended before the recorded one")
                else:
                    step = self._frame(index, rec)
                self._recorded_over = bool(rec.get("terminated") or rec.get("truncated"))
                index += 1
                self.frames_replayed = index
                self.last_frame = rec
                if not step.matches:
                    self.mismatches += 1
                yield step

    def _frame(self, index, rec):
        w = self.wrapper
        model = rec.get("model")
        recorded = rec.get("decision")
        if model is not None:
            w.sync_model(int(model["trained_on"]), model.get("components"))
        elif recorded is not None and recorded.get("trained_on") is not None and \
                int(recorded["trained_on"]) != w.trained_on:
            w.sync_model(int(recorded["trained_on"]))
        if rec.get("autonomy") is not None:
            w.autonomy = float(rec["autonomy"])
        state = w._state.tolist() if w._state is not None else None
        key = rec.get("key")
        self._teacher.key = key if rec.get("key_from") == "teacher" else None
        obs, _, terminated, truncated, info = w.step(None if rec.get("key_from") == "teacher" else key)
        self._teacher.key = None
        self._over = bool(terminated or truncated)
        d = info["cba"]["decision"]
        replayed = None if d is None else _as_json(d.to_dict())
        reason = None
        if replayed != recorded:
            reason = f"decision {replayed} != recorded {recorded}"
        elif rec.get("state") is not None and state != rec["state"]:
            reason = f"state {state} != recorded {rec['state']}"
        elif info["cba"]["action"] != rec.get("action"):
            reason = f"action {info['cba']['action']} != recorded {rec.get('action')}"
        return ReplayStep(index, rec, d, reason is None, obs, info, reason)


def _as_json(value):
    return json.loads(json.dumps(jsonable(value)))


def check_recording(path, **replay_options) -> ReplayResult:
    """Replay a whole recording headlessly and compare every frame.

    An error while replaying (e.g. a recorded key the env does not take) stops the check and
    counts as a mismatch at that frame, with the error as ``detail``.

    Args:
        path: the recording.
        **replay_options: passed to `Replay` (``make_env``, env overrides).

    Example:
        See the module docstring.
    """
    replay = Replay(path, **replay_options)
    checked = mismatches = 0
    first = detail = None
    it = iter(replay)
    while True:
        try:
            step = next(it)
        except StopIteration:
            break
        except Exception as e:  # noqa: BLE001 - reported as the check's result
            if first is None:
                first, detail = checked, f"replay stopped: {type(e).__name__}: {e}"
            mismatches += 1
            break
        checked += 1
        if not step.matches:
            mismatches += 1
            if first is None:
                first, detail = step.index, step.reason
    replay.wrapper.close()
    return ReplayResult(checked, mismatches, replay.truncated, first, detail)


def resume(path, *, teacher=None, strict=True, **replay_options) -> ConfidenceBasedAutonomy:
    """Replay a recording to its end, then return the live wrapper, appending to the same file.

    The wrapper has the recorded learner (demonstrations, model, autonomy), the env in the state
    of the last frame (its current observation and info are `ConfidenceBasedAutonomy.last_obs` /
    ``last_info``), the recorded ``auto_retrain`` setting back (with a retrain now if one was due
    at the end, as the live session did it), and writes new frames to ``path``
    (`cba.recording.RecordingWriter` with ``append=True``). A last line cut off by a crash is
    removed first (it could not be read; leaving it would make it a bad line in the middle).

    Args:
        path: the recording to continue.
        teacher: the teacher for the continued session.
        strict: raise ValueError when a frame does not replay exactly (the continued session would
            not be the recorded one); False continues anyway.
        **replay_options: passed to `Replay` (``render_mode``, ``make_env``, env overrides).

    Example:
        >>> import gymnasium as gym, os, tempfile
        >>> from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert
        >>> path = os.path.join(tempfile.mkdtemp(), "c.jsonl")
        >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path)
        >>> _ = env.reset(seed=1)
        >>> for _ in range(5):
        ...     _ = env.step()
        >>> env.close()
        >>> env = resume(path, teacher=ScriptedTeacher(cartpole_expert))
        >>> len(env.demonstrations)
        5
        >>> _ = env.step(); env.close()
        >>> check_recording(path).frames_checked
        6
    """
    replay = Replay(path, **replay_options)
    for step in replay:
        if strict and not step.matches:
            replay.wrapper.close()
            raise ValueError(f"{path}: frame {step.index} does not replay as recorded ({step.reason}); "
                             f"resume(strict=False) continues anyway")
    w = replay.wrapper
    w.teacher = teacher
    w._cba_config["auto_retrain"] = replay._auto_retrain
    if replay._auto_retrain and w.retrain_due:
        w.retrain()
    w._continue_recording(RecordingWriter(path, append=True), replay.frames_replayed)
    return w

