"""`cbatui experiment`: reproduce the paper's experiment (section 6) headlessly with a scripted teacher.

Runs the chosen methods (tg, ce_s, ce_m, cd, cba, and the baselines dagger, hg-dagger) for each
seed in parallel processes, prints a compact summary, and optionally writes every number to
``--json`` and Figures 8 and 9 to ``--plots``. The harness is `experiments.section6`; this module
only parses options and prints.

Example:
    cbatui experiment --method all --seeds 0-4 --json results.json --plots figures/
    cbatui experiment --method cba --max-demos 400 --eval-steps 200      # a quick look
"""

from __future__ import annotations

import os
import re
import shlex
import sys
import time

from cbatui.cli import POLICIES as _POLICIES  # the names, without importing cba

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    parser.add_argument("--method", default="all",
                        help="tg, ce_s, ce_m, cd, cba, dagger, hg-dagger, a comma list, or all (default)")
    parser.add_argument("--seeds", default="0", help="seeds, e.g. 0, 0-4 or 0,2,5 (default 0)")
    parser.add_argument("--json", metavar="FILE", help="write every number (each evaluation included) to FILE")
    parser.add_argument("--plots", metavar="DIR", help="write Figure 8 and Figure 9 as PNG files into DIR")
    parser.add_argument("--export", metavar="DIR",
                        help="record each run of tg, ce_s, ce_m, cd and cba and write it as a Minari dataset in DIR "
                             "(cba/highway-<method>-s<seed>-v0, cba/highway-ahead-... with --features ahead; needs "
                             "minari: pip install -e '.[minari]'; DAgger runs do not record)")
    parser.add_argument("--policy", default="gmm", choices=_POLICIES, help="the classifier (default gmm, the paper's)")
    parser.add_argument("--class-prior", default="empirical", choices=("empirical", "uniform"),
                        help="with gmm: the posterior's class priors, the classes' shares of the demonstrations "
                             "(default, the paper's) or uniform (equal: a rare action is not outvoted by numbers)")
    parser.add_argument("--discrete-features", default="", metavar="COLS",
                        help="state columns the learner treats as discrete, e.g. 0 (the lane: with gmm, one mixture "
                             "per lane and action); default none")
    parser.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    g = parser.add_argument_group("protocol (defaults are the paper's or documented in ExperimentConfig)")
    g.add_argument("--initial-demos", type=int, default=300, help="non-interactive start (default 300)")
    g.add_argument("--eval-every", type=int, default=100, help="evaluate every N demonstrations (default 100)")
    g.add_argument("--eval-steps", type=int, default=1000, help="timesteps per evaluation (default 1000)")
    g.add_argument("--max-demos", type=int, default=2000, help="hard cap on demonstrations per run (default 2000)")
    g.add_argument("--max-steps", type=int, default=30000,
                   help="hard cap on interactive training timesteps per run (default 30000)")
    g.add_argument("--quiet-decisions", type=int, default=500,
                   help="stop after this many decisions without a request/correction/takeover (default 500)")
    g.add_argument("--patience", type=int, default=3,
                   help="TG and DAgger stop after this many evaluations without improvement (default 3)")
    g.add_argument("--ce-s-thresholds", default="0.8,0.9,0.95,0.99",
                   help="CE_S's fixed thresholds to sweep; the best is reported (default 0.8,0.9,0.95,0.99)")
    g.add_argument("--distance-factor", type=float, default=3.0,
                   help="the distance test's factor x the mean nearest-neighbour distance (default 3, the paper's; "
                        "the learner's own default for the forests is 10)")
    g.add_argument("--holdout", default="0.25",
                   help="how CE_M's and CBA's thresholds are set: the share of demonstrations held out from a "
                        "second classifier (default 0.25), or out-of-bag (the forests: each demonstration judged "
                        "by the trees that did not see it)")
    g.add_argument("--confidence", default="multiple",
                   help="CE_M's and CBA's threshold rule: multiple (the paper's mean per boundary, default), "
                        "multiple-net (where the held-out mistakes outnumber the right actions), multiple-median, ...")
    g.add_argument("--confidence-weight", type=float, default=1.0,
                   help="with --confidence multiple-net: what a mistake caught counts against a needless request "
                        "(default 1)")
    g.add_argument("--teacher-inconsistency", type=float, default=0.0,
                   help="chance the scripted teacher picks among equally good actions at random (default 0)")
    g.add_argument("--driver", default=None, choices=("feature", "planner"),
                   help="the highway's scripted teacher: feature (FeatureDriver, a function of the noise-free "
                        "state; default) or planner (ScriptedDriver, plans over every car and their speeds)")
    # `wrappers.HIGHWAY_FEATURES`, spelled out: the command line is built before anything is imported
    g.add_argument("--features", default="nearest", choices=("nearest", "ahead"),
                   help="the highway's distance features: nearest (the paper's: the car nearest by absolute "
                        "distance, ahead or behind; default) or ahead (the nearest not wholly behind the agent)")
    g.add_argument("--domain", default="highway", choices=("highway", "toy"),
                   help="highway (the paper's road, default) or toy (a tiny stand-in for tests)")
    parser.add_argument("--no-progress", action="store_true", help="no progress line on stderr")


def _holdout(text):
    """A share as a number, anything else as given (ExperimentConfig names what it accepts)."""
    try:
        return float(text)
    except ValueError:
        return text


def _config(args):
    from cbatui.cli import CLIError
    from experiments.section6 import ExperimentConfig

    try:
        thresholds = tuple(float(t) for t in str(args.ce_s_thresholds).split(",") if t.strip())
    except ValueError:
        raise CLIError(f"--ce-s-thresholds must be numbers separated by commas, got {args.ce_s_thresholds!r}") from None
    teacher = {"inconsistency": args.teacher_inconsistency} if args.teacher_inconsistency else {}
    try:
        discrete = tuple(int(c) for c in str(args.discrete_features or "").split(",") if c.strip())
    except ValueError:
        raise CLIError(f"--discrete-features must be column numbers separated by commas, got "
                       f"{args.discrete_features!r}") from None
    features = getattr(args, "features", "nearest")
    if features != "nearest" and getattr(args, "domain", "highway") != "highway":
        raise CLIError("--features is the highway's setting; the toy road has no such option")
    env = {"features": features} if features != "nearest" else {}
    try:
        return ExperimentConfig(policy=args.policy, env_kwargs=env, initial_demos=args.initial_demos,
                                eval_every=args.eval_every, eval_steps=args.eval_steps, max_demos=args.max_demos,
                                max_steps=args.max_steps, quiet_decisions=args.quiet_decisions, patience=args.patience,
                                ce_s_thresholds=thresholds, teacher_kwargs=teacher, discrete_features=discrete,
                                class_prior=getattr(args, "class_prior", "empirical"),
                                distance_factor=getattr(args, "distance_factor", 3.0),
                                holdout=_holdout(getattr(args, "holdout", "0.25")),
                                confidence=getattr(args, "confidence", "multiple"),
                                confidence_weight=getattr(args, "confidence_weight", 1.0),
                                driver=getattr(args, "driver", None) or "feature")
    except (ValueError, TypeError) as e:  # the config's own check, said in the command line's words
        def option(m):
            name = m.group(1)
            return "--" + name.replace("_", "-") if hasattr(args, name) else name

        message = str(e).removeprefix("ExperimentConfig: ")
        raise CLIError(re.sub(r"ExperimentConfig\.(\w+)", option, message)) from None


class _Progress:
    """One status line on stderr (rewritten in place on a terminal, a line per finished run otherwise)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.last_done = -1
        self.last_print = 0.0

    def __call__(self, state):
        now = time.perf_counter()
        done, total = state["done"], state["total"]
        running = " | ".join(f"{k} {s['demonstrations']}d {s['steps']}st" for k, s in sorted(state["running"].items()))
        width = 30
        filled = int(width * done / max(1, total))
        line = f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs {now - self.t0:5.0f}s  {running}"
        if self.tty:
            if now - self.last_print > 0.2 or done != self.last_done:
                cols = _columns()
                self.stream.write("\r" + line[:cols - 1].ljust(cols - 1))
                self.stream.flush()
                self.last_print = now
        elif done != self.last_done:
            self.stream.write(line[:200] + "\n")
            self.stream.flush()
        self.last_done = done

    def close(self):
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _columns():
    try:
        return os.get_terminal_size(sys.stderr.fileno()).columns
    except OSError:
        return 120


def _command(args) -> str:
    """The command line that reproduces this run (every protocol option spelled out)."""
    parts = ["cbatui", "experiment"]
    for key in ("method", "seeds", "policy", "class_prior", "discrete_features", "initial_demos", "eval_every", "eval_steps", "max_demos", "max_steps",
                "quiet_decisions", "patience", "ce_s_thresholds", "distance_factor", "holdout", "confidence", "confidence_weight", "teacher_inconsistency", "driver", "features", "domain",
                "workers", "json", "plots"):
        value = getattr(args, key, None)
        if value is not None and value != "":
            parts += ["--" + key.replace("_", "-"), str(value)]
    return " ".join(shlex.quote(p) for p in parts)


def _check_output(path):
    """--json is checked before the run (which takes minutes): a folder, a missing or read-only
    folder, or a full device is a one-line error now."""
    from wrappers.recording import check_writable
    from cbatui.cli import CLIError

    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):  # made now: a folder that cannot be made is found before the run
        existing = _nearest_existing(parent)
        if not os.path.isdir(existing):
            raise CLIError(f"--json: cannot write the results to {path}: {existing} is a file, not a folder")
        try:
            os.makedirs(parent)
        except OSError as e:
            raise CLIError(f"--json: cannot make the folder {parent}: {e.strerror or e}") from None
    if os.path.isdir(path):
        raise CLIError(f"--json: {path} is a folder; give a file name")
    if os.path.isfile(path) and os.path.getsize(path) > 0:
        if not os.access(path, os.W_OK):
            raise CLIError(f"--json: {path} is not writable")
        if not _is_results(path):
            raise CLIError(f"--json: {path} exists and is not the results of a cbatui experiment; "
                           f"choose another name (results are replaced, other files never)")
        return  # an existing results file is replaced at the end
    try:
        check_writable(path, "results")
    except ValueError as e:
        raise CLIError(f"--json: {e}") from None


def _nearest_existing(path):
    """The nearest part of ``path`` (absolute) that exists: where a folder for it would be made."""
    existing = os.path.abspath(path)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    return existing


def _is_results(path):
    """Whether ``path`` holds what ``--json`` writes (an object with the run's config and runs)."""
    import json

    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and isinstance(data.get("runs"), list) and isinstance(data.get("config"), dict)


def _check_plots(folder):
    """--plots is checked before the run: it must be a folder, or a path one can be made at."""
    from cbatui.cli import CLIError
    from wrappers.recording import check_writable

    if os.path.exists(folder) and not os.path.isdir(folder):
        raise CLIError(f"--plots: {folder} is a file; give a folder for the figures")
    try:  # made now: a folder that cannot be made is found before the run
        os.makedirs(folder, exist_ok=True)
        check_writable(os.path.join(folder, ".cbatui-probe"), "figures")
    except (OSError, ValueError) as e:
        raise CLIError(f"--plots: cannot write the figures into {folder}: {getattr(e, 'strerror', None) or e}") from None


def _check_export(folder, domain, methods):
    from cbatui.cli import CLIError

    if all(m in ("dagger", "hg-dagger") for m in methods):
        raise CLIError("--export records tg, ce_s, ce_m, cd and cba runs; DAgger runs do not record")
    if domain != "highway":
        raise CLIError("--export needs the highway domain (the toy road is not a registered env a dataset can name)")
    try:
        import minari  # noqa: F401
    except ImportError:
        from wrappers.export import MINARI_INSTALL

        raise CLIError(f"--export needs minari: {MINARI_INSTALL}") from None
    recordings = os.path.join(folder, "recordings")
    if os.path.isdir(recordings) and os.listdir(recordings):
        raise CLIError(f"--export: {recordings} already holds recordings; choose another folder")
    datasets = os.path.join(folder, "cba")  # where the datasets cba/<name> go: never replaced
    if os.path.isdir(datasets) and os.listdir(datasets):
        raise CLIError(f"--export: {datasets} already holds datasets; choose another folder")
    try:
        os.makedirs(recordings, exist_ok=True)
    except OSError as e:
        raise CLIError(f"--export: cannot make the folder {recordings}: {e.strerror or e}") from None


def _export(result, folder):
    from experiments.section6.runner import record_name
    from wrappers.export import export_minari

    for run in result["runs"]:
        if run["method"] in ("dagger", "hg-dagger"):
            continue
        path = os.path.join(folder, "recordings", record_name(run["method"], run["seed"], run["threshold"]))
        th = "" if run["threshold"] is None else f"-t{run['threshold']:g}".replace(".", "")
        road = "highway" + ("-ahead" if (result["config"].get("env_kwargs") or {}).get("features") == "ahead" else "")
        dataset_id = f"cba/{road}-{run['method'].replace('_', '')}{th}-s{run['seed']}-v0"
        target = export_minari([path], dataset_id, to=folder, overwrite=False,
                               description=f"cbatui experiment, {run['method']}, seed {run['seed']}")
        print(f"wrote dataset {dataset_id} to {target}")


def _write_results(result, path):
    """--json's file; if it cannot be written after all, the results go to a file of their own in
    the temporary folder, whose path the error names (a run of minutes is never lost)."""
    import json
    import tempfile

    from cbatui.cli import CLIError

    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w") as f:
            json.dump(result, f)
    except OSError as e:
        fd, kept = tempfile.mkstemp(prefix="cbatui-experiment-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(result, f)
        raise CLIError(f"--json: cannot write {path}: {e.strerror or e}; the results are in {kept}") from None
    print(f"wrote {path}")


def run(args) -> int:
    import json

    from cbatui.cli import CLIError
    from experiments.section6 import Domain, format_summary, parse_methods, parse_seeds, run_experiment

    methods = parse_methods(args.method)
    seeds = parse_seeds(args.seeds)
    config = _config(args)
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    export = getattr(args, "export", None)
    for flag, value in (("--json", args.json), ("--plots", args.plots), ("--export", export)):
        if value is not None and not value.strip():
            raise CLIError(f"{flag} needs a {'file' if flag == '--json' else 'folder'} name, got an empty one")
    if args.json:
        _check_output(args.json)
    if args.plots:
        _check_plots(args.plots)
    if export is not None:
        _check_export(export, args.domain, methods)
    domain = Domain(args.domain, config.env_kwargs, config.teacher_kwargs, args.driver or "")
    progress = None if args.no_progress else _Progress()
    try:
        result = run_experiment(methods, seeds, config, domain=domain, workers=args.workers, progress=progress,
                                record_dir=None if export is None else os.path.join(export, "recordings"))
    finally:
        if progress is not None:
            progress.close()
    result["command"] = _command(args)
    print(format_summary(result))
    print(f"wall time {result['wall_time_s']:.0f} s on {result['machine']['cpus']} cores, "
          f"{result['workers']} worker processes")
    if args.json:
        _write_results(result, args.json)
    if export is not None:
        _export(result, export)
    if args.plots:
        from experiments.section6.figures import make_figures

        for path in make_figures(result, args.plots):
            print(f"wrote {path}")
    return 0
