"""Per-step overhead of `ConfidenceBasedAutonomy` over the bare CartPole-v1 step (a benchmark, not a test).

For 300 and 3000 demonstrations (the default policy, `cba.DEFAULT_POLICY`; the agent always acts on its own:
``autonomy=1``) it measures, in the same run and on the same states:

- ``bare``: ``env.step(a)`` of ``gym.make("CartPole-v1")``;
- ``decide``: the learner's own ``decide(state)`` on the wrapper (same model);
- ``decide>bare``: ``decide`` then the bare step in one loop (what a hand-written CBA loop costs:
  interleaving the two costs a little more than their sum, through caches and allocations);
- ``wrapper``: ``wrapper.step()`` (flatten, decide, env step, info), and ``wrapper+record``: the
  same while writing a recording (one JSON line per step, flushed);

each as the median over ``--repeat`` runs of the mean per-step time, wall clock and thread CPU
time (on a busy machine the wall clock includes other processes' time slices; CPU time does
not). Resets are not timed. The target of issue 5: ``wrapper <= 1.2 x (decide + bare)``, with
``decide`` and ``bare`` measured apart; the ratio to ``decide>bare`` is printed too.

Usage::

    python bench/wrapper.py                 # 300 and 3000 demonstrations, 2000 steps x 5 repeats
    python bench/wrapper.py --steps 5000 --repeat 7 --json
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from wrappers import ConfidenceBasedAutonomy, cartpole_expert

TARGET = 1.2


def demonstrations(n, seed=0):
    """``n`` CartPole states from the expert with 30% random actions (for variety), labelled by the expert."""
    rng = np.random.default_rng(seed)
    env = gym.make("CartPole-v1")
    X = []
    obs, _ = env.reset(seed=seed)
    while len(X) < n:
        X.append(obs)
        a = cartpole_expert(obs) if rng.random() > 0.3 else int(rng.integers(2))
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
    X = np.array(X)
    return X, [cartpole_expert(x) for x in X]


def timed(step, reset, steps):
    """Mean wall and thread-CPU nanoseconds per ``step()`` call over ``steps`` calls (resets untimed)."""
    wall = cpu = 0
    reset()
    for _ in range(steps):
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        done = step()
        cpu += time.thread_time_ns() - c0
        wall += time.perf_counter_ns() - w0
        if done:
            reset()
    return wall / steps, cpu / steps


def measure(n, steps, repeat, seed=0):
    X, y = demonstrations(n, seed)
    bare_env = gym.make("CartPole-v1")
    wrapper = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), autonomy=1.0, seed=seed)
    t = time.perf_counter()
    wrapper.learner.fit(X, y)
    fit_s = time.perf_counter() - t
    tmp = Path(tempfile.mkdtemp())
    rng = np.random.default_rng(seed)
    seeds = iter(rng.integers(2**31, size=10**6).tolist())
    actions = rng.integers(2, size=steps + 1).tolist()
    states = X[rng.integers(len(X), size=steps)]

    def bare():
        obs, _, term, trunc, _ = bare_env.step(actions[bare.i % steps])
        bare.i += 1
        return term or trunc

    bare.i = 0

    def decide():
        wrapper.learner.decide(states[decide.i % steps])
        decide.i += 1
        return False

    decide.i = 0

    def wrapped(w):
        def step():
            _, _, term, trunc, _ = w.step()
            return term or trunc
        return step

    loop_env = gym.make("CartPole-v1")
    loop = {"obs": None}

    def decide_then_bare():
        loop["obs"], _, term, trunc, _ = loop_env.step(wrapper.learner.decide(loop["obs"]).action)
        return term or trunc

    def loop_reset():
        loop["obs"] = loop_env.reset(seed=next(seeds))[0]

    rows = {k: [] for k in ("bare", "decide", "decide>bare", "wrapper", "wrapper+record")}
    for r in range(repeat):
        rows["bare"].append(timed(bare, lambda: bare_env.reset(seed=next(seeds)), steps))
        wrapper.reset(seed=next(seeds))
        rows["decide"].append(timed(decide, lambda: None, steps))
        rows["decide>bare"].append(timed(decide_then_bare, loop_reset, steps))
        rows["wrapper"].append(timed(wrapped(wrapper), lambda: wrapper.reset(seed=next(seeds)), steps))
        rec = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), autonomy=1.0, seed=seed, record=tmp / f"r{r}.jsonl")
        rec.learner.restore(wrapper.learner.to_dict())
        rows["wrapper+record"].append(timed(wrapped(rec), lambda: rec.reset(seed=next(seeds)), steps))
        rec.close()
    out = {"demonstrations": n, "fit_s": fit_s, "components": wrapper.learner.model_info["components"]}
    for k, v in rows.items():
        out[f"{k}_wall_us"] = statistics.median(w for w, _ in v) / 1e3
        out[f"{k}_cpu_us"] = statistics.median(c for _, c in v) / 1e3
    for clock in ("wall", "cpu"):
        base = out[f"decide_{clock}_us"] + out[f"bare_{clock}_us"]
        out[f"ratio_{clock}"] = out[f"wrapper_{clock}_us"] / base
        out[f"ratio_record_{clock}"] = out[f"wrapper+record_{clock}_us"] / base
        out[f"overhead_{clock}_us"] = out[f"wrapper_{clock}_us"] - base
        out[f"ratio_loop_{clock}"] = out[f"wrapper_{clock}_us"] / out[f"decide>bare_{clock}_us"]
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[300, 3000])
    parser.add_argument("--steps", type=int, default=2000, help="timed steps per run")
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement (the median is reported)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = parser.parse_args(argv)

    results = [measure(n, args.steps, args.repeat) for n in args.sizes]
    ok = all(r["ratio_cpu"] <= TARGET for r in results)
    if args.json:
        print(json.dumps({"python": sys.version.split()[0], "machine": platform.machine(), "target": TARGET,
                          "results": results, "target_met_cpu": ok}, indent=1))
        return 0
    from cba import DEFAULT_POLICY

    print(f"ConfidenceBasedAutonomy on CartPole-v1, the default policy ({DEFAULT_POLICY}), autonomy=1; "
          f"{args.steps} steps x {args.repeat} "
          f"runs, median of per-step means, microseconds (wall / thread CPU)")
    print(f"{'demos':>6} {'bare':>13} {'decide':>13} {'decide>bare':>13} {'wrapper':>13} {'+record':>13} "
          f"{'wrapper/(decide+bare)':>22} {'/(decide>bare)':>14} {'+record/(d+b)':>14}")
    for r in results:
        def pair(k):
            return f"{r[k + '_wall_us']:6.1f}/{r[k + '_cpu_us']:<6.1f}"
        print(f"{r['demonstrations']:>6} {pair('bare'):>13} {pair('decide'):>13} {pair('decide>bare'):>13} "
              f"{pair('wrapper'):>13} {pair('wrapper+record'):>13} {r['ratio_wall']:>10.2f} / {r['ratio_cpu']:<9.2f} "
              f"{r['ratio_loop_wall']:>5.2f} / {r['ratio_loop_cpu']:<6.2f} "
              f"{r['ratio_record_wall']:>5.2f} / {r['ratio_record_cpu']:<5.2f}")
    print(f"target wrapper <= {TARGET} x (decide + bare), on CPU time: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
