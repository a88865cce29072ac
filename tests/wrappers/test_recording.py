"""wrappers.recording: the JSON Lines session format (header, flushed lines, cut-off last line, errors)."""

import json
import math

import numpy as np
import pytest

from cba import CBALearner, Decision
from wrappers.recording import FRAME_KEYS, SCHEMA_VERSION, RecordingError, RecordingWriter, jsonable, read_recording

FRAME = {"type": "frame", "frame": 0, "state": [1.0, 2.0], "decision": None, "key": None, "counted_as": None,
         "action": 0}


def write(path, *records, header=None):
    with RecordingWriter(path, header or {"made_by": "test"}) as w:
        for r in records:
            w.write(r)
    return path


def test_header_then_one_line_per_record(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME, {"type": "reset", "seed": 3, "state": [0.0]}, {"type": "note", "x": 1},
              header={"mode": "cba", "seed": 7})
    lines = p.read_text().splitlines()
    assert len(lines) == 4
    head = json.loads(lines[0])
    assert head["type"] == "header" and head["schema"] == SCHEMA_VERSION and head["mode"] == "cba" and "created" in head
    rec = read_recording(p)
    assert [r["type"] for r in rec.records] == ["frame", "reset", "note"] and len(rec.frames) == 1
    assert not rec.truncated


def test_each_record_is_on_disk_before_close(tmp_path):
    p = tmp_path / "r.jsonl"
    w = RecordingWriter(p, {})
    w.write(FRAME)
    assert len(read_recording(p).frames) == 1  # flushed, readable while the session runs
    w.close()


def test_a_decision_round_trips(tmp_path):
    learner = CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
    d = learner.decide([50.0])
    p = write(tmp_path / "r.jsonl", {**FRAME, "decision": d.to_dict(), "model": learner.model_info})
    back = read_recording(p).frames[0]
    assert Decision.from_dict(back["decision"]) == d


def test_a_cut_off_last_line_is_dropped_and_reported(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME, {**FRAME, "frame": 1})
    p.write_bytes(p.read_bytes() + b'{"type": "frame", "fra')
    rec = read_recording(p)
    assert rec.truncated and [f["frame"] for f in rec.frames] == [0, 1]


def test_resuming_drops_a_cut_off_line_and_appends(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME)
    p.write_bytes(p.read_bytes() + b'{"type": "fr')
    with RecordingWriter(p, append=True) as w:
        w.write({**FRAME, "frame": 1})
    rec = read_recording(p)  # the cut-off line (lost in the crash anyway) is gone: the file reads whole
    assert not rec.truncated and [f["frame"] for f in rec.frames] == [0, 1]


@pytest.mark.parametrize("content, message", [
    (b"", ":1: empty file"),
    (b"hello\n", ":1: not a recording (the first line is not a JSON header: Expecting value"),
    (b'{"type": "frame"}\n', ":1: not a recording (no header with a schema version)"),
    (b'{"type": "header", "schema": 99}\n', ":1: unknown schema version 99"),
    (b'{"type": "header", "schema": 1}\nnot json\n{"type": "note"}\n', ":2: corrupted line"),
    (b'{"type": "header", "schema": 1}\n{"type": "frame", "frame": 0}\n', ":2: corrupted frame, missing state"),
])
def test_bad_files_name_the_file_and_line(tmp_path, content, message):
    p = tmp_path / "bad.jsonl"
    p.write_bytes(content)
    with pytest.raises(RecordingError, match="bad.jsonl" + message.replace("(", r"\(").replace(")", r"\)")):
        read_recording(p)


def test_a_recording_error_is_a_value_error():
    assert issubclass(RecordingError, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "nope.jsonl")


def test_the_writer_refuses_to_overwrite(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME)
    with pytest.raises(FileExistsError, match="already exists"):
        RecordingWriter(p, {})


@pytest.mark.parametrize("record, message", [({"frame": 0}, "needs a 'type'"),
                                             ({"type": "frame", "frame": 0}, "a frame record needs")])
def test_the_writer_checks_records(tmp_path, record, message):
    with RecordingWriter(tmp_path / "r.jsonl", {}) as w, pytest.raises(ValueError, match=message):
        w.write(record)


def test_frame_keys():
    assert FRAME_KEYS == ("frame", "state", "decision", "key", "counted_as", "action")


def test_jsonable():
    v = jsonable({"a": np.float32(1.5), 2: np.arange(3), "b": (math.inf, -math.inf), "c": math.nan,
                  "d": np.int64(4)})
    assert v == {"a": 1.5, "2": [0, 1, 2], "b": ["inf", "-inf"], "c": "nan", "d": 4}
    json.dumps(v)


# -- resuming never loses data ------------------------------------------------------------------

def test_resuming_a_file_whose_last_line_has_no_newline_keeps_that_line(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME)
    p.write_bytes(p.read_bytes().rstrip(b"\n"))  # a complete last line, without its newline
    assert len(read_recording(p).frames) == 1 and not read_recording(p).truncated
    with RecordingWriter(p, append=True) as w:
        w.write({**FRAME, "frame": 1})
    rec = read_recording(p)
    assert [f["frame"] for f in rec.frames] == [0, 1] and not rec.truncated


def test_resuming_a_header_only_file_without_newline_keeps_the_header(tmp_path):
    p = tmp_path / "h.jsonl"
    RecordingWriter(p, {"mode": "cd"}).close()
    p.write_bytes(p.read_bytes().rstrip(b"\n"))
    with RecordingWriter(p, append=True) as w:
        w.write(FRAME)
    rec = read_recording(p)
    assert rec.header["mode"] == "cd" and len(rec.frames) == 1


def test_record_line_numbers(tmp_path):
    p = write(tmp_path / "r.jsonl", {"type": "reset", "seed": 1, "state": [0.0]}, FRAME, {**FRAME, "frame": 1})
    rec = read_recording(p)
    assert rec.lines == [2, 3, 4] and rec.line_of(rec.frames[1]) == 4
    assert rec.end == p.stat().st_size


# -- bad files: one error naming the file and the line ------------------------------------------

def test_a_line_of_nested_brackets_is_a_corrupted_line(tmp_path):
    p = write(tmp_path / "r.jsonl", FRAME)
    with open(p, "ab") as f:
        f.write(b"[" * 100_000 + b"\n")
        f.write(json.dumps(FRAME).encode() + b"\n")
    with pytest.raises(RecordingError, match=r"r.jsonl:3: corrupted line \(nested too deeply\)"):
        read_recording(p)


def test_an_endless_line_is_refused(tmp_path, monkeypatch):
    import wrappers.recording

    with pytest.raises(RecordingError, match="/dev/zero:1: line longer than 64 MiB"):
        read_recording("/dev/zero")
    monkeypatch.setattr(wrappers.recording, "MAX_LINE_BYTES", 400)
    p = write(tmp_path / "r.jsonl", {**FRAME, "state": [1.0] * 100})
    with pytest.raises(RecordingError, match="r.jsonl:2: line longer than"):
        read_recording(p)


@pytest.mark.parametrize("schema", ["true", "1.0", '"1"', "null"])
def test_a_schema_must_be_the_integer_one(tmp_path, schema):
    p = tmp_path / "r.jsonl"
    p.write_text('{"type": "header", "schema": ' + schema + '}\n')
    with pytest.raises(RecordingError, match="r.jsonl:1: unknown schema version"):
        read_recording(p)


def test_a_folder_is_not_a_recording(tmp_path):
    with pytest.raises(RecordingError, match="is a folder"):
        read_recording(tmp_path)


def test_headers_are_stamped_with_versions(tmp_path):
    from cba.saved import software_versions

    assert read_recording(write(tmp_path / "r.jsonl")).header["versions"] == software_versions()


# -- unwritable or full output ------------------------------------------------------------------

def test_a_full_device_fails_with_one_clear_error_and_then_refuses_writes():
    with pytest.raises(OSError, match="could not write to the recording /dev/full"):
        RecordingWriter("/dev/full", {})


def test_a_write_that_fails_mid_session_keeps_what_was_written(tmp_path):
    p = tmp_path / "r.jsonl"
    w = RecordingWriter(p, {})
    w.write(FRAME)

    class Full:
        def __init__(self, f):
            self.f, self.closed = f, False

        def write(self, text):
            self.f.write(text[: len(text) // 2])  # half a line reaches the disk
            self.f.flush()
            raise OSError(28, "No space left on device")

        def flush(self):
            pass

        def close(self):
            self.closed = True
            self.f.close()

    w._file = Full(w._file)
    with pytest.raises(OSError, match="No space left on device.*holds the records before this one"):
        w.write({**FRAME, "frame": 1})
    with pytest.raises(OSError, match="could not write"):
        w.write({**FRAME, "frame": 2})
    w.close()
    rec = read_recording(p)
    assert len(rec.frames) == 1 and rec.truncated and w.frames_written == 1


@pytest.mark.parametrize("target, message", [
    ("/dev/full", "No space left on device"),
    ("/proc/cba-test.jsonl", "cannot write the recording"),
    ("file/inside.jsonl", "file is a file, not a folder"),
    ("file/deeper/inside.jsonl", "file is a file, not a folder"),
    (".", "it is a folder"),
])
def test_check_writable(tmp_path, target, message):
    from wrappers.recording import check_writable

    (tmp_path / "file").write_text("x")
    path = target if target.startswith("/") else tmp_path / target
    with pytest.raises(ValueError, match=message):
        check_writable(path)


def test_check_writable_leaves_nothing_behind(tmp_path):
    from wrappers.recording import check_writable

    check_writable(tmp_path / "new" / "r.jsonl")
    assert not (tmp_path / "new" / "r.jsonl").exists()
    (tmp_path / "empty.jsonl").write_text("")
    check_writable(tmp_path / "empty.jsonl")
    assert (tmp_path / "empty.jsonl").read_text() == ""
    (tmp_path / "full.jsonl").write_text("{}\n")
    with pytest.raises(FileExistsError):
        check_writable(tmp_path / "full.jsonl")


def test_nan_and_infinity_literals_are_not_ours(tmp_path):
    """The writers write non-finite floats as strings; a literal NaN or Infinity is a corrupted line."""
    p = write(tmp_path / "r.jsonl", FRAME)
    with open(p, "a") as f:
        f.write('{"type": "frame", "frame": 1, "state": [NaN], "decision": null, "key": null, "counted_as": null, '
                '"action": 0}\n')
        f.write(json.dumps(FRAME) + "\n")
    with pytest.raises(RecordingError, match=r"r.jsonl:3: corrupted line \(a non-finite number NaN"):
        read_recording(p)
