"""wrappers.export: a recording's demonstrations as arrays, and recordings as Minari datasets."""

from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from cba import CBALearner
from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert, check_recording
from wrappers.export import (INFO_FIELDS, SOURCE_CODES, export_minari, recording_demonstrations,
                             recording_episodes)
from wrappers.recording import RecordingError, read_recording

SAMPLES = sorted(Path(__file__).resolve().parents[2].joinpath("recordings").glob("sample-*.jsonl"))


def session(path, method, seed, steps=300, key_share=0.2):
    """A CartPole session in which a scripted teacher answers and corrects, and random keys come too."""
    rng = np.random.default_rng(seed)
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path,
                                  method=method, initial_demos=10, seed=seed,
                                  **({"confidence": 0.9} if method == "ce_s" else {}))
    env.reset(seed=seed)
    for _ in range(steps):
        key = int(rng.integers(2)) if rng.random() < key_share else None
        _, _, terminated, truncated, _ = env.step(key)
        if terminated or truncated:
            env.reset()
    env.close()
    return env


@pytest.mark.parametrize("method", ["cba", "cd", "tg", "ce_m", "ce_s"])
def test_a_recordings_demonstrations_are_the_live_training_set(tmp_path, method):
    env = session(tmp_path / "r.jsonl", method, seed=1)
    data = recording_demonstrations(tmp_path / "r.jsonl")
    live = env.learner.demonstrations
    assert len(live) > 50
    assert [(tuple(s), int(a), src) for s, a, src in zip(data.states, data.actions, data.sources)] == \
        [(d.state, d.action, d.source) for d in live]
    # keys and a teacher object together (a correction key, then a request): the file replays exactly
    assert check_recording(tmp_path / "r.jsonl").mismatches == 0


def test_demonstrations_do_not_depend_on_the_numerics(tmp_path):
    """A file made by another version (other floats in every decision) gives the same training set."""
    session(tmp_path / "r.jsonl", "cd", seed=3)
    lines = (tmp_path / "r.jsonl").read_text().splitlines()
    out = []
    for raw in lines:
        rec = json.loads(raw)
        if rec.get("type") == "frame" and rec.get("decision"):
            rec["decision"]["confidence"] = 0.5
            rec["decision"]["distance"] = 1.0
        out.append(json.dumps(rec))
    (tmp_path / "other.jsonl").write_text("\n".join(out) + "\n")
    a, b = recording_demonstrations(tmp_path / "r.jsonl"), recording_demonstrations(tmp_path / "other.jsonl")
    assert (a.states == b.states).all() and (a.actions == b.actions).all() and a.sources == b.sources
    assert check_recording(tmp_path / "other.jsonl").mismatches > 0


def once_each(data):
    """A recording's training set as an export's rows hold it: a decision corrected twice (a second key
    while its action still ran: the same s_c, the same step) is one row with the later label."""
    rows = {}
    for i, (s, a, src) in enumerate(zip(data.states, data.actions.tolist(), data.sources)):
        key = (tuple(s), src) if src == "corrective" else i
        rows[key] = (rows[key][0], a) if key in rows else (s, a)
    return np.array([s for s, _ in rows.values()]), [a for _, a in rows.values()]


def test_a_decision_corrected_twice_is_one_row_with_the_later_label(tmp_path):
    """A second key while the corrected lane change still runs corrects the same s_c again: two
    demonstrations of one state; the export's row of that decision holds one label, the later."""
    import gymnasium as gym

    import wrappers
    from cba import CBALearner
    from wrappers import ConfidenceBasedAutonomy
    from wrappers.replay import check_recording

    path = tmp_path / "twice.jsonl"
    obs, _ = gym.make(wrappers.ENV_ID).reset(seed=0)
    X = obs + np.random.default_rng(0).normal(0, 1, (20, len(obs)))
    X[:, 0] = obs[0]
    learner = CBALearner(method="cba", autonomy=1.0, seed=0).fit(X, [2] * 19 + [0])  # it turns right
    env = ConfidenceBasedAutonomy(gym.make(wrappers.ENV_ID), learner=learner, record=path)
    env.reset(seed=0)
    for key in (None, 1, 0, None):  # the agent turns; two keys while the lane change runs
        env.step(key)
    env.close()
    assert check_recording(path).mismatches == 0
    data = recording_demonstrations(path)
    assert list(data.sources[-2:]) == ["corrective", "corrective"] and data.actions[-2:].tolist() == [1, 0]
    assert tuple(data.states[-1]) == tuple(data.states[-2])
    (episode,) = recording_episodes(path)
    assert [int(v) for v in episode.infos["label"]] == [-1, 0, -1, -1, -1]  # the decision's row: the later key
    X, y = once_each(data)
    assert len(X) == len(data.actions) - 1 and y[-1] == 0


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.stem)
def test_sample_episodes_hold_every_env_step_and_every_label(path):
    rec = read_recording(path)
    steps = [f for f in rec.frames if f["action"] is not None]
    episodes = recording_episodes(path)
    assert sum(len(e.actions) for e in episodes) == len(steps)
    assert [a for e in episodes for a in e.actions] == [f["action"] for f in steps]
    for e in episodes:
        assert len(e.observations) == len(e.actions) + 1
        assert all(len(e.infos[k]) == len(e.actions) + 1 for k in INFO_FIELDS)
    # the labels, at the rows of the states they label, are the recording's training set
    X = [np.asarray(e.observations[t], float) for e in episodes for t in range(len(e.actions))
         if e.infos["label"][t + 1] >= 0]
    y = [e.infos["label"][t + 1] for e in episodes for t in range(len(e.actions)) if e.infos["label"][t + 1] >= 0]
    want_X, want_y = once_each(recording_demonstrations(path))
    assert np.allclose(X, want_X) and y == want_y


@pytest.fixture
def datasets(tmp_path, monkeypatch):
    pytest.importorskip("minari")  # part of the test extra: this skip only shows a broken install
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "ds"))
    return tmp_path / "ds"


@pytest.mark.slow
def test_the_samples_and_a_cartpole_recording_export_and_load_back(tmp_path, datasets):
    import minari

    for path in SAMPLES:
        dataset_id = f"cba/{path.stem}-v0"
        export_minari([path], dataset_id, to=datasets, author="tests")
        ds = minari.load_dataset(dataset_id)
        frames = [f for f in read_recording(path).frames if f["action"] is not None]
        assert ds.total_steps == len(frames)
        assert [int(a) for ep in ds.iterate_episodes() for a in ep.actions] == [f["action"] for f in frames]
        header = json.loads(ds.storage.metadata["cba_teach"])[0]
        assert header["mode"] == read_recording(path).header["mode"] and header["file"] == path.name
        assert ds.storage.metadata["algorithm_name"] == f"cba-teach {header['mode']}"
    session(tmp_path / "c.jsonl", "cba", seed=4, steps=120)
    export_minari([tmp_path / "c.jsonl"], "cba/cartpole-v0", to=datasets)
    ds = minari.load_dataset("cba/cartpole-v0")
    ep = next(ds.iterate_episodes())
    assert ep.observations.shape[1] == 4 and set(INFO_FIELDS) <= set(ep.infos)
    assert set(np.unique(ep.infos["source"][1:])) <= set(SOURCE_CODES.values())


def test_a_learner_fitted_from_an_export_decides_like_one_fitted_from_the_recording(tmp_path, datasets):
    import minari

    path = SAMPLES[0]
    export_minari([path], "cba/one-v0", to=datasets)
    ds = minari.load_dataset("cba/one-v0")
    X, y = [], []
    for ep in ds.iterate_episodes():
        rows = np.flatnonzero(ep.infos["label"][1:] >= 0)
        X.extend(ep.observations[rows])
        y.extend(ep.infos["label"][1:][rows])
    data = recording_demonstrations(path)
    want_X, want_y = once_each(data)  # a state labelled twice keeps its later label (docs/export.md)
    a = CBALearner(seed=0).fit(X, [int(v) for v in y])
    b = CBALearner(seed=0).fit(want_X, want_y)
    probe = data.states[::7] + 0.3
    assert [a.decide(s) for s in probe] == [b.decide(s) for s in probe]


def test_several_recordings_of_one_env_make_one_dataset(tmp_path, datasets):
    import minari

    session(tmp_path / "a.jsonl", "cd", seed=5, steps=60)
    session(tmp_path / "b.jsonl", "cba", seed=6, steps=60)
    export_minari([tmp_path / "a.jsonl", tmp_path / "b.jsonl"], "cba/two-v0", to=datasets)
    ds = minari.load_dataset("cba/two-v0")
    steps = sum(1 for p in ("a", "b") for f in read_recording(tmp_path / f"{p}.jsonl").frames if f["action"] is not None)
    assert ds.total_steps == steps > 100 and ds.total_episodes >= 2
    assert ds.storage.metadata["algorithm_name"] == "cba-teach cba+cd"


def test_export_errors(tmp_path, datasets):
    session(tmp_path / "a.jsonl", "cd", seed=5, steps=30)
    with pytest.raises(ValueError, match="dataset id must look like"):
        export_minari([tmp_path / "a.jsonl"], "no version", to=datasets)
    export_minari([tmp_path / "a.jsonl"], "cba/x-v0", to=datasets)
    with pytest.raises(FileExistsError, match="already exists.*--overwrite"):
        export_minari([tmp_path / "a.jsonl"], "cba/x-v0", to=datasets)
    export_minari([tmp_path / "a.jsonl"], "cba/x-v0", to=datasets, overwrite=True)
    mc = tmp_path / "m.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("MountainCar-v0"), ScriptedTeacher(lambda o: 0), record=mc)
    env.reset(seed=0)
    env.step()
    env.close()
    with pytest.raises(ValueError, match="one dataset holds one env"):
        export_minari([tmp_path / "a.jsonl", mc], "cba/y-v0", to=datasets)
    (tmp_path / "sub").mkdir()
    (tmp_path / "link.jsonl").symlink_to(tmp_path / "a.jsonl")
    for twice in (tmp_path / "sub" / ".." / "a.jsonl", tmp_path / "link.jsonl"):  # the same file by another name
        with pytest.raises(ValueError, match="is given twice"):
            export_minari([tmp_path / "a.jsonl", twice], "cba/y-v0", to=datasets)
    assert not (datasets / "cba" / "y-v0").exists()
    bad = tmp_path / "bad.jsonl"
    bad.write_text(read_recording(tmp_path / "a.jsonl").path.read_text().replace('"CartPole-v1"', '"evil:Env"', 1))
    with pytest.raises(RecordingError, match="names a module to import"):
        export_minari([bad], "cba/z-v0", to=datasets)
    assert not (datasets / "cba" / "z-v0").exists()


def test_minari_missing_is_one_clear_error(tmp_path, monkeypatch):
    import builtins

    from wrappers.export import MinariMissing

    real = builtins.__import__

    def no_minari(name, *args, **kwargs):
        if name == "minari" or name.startswith("minari."):
            raise ImportError("No module named 'minari'")
        return real(name, *args, **kwargs)

    session(tmp_path / "a.jsonl", "cd", seed=5, steps=10)
    monkeypatch.setattr(builtins, "__import__", no_minari)
    with pytest.raises(MinariMissing, match=r"pip install -e '\.\[minari\]' in the cba-teach folder"):
        export_minari([tmp_path / "a.jsonl"], "cba/x-v0", to=tmp_path)
    # a path that is no recording is said first: installing minari would not help with it
    with pytest.raises(FileNotFoundError, match=f"no recording at {tmp_path / 'nope.jsonl'}$"):
        export_minari([tmp_path / "a.jsonl", tmp_path / "nope.jsonl"], "cba/x-v0", to=tmp_path)
    with pytest.raises(FileNotFoundError, match=r"\(a folder\)"):
        export_minari([tmp_path], "cba/x-v0", to=tmp_path)


def test_tg_keys_while_an_action_runs_label_their_own_row(tmp_path):
    """A teacher label given while a lane change runs labels that step's state, not the decision's."""
    import experiments.section6.toy  # noqa: F401

    from wrappers.export import Episode  # noqa: F401

    path = tmp_path / "tg.jsonl"
    gym.register("cba-test/ToyRoad-v0", entry_point="experiments.section6.toy:ToyRoad") \
        if "cba-test/ToyRoad-v0" not in gym.registry else None
    rng = np.random.default_rng(3)
    env = ConfidenceBasedAutonomy(gym.make("cba-test/ToyRoad-v0"), None, record=path, method="tg", initial_demos=8,
                                  seed=0)
    env.reset(seed=0)
    for _ in range(120):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(3)) if rng.random() < 0.5 else None)
        if terminated or truncated:
            env.reset()
    env.close()
    episodes = recording_episodes(path)
    labelled = [(tuple(np.asarray(e.observations[t], float)), int(e.infos["label"][t + 1])) for e in episodes
                for t in range(len(e.actions)) if e.infos["label"][t + 1] >= 0]
    live = [(d.state, d.action) for d in env.learner.demonstrations]
    assert len(live) > 30
    assert labelled == [(tuple(np.float32(x).item() for x in s), a) for s, a in live]


def test_recordings_of_the_same_env_id_with_other_settings_are_refused(tmp_path, datasets):
    for name, steps in (("a", 20), ("b", 30)):
        env = ConfidenceBasedAutonomy(gym.make("CartPole-v1", max_episode_steps=steps),
                                      ScriptedTeacher(cartpole_expert), record=tmp_path / f"{name}.jsonl")
        env.reset(seed=0)
        env.step()
        env.close()
    with pytest.raises(ValueError, match="one dataset holds one env with one configuration"):
        export_minari([tmp_path / "a.jsonl", tmp_path / "b.jsonl"], "cba/mixed-v0", to=datasets)


def _edited(src, dst, edit):
    """``src``'s records, each passed through ``edit(record) -> record or a list of records``."""
    out = []
    for raw in Path(src).read_text().splitlines():
        got = edit(json.loads(raw))
        out.extend(got if isinstance(got, list) else [got])
    Path(dst).write_text("".join(json.dumps(r) + "\n" for r in out))
    return dst


def test_hand_edited_frames_are_refused_not_dropped(tmp_path):
    """What the replay refuses, the arrays refuse too, naming the line: a label the env does not have,
    an unknown counted_as, a withdraw whose count does not follow."""
    session(tmp_path / "r.jsonl", "cba", seed=1, steps=120)
    first = {}

    def relabel(rec):
        if rec.get("counted_as") == "requested" and not first:
            first["done"] = True
            rec["key"] = 7
        return rec

    bad = _edited(tmp_path / "r.jsonl", tmp_path / "label.jsonl", relabel)
    with pytest.raises(RecordingError, match=r"label\.jsonl:\d+: a requested frame labelled 7, which is not one of "
                                             r"the recording's actions \[0, 1\]"):
        recording_demonstrations(bad)
    bogus = _edited(tmp_path / "r.jsonl", tmp_path / "bogus.jsonl",
                    lambda r: {**r, "counted_as": "bogus"} if r.get("counted_as") == "requested" else r)
    with pytest.raises(RecordingError, match="counted_as must be one of .*got 'bogus'"):
        recording_demonstrations(bogus)

    def withdraw(rec):
        if rec.get("type") == "frame" and rec.get("frame") == 18:
            return [{"type": "withdraw", "frame": 18, "demonstrations": 5000}, rec]
        return rec

    with pytest.raises(RecordingError, match="withdraw leaves 5000 demonstrations; the records before it leave"):
        recording_demonstrations(_edited(tmp_path / "r.jsonl", tmp_path / "withdraw.jsonl", withdraw))
