"""Run the experiment: one method and seed (`run_method`), or many in parallel (`run_experiment`).

One run follows section 6.1: the scripted teacher drives for ``initial_demos`` decisions (the
non-interactive start, the same for every method of a seed), the learner is fitted on them, and
then the method's simulated teacher (`experiments.section6.teachers`) takes part until its
stopping rule fires or a hard cap is hit. TG, CE_S, CE_M, CD and CBA run through
`wrappers.ConfidenceBasedAutonomy` (the wrapper the app and users run, and so `cba.Algorithm2`),
with the simulated teacher as the wrapper's teacher; DAgger and HG-DAgger, which are not CBA,
keep a small loop of their own. The policy is evaluated on the fixed evaluation segment
after the start, every ``eval_every`` demonstrations, and at the end.

Everything the report needs is counted as it happens: demonstrations by source, collisions
during training (timesteps in contact, and collision *events*: a contact that begins), teacher
context switches (a decision with teacher input after one without), the teacher's judgements,
and a timeline per 100 timesteps (Figure 9).

Example:
    >>> from experiments.section6 import Domain, ExperimentConfig
    >>> cfg = ExperimentConfig(initial_demos=40, eval_every=20, eval_steps=50, max_demos=80, max_steps=300)
    >>> run = run_method("cba", 0, cfg, domain=Domain("toy"))
    >>> sum(run["demonstrations"][k] for k in ("initial", "requested", "corrective", "teacher")) == run["demonstrations"]["total"]
    True
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time

import numpy as np

from cba import CBALearner
from wrappers import ConfidenceBasedAutonomy

from .domain import Domain
from .protocol import METHOD_NAMES, ExperimentConfig
from .teachers import MISTAKES, Judge, WrapperTeacher, make_teacher

__all__ = ["run_method", "run_teacher", "run_experiment", "tv_distance", "learner_options", "TIMELINE_INTERVAL",
           "SCHEMA"]

#: Timesteps per timeline bin (Figure 9 counts demonstrations per 100-timestep interval).
TIMELINE_INTERVAL = 100
#: The ``schema`` of the JSON that `run_experiment` returns.
SCHEMA = "cba-experiment/1"
_TIMELINE_KEYS = ("decisions", "initial", "requested", "corrective", "teacher", "collision_steps",
                  "collision_events")


def tv_distance(p, q) -> float:
    """Total-variation distance between two lane preferences: half the sum of absolute differences.

    Example:
        >>> tv_distance([0.5, 0.5, 0, 0, 0], [0, 0.5, 0.5, 0, 0])
        0.5
    """
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if p.shape != q.shape:
        raise ValueError(f"lane preferences differ in length: {p.shape} and {q.shape}")
    return float(0.5 * np.abs(p - q).sum())


def learner_policy(config):
    """The classifier the learners get: ``config.policy``'s name, or for ``class_prior`` other than
    the empirical one, the pooled GMM with that option.

    Example:
        >>> learner_policy(ExperimentConfig(class_prior="uniform")).class_prior
        'uniform'
    """
    if config.class_prior == "empirical":
        return config.policy
    from cba.classifiers import GaussianMixtureClassifier

    return GaussianMixtureClassifier(class_prior=config.class_prior)


def learner_options(method, config, threshold=None) -> dict:
    """The `CBALearner` options for ``method`` (DAgger and HG-DAgger learn like TG: they never ask).

    Example:
        >>> learner_options("ce_s", ExperimentConfig(), threshold=0.9)["confidence"]
        0.9
    """
    if method not in METHOD_NAMES:
        raise ValueError(f"unknown method {method!r}; expected one of {METHOD_NAMES}")
    # the paper's cadence: a retrain every retrain_every demonstrations, whatever repeats
    opts = dict(retrain_every=config.retrain_every, actions=3, retrain_on_repeat=False)
    if config.discrete_features:  # the lane cells are the mixture's; the distance stays the paper's
        opts.update(discrete_features=config.discrete_features, familiar_cells=False)
    if method == "ce_s":
        if threshold is None:
            raise ValueError("ce_s needs a fixed confidence threshold")
        opts.update(method="ce_s", confidence=float(threshold), distance_factor=config.distance_factor)
    elif method in ("ce_m", "cba"):
        opts.update(method=method, distance_factor=config.distance_factor, holdout=config.holdout,
                    confidence=config.confidence, confidence_weight=config.confidence_weight)
    elif method == "cd":
        opts.update(method="cd")
    else:
        opts.update(method="tg")
    return opts


class _Run:
    """One method and seed; the context a simulated teacher acts through."""

    def __init__(self, method, seed, config, domain, *, threshold=None, teacher_eval=None, progress=None,
                 record=None):
        self.record = record
        self.method, self.seed, self.config, self.domain = method, int(seed), config, domain
        self.threshold = threshold
        self.teacher_eval = teacher_eval
        self.progress = progress
        self.learner = CBALearner(learner_policy(config), seed=self.seed, **learner_options(method, config, threshold))
        self.evaluations = []
        self.timeline = {k: [] for k in _TIMELINE_KEYS}
        self.global_step = 0
        self.steps = 0  # interactive training timesteps
        self.decisions = 0
        self.phase = "initial"
        self.collisions = {"initial": [0, 0], "training": [0, 0]}  # [events, steps in contact]
        self._in_contact = False
        self._interacted = False
        self._prev_interacted = False
        self.quiet = 0
        self.context_switches = 0
        self.teacher_decisions = 0
        self.best_score = math.inf
        self.stale = 0
        self.eval_time = 0.0
        self.training_lanes = [0] * 5
        self.stats = {}
        self.next_eval = config.initial_demos + config.eval_every
        self._decision_open = False  # a training decision is counted and not yet closed

    # -- what teachers call ---------------------------------------------------------------

    def demonstrate(self, state, action, source):
        self.learner.demonstrate(state, int(action), source=source)
        self._after_demo(source)

    def correct(self, action):
        self.learner.correct(int(action))
        self._after_demo("corrective")

    def _after_demo(self, source):
        self._interacted = True
        self._tick(source)
        if len(self.learner.demonstrations) >= self.next_eval:
            self.next_eval += self.config.eval_every
            self._evaluate()

    def note(self, key, n=1):
        """Count something a teacher wants reported (e.g. why the agent asked)."""
        self.stats[key] = self.stats.get(key, 0) + n

    # -- bookkeeping ----------------------------------------------------------------------

    def _tick(self, key, n=1):
        i = self.global_step // TIMELINE_INTERVAL
        row = self.timeline[key]
        while len(row) <= i:
            row.append(0)
        row[i] += n

    def _step(self, action):
        obs, _, term, trunc, info = self.env.step(int(action))
        self._account(obs, term, trunc, info, reset=self.env.reset)

    def _account(self, obs, term, trunc, info, *, reset):
        """Count one env step: collisions, lanes, the timeline; reset when the episode ended."""
        hit = bool(info.get("collision", False))
        c = self.collisions[self.phase]
        if hit:
            c[1] += 1
            self._tick("collision_steps")
            if not self._in_contact:
                c[0] += 1
                self._tick("collision_events")
        self._in_contact = hit
        self.global_step += 1
        if self.phase == "training":
            lane = info.get("lane")
            if lane is not None and 0 <= int(lane) < len(self.training_lanes):
                self.training_lanes[int(lane)] += 1
            self.steps += 1
            if self.steps % 250 == 0:
                self._report()
        if term or trunc:
            obs, info = reset()
            self._in_contact = False
        self.obs, self.info = obs, info

    def _close_decision(self):
        if self._interacted:
            self.teacher_decisions += 1
            self.quiet = 0
            if not self._prev_interacted:
                self.context_switches += 1
        else:
            self.quiet += 1
        self._prev_interacted, self._interacted = self._interacted, False

    def _evaluate(self):
        t0 = time.perf_counter()
        learner = self.learner
        ev = self.domain.evaluate(lambda obs, info: learner.act(obs), self.config.eval_steps)
        self.eval_time += time.perf_counter() - t0
        rec = {"demonstrations": len(learner.demonstrations), "trained_on": learner.trained_on, "step": self.steps,
               "decision": self.decisions, "counts": learner.demonstration_counts(),
               "lane_preference": [float(x) for x in ev["lane_preference"]],
               "collision_percent": float(ev["collision_percent"]),
               "components": learner.model_info["components"]}
        rec["tv_distance"] = tv_distance(rec["lane_preference"], self.teacher_eval["lane_preference"])
        rec["score"] = rec["collision_percent"] + 100.0 * rec["tv_distance"]
        if rec["score"] < self.best_score - 1e-9:
            self.best_score, self.stale = rec["score"], 0
        else:
            self.stale += 1
        self.evaluations.append(rec)
        self._report()

    def _report(self, done=False):
        if self.progress is not None:
            self.progress({"method": self.method, "seed": self.seed, "threshold": self.threshold,
                           "demonstrations": len(self.learner.demonstrations), "steps": self.steps, "done": done})

    def _stop_reason(self, rules):
        cfg = self.config
        if len(self.learner.demonstrations) >= cfg.max_demos:
            return "max_demos"
        if self.steps >= cfg.max_steps:
            return "max_steps"
        if "quiet" in rules and self.quiet >= cfg.quiet_decisions:
            return "quiet"
        if "plateau" in rules and self.stale >= cfg.patience:
            return "plateau"
        return None

    # -- the run --------------------------------------------------------------------------

    def _start_training(self, judge):
        self._evaluate()
        self.phase = "training"
        judge.counts = {k: 0 for k in MISTAKES}

    def _through_the_wrapper(self, judge, teacher):
        """TG, CE_S, CE_M, CD, CBA: every time step is `ConfidenceBasedAutonomy.step` (and so
        `cba.Algorithm2.step`), with the simulated teacher as the wrapper's teacher."""
        cfg, learner = self.config, self.learner
        w = ConfidenceBasedAutonomy(self.env, teacher, learner=learner, initial_demos=cfg.initial_demos,
                                    record=self.record,
                                    record_header={"made_by": f"cbatui experiment: simulated teacher ({self.method})"})
        self._wrapper = w
        self.obs, self.info = w.reset(seed=self.seed)
        stopped = None
        while stopped is None:
            key = None
            at_decision = bool(self.info["action_complete"])
            if at_decision:
                if self.phase == "training":
                    stopped = self._next_decision(teacher.stop_rules)
                    if stopped:
                        break
                self._tick("decisions")
                key = teacher.see(self.obs, self.info)
            n = len(learner.demonstrations)
            obs, _, term, trunc, info = w.step(key)
            cba = info["cba"]
            if at_decision and cba["action"] is not None:
                judge.executed(cba["action"])
            if cba["asked"] and cba["counted_as"] == "requested":
                self._note_request(cba["decision"], teacher.teacher_action)
            for demo in learner.demonstrations[n:]:
                if demo.source == "initial":
                    self._tick("initial")
                else:
                    self._after_demo(demo.source)
            self._account(obs, term, trunc, info, reset=w.reset)
            if self.phase == "initial" and not w.in_initial_phase:
                self._start_training(judge)
            elif not self.info["action_complete"]:
                stopped = self._stop_reason(())
        return stopped

    def _next_decision(self, rules):
        """A decision point of the training phase: close the previous decision (if one is open),
        check the stopping rules, and open the next one. Returns the stop reason, or None."""
        if self._decision_open:
            self._close_decision()
            self._decision_open = False
            stopped = self._stop_reason(rules)
            if stopped:
                return stopped
        self._decision_open = True
        self.decisions += 1
        return None

    def _note_request(self, decision, teacher_action):
        """Why the agent asked (low confidence, unfamiliar state), and whether it was already right."""
        if not decision.confident:
            self.note("requests_low_confidence")
        if not decision.familiar:
            self.note("requests_unfamiliar")
        if decision.action is not None and decision.action == teacher_action:
            self.note("requests_agent_already_right")

    def _baseline(self, judge, teacher):
        """DAgger and HG-DAgger (not CBA): their own loop over the env and the learner."""
        cfg = self.config
        self.obs, self.info = self.env.reset(seed=self.seed)
        states, actions, action = [], [], 0
        while len(states) < cfg.initial_demos:
            if self.info["action_complete"]:
                action = judge.teacher_action(self.obs, self.info)
                judge.executed(action)
                states.append(np.asarray(self.obs, dtype=float))
                actions.append(action)
                self._tick("decisions")
                self._tick("initial")
            self._step(action)
        self.learner.fit(states, actions)
        self._start_training(judge)
        stopped = None
        while stopped is None:
            if self.info["action_complete"]:
                stopped = self._next_decision(teacher.stop_rules)
                if stopped:
                    break
                self._tick("decisions")
                teacher_action = judge.teacher_action(self.obs, self.info)
                action = teacher.decide(self, self.obs, self.info, teacher_action)
                judge.executed(action)
            self._step(action)
            if not self.info["action_complete"]:
                stopped = self._stop_reason(())
        return stopped

    def run(self) -> dict:
        t0, c0 = time.perf_counter(), time.process_time()
        cfg = self.config
        if self.teacher_eval is None:
            self.teacher_eval = run_teacher(self.seed, cfg, domain=self.domain)["evaluation"]
        self.env = self.domain.make_env()
        judge = Judge(self.domain.make_driver(self.seed), lane_patience=cfg.lane_patience,
                      oscillation_window=cfg.oscillation_window)
        teacher = make_teacher(self.method, judge, cfg, np.random.default_rng([self.seed, 7]))
        if isinstance(teacher, WrapperTeacher):
            stopped = self._through_the_wrapper(judge, teacher)
        else:
            stopped = self._baseline(judge, teacher)
        if self._decision_open:
            self._close_decision()
        if self.evaluations[-1]["demonstrations"] != len(self.learner.demonstrations) or \
                self.evaluations[-1]["trained_on"] != self.learner.trained_on:
            if self.learner.trained_on != len(self.learner.demonstrations):
                self.learner.retrain()
            self._evaluate()
        final_segments = None
        if cfg.eval_segments:
            t_eval, learner = time.perf_counter(), self.learner
            final_segments = self.domain.evaluate_segments(lambda obs, infos: learner.act_batch(np.stack(obs)),
                                                           cfg.eval_steps, cfg.eval_segments, batched=True)
            self.eval_time += time.perf_counter() - t_eval
        counts = self.learner.demonstration_counts()
        last = {k: 0 for k in counts}
        for d in self.learner.demonstrations[-TIMELINE_INTERVAL:]:
            last[d.source] += 1
        final = self.evaluations[-1]
        out = {
            "method": self.method, "seed": self.seed, "threshold": self.threshold,
            "demonstrations": {"total": len(self.learner.demonstrations), **counts},
            "last_100_demonstrations": last,
            "final": {k: final[k] for k in ("demonstrations", "lane_preference", "collision_percent", "tv_distance",
                                             "score")},
            "final_segments": final_segments,
            "teacher": {"lane_preference": list(self.teacher_eval["lane_preference"]),
                        "collision_percent": float(self.teacher_eval["collision_percent"])},
            "training": {
                "steps": self.steps, "decisions": self.decisions,
                "collisions": self.collisions["training"][0], "collision_steps": self.collisions["training"][1],
                "context_switches": self.context_switches, "teacher_decisions": self.teacher_decisions,
                "mistakes_seen": dict(judge.counts),
                "takeovers": getattr(teacher, "takeovers", None),
                "lane_preference": [n / max(1, self.steps) for n in self.training_lanes],
                **self.stats,
            },
            "initial": {"steps": self.global_step - self.steps, "collisions": self.collisions["initial"][0],
                        "collision_steps": self.collisions["initial"][1]},
            "stopped": stopped, "cap_hit": stopped in ("max_demos", "max_steps"),
            "evaluations": self.evaluations,
            "timeline": {"interval": TIMELINE_INTERVAL, "initial_steps": self.global_step - self.steps,
                         **{k: v + [0] * (math.ceil(self.global_step / TIMELINE_INTERVAL) - len(v))
                            for k, v in self.timeline.items()}},
            "wall_time_s": time.perf_counter() - t0, "cpu_time_s": time.process_time() - c0,
            "eval_time_s": self.eval_time,
        }
        wrapper = getattr(self, "_wrapper", None)
        if wrapper is not None:
            wrapper.close()  # the recording, then the env
        elif hasattr(self.env, "close"):
            self.env.close()
        self._report(done=True)
        return out


def run_method(method, seed, config=None, *, domain=None, threshold=None, teacher_eval=None, progress=None,
               record=None) -> dict:
    """Run one method for one seed; returns a JSON-ready dict (see the module docstring).

    Args:
        method: one of `METHOD_NAMES`.
        seed: seeds the training traffic, the teacher, the learner and DAgger's mixing.
        config: an `ExperimentConfig` (the paper's protocol by default).
        domain: a `Domain` (the paper's highway by default).
        threshold: CE_S's fixed confidence threshold (required for ``ce_s``).
        teacher_eval: the teacher's own evaluation (`run_teacher`); computed when None.
        progress: called with a small dict now and then (and at every evaluation).
        record: a path for a recording of the run (TG, CE_S, CE_M, CD and CBA, which run through
            the wrapper; DAgger and HG-DAgger do not record); None: no recording.
    """
    config = config or ExperimentConfig()
    domain = domain or Domain("highway", config.env_kwargs, config.teacher_kwargs, config.driver)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return _Run(method, seed, config, domain, threshold=threshold, teacher_eval=teacher_eval,
                progress=progress, record=record).run()


def run_teacher(seed, config=None, *, domain=None) -> dict:
    """The scripted teacher's own evaluation on the fixed segment: the teacher bar of Figure 8.

    Example:
        >>> r = run_teacher(0, ExperimentConfig(eval_steps=100), domain=Domain("toy"))
        >>> round(sum(r["evaluation"]["lane_preference"]), 6)
        1.0
    """
    config = config or ExperimentConfig()
    domain = domain or Domain("highway", config.env_kwargs, config.teacher_kwargs, config.driver)
    t0 = time.perf_counter()
    driver = domain.make_driver(seed)
    ev = domain.evaluate(driver, config.eval_steps)
    ev = {"lane_preference": [float(x) for x in ev["lane_preference"]],
          "collision_percent": float(ev["collision_percent"])}
    out = {"seed": int(seed), "evaluation": ev}
    if config.eval_segments:
        out["segments"] = domain.evaluate_segments(domain.make_driver(seed), config.eval_steps, config.eval_segments)
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def _jobs(methods, seeds, config):
    out = []
    for seed in seeds:
        for m in methods:
            if m == "ce_s":
                out.extend(("ce_s", seed, t) for t in config.ce_s_thresholds)
            else:
                out.append((m, seed, None))
    return out


def _label(method, seed, threshold):
    return f"{method}{'' if threshold is None else f'@{threshold:g}'}/s{seed}"


def _record_path(record_dir, method, seed, threshold):
    if record_dir is None or method in ("dagger", "hg-dagger"):
        return None
    return str(os.path.join(record_dir, record_name(method, seed, threshold)))


def _worker(kind, args, config, domain, queue):
    # One BLAS thread per process: the processes already fill the cores.
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        if kind == "teacher":
            return run_teacher(args[0], config, domain=domain)
        method, seed, threshold, teacher_eval, record = args
        progress = None if queue is None else queue.put
        return run_method(method, seed, config, domain=domain, threshold=threshold, teacher_eval=teacher_eval,
                          progress=progress, record=record)


def code_version() -> dict:
    """The git commit of the code that ran, and whether the algorithm, the wrappers, the harness or its
    command line had local changes."""
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
        dirty = subprocess.run(["git", "status", "--porcelain", "cba", "wrappers", "experiments/section6",
                                "cbatui/cmd_experiment.py"],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(dirty)}


def machine_info() -> dict:
    """Where a run happened: platform, Python, processor count."""
    return {"platform": platform.platform(), "python": sys.version.split()[0], "processor": platform.processor(),
            "cpus": os.cpu_count()}


def record_name(method, seed, threshold=None) -> str:
    """The recording's file name of a run in ``record_dir`` (`run_experiment`).

    Example:
        >>> record_name("ce_s", 2, 0.9), record_name("cba", 0)
        ('ce_s@0.9-s2.jsonl', 'cba-s0.jsonl')
    """
    return f"{method}{'' if threshold is None else f'@{threshold:g}'}-s{seed}.jsonl"


def run_experiment(methods, seeds, config=None, *, domain=None, workers=None, progress=None,
                   record_dir=None) -> dict:
    """Run every method for every seed (CE_S once per swept threshold), in parallel processes.

    Args:
        methods: method names (see `parse_methods`).
        seeds: seeds (see `parse_seeds`).
        config: an `ExperimentConfig`.
        domain: a `Domain` (the highway by default).
        workers: processes (default: all cores); 1 runs everything in this process.
        progress: called with ``{"done", "total", "running": {label: snapshot}}`` as runs advance.
        record_dir: a folder for one recording per run of TG, CE_S, CE_M, CD and CBA
            (`record_name`; what ``cbatui experiment --export`` turns into datasets).

    Returns:
        A JSON-ready dict: ``schema``, ``config``, ``domain``, ``machine``, ``teacher`` (per seed),
        ``runs`` (one per method, seed and threshold) and ``summary`` (see `summarize`).
    """
    from .summary import summarize

    config = config or ExperimentConfig()
    domain = domain or Domain("highway", config.env_kwargs, config.teacher_kwargs, config.driver)
    methods, seeds = list(methods), [int(s) for s in seeds]
    bad = [m for m in methods if m not in METHOD_NAMES]
    if bad or not methods:
        raise ValueError(f"unknown method(s) {bad or methods}; expected some of {METHOD_NAMES}")
    if not seeds:
        raise ValueError("run_experiment needs at least one seed")
    workers = max(1, int(workers or os.cpu_count() or 1))
    jobs = _jobs(methods, seeds, config)
    code = code_version()  # before the runs: the code the workers import is the code at start
    t0 = time.perf_counter()
    state = {"done": 0, "total": len(jobs) + len(seeds), "running": {}}

    def note(snap):
        label = _label(snap["method"], snap["seed"], snap["threshold"])
        if snap.get("done"):
            state["running"].pop(label, None)
        else:
            state["running"][label] = snap
        if progress is not None:
            progress(state)

    teachers, runs = {}, []
    if workers == 1:
        for s in seeds:
            teachers[s] = _worker("teacher", (s,), config, domain, None)
            state["done"] += 1
        for m, s, th in jobs:
            runs.append(run_method(m, s, config, domain=domain, threshold=th,
                                   teacher_eval=teachers[s]["evaluation"], progress=note,
                                   record=_record_path(record_dir, m, s, th)))
            state["done"] += 1
            if progress is not None:
                progress(state)
    else:
        import multiprocessing
        import queue as queue_mod
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        with multiprocessing.Manager() as manager, ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            q = manager.Queue()

            def drain():
                while True:
                    try:
                        note(q.get_nowait())
                    except queue_mod.Empty:
                        return

            futs = {pool.submit(_worker, "teacher", (s,), config, domain, None): s for s in seeds}
            for f in futs:
                teachers[futs[f]] = f.result()
                state["done"] += 1
            pending = {pool.submit(_worker, "run", (m, s, th, teachers[s]["evaluation"],
                                                    _record_path(record_dir, m, s, th)), config, domain, q): i
                       for i, (m, s, th) in enumerate(jobs)}
            results = [None] * len(jobs)
            while pending:
                done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                drain()
                for f in done:
                    results[pending.pop(f)] = f.result()
                    state["done"] += 1
                if progress is not None:
                    progress(state)
            drain()
            runs = results
    out = {"schema": SCHEMA, "config": config.to_dict(),
           "domain": {"name": domain.name, "env_kwargs": domain.env_kwargs, "teacher_kwargs": domain.teacher_kwargs,
                      "driver": domain.driver},
           "methods": methods, "seeds": seeds, "machine": machine_info(), "code": code, "workers": workers,
           "teacher": [teachers[s] for s in seeds], "runs": runs}
    out["summary"] = summarize(out)
    out["wall_time_s"] = time.perf_counter() - t0
    return out
