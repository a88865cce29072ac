"""Building a teaching session for the app: the highway env inside a `ConfidenceBasedAutonomy` wrapper.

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

__all__ = ["make_session", "default_record_path", "history_from_recording"]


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


def make_session(*, mode="cba", seed=0, init_demos=300, threshold=None, policy="gmm", autonomy=0.5, fps=None,
                 record=None, made_by="cbatui teach", header=None, env_kwargs=None, **options):
    """A ``wrappers.ConfidenceBasedAutonomy`` around ``cba/PaperHighway-v0`` (ansi), ready for `TeachApp`.

    Args:
        mode: tg, ce_s, ce_m, cd or cba.
        seed: the learner's seed (the app resets the env with the same seed).
        init_demos: length of the non-interactive start (0 skips it).
        threshold: the fixed confidence threshold of ce_s (default: the method's).
        policy: the classifier name.
        autonomy: the initial autonomy knob.
        fps: written to the recording's header.
        record: the recording's path (None: no recording).
        made_by: the header's ``made_by`` (how the session was driven).
        header: further header fields (e.g. ``{"code": <git commit>}``).
        env_kwargs: configuration of the highway env.
        options: further keyword arguments of the wrapper.
    """
    import gymnasium

    from cba import get_method
    from wrappers import ENV_ID
    from wrappers.autonomy import ConfidenceBasedAutonomy

    method = get_method(mode)
    if not (isinstance(init_demos, int) and init_demos >= 0):
        raise ValueError(f"init_demos must be an integer >= 0, got {init_demos!r}")
    if threshold is not None:
        if method.name != "ce_s":
            raise ValueError(f"--threshold sets the single fixed threshold of ce_s; mode {method.name} does not use one")
        low, high = (0.0, 1.0) if policy in ("gmm", "random-forest") else (0.0, math.inf)
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not low <= threshold <= high:
            what = "a probability in [0, 1]" if high == 1.0 else "a margin >= 0"
            raise ValueError(f"--threshold for policy {policy} is {what}, got {threshold!r}")
        options["confidence"] = float(threshold)
    env_kwargs = dict(env_kwargs or {})
    env = gymnasium.make(ENV_ID, render_mode="ansi", **env_kwargs)
    header = {**(header or {}), "made_by": made_by, "fps": float(fps if fps is not None else method.default_fps)}
    return ConfidenceBasedAutonomy(
        env, None, record=None if record is None else str(record), record_header=header, initial_demos=init_demos,
        method=method.name, policy=policy, autonomy=autonomy, auto_retrain=False, seed=seed, **options)


def history_from_recording(path) -> dict:
    """Frame count, lane counts and collision timesteps of a recording (for the status panel of a resume).

    Frames where the agent waited for help (no time step) count as frames but not as timesteps.
    """
    from wrappers.recording import read_recording

    rec = read_recording(path)
    lanes, collisions, frames = {}, 0, 0
    for r in rec.frames:
        frames += 1
        if r.get("counted_as") == "waiting" or r.get("action") is None:
            continue
        info = r.get("info") if isinstance(r.get("info"), dict) else {}
        if isinstance(info.get("lane"), int) and not isinstance(info["lane"], bool):
            lanes[info["lane"]] = lanes.get(info["lane"], 0) + 1
        if info.get("collision"):
            collisions += 1
    return {"frames": frames, "lanes": lanes, "collisions": collisions}
