"""Session recordings: JSON Lines, append-only, one flushed line per record.

The terminal app and `wrappers.ConfidenceBasedAutonomy` (``record=``) write this format;
`wrappers.ReplayTeacher` and ``cbatui replay`` read it. A file is:

- line 1, the header: ``{"type": "header", "schema": 1, ...}`` with at least ``schema``; writers
  add ``created``, ``made_by`` (how the file was made), ``seed``, ``mode`` (the method),
  ``fps``, ``learner`` (the learner's configuration) and ``env`` (``{"id": ..., "kwargs": ...}``);
- then one line per record, each a JSON object with a ``type``:

  - ``"frame"``: one time step. Required keys: ``frame`` (int: 0, 1, 2, ... over the whole file,
    which a replay checks), ``state`` (list of floats, what
    the learner saw), ``decision`` (a `cba.Decision` as a dict, or null when no decision was made
    this step, e.g. while a lane change runs), ``key`` (the teacher's action this step, or null),
    ``counted_as`` (what the key became: ``"initial"``, ``"requested"``, ``"corrective"``,
    ``"teacher"``, ``"ignored"``, or null with no key; ``"waiting"`` when the agent asked and
    no answer came), ``action`` (what was executed, or null while waiting). Optional: ``model``
    (``{"trained_on": n, "components": ...}``, written whenever the model in force changed),
    ``info`` (env-specific JSON values such as ``lane`` and ``collision``), ``autonomy``.
  - ``"reset"``: an episode began: ``seed`` (or null), ``state``.
  - ``"withdraw"``: the teacher took the last demonstration back (undo): ``frame`` (the next
    frame), ``demonstrations`` (the training set's size after it), the withdrawn ``source`` and
    ``action``. Replays apply it (`wrappers.ConfidenceBasedAutonomy.withdraw`); readers of the
    training set drop that demonstration. ``reaction: true`` marks one the wrapper took back itself
    (`wrappers.ConfidenceBasedAutonomy.reaction_frames`), not the person's undo.
  - ``"relabel"``: the last ``count`` demonstrations got the label ``action`` (``frame``,
    ``demonstrations``: the training set's size; `wrappers.ConfidenceBasedAutonomy.reaction_relabel`).
    Replays and readers of the training set apply it.
  - any other type is an event a reader may skip.

Writers also stamp the header with ``versions`` (cba-teach, numpy, scikit-learn, Python; see
`cba.saved.software_versions`).

Readers ignore keys they do not know. A last line cut off mid-way (a crash, ``kill -9``) is
dropped and reported as ``truncated``; a bad line anywhere else is an error naming file and line.
A line longer than `MAX_LINE_BYTES` is an error too (a reader never takes an endless line into
memory). Reading a file never runs code: see `cba.saved` for what a header may name.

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

from cba.saved import reject_constant

__all__ = ["SCHEMA_VERSION", "FRAME_KEYS", "RECORD_TYPES", "MAX_LINE_BYTES", "RecordingError", "RecordingWriter",
           "Recording", "read_recording", "check_writable", "jsonable"]

SCHEMA_VERSION = 1
#: Keys every frame record has.
FRAME_KEYS = ("frame", "state", "decision", "key", "counted_as", "action")
#: The record types of their own (every other type is an event, `ConfidenceBasedAutonomy.record_event`).
RECORD_TYPES = ("header", "frame", "reset", "withdraw", "relabel")
#: The longest line a reader takes (a header with a large ``learner_state`` is the longest line).
MAX_LINE_BYTES = 64 * 2**20


class RecordingError(ValueError):
    """A file that is not a readable recording; the message names the file and the line."""


def _already_exists(path):
    return FileExistsError(f"{path} already exists; choose another path or resume it")


def check_writable(path, what="recording"):
    """Make sure a new file can be written at ``path`` before a session starts, without leaving one.

    Creates the folder, then writes one byte and removes it again (for a device such as
    ``/dev/full`` the byte is written to it, which is how a full device is found).

    Raises:
        FileExistsError: a non-empty file is there already.
        ValueError: a folder is there, or the file cannot be written (the message says why).

    Example:
        >>> check_writable("/dev/full")
        Traceback (most recent call last):
        ...
        ValueError: cannot write the recording to /dev/full: No space left on device
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"cannot write the {what} to {path}: it is a folder")
    existed = path.exists()
    if existed and path.is_file() and path.stat().st_size > 0:
        raise _already_exists(path)
    blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        raise ValueError(f"cannot write the {what} to {path}: {blocking} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK, 0o644)
        try:
            os.write(fd, b"\n")
        finally:
            os.close(fd)
        if not existed:
            path.unlink()
        elif path.is_file():
            os.truncate(path, 0)
    except OSError as e:
        raise ValueError(f"cannot write the {what} to {path}: {e.strerror or e}") from None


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


def _locked(path, mode):
    """``open(path, mode)`` holding an exclusive lock on the file until it is closed (where the
    platform has ``fcntl``): two sessions writing one recording would interleave their frames.

    Raises:
        RecordingError: another process (or writer) holds the lock.
    """
    f = open(path, mode, encoding="utf-8")
    try:
        import fcntl
    except ImportError:  # no advisory locks here (Windows): as before
        return f
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise RecordingError(f"{path} is being written by another session; close that one first") from None
    return f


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
        self.frames_written = 0
        self.failed = None
        if append:
            self._file = _locked(self.path, "a")  # another session appending to it would interleave frames
            try:
                rec = read_recording(self.path)
                self.header = rec.header
                with open(self.path, "r+b") as f:
                    if rec.truncated:  # drop the cut-off line
                        f.truncate(rec.end)
                    else:  # a complete last line without its newline gets one, so the next record is a line of its own
                        f.seek(0, os.SEEK_END)
                        if f.tell() > 0:
                            f.seek(-1, os.SEEK_END)
                            if f.read(1) != b"\n":
                                f.write(b"\n")
            except BaseException:
                self._file.close()
                raise
        else:
            if self.path.exists() and self.path.stat().st_size > 0:
                raise _already_exists(self.path)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            from cba.saved import software_versions

            self.header = {"type": "header", "schema": SCHEMA_VERSION,
                           "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                           "versions": software_versions(), **(header or {})}
            self.header["type"], self.header["schema"] = "header", SCHEMA_VERSION
            self._file = _locked(self.path, "a")
            if os.fstat(self._file.fileno()).st_size > 0:  # another session started it a moment ago
                self._file.close()
                raise _already_exists(self.path)
            self._line(self.header)

    def _line(self, record):
        if self.failed is not None:
            raise OSError(self.failed)
        line = json.dumps(jsonable(record), separators=(",", ":")) + "\n"
        try:
            self._file.write(line)
            self._file.flush()
        except OSError as e:
            # what reached the disk stays readable: at worst a cut-off last line, which readers drop
            self.failed = (f"could not write to the recording {self.path} ({e.strerror or e}); it holds "
                           f"the records before this one")
            try:
                self._file.close()
            except OSError:
                pass
            raise OSError(e.errno, self.failed) from None
        if record.get("type") == "frame":
            self.frames_written += 1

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
            try:
                self._file.flush()
                os.fsync(self._file.fileno())
            except OSError:
                pass  # os.fsync refuses devices and pipes; a failed flush is reported by _line
            finally:
                try:
                    self._file.close()
                except OSError:
                    pass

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
    lines: list = field(default_factory=list)
    """The line number (1-based) of each record, in step with `records`."""
    end: int = 0
    """Byte offset just after the last whole line (where a cut-off line starts)."""

    def line_of(self, record) -> int | None:
        """The line number of ``record`` (one of `records`), or None."""
        for r, n in zip(self.records, self.lines):
            if r is record:
                return n
        return None

    @property
    def frames(self) -> list:
        """The frame records only."""
        return [r for r in self.records if r.get("type") == "frame"]


def _lines(f, path):
    """``(line number, bytes, ends with a newline)`` for each line, each at most `MAX_LINE_BYTES`."""
    n = 0
    while True:
        raw = f.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        n += 1
        if len(raw) > MAX_LINE_BYTES:
            size = f"{MAX_LINE_BYTES // 2**20} MiB" if MAX_LINE_BYTES >= 2**20 else f"{MAX_LINE_BYTES} bytes"
            raise RecordingError(f"{path}:{n}: line longer than {size}, not a recording")
        yield n, raw, raw.endswith(b"\n")


def read_recording(path) -> Recording:
    """Read and check a recording.

    Raises:
        RecordingError: not a recording, an unknown schema version, a corrupted line (not the
            last one), or a line longer than `MAX_LINE_BYTES`; the message is
            ``"<path>:<line>: <what is wrong>"``.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    if path.is_dir():
        raise RecordingError(f"{path}: is a folder, not a recording")
    try:
        return _read(path)
    except OSError as e:
        if e.filename is None:  # a read that failed (EIO, ...): say which file
            raise OSError(e.errno, e.strerror or str(e), str(path)) from None
        raise


def _read(path) -> Recording:
    records, lines, truncated, header, end = [], [], False, None, 0
    with open(path, "rb") as f:
        pending = None  # a line that failed to parse; an error unless it is the cut-off last line
        for i, raw, whole in _lines(f, path):
            if pending is not None:
                raise pending
            try:
                obj = json.loads(raw.decode("utf-8"), parse_constant=reject_constant)
                if not isinstance(obj, dict):
                    raise ValueError("not a JSON object")
            except (ValueError, UnicodeDecodeError, RecursionError) as e:
                why = "nested too deeply" if isinstance(e, RecursionError) else str(e)
                if i == 1:
                    what = "empty file, not a recording" if not raw.strip() else \
                        f"not a recording (the first line is not a JSON header: {why})"
                    raise RecordingError(f"{path}:1: {what}") from None
                pending = RecordingError(f"{path}:{i}: corrupted line ({why})")
                if not whole:  # the last line, cut off: dropped
                    truncated = True
                continue
            end += len(raw)
            if i == 1:
                _check_header(obj, path)
                header = obj
                continue
            if obj.get("type") == "frame":
                missing = [k for k in FRAME_KEYS if k not in obj]
                if missing:
                    raise RecordingError(f"{path}:{i}: corrupted frame, missing {', '.join(missing)}")
            records.append(obj)
            lines.append(i)
        if pending is not None and not truncated:
            raise pending
    if header is None:
        raise RecordingError(f"{path}:1: empty file, not a recording")
    return Recording(path, header, records, truncated, lines, end)


def _check_header(obj, path):
    if obj.get("type") != "header" or "schema" not in obj:
        raise RecordingError(f"{path}:1: not a recording (no header with a schema version)")
    schema = obj["schema"]
    if isinstance(schema, bool) or not isinstance(schema, int) or schema != SCHEMA_VERSION:
        raise RecordingError(f"{path}:1: unknown schema version {schema!r} (this version reads {SCHEMA_VERSION})")
