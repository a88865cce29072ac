"""`cbatui export` and `cbatui teach --init-from`: recordings as datasets, sessions started from data."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cbatui.cli import build_parser, main
from cbatui.cmd_teach import build_app
from wrappers.export import recording_demonstrations
from wrappers.recording import read_recording

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample-cd.jsonl"


def test_export_writes_a_dataset_that_minari_loads(tmp_path, capsys, monkeypatch):
    minari = pytest.importorskip("minari")
    assert main(["export", str(SAMPLE), "--to", str(tmp_path), "--dataset-id", "cba/cd-sample-v0",
                 "--author", "a person"]) == 0
    assert capsys.readouterr().out.startswith("cbatui: wrote dataset cba/cd-sample-v0 to ")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds = minari.load_dataset("cba/cd-sample-v0")
    assert ds.total_steps == sum(1 for f in read_recording(SAMPLE).frames if f["action"] is not None)
    assert "a person" in str(ds.storage.metadata["author"])


@pytest.mark.parametrize("argv, words", [
    (["--dataset-id", "bad id"], "dataset id must look like NAMESPACE/NAME-vN"),
    (["--dataset-id", "cba/x-v0", "/no/such.jsonl"], "no recording at /no/such.jsonl"),
])
def test_export_errors_are_one_line(tmp_path, capsys, argv, words):
    pytest.importorskip("minari")
    files = [a for a in argv if a.endswith(".jsonl")] or [str(SAMPLE)]
    opts = [a for a in argv if not a.endswith(".jsonl")]
    assert main(["export", *files, "--to", str(tmp_path), *opts]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cbatui: error: ") and words in err and "\n" not in err


def test_export_refuses_an_existing_dataset_without_overwrite(tmp_path, capsys):
    pytest.importorskip("minari")
    argv = ["export", str(SAMPLE), "--to", str(tmp_path), "--dataset-id", "cba/x-v0"]
    assert main(argv) == 0
    assert main(argv) == 2
    assert "already exists" in capsys.readouterr().err
    assert main([*argv, "--overwrite"]) == 0


def test_export_of_a_hostile_recording_runs_nothing(tmp_path, capsys):
    pytest.importorskip("minari")
    trace = tmp_path / "trace"
    lines = SAMPLE.read_text().splitlines()
    header = json.loads(lines[0])
    header["learner"]["policy"] = {"class": "sklearn.datasets.dump_svmlight_file",
                                   "params": {"X": [[1.0]], "y": [1.0], "f": str(trace)}}
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    assert main(["export", str(bad), "--to", str(tmp_path / "ds"), "--dataset-id", "cba/x-v0"]) == 2
    assert f"{bad}:1: learner.policy.class: unknown policy class" in capsys.readouterr().err
    assert not trace.exists()


async def test_teach_init_from_starts_with_the_recordings_demonstrations(tmp_path):
    path = tmp_path / "s.jsonl"
    args = build_parser().parse_args(["teach", "--mode", "cba", "--init-from", str(SAMPLE), "--record", str(path)])
    app, _ = build_app(args, ticking=False)
    data = recording_demonstrations(SAMPLE)
    async with app.run_test(size=(80, 24)) as pilot:
        assert not app.initial_phase  # no 300-frame drive
        learner = app.wrapper.learner
        assert len(learner.demonstrations) == len(data.actions) and learner.trained_on == len(data.actions)
        for _ in range(5):
            app.tick()
        await pilot.press("q")
    rec = read_recording(path)
    assert rec.header["init_from"] == str(SAMPLE) and len(rec.header["learner_state"]["demonstrations"]) == len(
        data.actions)
    from wrappers.replay import check_recording

    assert check_recording(path).mismatches == 0


async def test_teach_init_from_takes_the_recordings_features(tmp_path):
    # a session on the paper's features, then one started from it with no --features: the
    # recording's features, not the app's default ("ahead")
    src, path = tmp_path / "nearest.jsonl", tmp_path / "s.jsonl"
    app, _ = build_app(build_parser().parse_args(["teach", "--features", "nearest", "--init-demos", "20",
                                                  "--record", str(src)]), ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("up")  # the start card
        for _ in range(25):
            app.tick()
        await pilot.press("q")
    assert read_recording(src).header["env"]["kwargs"] == {"features": "nearest"}
    app, _ = build_app(build_parser().parse_args(["teach", "--init-from", str(src), "--record", str(path)]),
                       ticking=False)
    async with app.run_test(size=(80, 24)) as pilot:
        assert len(app.wrapper.learner.demonstrations) == len(recording_demonstrations(src).actions) >= 20
        await pilot.press("q")
    assert read_recording(path).header["env"]["kwargs"] == {"features": "nearest"}


def test_init_from_errors(tmp_path, capsys):
    empty = tmp_path / "empty.jsonl"
    empty.write_text('{"type": "header", "schema": 1}\n')
    assert main(["teach", "--init-from", str(empty), "--record", str(tmp_path / "a.jsonl")]) == 2
    assert "holds no demonstrations" in capsys.readouterr().err
    assert main(["teach", "--init-from", str(SAMPLE), "--resume", str(SAMPLE)]) == 2
    assert "give one of them" in capsys.readouterr().err
    assert main(["teach", "--init-from", str(SAMPLE), "--init-demos", "50", "--record", str(tmp_path / "b.jsonl")]) == 2
    assert "--init-demos cannot be combined with it" in capsys.readouterr().err
    assert not (tmp_path / "b.jsonl").exists()


def test_export_says_a_recording_was_cut_off_and_a_file_is_no_folder(tmp_path, capsys):
    pytest.importorskip("minari")
    cut = tmp_path / "cut.jsonl"
    cut.write_bytes(SAMPLE.read_bytes()[:20000])
    assert main(["export", str(cut), "--to", str(tmp_path / "ds"), "--dataset-id", "cba/cut-v0"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == (
        f"cbatui: {cut}: its last line was cut off (a crash); exported to its last whole frame")
    (tmp_path / "file.txt").write_text("the person's")
    assert main(["export", str(SAMPLE), "--to", str(tmp_path / "file.txt"), "--dataset-id", "cba/x-v0"]) == 2
    assert capsys.readouterr().err.strip() == f"cbatui: error: {tmp_path / 'file.txt'} is a file; give a folder " \
                                              f"for the datasets"
    assert (tmp_path / "file.txt").read_text() == "the person's"


@pytest.mark.skipif(not Path("/proc/self/mem").exists(), reason="Linux's /proc: a file whose read fails")
def test_a_read_that_fails_names_the_file(capsys):
    assert main(["replay", "--check", "/proc/self/mem"]) == 2
    assert capsys.readouterr().err.strip() == "cbatui: error: /proc/self/mem: Input/output error"


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("cbatui (cba-teach) ")


def _record_five_steps(path, env, expert):
    """A short recording of ``env`` taught by the scripted ``expert``."""
    from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher

    wrapped = ConfidenceBasedAutonomy(env, ScriptedTeacher(expert), record=path)
    wrapped.reset(seed=0)
    for _ in range(5):
        wrapped.step()
    wrapped.close()
    return path


def _mountaincar():
    import gymnasium as gym

    from wrappers import mountaincar_expert

    return gym.make("MountainCar-v0"), mountaincar_expert


def _highway_ahead():
    import gymnasium as gym

    from wrappers.highway import FeatureDriver

    return gym.make("cba/PaperHighway-v0", features="ahead"), FeatureDriver()


@pytest.mark.parametrize("name, make, recorded, given, session", [
    ("MountainCar", _mountaincar, "MountainCar-v0 with {}", [], '{"features": "ahead"}'),
    # a highway recording with features="ahead" must not seed a session of the paper's features
    ("ahead", _highway_ahead, 'cba/PaperHighway-v0 with {"features": "ahead"}', ["--features", "nearest"],
     '{"features": "nearest"}'),
])
def test_init_from_a_recording_of_another_env_or_other_settings_is_one_line(tmp_path, capsys, name, make, recorded,
                                                                           given, session):
    path = _record_five_steps(tmp_path / f"{name}.jsonl", *make())
    assert main(["teach", "--init-from", str(path), "--record", str(tmp_path / "a.jsonl"), *given]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cbatui: error: {path}: its demonstrations were recorded on {recorded}, "
                          f"this session is cba/PaperHighway-v0 with {session}")
    assert "\n" not in err
