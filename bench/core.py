"""Speed of the CBA core on data shaped like the paper's driving task (a benchmark, not a test).

For each classifier and each number of demonstrations it prints:

- ``decide`` latency, p50 and p99, over many single-state queries;
- the bare cost of the classifier's own single-sample scoring call (``classifier.score`` on one
  row), measured in the same run on the same queries, and the ratio decide / bare;
- the same two as thread CPU time (``--json`` only: ``*_cpu_*``): on a busy machine the wall-clock
  p99 is the scheduler's time slice, not the code;
- retraining time (classifier plus both thresholds): ``fit`` from scratch (after a warm-up fit on 20
  points, so that importing scikit-learn's modules is not counted), and ``retrain`` after
  ``retrain_every`` (10) new demonstrations, as during teaching (the GMM's BIC search then starts
  from the previous component counts): the median wall time, the worst, and the median CPU time
  of the process (on a busy machine the wall time grows with the load; the CPU time does not).

The targets of issues 2 and 11 (teaching runs at 5 fps, one frame is 200 ms) are checked at the
end, for the GMM and for the default policy (`cba.DEFAULT_POLICY`, the extra trees), each when it
was run: ``decide`` p99 <= 1 ms at 1000 demonstrations and within 3x of the bare scoring call,
and retraining with thresholds <= 300 ms at 1000 demonstrations.

The data: states ``(lane, d_left, d_centre, d_right)`` with lane in 0..4 and distances in
[-25, 25] (sensor noise, clipped), actions 0 forward / 1 left / 2 right from a scripted driver
(pass a blocked car on the free side, leave the shoulder when the inner lane is free), with 5% of
the labels replaced at random (an inconsistent teacher).

Usage::

    python bench/core.py                       # every built-in classifier at 300, 1000, 3000, 10000
    python bench/core.py --classifiers gmm --sizes 300 1000 --json
    python bench/core.py --threads 1           # limit BLAS/OpenMP threads (see docs/core.md)
    python bench/core.py --classifiers extra-trees --sizes 1000 --holdout 0.25 out-of-bag   # both ways to set the thresholds
    python bench/core.py --classifiers extra-trees --sizes 1000 --forest-fit fast scikit-learn   # both ways to fit a forest
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cba import CLASSIFIER_NAMES, CBALearner, CBAOptions  # noqa: E402

__all__ = ["driving_demonstrations", "bench_one", "main"]

SIZES = (300, 1000, 3000, 10000)
FORWARD, LEFT, RIGHT = 0, 1, 2


def driving_demonstrations(n, *, seed=0, label_noise=0.05, sensor_noise=0.5):
    """``n`` demonstrations of the driving task's shape: states (n, 4) and actions (n,).

    Example:
        >>> X, y = driving_demonstrations(5, seed=1)
        >>> X.shape, set(X[:, 0]) <= {0.0, 1.0, 2.0, 3.0, 4.0}, set(y) <= {0, 1, 2}
        ((5, 4), True, True)
    """
    rng = np.random.default_rng(seed)
    lane = rng.integers(0, 5, n)
    d = rng.uniform(-25, 25, (n, 3))
    blocked = (d > -4) & (d < 10)  # a car just behind or ahead in (left, centre, right)
    can_left, can_right = lane > 0, lane < 4
    a = np.full(n, FORWARD)
    go_left = blocked[:, 1] & can_left & ~blocked[:, 0]
    go_right = blocked[:, 1] & ~go_left & can_right & ~blocked[:, 2]
    a[go_left], a[go_right] = LEFT, RIGHT
    calm = ~blocked[:, 1]
    a[calm & (lane == 0) & ~blocked[:, 2]] = RIGHT  # leave the shoulders when the inner lane is free
    a[calm & (lane == 4) & ~blocked[:, 0]] = LEFT
    flip = rng.random(n) < label_noise
    a[flip] = rng.integers(0, 3, int(flip.sum()))
    X = np.c_[lane.astype(float), np.clip(d + rng.normal(0, sensor_noise, d.shape), -25, 25)]
    return X, a


def _percentiles(ns):
    us = np.asarray(ns, dtype=float) / 1e3
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


def bench_one(policy, n, *, queries=2000, repeats=3, seed=0, retrain_every=10, holdout=0.25, forest_fit="fast"):
    """Time one classifier at ``n`` demonstrations; returns a row (times in ms and us).

    ``forest_fit="scikit-learn"`` fits the forests with scikit-learn's own loop instead of
    `cba.classifiers`' faster one (the same forests; ``cba.classifiers.FAST_FOREST_FIT``).
    """
    from cba import classifiers

    saved, classifiers.FAST_FOREST_FIT = classifiers.FAST_FOREST_FIT, forest_fit == "fast"
    try:
        return _bench_one(policy, n, queries=queries, repeats=repeats, seed=seed, retrain_every=retrain_every,
                          holdout=holdout, forest_fit=forest_fit)
    finally:
        classifiers.FAST_FOREST_FIT = saved


def _bench_one(policy, n, *, queries, repeats, seed, retrain_every, holdout, forest_fit):
    X, y = driving_demonstrations(n + retrain_every * repeats, seed=seed)
    Q, _ = driving_demonstrations(queries, seed=seed + 1)
    # a first fit imports the classifier's scikit-learn modules (~1-2 s): not the fit's own cost
    CBALearner(policy, seed=seed, auto_retrain=False, holdout=holdout).fit(X[:20], y[:20])
    t0 = time.perf_counter()
    learner = CBALearner(policy, seed=seed, retrain_every=retrain_every, auto_retrain=False,
                         holdout=holdout).fit(X[:n], y[:n])
    fit_ms = (time.perf_counter() - t0) * 1e3
    retrain, retrain_cpu = [], []
    for r in range(repeats):  # as during teaching: 10 new demonstrations, then a retrain
        lo = n + r * retrain_every
        for s, a in zip(X[lo:lo + retrain_every], y[lo:lo + retrain_every]):
            learner.demonstrate(s, a, source="teacher")
        t0, c0 = time.perf_counter(), time.process_time()
        learner.retrain()
        retrain.append((time.perf_counter() - t0) * 1e3)
        retrain_cpu.append((time.process_time() - c0) * 1e3)
    clf = learner._model.classifier
    for q in Q[:50]:  # warm up both paths
        learner.decide(q)
        clf.classify(q[None, :])
    decide_ns, bare_ns, decide_cpu, bare_cpu = [], [], [], []
    clock, cpu = time.perf_counter_ns, time.thread_time_ns
    for q in Q:  # interleaved, so that both see the same machine load
        c0, t0 = cpu(), clock()
        learner.decide(q)
        t1, c1 = clock(), cpu()
        clf.classify(q[None, :])
        t2, c2 = clock(), cpu()
        decide_ns.append(t1 - t0)
        bare_ns.append(t2 - t1)
        decide_cpu.append(c1 - c0)
        bare_cpu.append(c2 - c1)
    d50, d99 = _percentiles(decide_ns)
    b50, b99 = _percentiles(bare_ns)
    dc50, dc99 = _percentiles(decide_cpu)
    bc50, bc99 = _percentiles(bare_cpu)
    return {
        "classifier": policy, "holdout": holdout, "forest_fit": forest_fit, "demonstrations": n,
        "decide_p50_us": d50, "decide_p99_us": d99, "bare_p50_us": b50, "bare_p99_us": b99,
        "ratio_p50": d50 / b50, "ratio_p99": d99 / b99,
        "decide_cpu_p50_us": dc50, "decide_cpu_p99_us": dc99, "bare_cpu_p50_us": bc50, "bare_cpu_p99_us": bc99,
        "fit_ms": fit_ms, "retrain_ms": float(np.median(retrain)), "retrain_max_ms": float(np.max(retrain)),
        "retrain_cpu_ms": float(np.median(retrain_cpu)),
        "components": learner.model_info["components"],
    }


def check_targets(rows):
    """The issue's targets, as (name, measured, limit, met), at 1000 demonstrations: for the GMM (the
    paper's policy) and for `cba.DEFAULT_POLICY` (the extra trees), for each that was run."""
    from cba import DEFAULT_POLICY

    names = {"gmm": "GMM", DEFAULT_POLICY: DEFAULT_POLICY + " (the default)"}
    out = []
    for r in rows:
        name = names.get(r["classifier"])
        if name is None or r["demonstrations"] != 1000:
            continue
        if r["holdout"] != CBAOptions.holdout:  # not the default way: an option, named as such
            name = f"{r['classifier']} with holdout={r['holdout']} (an option)"
        if r.get("forest_fit", "fast") != "fast":
            name += " with scikit-learn's forest fit"
        out += [(f"{name} decide p99 at 1000 (us)", r["decide_p99_us"], 1000.0, r["decide_p99_us"] <= 1000.0),
                (f"{name} decide p99 at 1000, thread CPU time (us)", r["decide_cpu_p99_us"], 1000.0,
                 r["decide_cpu_p99_us"] <= 1000.0),
                (f"{name} decide / bare score, p99", r["ratio_p99"], 3.0, r["ratio_p99"] <= 3.0),
                (f"{name} decide / bare score, p50", r["ratio_p50"], 3.0, r["ratio_p50"] <= 3.0),
                (f"{name} retrain at 1000 (ms, median)", r["retrain_ms"], 300.0, r["retrain_ms"] <= 300.0),
                (f"{name} fit from scratch at 1000 (ms)", r["fit_ms"], 300.0, r["fit_ms"] <= 300.0)]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--classifiers", nargs="+", default=list(CLASSIFIER_NAMES), choices=CLASSIFIER_NAMES)
    p.add_argument("--sizes", nargs="+", type=int, default=list(SIZES))
    p.add_argument("--queries", type=int, default=2000, help="decide calls per row (default 2000)")
    p.add_argument("--repeats", type=int, default=3, help="retrains per row (default 3)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=None, help="limit BLAS/OpenMP threads (threadpoolctl)")
    p.add_argument("--holdout", nargs="+", default=["0.25"], metavar="H",
                   help="how the thresholds are set (cba.CBAOptions.holdout): a held-out share (default 0.25) or "
                        "out-of-bag (the forests only); several: a row for each")
    p.add_argument("--forest-fit", nargs="+", default=["fast"], choices=("fast", "scikit-learn"),
                   help="how the forests are fitted: fast (the default, cba.classifiers.FAST_FOREST_FIT) or "
                        "scikit-learn's own loop (the same forests); several: a row for each")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = p.parse_args(argv)
    try:
        holdouts = list(dict.fromkeys(_number_or_text(h) for h in args.holdout))  # each once, in order
        for policy in args.classifiers:
            for h in holdouts:
                CBAOptions(policy, holdout=h)
    except ValueError as e:
        p.error(f"--holdout: {e}")
    limiter = None
    if args.threads is not None:
        from threadpoolctl import threadpool_limits

        limiter = threadpool_limits(args.threads)
    env = {"python": platform.python_version(), "cpus": os.cpu_count(), "threads": args.threads,
           "load_before": os.getloadavg()[0]}
    rows = []
    for policy in args.classifiers:
        for holdout in holdouts:
            for fit in dict.fromkeys(args.forest_fit):
                for n in args.sizes:
                    rows.append(bench_one(policy, n, queries=args.queries, repeats=args.repeats, seed=args.seed,
                                          holdout=holdout, forest_fit=fit))
                    if not args.json:
                        _print_row(rows[-1], header=len(rows) == 1)
    env["load_after"] = os.getloadavg()[0]
    targets = check_targets(rows)
    if args.json:
        print(json.dumps({"environment": env, "rows": rows,
                          "targets": [dict(target=t, measured=m, limit=lim, met=ok) for t, m, lim, ok in targets]},
                         indent=1))
    else:
        print(f"\n{env}")
        for t, m, lim, ok in targets:
            print(f"{'MET ' if ok else 'MISS'}  {t}: {m:.2f} (limit {lim:g})")
    if limiter is not None:
        limiter.unregister()
    return 0


def _number_or_text(text):
    try:
        return float(text)
    except ValueError:
        return text  # CBAOptions names what it accepts


def _print_row(r, header):
    if header:
        print(f"{'classifier':<26}{'demos':>6} | {'decide p50':>10} {'p99':>8} | {'bare p50':>9} {'p99':>8} | "
              f"{'ratio p50':>9} {'p99':>5} {'cpu p99':>8} | {'fit ms':>8} {'retrain ms':>10} {'max':>7} "
              f"{'cpu':>7} | components")
    label = r["classifier"] if r["holdout"] == CBAOptions.holdout else f"{r['classifier']} ({r['holdout']})"
    if r.get("forest_fit", "fast") != "fast":
        label += " (sk fit)"
    print(f"{label:<26}{r['demonstrations']:>6} | {r['decide_p50_us']:>8.1f}us "
          f"{r['decide_p99_us']:>6.1f}us | {r['bare_p50_us']:>7.1f}us {r['bare_p99_us']:>6.1f}us | "
          f"{r['ratio_p50']:>9.2f} {r['ratio_p99']:>5.2f} {r['decide_cpu_p99_us']:>6.1f}us | "
          f"{r['fit_ms']:>8.1f} {r['retrain_ms']:>10.1f} {r['retrain_max_ms']:>7.1f} {r['retrain_cpu_ms']:>7.1f} | "
          f"{r['components'] or ''}",
          flush=True)


if __name__ == "__main__":
    sys.exit(main())
