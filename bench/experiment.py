"""Benchmark: wall time of one seed of ``cbatui experiment --method all`` (target: < 10 minutes on 2 cores).

Runs the experiment as the command does (default protocol, all methods, the CE_S sweep, worker
processes on every core) and prints the total wall time and, per run, its wall time, the share
spent in evaluations, its timesteps and demonstrations.

Usage:
    python bench/experiment.py [--seeds 0] [--method all] [--workers N] [--json FILE]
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
    args = parser.parse_args(argv)

    from wrappers.experiment import ExperimentConfig, format_summary, parse_methods, parse_seeds, run_experiment

    kw = {k: v for k, v in (("max_demos", args.max_demos), ("max_steps", args.max_steps)) if v is not None}
    config = ExperimentConfig(**kw)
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


if __name__ == "__main__":
    sys.exit(main())
