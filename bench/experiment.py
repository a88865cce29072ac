"""Benchmark: wall time of one seed of ``cbatui experiment --method all`` (target: < 10 minutes on 2 cores).

Runs the experiment as the command does (default protocol, all methods, the CE_S sweep, worker
processes on every core) and prints the total wall time and, per run, its wall time, the share
spent in evaluations, its timesteps and demonstrations.

With ``--ceiling`` it instead measures what the classifier can learn from the teacher at all
(no interaction): behavioural cloning on N teacher-driven demonstrations for several N, evaluated
on the fixed segment, and how well the 4 observed features determine the teacher's action
(cross-validated k-nearest-neighbour accuracy and balanced accuracy, and a decision tree's balanced
accuracy, on the noisy observation, on the noise-free features, and on the noise-free features plus
the closing speed of the nearest car in each lane). The teacher is `FeatureDriver` (``--driver planner``: `ScriptedDriver`).

Usage:
    python bench/experiment.py [--seeds 0] [--method all] [--workers N] [--json FILE]
    python bench/experiment.py --ceiling [--seeds 0] [--policy gmm] [--driver planner]

``--ceiling --policy`` takes the named classifiers of `cba.make_classifier` and two mixtures of
`cba.classifiers` with options: ``gmm-lane`` (a mixture per lane, ``discrete_features=(0,)``) and
``gmm-uniform`` (the default mixtures with equal class priors, ``class_prior="uniform"``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--method", default="all")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--json", help="also write the experiment's JSON here")
    parser.add_argument("--max-demos", type=int, default=None)
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--ceiling", action="store_true", help="behavioural-cloning ceiling and label ambiguity")
    parser.add_argument("--segments", type=int, default=10,
                        help="--ceiling: further fixed evaluation segments, reported as mean [95%% interval]")
    parser.add_argument("--policy", default="gmm", help="the classifier (--ceiling: also gmm-lane, gmm-uniform)")
    parser.add_argument("--teacher", action="append", default=[], metavar="KEY=VALUE",
                        help="a driver option for the simulated teacher, e.g. horizon=5 (repeatable)")
    parser.add_argument("--driver", default="feature", choices=("feature", "planner"),
                        help="the teacher: feature (FeatureDriver, default) or planner (ScriptedDriver)")
    args = parser.parse_args(argv)
    args.teacher_kwargs = {}
    for item in args.teacher:
        key, _, value = item.partition("=")
        if not key or not value:
            parser.error(f"--teacher needs KEY=VALUE, got {item!r}")
        args.teacher_kwargs[key] = json.loads(value)
    if args.ceiling:
        return ceiling(args)

    from experiments.section6 import ExperimentConfig, format_summary, parse_methods, parse_seeds, run_experiment

    kw = {k: v for k, v in (("max_demos", args.max_demos), ("max_steps", args.max_steps)) if v is not None}
    config = ExperimentConfig(teacher_kwargs=args.teacher_kwargs, driver=args.driver, **kw)
    t0 = time.perf_counter()
    result = run_experiment(parse_methods(args.method), parse_seeds(args.seeds), config, workers=args.workers)
    total = time.perf_counter() - t0
    print(format_summary(result))
    print()
    print(f"{'run':<16} {'wall s':>7} {'cpu s':>7} {'eval s':>7} {'steps':>7} {'demos':>6} stopped")
    for r in result["runs"]:
        label = r["method"] + ("" if r["threshold"] is None else f"@{r['threshold']:g}") + f"/s{r['seed']}"
        print(f"{label:<16} {r['wall_time_s']:7.1f} {r['cpu_time_s']:7.1f} {r['eval_time_s']:7.1f} "
              f"{r['training']['steps']:7d} {r['demonstrations']['total']:6d} {r['stopped']}")
    cpu = sum(r["cpu_time_s"] for r in result["runs"]) + sum(t["wall_time_s"] for t in result["teacher"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    per_seed = total / len(result["seeds"])
    print(f"\nseeds {result['seeds']}, methods {','.join(result['methods'])}: total wall time {total:.1f} s "
          f"({total / 60:.1f} min) with {result['workers']} workers; CPU time of the runs {cpu:.0f} s "
          f"(>= {cpu / result['workers']:.0f} s of wall time on {result['workers']} idle cores); "
          f"load average at the end {load:.1f}")
    print(f"target < 600 s per seed: {'met' if per_seed < 600 else 'NOT met'} ({per_seed:.0f} s per seed)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f)
    return 0


def ceiling(args) -> int:
    """Behavioural cloning on teacher-driven data, and how far the observed state determines the teacher."""
    import numpy as np
    from sklearn.model_selection import cross_val_score
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.tree import DecisionTreeClassifier
    from threadpoolctl import threadpool_limits

    from cba import CBALearner
    from experiments.section6 import Domain, parse_seeds, tv_distance

    threadpool_limits(1)
    domain = Domain("highway", teacher_kwargs=args.teacher_kwargs, driver=args.driver)
    sizes = (300, 500, 700, 1000, 1500, 2000)
    for seed in parse_seeds(args.seeds):
        env, driver = domain.make_env(), domain.make_driver(seed)
        obs, info = env.reset(seed=seed)
        X, T, V, y, action = [], [], [], [], 0
        while len(X) < max(sizes):
            if info["action_complete"]:
                action = int(driver(obs, info))
                X.append(np.asarray(obs, float))
                T.append(np.asarray(info["true_features"], float))
                cars = np.asarray(info["cars"], float).reshape(-1, 3)
                lane = info["lane"]
                closing = []
                for l in (lane - 1, lane, lane + 1):
                    c = cars[cars[:, 0] == l]
                    closing.append(float(c[np.argmin(np.abs(c[:, 1])), 2]) if len(c) else 0.0)
                V.append(closing)
                y.append(action)
            obs, _, term, trunc, info = env.step(action)
            if term or trunc:
                obs, info = env.reset()
        X, T, V, y = np.array(X), np.array(T), np.array(V), np.array(y)
        teacher = domain.evaluate(domain.make_driver(seed), 1000)
        teacher_set = domain.evaluate_segments(domain.make_driver(seed), 1000, args.segments)
        print(f"seed {seed}: teacher actions forward/left/right = {np.bincount(y, minlength=3) / len(y)}; "
              f"teacher on the segment: lanes {np.round(teacher['lane_preference'], 2).tolist()}, "
              f"{teacher['collision_percent']:.1f}% collisions; over {args.segments} further segments "
              f"{_segments_text(teacher_set)}")
        for name, F in (("noisy observation", X), ("noise-free features", T),
                        ("noise-free + closing speeds", np.c_[T, V])):
            F = (F - F.mean(0)) / np.where(F.std(0) > 0, F.std(0), 1)
            acc = cross_val_score(KNeighborsClassifier(5), F, y, cv=5).mean()
            bal = cross_val_score(KNeighborsClassifier(5), F, y, cv=5, scoring="balanced_accuracy").mean()
            print(f"  5-NN predicting the teacher's action from the {name}: accuracy {acc:.3f}, "
                  f"balanced accuracy {bal:.3f} (always-forward: {np.mean(y == 0):.3f} and 0.333)")
            tree = cross_val_score(DecisionTreeClassifier(random_state=0), F, y, cv=5,
                                   scoring="balanced_accuracy").mean()
            print(f"  a decision tree from the {name}: balanced accuracy {tree:.3f}")
        from cba.classifiers import CellGaussianMixtureClassifier, GaussianMixtureClassifier

        policy = args.policy
        if policy == "gmm-lane":
            policy = CellGaussianMixtureClassifier(discrete_features=(0,))
        elif policy == "gmm-uniform":
            policy = GaussianMixtureClassifier(class_prior="uniform")
        for n in sizes:
            learner = CBALearner(policy, method="tg", seed=seed).fit(X[:n], y[:n])
            ev = domain.evaluate(lambda o, i: learner.act(o), 1000)
            ev_set = domain.evaluate_segments(lambda o, i: learner.act_batch(np.stack(o)), 1000, args.segments,
                                              batched=True)
            print(f"  behavioural cloning on {n:4d} teacher-driven demos: {ev['collision_percent']:5.1f}% collisions, "
                  f"TV {tv_distance(ev['lane_preference'], teacher['lane_preference']):.2f}, "
                  f"lanes {np.round(ev['lane_preference'], 2).tolist()}; over {args.segments} further segments "
                  f"{_segments_text(ev_set)}, TV "
                  f"{tv_distance(ev_set['lane_preference'], teacher_set['lane_preference']):.2f}", flush=True)
    return 0


def _segments_text(r) -> str:
    return (f"{r['collision_percent']:.2f}% [{r['collision_ci95'][0]:.2f}, {r['collision_ci95'][1]:.2f}] "
            f"(worst {r['collision_max']:.1f}%)")


if __name__ == "__main__":
    sys.exit(main())
