"""The replay engine on CartPole recordings made here: exact replays, tampering, truncation, odd retrains, resume."""

from __future__ import annotations

import json
import re
import threading
import time

import gymnasium as gym
import numpy as np
import pytest

import wrappers.replay
from wrappers.recording import FRAME_KEYS, RecordingError, read_recording
from wrappers import (ConfidenceBasedAutonomy, Replay, ReplayResult, ScriptedTeacher, cartpole_expert,
                      check_recording, resume)


def teach(path, steps=160, *, seeds=(0, None, 5), method="cba", teacher=None, hook=None, make=None, **options):
    """Record a CartPole session of ``steps`` frames (resets with ``seeds`` in turn); ``hook(env, i)`` runs per step."""
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1", **(make or {})), teacher or ScriptedTeacher(cartpole_expert),
                                  record=path, method=method, **options)
    seeds = list(seeds)
    env.reset(seed=seeds.pop(0))
    for i in range(steps):
        if hook is not None:
            hook(env, i)
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset(seed=seeds.pop(0) if seeds else None)
    env.close()
    return env


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "cartpole.jsonl"
    env = teach(path, 250, initial_demos=15, retrain_every=10, seed=2, record_header={"fps": 10},
                make={"max_episode_steps": 100})
    return path, env


def test_the_recording(recorded):
    path, env = recorded
    rec = read_recording(path)
    h = rec.header
    assert h["made_by"] == "wrappers.ConfidenceBasedAutonomy" and h["fps"] == 10 and h["mode"] == "cba"
    assert h["seed"] == 0 and h["initial_demos"] == 15
    assert h["env"]["id"] == "CartPole-v1" and "render_mode" not in h["env"]["kwargs"]
    assert h["env"]["max_episode_steps"] == 100
    assert h["learner"]["seed"] == 2 and h["learner"]["retrain_every"] == 10
    frames = rec.frames
    assert len(frames) == 250 and [f["frame"] for f in frames] == list(range(250))
    assert all(set(FRAME_KEYS) <= set(f) for f in frames)
    assert [f["counted_as"] for f in frames[:15]] == ["initial"] * 15
    assert frames[0]["model"] == {"trained_on": 0, "components": None} and frames[0]["autonomy"] == 0.5
    # the model record appears exactly when the model in force changed
    models = [f["decision"]["trained_on"] for f in frames if f["decision"] is not None]
    with_model = [f for f in frames if "model" in f]
    assert len(with_model) > 5 and sum(1 for a, b in zip(models, models[1:]) if a != b) <= len(with_model)
    resets = [r for r in rec.records if r["type"] == "reset"]
    assert [r["seed"] for r in resets[:3]] == [0, None, 5]
    counts = env.learner.demonstration_counts()
    assert counts["requested"] > 0 and counts["corrective"] > 0
    assert sum(1 for f in frames if f["counted_as"] == "corrective") == counts["corrective"]


def test_a_recording_replays_with_no_mismatch(recorded):
    path, env = recorded
    result = check_recording(path)
    assert result == ReplayResult(250, 0, False, None, None)


def test_replay_steps_and_properties(recorded):
    path, env = recorded
    replay = Replay(path)
    assert replay.recording.header["mode"] == "cba" and isinstance(replay.wrapper, ConfidenceBasedAutonomy)
    assert replay.wrapper.learner.cba_config["auto_retrain"] is False
    steps = list(replay)
    assert [s.index for s in steps] == list(range(250)) and all(s.matches for s in steps)
    assert steps[20].decision.to_dict() == steps[20].record["decision"]
    assert replay.wrapper.learner.demonstrations == env.learner.demonstrations  # the same training set, in order
    last = next(s.record["decision"]["trained_on"] for s in reversed(steps) if s.record["decision"] is not None)
    assert replay.wrapper.learner.trained_on == last  # the model of the last recorded decision ...
    assert env.learner.trained_on in (last, len(env.learner.demonstrations))  # ... the live one may have retrained after it
    with pytest.raises(RuntimeError, match="iterated once"):
        list(replay)


def tamper(src, dst, index, change):
    lines = src.read_text().splitlines()
    frame_lines = [i for i, line in enumerate(lines) if json.loads(line).get("type") == "frame"]
    rec = json.loads(lines[frame_lines[index]])
    change(rec)
    lines[frame_lines[index]] = json.dumps(rec)
    dst.write_text("\n".join(lines) + "\n")


def test_a_tampered_decision_is_reported(recorded, tmp_path):
    path, _ = recorded
    bad = tmp_path / "bad.jsonl"
    frames = read_recording(path).frames
    i = next(i for i, f in enumerate(frames) if f["decision"] is not None and i > 80)

    def change(rec):
        rec["decision"]["confidence"] = rec["decision"]["confidence"] * 0.999 if isinstance(
            rec["decision"]["confidence"], float) else 0.5

    tamper(path, bad, i, change)
    result = check_recording(bad)
    assert result.mismatches == 1 and result.first_mismatch == i and "decision" in result.detail
    assert result.frames_checked == 250


def test_a_tampered_key_diverges_from_there_on(recorded, tmp_path):
    path, _ = recorded
    bad = tmp_path / "bad.jsonl"
    frames = read_recording(path).frames
    i = next(i for i, f in enumerate(frames) if f["counted_as"] == "requested" and i > 50)

    def change(rec):
        rec["key"] = 1 - rec["key"]
        rec["key_from"] = "step"

    tamper(path, bad, i, change)
    result = check_recording(bad)
    assert result.first_mismatch is not None and result.first_mismatch >= i and result.mismatches >= 1


def test_a_truncated_recording_replays_up_to_its_last_whole_frame(recorded, tmp_path):
    path, _ = recorded
    cut = tmp_path / "cut.jsonl"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) - 40])  # the last frame loses its end
    result = check_recording(cut)
    assert result.truncated is True and result.mismatches == 0
    assert result.frames_checked == 249


def test_a_corrupted_line_is_an_error_naming_file_and_line(recorded, tmp_path):
    path, _ = recorded
    bad = tmp_path / "bad.jsonl"
    lines = path.read_text().splitlines()
    lines[10] = lines[10][:20]
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"bad.jsonl:11: corrupted line"):
        check_recording(bad)


def test_retrains_at_odd_times_from_outside_replay_exactly(tmp_path):
    path = tmp_path / "odd.jsonl"

    def every_7(env, i):
        if i % 7 == 6 and len(env.learner.demonstrations) > env.learner.trained_on:
            env.learner.retrain()

    env = teach(path, 200, auto_retrain=False, retrain_every=10, seed=1, hook=every_7)
    trained = {f["model"]["trained_on"] for f in read_recording(path).frames if "model" in f}
    assert any(n % 10 for n in trained)  # models the learner's own cadence would never build
    assert check_recording(path) == ReplayResult(200, 0, False, None, None)


def test_a_retrain_in_a_worker_thread_replays_exactly(tmp_path):
    path = tmp_path / "thread.jsonl"
    workers = []

    def late_retrain(env):
        time.sleep(0.002)  # let the main loop step on meanwhile: the new model lands mid-frame
        env.learner.retrain()

    def background(env, i):
        if i % 40 == 39:  # however slow the machine, several retrains happen in the 200 steps
            for w in workers:
                w.join()
        if env.retrain_due and not any(w.is_alive() for w in workers):
            w = threading.Thread(target=late_retrain, args=(env,))
            w.start()
            workers.append(w)

    teach(path, 200, auto_retrain=False, retrain_every=10, seed=4, hook=background)
    for w in workers:
        w.join()
    assert len(workers) >= 2
    assert check_recording(path).mismatches == 0


def test_waiting_frames_replay(tmp_path):
    path = tmp_path / "wait.jsonl"
    expert = ScriptedTeacher(cartpole_expert)
    calls = []

    def slow_teacher(obs, info):  # answers only every third time it is asked
        calls.append(1)
        return expert(obs, info) if len(calls) % 3 == 0 else None

    teach(path, 120, teacher=slow_teacher)
    frames = read_recording(path).frames
    assert sum(f["counted_as"] == "waiting" for f in frames) > 20
    assert all(f["action"] is None for f in frames if f["counted_as"] == "waiting")
    assert check_recording(path) == ReplayResult(120, 0, False, None, None)


@pytest.mark.parametrize("method", ["tg", "cd", "ce_m", "ce_s"])
def test_every_method_replays(tmp_path, method):
    path = tmp_path / f"{method}.jsonl"
    teach(path, 100, method=method, seed=0)
    assert check_recording(path).mismatches == 0


def test_keys_given_to_step_replay(tmp_path):
    """A person's keys (given to step) under tg execute; under cba they correct: both replay."""
    for method in ("tg", "cba"):
        path = tmp_path / f"keys-{method}.jsonl"
        env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), None, record=path, method=method, retrain_every=5)
        obs, _ = env.reset(seed=3)
        for i in range(120):
            key = cartpole_expert(obs) if i % 2 == 0 or env.learner.trained_on == 0 else None
            obs, _, terminated, truncated, info = env.step(key)
            if terminated or truncated:
                obs, _ = env.reset()
        env.close()
        frames = read_recording(path).frames
        assert {f["key_from"] for f in frames} >= {"step"}
        assert check_recording(path).mismatches == 0, method


def test_autonomy_changes_are_recorded_and_replayed(tmp_path):
    path = tmp_path / "knob.jsonl"

    def knob(env, i):
        if i == 60:
            env.learner.autonomy = 0.8
        if i == 90:
            env.learner.autonomy = 0.2

    teach(path, 130, hook=knob)
    frames = read_recording(path).frames
    assert [(f["frame"], f["autonomy"]) for f in frames if "autonomy" in f] == [(0, 0.5), (60, 0.8), (90, 0.2)]
    assert check_recording(path).mismatches == 0


def test_resume_continues_the_recording(tmp_path):
    path = tmp_path / "resume.jsonl"
    teach(path, 100, seed=3)
    before = read_recording(path)
    env = resume(path, teacher=ScriptedTeacher(cartpole_expert))
    assert len(env.learner.demonstrations) == len(
        [f for f in before.frames if f["counted_as"] in ("initial", "requested", "corrective", "teacher")])
    assert env.last_obs is not None and env.record_header["seed"] == before.header["seed"]
    for _ in range(80):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset(seed=11)
    env.close()
    after = read_recording(path)
    assert [f["frame"] for f in after.frames] == list(range(180))
    assert "model" in after.frames[100] and "autonomy" in after.frames[100]
    assert check_recording(path) == ReplayResult(180, 0, False, None, None)


def test_resume_of_a_truncated_recording(tmp_path):
    path = tmp_path / "crash.jsonl"
    teach(path, 60, seed=3)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 30])
    env = resume(path, teacher=ScriptedTeacher(cartpole_expert))
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset(seed=11)
    env.close()
    # the cut-off line (unreadable anyway) is dropped before appending, so the file stays readable
    assert check_recording(path) == ReplayResult(79, 0, False, None, None)


def test_resume_refuses_a_recording_that_does_not_replay(recorded, tmp_path):
    path, _ = recorded
    bad = tmp_path / "bad.jsonl"
    tamper(path, bad, 30, lambda rec: rec.update(decision={**(rec["decision"] or {}), "distance": 123.0}))
    with pytest.raises(ValueError, match="frame 30 does not replay"):
        resume(bad)


def test_a_learner_fitted_before_the_recording_replays(tmp_path):
    path = tmp_path / "fitted.jsonl"
    env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path, seed=5)
    env.learner.fit([[0, 0, -0.05, 0], [0, 0, -0.02, 0], [0, 0, 0.02, 0], [0, 0, 0.05, 0]], [0, 0, 1, 1])
    env.learner.decide([0, 0, 0.01, 0])  # a decision before the recording: the learner's clock is not at 0
    env.reset(seed=2)
    for _ in range(60):
        _, _, terminated, truncated, _ = env.step()
        if terminated or truncated:
            env.reset()
    env.close()
    header = read_recording(path).header
    assert len(header["learner_state"]["demonstrations"]) == 4 and header["learner_state"]["timestep"] == 1
    replay = Replay(path)
    assert all(step.matches for step in replay)
    assert replay.wrapper.learner.demonstrations == env.learner.demonstrations


def test_replay_needs_an_env_id(tmp_path):
    path = tmp_path / "noenv.jsonl"
    from tests.wrappers.test_autonomy import FakeEnv

    env = ConfidenceBasedAutonomy(FakeEnv(), lambda obs, info: 1, record=path)
    env.reset(seed=0)
    for _ in range(12):
        env.step()
    env.close()
    with pytest.raises(ValueError, match="names no env"):
        Replay(path)
    assert check_recording(path, make_env=FakeEnv).mismatches == 0



# -- float noise: discrete fields exactly, floats within a relative tolerance -------------------

def _perturbed(path, tmp_path, edit):
    lines = path.read_bytes().split(b"\n")
    changed = None
    for i, raw in enumerate(lines):
        rec = json.loads(raw) if raw.strip() else {}
        if rec.get("type") == "frame" and rec.get("decision") is not None and \
                isinstance(rec["decision"].get("confidence"), float) and rec["decision"]["confidence"] > 0.1:
            edit(rec)
            lines[i] = json.dumps(rec).encode()
            changed = rec["frame"]
            break
    out = tmp_path / "perturbed.jsonl"
    out.write_bytes(b"\n".join(lines))
    return out, changed


@pytest.mark.parametrize("edit, matches", [
    (lambda r: r["decision"].update(confidence=r["decision"]["confidence"] * (1 + 1e-12)), True),
    (lambda r: r["decision"].update(distance=r["decision"]["distance"] * (1 - 3e-10)), True),
    (lambda r: r["state"].__setitem__(0, r["state"][0] * (1 + 1e-11) + 1e-300), True),
    (lambda r: r["decision"].update(confidence=r["decision"]["confidence"] * (1 + 1e-6)), False),
    (lambda r: r["decision"].update(autonomous=not r["decision"]["autonomous"]), False),
    (lambda r: r["decision"].update(autonomous=int(r["decision"]["autonomous"])), False),
    (lambda r: r["decision"].update(boundary=r["decision"]["boundary"] + 1), False),
    (lambda r: r["decision"].update(trained_on=r["decision"]["trained_on"] + 0.0 + 1), False),
    (lambda r: r.update(source="teacher"), False),
])
def test_floats_drift_within_a_tolerance_discrete_fields_match_exactly(recorded, tmp_path, edit, matches):
    path, frame = _perturbed(recorded[0], tmp_path, edit)
    result = check_recording(path)
    if matches:
        assert result.mismatches == 0, result.detail
        assert 0 < result.max_drift <= wrappers.replay.FLOAT_TOLERANCE
    else:
        assert result.mismatches >= 1 and result.first_mismatch == frame


def test_a_frame_record_that_lost_its_type_is_named_at_the_next_frame(recorded, tmp_path):
    """A frame retyped (here "frme") would be skipped as an event; the next frame's number stops
    the replay there, naming the line, before anything else differs."""
    lines = recorded[0].read_text().splitlines()
    at = [i for i, line in enumerate(lines) if '"type":"frame"' in line][100]
    lines[at] = lines[at].replace('"type":"frame"', '"type":"frme"', 1)
    path = tmp_path / "retyped.jsonl"
    path.write_text("\n".join(lines) + "\n")
    result = check_recording(path)
    assert result.frames_checked == 100 and result.first_mismatch == 100 and result.line == at + 2
    assert f"retyped.jsonl:{at + 2}: frame 100: the recording numbers this frame 101, the replay 100: a frame " \
           f"before it is missing or is no longer a frame record" in result.detail
    assert result.frames_total == 249 and result.stopped == result.detail  # it stopped short of the file's end


def test_check_line_reports_the_drift(recorded, tmp_path, capsys):
    from cbatui.cli import main

    path, _ = _perturbed(recorded[0], tmp_path, lambda r: r["decision"].update(
        confidence=r["decision"]["confidence"] * (1 + 2e-12)))
    assert main(["replay", "--check", str(path)]) == 0
    out = capsys.readouterr().out.strip()
    assert re.fullmatch(r"250 frames checked, 0 mismatches, floats within (2\.0|1\.9)e-12 of the recorded ones", out)


def test_a_session_with_thresholds_set_out_of_bag_replays(tmp_path):
    """``holdout="out-of-bag"`` is in the recording's learner header and the replay sets the
    thresholds the same way: no mismatch."""
    path = tmp_path / "oob.jsonl"
    env = teach(path, 150, initial_demos=15, holdout="out-of-bag", seed=1)
    assert read_recording(path).header["learner"]["holdout"] == "out-of-bag"
    assert env.learner.model.thresholds is not None and env.learner.demonstration_counts()["requested"] > 0
    assert check_recording(path).mismatches == 0


class _NaNAtStep5(gym.Env):
    """Moves a point; its fifth observation of each episode has a NaN."""
    observation_space = gym.spaces.Box(-10.0, 10.0, (2,))
    action_space = gym.spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.x = 0, self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return self.x.copy(), {}

    def step(self, action):
        self.t += 1
        self.x = (self.x + (0.1 if action else -0.1)).astype(np.float32)
        obs = self.x.copy()
        if self.t == 5:
            obs[0] = np.nan
        return obs, 0.0, False, self.t >= 20, {}


def test_a_session_whose_env_gave_a_nan_replays_and_resumes(tmp_path):
    from wrappers import ObservationRefused

    gym.register("tests/NaNAtStep5-v0", entry_point=_NaNAtStep5)
    try:
        path = tmp_path / "nan.jsonl"
        env = ConfidenceBasedAutonomy(gym.make("tests/NaNAtStep5-v0"), lambda obs, info: int(obs[0] < 0),
                                      record=path, seed=0)
        refused = 0
        for episode in range(3):
            env.reset(seed=episode)
            for _ in range(10):
                try:
                    env.step()
                except ObservationRefused as e:  # a ValueError, raised after the frame was recorded
                    refused += 1
                    assert isinstance(e, ValueError) and "NaN" in str(e) and e.result[4]["cba"]["action"] in (0, 1)
                    break
        demonstrations = env.learner.demonstrations
        env.close()
        assert refused == 3 and 0 < len(demonstrations) <= 15
        result = check_recording(path)
        assert (result.frames_checked, result.mismatches, result.detail) == (15, 0, None)
        again = resume(path)
        assert again.learner.demonstrations == demonstrations
        again.reset(seed=9)
        again.step()
        again.close()
        assert check_recording(path).frames_checked == 16
    finally:
        gym.registry.pop("tests/NaNAtStep5-v0", None)


def late_retrains(env, i, marks):
    """As the app's worker retrains: every 5 frames, a model of the demonstrations that were in 5 frames
    before comes into force (its last demonstration came frames before the model)."""
    if i % 5 == 0:
        if marks:
            env.learner.retrain(min(marks[-1], len(env.learner.demonstrations)))  # less after an undo
        marks.append(len(env.learner.demonstrations))


def count_fits(monkeypatch):
    """Patch the learner's fit to log the thread of every fit: the list it appends to."""
    import threading

    import cba.learner

    fits, build = [], cba.learner.CBAMixin._build

    def logged(self, *args, **kwargs):
        fits.append(threading.current_thread())
        return build(self, *args, **kwargs)

    monkeypatch.setattr(cba.learner.CBAMixin, "_build", logged)
    return fits


def test_prefetch_fits_a_model_as_soon_as_its_demonstrations_are_in(tmp_path, monkeypatch):
    """A model that came into force frames after its last demonstration is fitted by prefetch then,
    so the frames never fit one themselves."""
    path, marks = tmp_path / "r.jsonl", []
    teach(path, 200, initial_demos=15, auto_retrain=False, seed=3, hook=lambda env, i: late_retrains(env, i, marks))
    plain = [(s.decision and s.decision.to_dict(), s.matches) for s in Replay(path)]
    replay, frames, fitted_after = Replay(path), [], []
    fits = count_fits(monkeypatch)
    for step in replay:
        assert not fits, f"frame {step.index} fitted its own model"
        frames.append((step.decision and step.decision.to_dict(), step.matches))
        if replay.prefetch():
            fitted_after.append(step.index)
        fits.clear()
    in_force, have = [], 0  # the frames where another model came into force
    for f in replay.recording.frames:
        if f.get("model") and f["model"]["trained_on"] != have:
            have = f["model"]["trained_on"]
            in_force.append(f["frame"])
    assert frames == plain and all(m for _, m in frames)
    assert len(fitted_after) == len(in_force) >= 10
    # each model was fitted as soon as its demonstrations were in, frames before it came into force
    assert all(fit <= frame - 4 for fit, frame in zip(fitted_after, in_force)), list(zip(fitted_after, in_force))


def test_prefetch_looks_only_where_the_recorded_model_changes(tmp_path):
    """The records prefetch looks at past the next frame: every withdraw and relabel, and the frames
    where the recorded model changes; none of the frames that keep it (a long tail costs nothing)."""
    path, marks = tmp_path / "r.jsonl", []

    def hook(env, i):
        late_retrains(env, i, marks)
        if i == 61 and env.learner.demonstrations:
            env.withdraw()

    teach(path, 150, initial_demos=15, auto_retrain=False, seed=4, hook=hook)
    replay = Replay(path)
    records, points = replay.recording.records, replay._change_points()
    undo = [j for j, r in enumerate(records) if r.get("type") in ("withdraw", "relabel")]
    assert undo and set(undo) <= set(points)
    last = None  # the recorded model: no frame outside the points changes it
    for j, rec in enumerate(records):
        if rec.get("type") == "frame":
            trained_on = (rec.get("model") or rec["decision"] or {}).get("trained_on")
            if trained_on is not None and trained_on != last:
                assert j in points, j
                last = trained_on
    assert 10 <= len(points) < len(replay.recording.frames) / 3


def test_warm_up_fits_a_throwaway_learner_and_leaves_the_replay_as_it_was(tmp_path, monkeypatch):
    path, marks = tmp_path / "r.jsonl", []
    teach(path, 60, initial_demos=15, auto_retrain=False, seed=4, hook=lambda env, i: late_retrains(env, i, marks))
    plain = [(s.decision and s.decision.to_dict(), s.matches) for s in Replay(path)]
    replay = Replay(path)
    fits = count_fits(monkeypatch)
    replay.warm_up()
    assert len(fits) == 1 and replay.wrapper.learner.demonstrations == () and replay.wrapper.learner.model is None
    assert [(s.decision and s.decision.to_dict(), s.matches) for s in replay] == plain


def test_prefetch_in_a_worker_thread_while_frames_go_on_changes_nothing(tmp_path, monkeypatch):
    """As the player runs it: a thread fits ahead while the replay steps on without waiting for it."""
    import threading

    path, marks = tmp_path / "r.jsonl", []

    def hook(env, i):
        late_retrains(env, i, marks)
        if i in (61, 62, 131) and env.learner.demonstrations:
            env.withdraw()

    teach(path, 200, initial_demos=15, auto_retrain=False, seed=4, hook=hook)
    plain = [(s.decision and s.decision.to_dict(), s.matches) for s in Replay(path)]
    fits = count_fits(monkeypatch)
    replay, frames, worker = Replay(path), [], None
    for step in replay:
        frames.append((step.decision and step.decision.to_dict(), step.matches))
        if worker is None or not worker.is_alive():
            worker = threading.Thread(target=replay.prefetch)
            worker.start()
    worker.join()
    assert frames == plain and all(m for _, m in frames)
    assert any(t is not threading.main_thread() for t in fits)  # the worker did fit


def test_prefetch_fits_the_next_frames_model_early_and_changes_nothing(tmp_path):
    """A player fits the next frame's model between frames; the frames replay exactly as without."""
    path = tmp_path / "r.jsonl"

    def withdraw_now_and_then(env, i):
        if i in (60, 61, 130) and env.learner.demonstrations:
            env.withdraw()

    teach(path, 200, initial_demos=15, retrain_every=5, seed=3, hook=withdraw_now_and_then)
    plain = [(s.decision and s.decision.to_dict(), s.matches) for s in Replay(path)]
    replay, fitted, frames = Replay(path), 0, []
    assert replay.prefetch() is False  # before the first frame: nothing to look at
    for step in replay:
        frames.append((step.decision and step.decision.to_dict(), step.matches))
        fitted += replay.prefetch()
        assert replay.prefetch() is False  # once fitted, the same model is not fitted twice
    assert frames == plain and all(m for _, m in frames)
    assert fitted >= 10  # the models of the recording, each fitted ahead of its frame
