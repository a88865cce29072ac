"""Teaching cost through the real app: minutes until a simulated person has taught a safe policy.

How many minutes until a simulated person has taught a collision-free policy on the highway
(issue 12).

The app (`cbatui.app.TeachApp`, headless through Textual's ``run_test``) runs in simulated time:
frames are ticked by hand, each one 1/fps s of the person's time (frozen frames included), as
fast as they compute, except while a retrain runs: then, as in the app, frames go on at the real
frame rate on the previous model until the new one is in force (so a slow classifier pays for its
retrains; the number of such frames depends on the machine). ``--wait-retrains`` holds the road
instead, which makes a run deterministic given its seed. The person
is `cbatui.scripted.SimulatedPerson`: it reads only the rendered screen (the road's text and the
panel's words), drives by `wrappers.highway.FeatureDriver`'s rule on what it reads, answers
requests, corrects the agent's visible choices that the rule would not make, and makes the
mistakes of `cbatui.scripted.PersonModel` (reaction 300-500 ms, 4% wrong keys, 5% missed reactions,
half of its wrong keys undone with u), all fixed before any result was seen. It starts the road
from the start card with ↑.

Every simulated minute the policy alone is judged on the set of segments
(`wrappers.highway.evaluate_segments`, mean collisions over 10 segments of 1000 steps) and its lane
preference compared with the teacher's (FeatureDriver on the same segments, total variation).
"Collision-free" is mean collisions at most 0.3% with lane TV at most 0.2. The run stops there, or
at the budget.

Usage::

    python bench/teaching.py                      # cba, 5 fps, 300 initial demonstrations, 20 min budget, the app's
                                                  # highway defaults (features ahead, extra-trees-hybrid-balanced)
    python bench/teaching.py --seed 1 --json      # the last line is one JSON object
    python bench/teaching.py --mode cd --fps 2
    python bench/teaching.py --autonomy 0.7       # the knob turned up: the agent asks less
    python bench/teaching.py --features nearest --policy extra-trees   # the paper's features, the library's trees
    python bench/teaching.py --view road          # the person reads the road, every car as it is
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Mean collisions over the segments at most this [% of timesteps] ...
COLLISION_FREE_PERCENT = 0.3
#: ... with the lane preference this close to the teacher's (total variation).
LANE_TV = 0.2


def lane_tv(p, q) -> float:
    """Total variation between two lane preferences."""
    return 0.5 * sum(abs(float(a) - float(b)) for a, b in zip(p, q))


async def _run(args) -> dict:
    import numpy as np

    from cbatui.app import TeachApp
    from cbatui.scripted import PersonModel, SimulatedPerson
    from cbatui.session import make_session
    from wrappers.autonomy import observation_flattener
    from wrappers.highway import FeatureDriver, evaluate_segments

    env_kwargs = {"features": args.features}
    record = Path(tempfile.mkdtemp()) / f"teaching-{args.mode}-{args.seed}.jsonl"
    wrapper = make_session(mode=args.mode, seed=args.seed, init_demos=args.init_demos, fps=args.fps, record=record,
                           policy=args.policy, autonomy=args.autonomy, env_kwargs=env_kwargs,
                           made_by="bench/teaching.py: SimulatedPerson(FeatureDriver) "
                                   "reading the screen, through Textual's Pilot",
                           **{k: v for k, v in (("retrain_every", args.retrain_every), ("confidence", args.confidence),
                                                ("confidence_weight", args.confidence_weight),
                                                ("distance_factor", args.distance_factor)) if v is not None})
    wrapper.reaction_relabel = args.reaction_relabel
    teacher = evaluate_segments(FeatureDriver(), segments=args.segments, config=env_kwargs)
    app = TeachApp(wrapper, fps=args.fps, seed=args.seed, ticking=False, start_card=True, view=args.view,
                   **({} if args.reaction_s is None else {"reaction_s": args.reaction_s}))
    model = PersonModel(**_PERSONS[args.person])
    person = SimulatedPerson(FeatureDriver(), model=model, seed=args.seed, fps=args.fps, method=args.mode,
                             sees=args.sees, features=args.features)
    per_minute = int(round(60 * args.fps))
    evaluations, minutes_to = [], None
    asks = []                     # (frame, agent's own action == the person's, at the ask)
    waiting_frames = 0
    started = time.perf_counter()
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("up")  # the start card: the person starts the road
        flat = observation_flattener(wrapper.observation_space)
        was_waiting, last_tick, lag_frames = False, 0.0, 0
        for frame in range(1, int(args.minutes * per_minute) + 1):
            key = person.key_before_tick()
            if key is not None:
                app.simulate_key(key)
                await pilot.pause(0)
            if app._undoing or (app._retraining and args.wait_retrains):
                await app.workers.wait_for_complete()
                await pilot.pause(0)
            if app._retraining:  # as in the app: frames go on at the frame rate, on the previous model
                await asyncio.sleep(max(0.0, last_tick + 1.0 / args.fps - time.perf_counter()))
                lag_frames += 1
            last_tick = time.perf_counter()
            app.tick()
            await pilot.pause(0)
            if app.retrain_due and not app._retraining:
                app._maybe_retrain()
                await pilot.pause(0)
                if args.wait_retrains:
                    await app.workers.wait_for_complete()
                    await pilot.pause(0)
            if app.waiting:
                waiting_frames += 1
                if not was_waiting:
                    d = app.last_decision
                    want = person.driver.rule_action(app.info["true_features"])  # measured, not seen
                    asks.append((frame, d is not None and d.action == want))
            was_waiting = app.waiting
            person.observe(app)
            if frame % per_minute == 0 and wrapper.learner.trained_on:
                classify = wrapper.learner.model.classifier.classify  # the model in force (act_batch's call)
                r = evaluate_segments(lambda obs, infos: classify(np.stack([flat(o) for o in obs]))[0],
                                      segments=args.segments, config=env_kwargs, batched=True)
                tv = lane_tv(r["lane_preference"], teacher["lane_preference"])
                minute = frame // per_minute
                evaluations.append({"minute": minute, "collision_percent": r["collision_percent"],
                                    "collision_ci95": r["collision_ci95"], "lane_preference": r["lane_preference"],
                                    "lane_tv": tv, "demonstrations": len(wrapper.learner.demonstrations)})
                if not args.quiet:
                    print(f"minute {minute:2d}: collisions {r['collision_percent']:.2f}% "
                          f"[{r['collision_ci95'][0]:.2f}, {r['collision_ci95'][1]:.2f}] lane TV {tv:.2f} · "
                          f"{len(wrapper.learner.demonstrations)} demonstrations", flush=True)
                if r["collision_percent"] <= COLLISION_FREE_PERCENT and tv <= LANE_TV:
                    minutes_to = minute
                    break
        frames = app.frame
        counts = wrapper.learner.demonstration_counts()
        opts = wrapper.learner.options  # as resolved (the policy's own distance factor, ...)
        learner_options = {k: getattr(opts, k) for k in ("policy", "confidence", "confidence_weight", "distance_factor",
                                                         "retrain_every")}
        learner_options["autonomy"] = float(wrapper.learner.autonomy)
        collisions = app.collisions
        await app.workers.wait_for_complete()
        spans = sorted(1000.0 * (b - a) for a, b in app.retrain_spans)
        await pilot.press("q")
    minutes = frames / per_minute
    after3 = [f for f, _ in asks if f > 3 * per_minute]
    return {
        "mode": args.mode, "seed": args.seed, "fps": args.fps, "person_model": args.person, "person_sees": args.sees, "view": args.view,
        "features": args.features,
        "learner": learner_options, "reaction_frames": wrapper.reaction_frames,
        "reaction_relabel": wrapper.reaction_relabel,
        "init_demos": args.init_demos,
        "minutes_to_collision_free": minutes_to, "budget_minutes": args.minutes, "minutes": round(minutes, 3),
        "requests_per_minute_after_3": (len(after3) / (minutes - 3)) if minutes > 3 else None,
        "frozen_share": waiting_frames / frames if frames else None,
        "redundant_request_share": (sum(1 for _, same in asks if same) / len(asks)) if asks else None,
        "requests": len(asks), "demonstrations": sum(counts.values()), "counts": counts,
        "training_collision_timesteps": collisions,
        "retrains": len(spans), "frames_during_retrains": lag_frames, "waited_for_retrains": args.wait_retrains,
        "retrain_ms_median": spans[len(spans) // 2] if spans else None,
        "retrain_ms_max": spans[-1] if spans else None,
        "person": {"pressed": person.pressed, "wrong_keys": person.wrong, "undos": person.undos,
                   "corrections": person.corrections, "answers": person.answers},
        "teacher_segments": {"collision_percent": teacher["collision_percent"],
                             "lane_preference": teacher["lane_preference"]},
        "evaluations": evaluations, "record": str(record), "wall_seconds": round(time.perf_counter() - started, 1),
    }


#: `--person`: the measurement (typical) and the diagnoses, each `PersonModel` with one thing or all of
#: what makes it imperfect taken away (how much of the teaching cost is that of the person's).
_PERSONS = {
    "typical": {},
    "perfect": {"reaction_ms": (0.0, 0.0), "wrong_key": 0.0, "missed": 0.0},
    "no-delay": {"reaction_ms": (0.0, 0.0)},
    "no-wrong-keys": {"wrong_key": 0.0},
    "no-misses": {"missed": 0.0},
    "no-delay-start": {"start_reaction_ms": (0.0, 0.0)},                         # the delay after the start only
    "no-delay-after": {"reaction_ms": (0.0, 0.0), "start_reaction_ms": (300.0, 500.0)},  # the start's only
}


def _confidence(text):
    """``--confidence``: a rule's name, or a number (one fixed threshold, as for ce_s)."""
    try:
        return float(text)
    except ValueError:
        return text


def main(argv=None) -> int:
    from cbatui.app import DEFAULT_VIEW, VIEWS
    from cbatui.cli import count, frame_rate, positive_count, positive_float, unit_interval
    from cbatui.session import HIGHWAY_DEFAULT_FEATURES, HIGHWAY_DEFAULT_POLICY
    from wrappers import HIGHWAY_FEATURES

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mode", default="cba", choices=("tg", "ce_s", "ce_m", "cd", "cba"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fps", type=frame_rate, default=5.0)
    p.add_argument("--init-demos", type=count, default=300)
    p.add_argument("--minutes", type=positive_float, default=20.0, help="the budget of simulated minutes (default 20)")
    p.add_argument("--segments", type=positive_count, default=10, help="evaluation segments (default 10)")
    p.add_argument("--policy", default=None,
                   help=f"the classifier (default: the app's on the highway, {HIGHWAY_DEFAULT_POLICY})")
    p.add_argument("--retrain-every", type=positive_count, default=None,
                   help="retrain after this many new demonstrations (default: the learner's, 10; 1 retrains "
                        "after every one, as Algorithm 2 does)")
    p.add_argument("--confidence", default=None, type=_confidence,
                   help="the learner's confidence rule (cba.CBAOptions.confidence: multiple, multiple-max, a number, ...; "
                        "default: the mode's)")
    p.add_argument("--confidence-weight", type=positive_float, default=None,
                   help="with --confidence multiple-net: what a held-out mistake caught counts against a needless "
                        "request (cba.CBAOptions.confidence_weight; default 1)")
    p.add_argument("--distance-factor", type=float, default=None,
                   help="tau_dist's factor (default: the policy's, 10 for the forests, 3 for the GMM)")
    p.add_argument("--autonomy", type=unit_interval, default=0.5,
                   help="the app's autonomy knob, as `cbatui teach --autonomy`: 0.5 the learned thresholds "
                        "(default), above asks less, below more")
    p.add_argument("--features", choices=HIGHWAY_FEATURES, default=HIGHWAY_DEFAULT_FEATURES,
                   help=f"the highway's distance features (its config key 'features'): ahead (the nearest car not "
                        f"wholly behind the agent) or nearest, the paper's (the car nearest by absolute distance, "
                        f"ahead or behind); default {HIGHWAY_DEFAULT_FEATURES}, the app's; the person counts the "
                        f"same cars")
    p.add_argument("--reaction-s", type=float, default=None,
                   help="the app's allowance for the person's reaction time in seconds (cbatui.app.TeachApp's "
                        "reaction_s; default the app's, cbatui.app.REACTION_SECONDS; 0 takes nothing back)")
    p.add_argument("--reaction-relabel", action="store_true",
                   help="the reaction allowance gives the frames it spans the key's label instead of taking them "
                        "back (ConfidenceBasedAutonomy.reaction_relabel)")
    p.add_argument("--person", choices=tuple(_PERSONS), default="typical",
                   help="typical: PersonModel's delays and errors (the measurement); perfect: keys at the next frame, "
                        "no wrong keys, no missed reactions (a diagnosis: how much of the cost is the person's); "
                        "no-delay, no-wrong-keys, no-misses: the typical person without that one of them; "
                        "no-delay-start, no-delay-after: without the delay in the start, or after it")
    p.add_argument("--sees", choices=("screen", "state", "observation"), default="screen",
                   help="a diagnosis: the person's distances from the noise-free state, or from the agent's "
                        "observation, instead of the screen (default screen, what a person sees)")
    p.add_argument("--view", choices=VIEWS, default=DEFAULT_VIEW,
                   help=f"the app's view of the highway, which the person reads: sensed (what the agent senses: its "
                        f"nearest car in each lane, noise included) or road (every car as it is); default "
                        f"{DEFAULT_VIEW}, the app's")
    p.add_argument("--wait-retrains", action="store_true",
                   help="hold the road while a retrain runs (deterministic given the seed; the app does not wait)")
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    p.add_argument("--quiet", action="store_true", help="no line per evaluation")
    args = p.parse_args(argv)
    try:
        r = asyncio.run(_run(args))
    except ValueError as e:  # a setting the session refuses (e.g. --policy), before anything ran
        print(f"teaching: {e}", file=sys.stderr)
        return 2
    m = r["minutes_to_collision_free"]
    print(f"{args.mode} seed {args.seed}: collision-free after "
          f"{'—' if m is None else m} minutes (budget {args.minutes:g}; at most {COLLISION_FREE_PERCENT}% "
          f"collisions over {args.segments} segments, lane TV at most {LANE_TV})")
    rpm = r["requests_per_minute_after_3"]
    print(f"requests {r['requests']} ({'—' if rpm is None else f'{rpm:.1f}'} a minute after minute 3), frozen share "
          f"{100 * (r['frozen_share'] or 0):.1f}%, redundant requests "
          f"{100 * (r['redundant_request_share'] or 0):.1f}%, demonstrations {r['demonstrations']} {r['counts']}")
    print(f"person: {r['person']}; collision timesteps while teaching {r['training_collision_timesteps']}; "
          f"{r['minutes']:.1f} simulated minutes in {r['wall_seconds']} s")
    if r["retrains"]:
        how = ("waited for (--wait-retrains)" if args.wait_retrains else
               f"{r['frames_during_retrains']} frames ran on the previous model meanwhile, at the real frame rate")
        print(f"retrains {r['retrains']}: median {r['retrain_ms_median']:.0f} ms, max {r['retrain_ms_max']:.0f} ms; {how}")
    if args.json:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
