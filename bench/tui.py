"""Frame-interval benchmark of the teaching app: does the road keep its pace while the learner retrains?

Runs `cbatui.app.TeachApp` headlessly (Textual's ``run_test``) with its real frame timer, a
scripted person (`cbatui.scripted.ScriptedKeys` over ``wrappers.highway.ScriptedDriver``)
pressing keys through Pilot, and prints the p50/p99/max of the intervals between frame ticks,
over all frames and over the frames that ran while a retrain worker was busy. The target is
p99 within 30 ms of the nominal interval (200 ms at 5 fps).

Usage::

    python bench/tui.py                      # cba, 5 fps, 100 initial demos, 400 frames
    python bench/tui.py --mode cd --fps 2 --frames 200
    python bench/tui.py --init-demos 300 --frames 700 --policy random-forest
    python bench/tui.py --replay recordings/sample-cba.jsonl --speed 4    # the player instead
    python bench/tui.py --record /tmp/rt.jsonl && python bench/tui.py --replay /tmp/rt.jsonl
                                             # the player on a session recorded in real time

With ``--replay`` it runs `cbatui.replay_app.ReplayApp` on a recording with its real frame timer
and prints how late each frame came against the delay the player asked for (the player fits the
replayed learner's models in a worker as soon as their demonstrations are in; a fit that is not
done when its frame is due shows up here; the target is the same 30 ms). ``--record`` keeps the
teaching session's recording, made in real time, to play it back so.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


async def _run(args) -> dict:
    from cbatui.app import TeachApp
    from cbatui.scripted import ScriptedKeys
    from cbatui.session import make_session
    from wrappers.highway import ScriptedDriver

    record = Path(args.record) if args.record else Path(tempfile.mkdtemp()) / f"bench-{args.mode}.jsonl"
    wrapper = make_session(mode=args.mode, seed=args.seed, init_demos=args.init_demos, fps=args.fps, record=record,
                           policy=args.policy, **({} if args.retrain_every is None else
                                                  {"retrain_every": args.retrain_every}),
                           made_by="bench/tui.py: ScriptedKeys(ScriptedDriver(seed)) through Textual's Pilot")
    app = TeachApp(wrapper, fps=args.fps, seed=args.seed)
    keys = ScriptedKeys(ScriptedDriver(seed=args.seed), method=args.mode)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("up")  # the start card: the person's first key starts the road
        seen = app.frame
        deadline = time.perf_counter() + args.frames / args.fps * 3 + 30
        while app.frame < args.frames and time.perf_counter() < deadline:
            if app.frame != seen:
                seen = app.frame
                key = keys.key(app)
                if key is not None:
                    await pilot.press(key)
            await asyncio.sleep(0.005)
        frames, retrains, spans = app.frame, app.retrains, list(app.retrain_spans)
        ticks = np.array(app.tick_times)
        counts = wrapper.learner.demonstration_counts()
        policy = wrapper.learner.options.policy
        await app.workers.wait_for_complete()
    iv = np.diff(ticks) * 1000.0
    mid = ticks[1:]
    busy = np.zeros(len(iv), dtype=bool)
    for t0, t1 in spans:
        busy |= (mid >= t0) & (ticks[:-1] <= t1)
    return {"frames": frames, "retrains": retrains, "retrain_ms": [1000 * (b - a) for a, b in spans],
            "intervals": iv, "busy": busy, "counts": counts, "record": record,
            "policy": policy if isinstance(policy, str) else type(policy).__name__,
            "retrain_every": wrapper.learner.options.retrain_every}


async def _run_replay(args) -> dict:
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    app = ReplayApp(Replay(args.replay, render_mode="ansi"), speed=args.speed)
    times, asked = [], []
    step = app.step

    def timed_step():
        times.append(time.perf_counter())
        shown = step()
        asked.append(app.next_delay)
        return shown

    app.step = timed_step
    async with app.run_test(size=(80, 24)):
        deadline = time.perf_counter() + args.frames / (app.record_fps * args.speed) * 3 + 30
        while not app.finished and len(times) < args.frames and time.perf_counter() < deadline:
            await asyncio.sleep(0.25)  # seldom: a person watching sends no events (frames past the cap are cut below)
    times = times[:args.frames]  # the poll above can let a frame or two more through at a high speed
    asked = np.array(asked[:len(times) - 1])
    late = (np.diff(times) - asked) * 1000.0
    return {"frames": len(times), "late": late, "fps": app.record_fps,
            "played_s": times[-1] - times[0] if len(times) > 1 else 0.0, "asked_s": float(asked.sum())}


def main_replay(args) -> int:
    r = asyncio.run(_run_replay(args))
    late = r["late"]
    worst = int(np.argmax(late)) + 1 if len(late) else 0
    print(f"replay {args.replay} x{args.speed:g} (recorded at {r['fps']:g} fps) frames={r['frames']}")
    if len(late):
        print(f"lateness: p50={np.percentile(late, 50):.1f} ms p99={np.percentile(late, 99):.1f} ms "
              f"max={late.max():.1f} ms (frame {worst})")
        print(f"played the frames in {r['played_s']:.2f} s against {r['asked_s']:.2f} s of asked delays "
              f"(x{r['played_s'] / r['asked_s']:.2f}: the player falls behind its speed by that factor)")
        p99 = float(np.percentile(late, 99))
        print(f"target p99 within 30 ms of the asked delay: {'met' if p99 <= 30.0 else 'NOT met'} (p99 {p99:.1f} ms)")
    return 0


def main(argv=None) -> int:
    from cbatui.cli import count, frame_rate, positive_count, positive_float

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mode", default="cba", choices=("tg", "ce_s", "ce_m", "cd", "cba"))
    p.add_argument("--fps", type=frame_rate, default=5.0)
    p.add_argument("--frames", type=positive_count, default=400)
    p.add_argument("--init-demos", type=count, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", default=None,
                   help="the classifier (default: the app's on the highway, "
                        "cbatui.session.HIGHWAY_DEFAULT_POLICY; one of cba.CLASSIFIER_NAMES)")
    p.add_argument("--retrain-every", type=positive_count, default=None,
                   help="retrain after this many new demonstrations (default: the learner's, 10; 1 retrains "
                        "after every one, as Algorithm 2 does)")
    p.add_argument("--replay", metavar="RECORDING", default=None,
                   help="measure the replay player on this recording instead (--frames caps it)")
    p.add_argument("--record", metavar="PATH", default=None,
                   help="keep the session's recording here (a new file; default: a temporary one)")
    p.add_argument("--speed", type=positive_float, default=1.0, help="the player's speed with --replay (default 1)")
    args = p.parse_args(argv)
    try:
        if args.replay is not None:
            return main_replay(args)
        r = _run_sync(args)
    except (ValueError, OSError) as e:  # a setting the session refuses, or a recording that cannot be read
        print(f"tui: {e}", file=sys.stderr)
        return 2
    nominal = 1000.0 / args.fps
    iv, busy = r["intervals"], r["busy"]

    def stats(x):
        if len(x) == 0:
            return "n=0"
        return (f"n={len(x)} p50={np.percentile(x, 50):.1f} ms p99={np.percentile(x, 99):.1f} ms "
                f"max={x.max():.1f} ms")

    print(f"mode={args.mode} policy={r['policy']} retrain_every={r['retrain_every']} fps={args.fps:g} (nominal interval {nominal:.0f} ms) frames={r['frames']} "
          f"init-demos={args.init_demos} demonstrations={r['counts']}")
    rt = np.array(r["retrain_ms"])
    print(f"retrains in a worker: {r['retrains']}" + (
        f" (each {np.median(rt):.0f} ms median, {rt.max():.0f} ms max)" if len(rt) else ""))
    print(f"all frames:            {stats(iv)}")
    print(f"frames during retrain: {stats(iv[busy])}")
    print(f"recording: {r['record']}")
    p99 = float(np.percentile(iv, 99)) if len(iv) else float("nan")
    ok = abs(p99 - nominal) <= 30.0
    print(f"target p99 within 30 ms of {nominal:.0f} ms: {'met' if ok else 'NOT met'} (p99 {p99:.1f} ms)")
    return 0


def _run_sync(args):
    return asyncio.run(_run(args))


if __name__ == "__main__":
    sys.exit(main())
