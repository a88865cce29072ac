"""Session recordings: JSON Lines, append-only, one flushed line per record.

The terminal app and `wrappers.RecordSession` write this format, `wrappers.ReplayTeacher` and
``cbatui replay`` read it. A file is:

- line 1, the header: ``{"type": "header", "schema": 1, ...}`` with at least ``schema``; writers
  add ``created``, ``made_by`` (how the file was made), ``seed``, ``mode`` (the method),
  ``fps``, ``learner`` (the learner's configuration) and ``env`` (``{"id": ..., "kwargs": ...}``);
- then one line per record, each a JSON object with a ``type``:

  - ``"frame"``: one time step. Required keys: ``frame`` (int), ``state`` (list of floats, what
    the learner saw), ``decision`` (a `cba.Decision` as a dict, or null when no decision was made
    this step, e.g. while a lane change runs), ``key`` (the teacher's action this step, or null),
    ``counted_as`` (what the key became: ``"initial"``, ``"requested"``, ``"corrective"``,
    ``"teacher"``, ``"ignored"``, or null with no key; ``"waiting"`` when the agent asked and
    no answer came), ``action`` (what was executed, or null while waiting). Optional: ``model``
    (``{"trained_on": n, "components": ...}``, written whenever the model in force changed),
    ``info`` (env-specific JSON values such as ``lane`` and ``collision``), ``autonomy``.
  - ``"reset"``: an episode began: ``seed`` (or null), ``state``.
  - any other type is an event a reader may skip.

Readers ignore keys they do not know. A last line cut off mid-way (a crash, ``kill -9``) is
dropped and reported as ``truncated``; a bad line anywhere else is an error naming file and line.

Example:
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "s.jsonl")
    >>> with RecordingWriter(path, {"mode": "cba"}) as w:
    ...     w.write({"type": "frame", "frame": 0, "state": [1.0], "decision": None, "key": 0,
    ...              "counted_as": "initial", "action": 0})
    >>> rec = read_recording(path)
    >>> rec.header["mode"], len(rec.frames), rec.truncated
    ('cba', 1, False)
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

__all__ = ["SCHEMA_VERSION", "FRAME_KEYS", "RecordingError", "RecordingWriter", "Recording", "read_recording", "jsonable"]

SCHEMA_VERSION = 1
#: Keys every frame record has.
FRAME_KEYS = ("frame", "state", "decision", "key", "counted_as", "action")


class RecordingError(ValueError):
    """A file that is not a readable recording; the message names the file and the line."""


def jsonable(value):
    """Plain JSON values from numpy scalars/arrays and non-finite floats (as "inf"/"-inf"/"nan")."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


class RecordingWriter:
    """Append records to a recording, one flushed line each, so a killed process loses at most one.

    Args:
        path: the file; its folder is created.
        header: header fields; ``type``, ``schema`` and ``created`` are filled in. Ignored with
            ``append=True``.
        append: continue an existing recording (for a resumed session) instead of starting one;
            the file must exist and be a readable recording. A cut-off last line (a crash) is
            removed first, so the file stays readable.

    Example:
        >>> import tempfile, os
        >>> p = os.path.join(tempfile.mkdtemp(), "r.jsonl")
        >>> RecordingWriter(p, {"made_by": "doctest"}).close()
        >>> read_recording(p).header["schema"]
        1
    """

    def __init__(self, path, header=None, *, append=False):
        self.path = Path(path)
        if append:
            rec = read_recording(self.path)
            self.header = rec.header
            if rec.truncated:
                with open(self.path, "r+b") as f:
                    f.truncate(f.read().rfind(b"\n") + 1)
            self._file = open(self.path, "a", encoding="utf-8")
        else:
            if self.path.exists() and self.path.stat().st_size > 0:
                raise FileExistsError(f"{self.path} already exists; choose another path or resume it")
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.header = {"type": "header", "schema": SCHEMA_VERSION,
                           "created": datetime.now(timezone.utc).isoformat(timespec="seconds"), **(header or {})}
            self.header["type"], self.header["schema"] = "header", SCHEMA_VERSION
            self._file = open(self.path, "a", encoding="utf-8")
            self._line(self.header)

    def _line(self, record):
        self._file.write(json.dumps(jsonable(record), separators=(",", ":")) + "\n")
        self._file.flush()

    def write(self, record: dict):
        """Append one record (a dict with a ``type``) and flush it."""
        if "type" not in record:
            raise ValueError(f"a record needs a 'type', got keys {sorted(record)}")
        if record["type"] == "frame":
            missing = [k for k in FRAME_KEYS if k not in record]
            if missing:
                raise ValueError(f"a frame record needs {missing}")
        self._line(record)

    def close(self):
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass(frozen=True)
class Recording:
    """A recording read back: the header, every record in order, and whether the end was cut off."""

    path: Path
    """Where it was read from."""
    header: dict
    """The header line."""
    records: list = field(default_factory=list)
    """Every record after the header (frames, resets, other events), in file order."""
    truncated: bool = False
    """True when the last line was cut off mid-way and was dropped."""

    @property
    def frames(self) -> list:
        """The frame records only."""
        return [r for r in self.records if r.get("type") == "frame"]


def read_recording(path) -> Recording:
    """Read and check a recording.

    Raises:
        RecordingError: not a recording, an unknown schema version, or a corrupted line (not the
            last one); the message is ``"<path>:<line>: <what is wrong>"``.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    data = path.read_bytes()
    lines = data.split(b"\n")
    ends_cleanly = data.endswith(b"\n")
    if ends_cleanly:
        lines = lines[:-1]
    if not lines or not lines[0].strip():
        raise RecordingError(f"{path}:1: empty file, not a recording")
    records, truncated = [], False
    header = None
    for i, raw in enumerate(lines, start=1):
        last = i == len(lines)
        try:
            obj = json.loads(raw.decode("utf-8"))
            if not isinstance(obj, dict):
                raise ValueError("not a JSON object")
        except (ValueError, UnicodeDecodeError) as e:
            if last and not ends_cleanly and i > 1:
                truncated = True
                break
            what = "not a recording (the first line is not a JSON header)" if i == 1 else f"corrupted line ({e})"
            raise RecordingError(f"{path}:{i}: {what}") from None
        if i == 1:
            if obj.get("type") != "header" or "schema" not in obj:
                raise RecordingError(f"{path}:1: not a recording (no header with a schema version)")
            if obj["schema"] != SCHEMA_VERSION:
                raise RecordingError(f"{path}:1: unknown schema version {obj['schema']!r} (this version reads {SCHEMA_VERSION})")
            header = obj
            continue
        if obj.get("type") == "frame":
            missing = [k for k in FRAME_KEYS if k not in obj]
            if missing:
                raise RecordingError(f"{path}:{i}: corrupted frame, missing {', '.join(missing)}")
        records.append(obj)
    return Recording(path, header, records, truncated)
