"""How often a CBA agent on the highway must ask: the posterior of the teacher's action against the built-in classifiers.

The highway's teacher (`wrappers.highway.FeatureDriver`) labels from the noise-free state; the
agent sees the state with its observation noise (0.5 units on each distance). Near the rule's
boundaries the label is therefore uncertain from the agent's view, and an agent there is right to
ask. How many such states there are is a property of the task, not of the learner: this measures it.

- **The posterior.** At every decision of the teacher's own driving over the 10 evaluation
  segments, the probability of each action given the observation is estimated by drawing the
  distances again around the observation (``samples`` draws, the env's noise, clipped as the env
  clips) and applying the rule. An agent whose confidence were this posterior, with the paper's
  thresholds (per chosen action, the mean confidence of the decisions it would get wrong), asks at
  the decisions whose confidence is at or below that threshold.
- **The classifiers.** A `cba.CBALearner` with the built-in classifier, fitted on ``n`` decisions of
  the teacher's driving on training segments of 1000 steps (seeds 100, 101, ..., as many as ``n``
  needs for twice the largest ``n``), ``n`` of them drawn with each seed, decides every state of
  the same evaluation decisions: it asks where it is not confident or not familiar (its own tests).
  That driving is 97% "forward": below about 1000 decisions it holds a dozen lane changes, and the
  thresholds from so few held-out mistakes can be anything (a seed may ask about every state).
- **Recorded sessions** (``--recordings``): the session's own learner (its recorded options, each
  seed) refitted on all of the demonstrations the session ended with, on the same decisions: the
  data an interactive learner really has. Then the same states relabelled with the teacher's rule
  applied to each observation (a diagnosis: how much of the requests the labels' disagreement
  with what the agent senses makes), and the share of the session's labels that already were the
  rule's action on the observation, by source. And the posterior, with its thresholds from the
  teacher's decisions, on the states where the session's agent decided (the agent's own road).

Which ``n`` decisions a classifier gets moves its thresholds, and its requests by a factor of
several, so each size is fitted with several seeds (each its own draw of the training decisions
and its own learner seed) and reported as the mean and the range. Both count the requests as a
share of the decisions and a minute at 5 fps (about 286 decisions a minute on this road), how many
were redundant (the agent's own action was the teacher's), and the mistakes the agent would make
without asking (its own action, not the teacher's, taken alone; a share of the decisions), which a
gate that asks less must not let through. The data here is the teacher's driving, not an agent's:
an interactive learner's states differ, and so do a person's labels (`bench/perception.py`). It is
a yardstick for the confidence, not a run of CBA.

Usage::

    python bench/calibration.py                               # the posterior; extra-trees at 250 ... 4000, seeds 0-4
    python bench/calibration.py --policies extra-trees,random-forest --sizes 500,2000 --json
    python bench/calibration.py --sizes 1000 --recordings SESSION.jsonl   # also a session's own learner
    python bench/calibration.py --option 'holdout="out-of-bag"' ...      # another option for every learner

Example:
    >>> r = posterior_requests(segments=1, steps=60, samples=20)
    >>> r["decisions"] > 0 and 0.0 <= r["request_share"] <= 1.0
    True
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

#: Decisions a minute at 5 fps on the paper's road (a lane change takes 3 frames): measured as the
#: teacher's decisions over the 10 segments (9531 in 10 000 frames) times 300 frames a minute.
DECISIONS_PER_MINUTE = 286.0
#: The most training decisions a size may ask for (twice as many are driven).
MAX_SIZE = 20_000


def _drive(env, driver, steps, seed):
    """The teacher drives ``steps`` steps of ``env`` reset with ``seed``: its decisions as (obs, action)."""
    import numpy as np

    out, (obs, info) = [], env.reset(seed=seed)
    for _ in range(int(steps)):
        if info["action_complete"]:
            a = driver(obs, info)
            out.append((np.asarray(obs, dtype=float), int(a)))
        else:
            a = 0
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return out


def evaluation_decisions(segments=10, steps=1000):
    """The teacher's decisions on the evaluation segments 1..``segments``: (observation, action) pairs."""
    from wrappers.highway import EVAL_NOISE_SEED, FeatureDriver, make_eval_env

    driver, out = FeatureDriver(0), []
    for k in range(1, int(segments) + 1):
        env = make_eval_env(steps=steps, segment=k)
        out += _drive(env, driver, steps, EVAL_NOISE_SEED + k)
        env.close()
    return out


def training_decisions(n, first_seed=100):
    """At least ``n`` of the teacher's decisions on training segments (seeds ``first_seed``, ...; a
    segment each until there are enough), in the order driven."""
    import gymnasium as gym

    import wrappers  # noqa: F401 - registers the highway
    from wrappers.highway import FeatureDriver

    driver, out, k = FeatureDriver(0), [], 0
    while len(out) < n:
        env = gym.make("cba/PaperHighway-v0")
        out += _drive(env, driver, 1000, first_seed + k)
        env.close()
        k += 1
    return out


def _summary(asked, redundant, leaked, decisions) -> dict:
    share = asked / max(decisions, 1)
    return {"decisions": decisions, "requests": asked, "request_share": share,
            "requests_per_minute": share * DECISIONS_PER_MINUTE,
            "redundant_share": None if not asked else redundant / asked,
            "unasked_mistake_share": leaked / max(decisions, 1),
            "error_share": (asked - redundant + leaked) / max(decisions, 1)}


def _posterior(states, samples, rng):
    """Per state, the posterior of the teacher's action given the observation under a flat prior
    (`wrappers.highway.FeatureDriver.posterior`, with the env's noise)."""
    import numpy as np

    from wrappers.highway import FeatureDriver, PaperHighwayEnv

    rule = FeatureDriver(0)
    noise = PaperHighwayEnv.default_config()["noise_std"]  # [units], as the decisions were driven
    return np.array([rule.posterior(obs, noise, samples, rng) for obs in states]).reshape(-1, 3)


def posterior_requests(segments=10, steps=1000, samples=200, seed=0, decisions=None) -> dict:
    """The requests of an agent whose confidence is the posterior of the teacher's action (above)."""
    import numpy as np

    decisions = evaluation_decisions(segments, steps) if decisions is None else decisions
    P = _posterior([obs for obs, _ in decisions], samples, np.random.default_rng(seed))
    teacher = np.array([a for _, a in decisions])
    chosen, confidence = P.argmax(axis=1), P.max(axis=1)
    wrong = chosen != teacher
    thresholds = [float(confidence[wrong & (chosen == a)].mean()) if np.any(wrong & (chosen == a)) else 0.0
                  for a in range(3)]
    asks = confidence <= np.array(thresholds)[chosen]
    out = _summary(int(asks.sum()), int((asks & ~wrong).sum()), int((~asks & wrong).sum()), len(decisions))
    out.update({"what": "posterior", "thresholds": thresholds, "samples": samples})
    return out


def session_decision_states(path):
    """The states at which a recorded session's agent decided (once each: a request's frozen frames
    repeat its decision) and how many of those decisions were requests."""
    from wrappers.recording import read_recording

    states, requests = [], 0
    for r in read_recording(path).records:
        if r.get("type") == "frame" and r.get("decision") is not None and r.get("counted_as") != "waiting":
            states.append(r["state"])
            requests += not r["decision"]["autonomous"]
    return states, requests


def session_posterior_requests(path, thresholds, samples=200, seed=0) -> dict:
    """How often the posterior, with ``thresholds`` (per action, set on the teacher's decisions by
    `posterior_requests`), would ask at the states where a recorded session's agent decided, against
    how often that agent asked."""
    import numpy as np

    states, asked = session_decision_states(path)
    P = _posterior(states, samples, np.random.default_rng(seed))
    chosen, confidence = P.argmax(axis=1), P.max(axis=1)
    n = max(len(states), 1)
    share = float(np.sum(confidence <= np.asarray(thresholds, dtype=float)[chosen])) / n
    return {"what": Path(path).name, "decisions": len(states), "request_share": share,
            "requests_per_minute": share * DECISIONS_PER_MINUTE, "session_request_share": asked / n}


def _asks(learner, decisions) -> dict:
    """``learner.decide`` on every decision's state: its requests, redundant ones and unasked mistakes."""
    asked = redundant = leaked = 0
    for obs, action in decisions:
        d = learner.decide(obs)
        if not d.autonomous:
            asked += 1
            redundant += d.action == action
        else:
            leaked += d.action != action
    return _summary(asked, redundant, leaked, len(decisions))


def classifier_requests(policy, n, train, decisions, seed=0, **options) -> dict:
    """The requests of a `cba.CBALearner` with ``policy`` (and ``seed``, and further `cba.CBAOptions`)
    fitted on ``n`` of ``train`` drawn without replacement with ``seed``."""
    import numpy as np

    from cba import CBALearner

    if n > len(train):
        raise ValueError(f"classifier_requests: {n} training decisions asked for, {len(train)} driven")
    pick = np.random.default_rng(seed).permutation(len(train))[:n]
    X = np.array([train[i][0] for i in pick])
    y = np.array([train[i][1] for i in pick])
    learner = CBALearner(policy, method="cba", seed=seed, **options).fit(X, y)
    out = _asks(learner, decisions)
    out.update({"what": policy, "n": int(n), "seed": int(seed)})
    return out


def recorded_demonstrations(path):
    """The learner options, the demonstrations ``(X, y)`` a recorded session ended with (replayed,
    so the app's undos are applied) and each one's source ("initial", "requested", ...)."""
    import numpy as np

    from wrappers.replay import replay_to_end

    learner = replay_to_end(path).wrapper.learner
    demos = learner.demonstrations
    options = learner.options.to_dict()
    return (options, np.array([d.state for d in demos], dtype=float), np.array([d.action for d in demos]),
            [d.source for d in demos])


def session_requests(path, decisions, seed=0, labels="session", recorded=None, **overrides) -> dict:
    """The requests of the session's own learner (its options, another ``seed``) refitted on all of
    the recorded session's demonstrations: with their own labels (``labels="session"``), or with the
    teacher's rule applied to each demonstrated observation (``"rule"``, a diagnosis: answers that
    are a function of what the agent senses). ``rule_agreement`` is the share of the session's
    labels that are the rule's action on the observation, by source; ``out_of_view``, by source,
    ``[others, of them with a sensed car further behind than the app's road shows, agreeing, of
    them with such a car]`` (`wrappers.highway.VIEW_BEHIND_UNITS`: a car the person cannot see).
    ``recorded``: `recorded_demonstrations(path)` if already read (default: read it). ``overrides``:
    `cba.CBAOptions` that replace the recorded ones (e.g. ``holdout="out-of-bag"``)."""
    import numpy as np

    from cba import CBALearner
    from wrappers.highway import FEATURE_RANGE, VIEW_BEHIND_UNITS, FeatureDriver

    if labels not in ("session", "rule"):
        raise ValueError(f"session_requests: labels must be 'session' or 'rule', got {labels!r}")
    options, X, y, sources = recorded_demonstrations(path) if recorded is None else recorded
    rule = np.array([FeatureDriver(0).rule_action(x) for x in X], dtype=int)
    learner = CBALearner(**{**options, **overrides, "seed": seed}).fit(X, y if labels == "session" else rule)
    out = _asks(learner, decisions)
    agree = {src: float(np.mean([rule[i] == y[i] for i in range(len(y)) if sources[i] == src]))
             for src in sorted(set(sources))}
    hidden = ((X[:, 1:] < -VIEW_BEHIND_UNITS) & (X[:, 1:] > -FEATURE_RANGE)).any(axis=1)
    unseen = {src: [int(sum(same == (rule[i] == y[i]) and (not behind or hidden[i])
                            for i in range(len(y)) if sources[i] == src))
                    for same in (False, True) for behind in (False, True)]
              for src in sorted(set(sources))}
    what = f"{Path(path).name} ({options.get('policy')}" + (", the rule's labels)" if labels == "rule" else ")")
    out.update({"what": what, "n": int(len(X)), "seed": int(seed), "rule_agreement": agree, "out_of_view": unseen})
    return out


def spread(rows) -> dict:
    """Rows of one policy and size over several seeds: the mean share, its range, a minute, redundant."""
    import numpy as np

    shares = [r["request_share"] for r in rows]
    asked = sum(r["requests"] for r in rows)
    extra = {k: rows[0][k] for k in ("rule_agreement", "out_of_view") if k in rows[0]}
    return {**extra, "what": rows[0]["what"], "n": rows[0]["n"], "seeds": [r["seed"] for r in rows],
            "request_share": float(np.mean(shares)), "request_share_range": [min(shares), max(shares)],
            "requests_per_minute": float(np.mean(shares)) * DECISIONS_PER_MINUTE,
            "unasked_mistake_share": float(np.mean([r["unasked_mistake_share"] for r in rows])),
            "error_share": float(np.mean([r["error_share"] for r in rows])),
            "redundant_share": None if not asked else sum(r["requests"] * r["redundant_share"] for r in rows
                                                          if r["requests"]) / asked}


def _check_recording(path) -> None:
    """A readable recording of the highway with its default config (the decisions it is scored on)."""
    from wrappers import ENV_ID
    from wrappers.recording import read_recording

    if not Path(path).is_file():
        raise ValueError(f"no recording at {path}")
    env = read_recording(path).header.get("env") or {}
    if env.get("id") != ENV_ID or env.get("kwargs"):
        raise ValueError(f"{path}: a recording of {env.get('id')!r} with {env.get('kwargs')!r}; these "
                         f"decisions are {ENV_ID}'s with its default config")


def _row(r) -> str:
    red = "–" if r["redundant_share"] is None else f"{100 * r['redundant_share']:.0f}%"
    if r["what"] == "posterior":
        return (f"| posterior | {100 * r['request_share']:.2f}% | {r['requests_per_minute']:.1f} | {red} "
                f"| {100 * r['unasked_mistake_share']:.2f}% | {100 * r['error_share']:.2f}% |")
    lo, hi = r["request_share_range"]
    return (f"| {r['what']}, {r['n']} demonstrations | {100 * r['request_share']:.2f}% ({100 * lo:.2f}–{100 * hi:.2f}%) "
            f"| {r['requests_per_minute']:.1f} | {red} | {100 * r['unasked_mistake_share']:.2f}% "
            f"| {100 * r['error_share']:.2f}% |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", default="extra-trees", help="built-in classifiers, comma-separated (cba.CLASSIFIER_NAMES)")
    p.add_argument("--sizes", default="250,500,1000,2000,4000", help="training decisions, comma-separated")
    p.add_argument("--samples", type=int, default=200, help="draws of the noise per decision for the posterior")
    p.add_argument("--seeds", default="0-4", help="the learners' seeds, each also drawing its training decisions")
    p.add_argument("--recordings", nargs="*", default=[], metavar="RECORDING",
                   help="also refit the learner of each recorded session on its demonstrations")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help='a learner option (cba.CBAOptions) for every learner, e.g. holdout=\'"out-of-bag"\' '
                        "(repeatable; JSON values)")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON list")
    args = p.parse_args(argv)
    from cba import CLASSIFIER_NAMES, CBAOptions
    from experiments.section6 import parse_seeds

    try:
        seeds = parse_seeds(args.seeds)
        policies = [x.strip() for x in args.policies.split(",") if x.strip()]
        for name in policies:
            if name not in CLASSIFIER_NAMES:
                raise ValueError(f"unknown classifier {name!r}; expected some of {', '.join(CLASSIFIER_NAMES)}")
        try:
            sizes = [int(x) for x in args.sizes.split(",") if x.strip()]
        except ValueError:
            raise ValueError(f"--sizes must be whole numbers, comma-separated, got {args.sizes!r}") from None
        if not sizes or min(sizes) < 2 or max(sizes) > MAX_SIZE or not policies:
            raise ValueError(f"--sizes needs numbers from 2 to {MAX_SIZE} and --policies at least one name")
        for path in args.recordings:
            _check_recording(path)
        if args.samples < 1:
            raise ValueError(f"--samples must be >= 1, got {args.samples}")
        options = {}
        for item in args.option:
            key, _, value = item.partition("=")
            if not key.strip() or not value.strip():
                raise ValueError(f"--option needs KEY=VALUE, got {item!r}")
            try:
                options[key.strip()] = json.loads(value)
            except json.JSONDecodeError:
                raise ValueError(f"--option {key.strip()}: the value must be JSON (a string in double quotes), "
                                 f"got {value!r}") from None
        if "policy" in options or "seed" in options:
            raise ValueError("--option cannot set policy or seed (use --policies and --seeds)")
        for policy in policies:
            CBAOptions(policy=policy, **options)  # the learner's own checks, before any run
    except (ValueError, TypeError) as e:
        p.error(str(e))
    start = time.perf_counter()
    decisions = evaluation_decisions()
    rows = [posterior_requests(samples=args.samples, decisions=decisions)]
    train = training_decisions(2 * max(sizes))
    for policy in policies:
        for n in sizes:
            rows.append(spread([classifier_requests(policy, n, train, decisions, seed=s, **options) for s in seeds]))
    for path in args.recordings:
        recorded = recorded_demonstrations(path)
        for labels in ("session", "rule"):
            rows.append(spread([session_requests(path, decisions, seed=s, labels=labels, recorded=recorded, **options)
                                for s in seeds]))
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"the teacher's {rows[0]['decisions']} decisions on the 10 evaluation segments; posterior from "
          f"{args.samples} draws, its error {100 * rows[0]['error_share']:.2f}%, thresholds "
          f"{', '.join(f'{t:.3f}' for t in rows[0]['thresholds'])}")
    print(f"| confidence | requests (share of decisions; classifiers: mean over seeds {args.seeds}, range) "
          f"| a minute at 5 fps | redundant | mistakes not asked about | its own action wrong |\n|---|---|---|---|---|---|")
    for r in rows:
        print(_row(r))
    for path in args.recordings:
        q = session_posterior_requests(path, rows[0]["thresholds"], samples=args.samples)
        print(f"{q['what']}: at the {q['decisions']} states where its agent decided, the posterior would ask at "
              f"{100 * q['request_share']:.2f}% ({q['requests_per_minute']:.1f} a minute), the agent asked at "
              f"{100 * q['session_request_share']:.2f}%")
    for r in rows:
        if "rule_agreement" in r and "rule's" not in r["what"]:
            print(f"{r['what']}: labels that are the rule's action on the observation: "
                  + ", ".join(f"{src} {100 * v:.0f}%" for src, v in r["rule_agreement"].items())
                  + "; with a sensed car behind out of the view: "
                  + ", ".join(f"{src} {k} of the {n} others ({m} of {a} agreeing)"
                              for src, (n, k, a, m) in r["out_of_view"].items()))
    print(f"{time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
