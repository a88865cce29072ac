"""Benchmark: teacher labels until the learned policy alone reaches expert level, on several tasks.

On each task (`TASKS`: CartPole-v1, MountainCar-v0, Acrobot-v1, FrozenLake-v1 without slipping,
and the paper's highway) and for each method (`METHODS`), a scripted expert teaches a learner with
the same classifier until the policy alone (``learner.act``, never asking) reaches `LEVEL` (95%) of
the expert's own mean return, or the label budget (or the step cap) runs out:

- ``bc``: behavioural cloning: the expert drives and labels every decision;
- ``dagger``: DAgger (`experiments.section6.teachers.DAggerTeacher`): every visited state is
  labelled; the expert's action runs with probability beta = 0.5^k after k x 100 labels;
- ``hg-dagger``: HG-DAgger (`HGDAggerTeacher` with ``takeover="mistake"``): the expert takes over
  before a mistaken action of the agent runs and drives (labelling) until the agent agrees again;
- ``ce_m``, ``cd``, ``cba``: through `wrappers.ConfidenceBasedAutonomy` with the defaults of the
  wrapper and of `cba.CBALearner` (no initial demonstrations), taught by the experiment's
  simulated teachers (`experiments.section6.make_teacher`): answer requests (ce_m, cba), correct
  mistaken autonomous actions (cd, cba).

DAgger and HG-DAgger start from ``retrain_every`` (10) expert-driven labels, their first model.
Every teacher answer that becomes a demonstration is a label (requests, corrections, DAgger's and
HG-DAgger's labels, the start). A mistake is an executed action of the agent that the expert would
not take (`wrappers.teachers.is_mistake`). The learned policy is evaluated whenever a new model is
in force and ``eval_every`` more labels have arrived: on 20 seeded episodes (seeds 10000-10019,
never used in training; the mean return), on the highway with `wrappers.highway.evaluate_segments`
(10 fixed segments of 1000 steps). The highway has no return to speak of (its reward only counts
collisions), so its "return" is the experiment's score turned round: 100 - (collision % + 100 x
the total-variation distance of the lane preference to the teacher's), 100 - its collision % for
the teacher. "Expert level" is a mean return of at least the expert's minus 5% of its magnitude
(95% of it for a positive return; for MountainCar's and Acrobot's negative returns, 5% more steps).
``--tasks highway-ahead`` (`EXTRA_TASKS`, not part of ``all``) is the highway with its distance
features ahead (``features="ahead"``, not the paper's), teacher and segments included; ``--tasks
taxi`` (also extra: the trees on its 500 one-hot columns retrain slowly) is Taxi-v4 with
`wrappers.teachers.TaxiExpert`.

Run on 2 worker processes by default (one BLAS thread each). The table gives, per task and method
over the seeds, how many runs reached expert level, the labels they needed (mean +- standard
deviation over those runs), the return at the end (mean +- sd), the agent's mistakes during
training and the wall time per run. ``--json`` prints the rows (and the summary) as JSON instead.

Usage:
    python bench/tasks.py [--tasks all] [--methods all] [--seeds 0-4] [--workers 2] [--quick]
                          [--json] [--out FILE.json] [--plot FILE.png]
                          [--profile defaults|extra-trees|proposed|paper|forest] [--option KEY=VALUE ...]
                          [--policy SPEC] [--level 0.95] [--noise-draws K]
    python bench/tasks.py --tasks highway --reference 8     # the teacher's rule, and its posterior, on the observation
    python bench/tasks.py --tasks highway --methods cba --noise-draws 4   # judged on the mean of 4 noise draws
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SCHEMA = "cba-bench-tasks/1"
#: The share of the expert's return that counts as expert level.
LEVEL = 0.95
#: Episode i of an evaluation has seed ``EVAL_SEED + i`` (no training episode starts from these).
EVAL_SEED = 10_000
#: The methods compared, in the table's order.
METHODS = ("bc", "dagger", "hg-dagger", "ce_m", "cd", "cba")
#: Methods that run through `wrappers.ConfidenceBasedAutonomy`.
WRAPPER_METHODS = ("ce_m", "cd", "cba")


@dataclass(frozen=True)
class Task:
    """One task of the benchmark and its budgets."""

    name: str
    """The name ``--tasks`` takes."""
    env_id: str
    """The Gymnasium id."""
    env_kwargs: dict = field(default_factory=dict)
    """Arguments of ``gymnasium.make``."""
    budget: int = 1000
    """Labels at most per run."""
    eval_every: int = 20
    """Labels between two evaluations of the learned policy up to 5 x this, then 2.5 times as many
    up to 15 x, then five times as many (`checkpoint_after`)."""
    max_steps: int = 20_000
    """Training env steps at most per run (a learner that stops asking stops adding labels)."""
    episodes: int = 20
    """Seeded evaluation episodes (the highway: ``segments`` segments of ``segment_steps`` steps)."""
    segments: int = 10
    segment_steps: int = 1000
    noise_draws: int = 1
    """The highway: draws of the observation noise a learned policy is judged over (its return the
    mean of theirs; ``--noise-draws``). 1, the benchmark's rule, is the evaluation's own draw."""

    @property
    def highway(self) -> bool:
        """Whether this is the paper's highway (judged on its segments, taught by its teacher)."""
        return self.env_id == "cba/PaperHighway-v0"

    def checkpoint_after(self, labels) -> int:
        """The next number of labels at which the policy is evaluated.

        Example:
            >>> t = Task("x", "CartPole-v1", eval_every=20)
            >>> [t.checkpoint_after(n) for n in (0, 19, 20, 100, 290, 300, 1234)]
            [20, 20, 40, 150, 300, 400, 1300]
        """
        e = self.eval_every
        step = e if labels < 5 * e else (max(1, int(2.5 * e)) if labels < 15 * e else 5 * e)
        return (int(labels) // step + 1) * step

    def quick(self) -> "Task":
        """Tiny budgets: what ``--quick`` runs (a check of the output, not a measurement)."""
        small = self.eval_every <= 5
        return replace(self, budget=12 if small else 30, eval_every=2 if small else 10, max_steps=300, episodes=3,
                       segments=1, segment_steps=100)


TASKS = {t.name: t for t in (
    Task("cartpole", "CartPole-v1", budget=1500, eval_every=20, max_steps=25_000),
    Task("mountaincar", "MountainCar-v0", budget=1000, eval_every=20, max_steps=20_000),
    Task("acrobot", "Acrobot-v1", budget=1500, eval_every=20, max_steps=25_000),
    Task("frozenlake", "FrozenLake-v1", {"is_slippery": False}, budget=60, eval_every=2, max_steps=2_000),
    Task("highway", "cba/PaperHighway-v0", budget=1000, eval_every=100, max_steps=15_000),
)}
#: Tasks ``--tasks`` names but ``all`` leaves out: the highway with its distance features ahead
#: (``features="ahead"``, `docs/highway.md`; not the paper's), with the highway's budgets; Taxi
#: (a 500-square discrete task; a run takes minutes, behavioural cloning's most).
EXTRA_TASKS = {t.name: t for t in (
    Task("highway-ahead", "cba/PaperHighway-v0", {"features": "ahead"}, budget=1000, eval_every=100,
         max_steps=15_000),
    Task("taxi", "Taxi-v4", budget=1500, eval_every=20, max_steps=60_000),
)}
#: The names of the highway's tasks (their rows hold the final collisions and lane TV).
HIGHWAY_TASKS = tuple(t.name for t in (*TASKS.values(), *EXTRA_TASKS.values()) if t.highway)


def _experts():
    from wrappers.teachers import FrozenLakeExpert, TaxiExpert, acrobot_expert, cartpole_expert, mountaincar_expert

    return {"cartpole": lambda: cartpole_expert, "mountaincar": lambda: mountaincar_expert,
            "acrobot": lambda: acrobot_expert, "frozenlake": FrozenLakeExpert, "taxi": TaxiExpert}


def highway_domain(task=None):
    """The experiment's highway with its default teacher (`ExperimentConfig`'s ``driver``), and the
    task's env settings (``highway-ahead``'s features)."""
    from experiments.section6 import Domain, ExperimentConfig

    cfg = ExperimentConfig()
    env = {**cfg.env_kwargs, **(task.env_kwargs if task is not None else {})}
    return Domain("highway", env, cfg.teacher_kwargs, cfg.driver)


def make_driver(task, seed):
    """The task's scripted expert as a `wrappers.teachers.Driver` (the highway's is seeded)."""
    if task.highway:
        return highway_domain(task).make_driver(seed)
    from wrappers.teachers import PolicyDriver

    return PolicyDriver(_experts()[task.name]())


def make_env(task):
    import gymnasium as gym

    import wrappers  # noqa: F401  (registers the highway)

    return gym.make(task.env_id, **task.env_kwargs)


#: Learner options a named ``--profile`` sets (for every method: the classifier; for ce_m, cd and
#: cba also the rest). ``defaults`` is what a new user gets (since 2026-12-18 extremely randomised
#: trees with a distance test of 10 mean nearest-neighbour distances); ``extra-trees`` names those
#: values; ``proposed`` the defaults of 2026-12-17 (the random forest with 10, the change
#: docs/tasks.md measured before making it); ``paper`` the defaults before, the paper's Gaussian
#: mixtures with a distance test of 3; ``forest`` the random forest with 3.
PROFILES = {"defaults": {}, "extra-trees": {"policy": "extra-trees", "distance_factor": 10.0},
            "proposed": {"policy": "random-forest", "distance_factor": 10.0},
            "paper": {"policy": "gmm", "distance_factor": 3.0},
            "forest": {"policy": "random-forest", "distance_factor": 3.0}}


def method_options(method, options) -> dict:
    """The options CE_M, CD and CBA take: all, except a distance factor for a method whose preset has
    no distance test (cd), so that a profile stands for a change of the default value.

    Example:
        >>> method_options("cd", {"distance_factor": 10.0, "holdout": 0.5})
        {'holdout': 0.5}
    """
    from cba import get_method

    if get_method(method).distance:
        return dict(options)
    return {k: v for k, v in options.items() if k != "distance_factor"}


def baseline_options(options) -> dict:
    """The options BC, DAgger and HG-DAgger take (the classifier and when it retrains); they never ask.

    Example:
        >>> baseline_options({"policy": "gmm", "distance_factor": 3.0, "retrain_on_repeat": False})
        {'policy': 'gmm', 'retrain_on_repeat': False}
    """
    return {k: v for k, v in options.items() if k in ("policy", "retrain_every", "retrain_on_repeat")}


# -- evaluation ----------------------------------------------------------------------------------

class Evaluator:
    """The policy alone on the task's fixed evaluation: returns ``{"return": value, ...}``."""

    def __init__(self, task):
        self.task = task
        self._envs = None

    def learner(self, learner) -> dict:
        """The learned policy (``learner.act``, here in batches of the still-running episodes)."""
        if self.task.highway:
            return self.highway(lambda obs, infos: learner.act_batch(np.stack(obs)), batched=True)
        classify = learner.model.classifier.classify  # what act() calls, for many rows at once
        return self.episodes(lambda obs, X: classify(X)[0])

    def expert(self, driver) -> dict:
        if self.task.highway:
            return self.highway(driver, teacher=True)
        return self.episodes(lambda obs, X: [driver(o, {}) for o in obs])

    def episodes(self, act) -> dict:
        """``act(observations, flat rows) -> actions`` on the seeded episodes, all in step."""
        from wrappers.autonomy import observation_flattener

        n = self.task.episodes
        if self._envs is None:
            self._envs = [make_env(self.task) for _ in range(n)]
        envs = self._envs
        flat = observation_flattener(envs[0].observation_space)
        obs = [env.reset(seed=EVAL_SEED + i)[0] for i, env in enumerate(envs)]
        returns = np.zeros(n)
        alive = list(range(n))
        while alive:
            actions = act([obs[i] for i in alive], np.stack([flat(obs[i]) for i in alive]))
            still = []
            for i, a in zip(alive, actions):
                obs[i], r, term, trunc, _ = envs[i].step(int(a))
                returns[i] += r
                if not (term or trunc):
                    still.append(i)
            alive = still
        return {"return": float(returns.mean()), "returns": returns.tolist()}

    def highway(self, policy, teacher=False, batched=False) -> dict:
        t = self.task
        r = highway_domain(t).evaluate_segments(policy, t.segment_steps, t.segments, batched=batched)
        out = {"collision_percent": r["collision_percent"], "collision_ci95": r["collision_ci95"],
               "lane_preference": r["lane_preference"]}
        if teacher:  # the teacher reads the noise-free state: one draw is all of it
            out["return"] = 100.0 - r["collision_percent"]
            return out
        draws = [highway_score(r, self.teacher_lanes)]
        if t.noise_draws > 1:  # the same traffic under further draws of the noise, as `highway_reference` draws them
            from wrappers.highway import evaluate_segments

            config = dict(highway_domain(t).env_kwargs)
            draws += [highway_score(evaluate_segments(policy, segments=t.segments, steps=t.segment_steps, config=config,
                                                      batched=batched, noise_seed=noise_draw_seed(k)),
                                    self.teacher_lanes) for k in range(1, t.noise_draws)]
            out["draws"] = draws
        out.update({k: float(np.mean([d[k] for d in draws])) for k in draws[0]})
        return out

    teacher_lanes = None
    """The teacher's lane preference on the segments (set before judging a learner on the highway)."""

    def close(self):
        for env in self._envs or ():
            env.close()


def highway_score(result, teacher_lanes) -> dict:
    """A learned policy's highway `evaluate_segments` result scored: its collision %, the lane TV to
    ``teacher_lanes`` and the return, 100 - collisions - 100 x TV."""
    from experiments.section6.runner import tv_distance

    tv = tv_distance(result["lane_preference"], teacher_lanes)
    return {"collision_percent": result["collision_percent"], "tv_distance": tv,
            "return": 100.0 - result["collision_percent"] - 100.0 * tv}


def noise_draw_seed(k) -> int:
    """The noise seed of the highway's draw ``k`` (0: the evaluation's own, `EVAL_NOISE_SEED`)."""
    from wrappers.highway import EVAL_NOISE_SEED

    return EVAL_NOISE_SEED + 1000 * int(k)


def target(expert_return, level=LEVEL) -> float:
    """Expert level: the expert's return less (1 - ``level``) of its magnitude.

    Example:
        >>> target(500.0), round(target(-120.0), 6), target(500.0, level=1.0)
        (475.0, -126.0, 500.0)
    """
    return float(expert_return) - (1.0 - float(level)) * abs(float(expert_return))


def evaluate_expert(task, seed, level=LEVEL) -> dict:
    """The expert's own evaluation (seeded: the highway's teacher is), and the level to reach."""
    ev = Evaluator(task)
    try:
        out = ev.expert(make_driver(task, seed))
    finally:
        ev.close()
    out["target"] = target(out["return"], level)
    return out


#: Redraws of the noise per decision for the posterior's reference policy (`highway_reference`).
REFERENCE_SAMPLES = 100


def highway_reference(task, draws=8, level=LEVEL, samples=REFERENCE_SAMPLES) -> dict:
    """How the teacher's own rule, and the best imitation of it from one frame, score on the highway
    from what the agent sees.

    The highway's teacher acts on the noise-free state (``info["true_features"]``), the learner on
    the noisy observation. This drives two policies of the observation over the task's segments,
    under the evaluation's noise (draw 0) and ``draws - 1`` further draws of it on the same traffic
    (`evaluate_segments`'s ``noise_seed``), and scores each as a learner is scored: against the
    teacher's lane preference on the state. No teaching is involved.

    - ``rows``: the teacher's rule applied to the observation (`FeatureDriver.rule_action`): how a
      learner that copied the rule exactly would score.
    - ``posterior``: the most likely action of the rule given the observation
      (`FeatureDriver.posterior` with ``samples`` redraws of the env's noise, seeded by the draw):
      the best a learner that sees one frame can do at imitating the teacher decision by decision,
      which a learner with unlimited labels would approach. ``None`` with ``samples=0``.

    Example:
        >>> r = highway_reference(TASKS["highway"].quick(), draws=2, samples=5)
        >>> [row["draw"] for row in r["rows"]], r["passed"] <= 2, len(r["posterior"]["rows"])
        ([0, 1], True, 2)
    """
    from wrappers.highway import EVAL_NOISE_SEED, FeatureDriver, PaperHighwayEnv, evaluate_segments

    if isinstance(draws, bool) or not isinstance(draws, int) or draws < 1:
        raise ValueError(f"highway_reference: draws must be an integer >= 1, got {draws!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ValueError(f"highway_reference: samples must be an integer >= 0, got {samples!r}")
    if not task.highway:
        raise ValueError(f"highway_reference: {task.name!r} is not a highway task")
    domain = highway_domain(task)
    driver = domain.make_driver(0)
    if not isinstance(driver, FeatureDriver):
        raise ValueError(f"highway_reference: the teacher {domain.driver!r} is no rule of the state")
    config = dict(domain.env_kwargs)
    noise = config.get("noise_std", PaperHighwayEnv.default_config()["noise_std"])

    def segments(policy, noise_seed=EVAL_NOISE_SEED):
        return evaluate_segments(policy, segments=task.segments, steps=task.segment_steps, config=config,
                                 batched=True, noise_seed=noise_seed)

    teacher = segments(lambda obs, infos: [driver(o, i) for o, i in zip(obs, infos)])
    expert = 100.0 - teacher["collision_percent"]

    def score(k, r):
        scored = highway_score(r, teacher["lane_preference"])
        return {"draw": k, **scored, "lane_preference": r["lane_preference"],
                "reached": scored["return"] >= target(expert, level)}

    def summary(rows):
        scores = [row["return"] for row in rows]
        return {"rows": rows, "passed": sum(row["reached"] for row in rows), "return_mean": float(np.mean(scores)),
                "return_sd": float(np.std(scores, ddof=1)) if len(rows) > 1 else 0.0}

    def posterior_policy(rng):
        return lambda obs, infos: [int(np.argmax(driver.posterior(o, noise, samples, rng, i.get("lane_change_steps", 3))))
                                   for o, i in zip(obs, infos)]

    seeds = [noise_draw_seed(k) for k in range(draws)]
    rule = summary([score(k, segments(lambda obs, infos: [driver.rule_action(o) for o in obs], s))
                    for k, s in enumerate(seeds)])
    best = None
    if samples:
        best = summary([score(k, segments(posterior_policy(np.random.default_rng([k, samples])), s))
                        for k, s in enumerate(seeds)])
        best["samples"] = samples
    return {"task": task.name, "expert_return": expert, "target": target(expert, level),
            "teacher_lane_preference": teacher["lane_preference"], **rule, "posterior": best}


def format_reference(ref) -> str:
    """`highway_reference`'s result as a table."""
    lines = [f"{ref['task']}: the teacher on the state scores {ref['expert_return']:.2f} (the level: "
             f"{ref['target']:.2f}); from the agent's observation:",
             "| policy | noise draw | collisions % | lane TV to the teacher | return | at the level |",
             "|---|---|---|---|---|---|"]
    parts = [("the rule on the observation", ref)]
    if ref.get("posterior"):
        parts.append((f"the rule's most likely action ({ref['posterior']['samples']} redraws)", ref["posterior"]))
    for name, part in parts:
        for row in part["rows"]:
            draw = f"{row['draw']} (the evaluation's)" if row["draw"] == 0 else str(row["draw"])
            lines.append(f"| {name} | {draw} | {row['collision_percent']:.2f} | {row['tv_distance']:.3f} | "
                         f"{row['return']:.2f} | {'yes' if row['reached'] else 'no'} |")
    for name, part in parts:
        lines.append(f"{name}: mean {part['return_mean']:.2f} +- {part['return_sd']:.2f}; at the level in "
                     f"{part['passed']} of {len(part['rows'])} draws")
    return "\n".join(lines)


# -- one run ---------------------------------------------------------------------------------------

class _Context:
    """What DAgger's and HG-DAgger's teachers act through: the learner, and a way to label."""

    def __init__(self, learner):
        self.learner = learner

    def demonstrate(self, state, action, source):
        self.learner.demonstrate(state, int(action), source=source)


class _Run:
    """One task, method and seed: the teaching loop's bookkeeping and the stopping rule."""

    def __init__(self, task, method, seed, expert, options):
        from wrappers.teachers import is_mistake

        self.task, self.method, self.seed, self.expert, self.options = task, method, int(seed), expert, options
        self.target = expert["target"]
        self.driver = make_driver(task, seed)
        self.is_mistake = is_mistake
        self.evaluator = Evaluator(task)
        self.evaluator.teacher_lanes = expert.get("lane_preference")
        self.learner = None
        self.curve = []
        self.last_eval = None
        self.evaluated = None
        self.reached = None
        self.next_eval = task.eval_every
        self.steps = self.decisions = self.mistakes = 0
        self.eval_time = 0.0

    def decision(self, info, executed, teacher_action):
        """A decision point: the executed action against the expert's."""
        self.decisions += 1
        if self.is_mistake(self.driver, info, executed, teacher_action):
            self.mistakes += 1

    def after_step(self):
        """Count an env step; evaluate a new model when due. Returns why the run stops, or None."""
        self.steps += 1
        learner = self.learner
        n = len(learner.demonstrations)
        if learner.model is not None and learner.model is not self.evaluated and n >= self.next_eval:
            self._evaluate(n)
        if self.reached is not None:
            return "expert"
        if n >= self.task.budget:
            return "budget"
        if self.steps >= self.task.max_steps:
            return "steps"
        return None

    def _evaluate(self, n):
        t0 = time.perf_counter()
        ev = self.evaluator.learner(self.learner)
        self.eval_time += time.perf_counter() - t0
        self.evaluated = self.learner.model
        ev.pop("returns", None)
        self.last_eval = {"labels": n, **ev}
        self.curve.append([n, ev["return"]])
        self.next_eval = self.task.checkpoint_after(n)
        if ev["return"] >= self.target - 1e-9:
            self.reached = n

    def run(self) -> dict:
        t0, c0 = time.perf_counter(), time.process_time()
        if self.method in WRAPPER_METHODS:
            stopped = self._through_the_wrapper()
        else:
            stopped = self._baseline()
        if self.learner.model is not None and self.learner.model is not self.evaluated:
            self._evaluate(len(self.learner.demonstrations))
        self.evaluator.close()
        last = self.last_eval or {"return": None}
        row = {"task": self.task.name, "method": self.method, "seed": self.seed,
               "reached": self.reached is not None, "labels_to_expert": self.reached,
               "labels": len(self.learner.demonstrations), "label_sources": self.learner.demonstration_counts(),
               "return": last["return"], "best_return": max((r for _, r in self.curve), default=None),
               "expert_return": self.expert["return"], "target": self.target,
               "mistakes": self.mistakes, "decisions": self.decisions, "steps": self.steps, "stopped": stopped,
               "components": self.learner.model_info["components"], "curve": self.curve,
               "wall_time_s": time.perf_counter() - t0, "cpu_time_s": time.process_time() - c0,
               "eval_time_s": self.eval_time}
        if self.task.highway:
            row["final"] = {k: last.get(k) for k in ("collision_percent", "collision_ci95", "lane_preference",
                                                     "tv_distance")}
            if self.task.noise_draws > 1:
                row["final"]["draws"] = last.get("draws")
                row["noise_draws"] = self.task.noise_draws
        return row

    def _judge(self):
        from experiments.section6 import Judge

        return Judge(self.driver)

    def _config(self):
        """The experiment's numbers the teachers read: DAgger's beta halves every 100 labels (as in
        the experiment), HG-DAgger's takeover lasts at most 25 decisions, both start from 10 labels."""
        from experiments.section6 import ExperimentConfig

        return ExperimentConfig(initial_demos=self.options.get("retrain_every", 10))

    def _through_the_wrapper(self):
        """CE_M, CD, CBA: every time step is `ConfidenceBasedAutonomy.step`, the teacher the experiment's."""
        from experiments.section6 import make_teacher
        from wrappers import ConfidenceBasedAutonomy

        judge = self._judge()
        teacher = make_teacher(self.method, judge, self._config(), np.random.default_rng([self.seed, 7]))
        w = ConfidenceBasedAutonomy(make_env(self.task), teacher, method=self.method, seed=self.seed,
                                    **method_options(self.method, self.options))
        self.learner = w.learner
        obs, info = w.reset(seed=self.seed)
        try:
            while True:
                at_decision = bool(info.get("action_complete", True))
                key = teacher.see(obs, info) if at_decision else None
                obs, _, term, trunc, info2 = w.step(key)
                executed = info2["cba"]["action"]
                if at_decision and executed is not None:
                    judge.executed(executed)
                    self.decision(info, executed, teacher.teacher_action)
                info = info2
                if term or trunc:
                    obs, info = w.reset()
                stopped = self.after_step()
                if stopped:
                    return stopped
        finally:
            w.close()

    def _baseline(self):
        """BC, DAgger, HG-DAgger: a small loop over the env and a learner that never asks."""
        from cba import CBALearner
        from experiments.section6.teachers import DAggerTeacher, HGDAggerTeacher
        from wrappers.autonomy import observation_flattener

        env = make_env(self.task)
        flat = observation_flattener(env.observation_space)
        opts = baseline_options(self.options)
        self.learner = learner = CBALearner(method="tg", actions=int(env.action_space.n), seed=self.seed, **opts)
        judge, config = self._judge(), self._config()
        rng = np.random.default_rng([self.seed, 7])
        teacher, start = None, 0
        if self.method == "dagger":
            teacher, start = DAggerTeacher(judge, config, rng), config.initial_demos
        elif self.method == "hg-dagger":
            teacher, start = HGDAggerTeacher(judge, config, rng, takeover="mistake"), config.initial_demos
        ctx = _Context(learner)
        obs, info = env.reset(seed=self.seed)
        action = 0
        try:
            while True:
                if info.get("action_complete", True):
                    teacher_action = judge.teacher_action(obs, info)
                    state = flat(obs)
                    if teacher is None or len(learner.demonstrations) < start:
                        learner.demonstrate(state, teacher_action, source="teacher" if teacher is None else "initial")
                        action = teacher_action
                    else:
                        action = teacher.decide(ctx, state, info, teacher_action)
                    judge.executed(action)
                    self.decision(info, action, teacher_action)
                obs, _, term, trunc, info = env.step(int(action))
                if term or trunc:
                    obs, info = env.reset()
                stopped = self.after_step()
                if stopped:
                    return stopped
        finally:
            env.close()


def run_one(task, method, seed, expert, options=None) -> dict:
    """One run (see the module docstring); a JSON-ready row."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")
    return _Run(task, method, seed, expert, dict(options or {})).run()


# -- many runs -------------------------------------------------------------------------------------

def _worker(kind, args):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):  # the processes already fill the cores
        if kind == "expert":
            return evaluate_expert(*args)
        return run_one(*args)


def run_all(tasks, methods, seeds, options=None, workers=2, progress=None, level=LEVEL) -> dict:
    """Every task, method and seed; the experts first. Returns ``{"rows", "experts", ...}``."""
    options = dict(options or {})
    expert_jobs = [(t, s, level) for t in tasks for s in (seeds if t.highway else seeds[:1])]
    t0 = time.perf_counter()
    experts = {}

    def key(task, seed):
        return (task.name, seed if task.highway else seeds[0])

    jobs = [(t, m, s) for t in tasks for s in seeds for m in methods]
    jobs.sort(key=lambda j: not j[0].highway)  # the longest first
    rows = [None] * len(jobs)
    if workers <= 1:
        for t, s, lv in expert_jobs:
            experts[key(t, s)] = _worker("expert", (t, s, lv))
        for i, (t, m, s) in enumerate(jobs):
            rows[i] = _worker("run", (t, m, s, experts[key(t, s)], options))
            if progress:
                progress(rows[i])
    else:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers) as pool:
            futs = {pool.submit(_worker, "expert", job): job[:2] for job in expert_jobs}
            for f in as_completed(futs):
                experts[key(*futs[f])] = f.result()
            futs = {pool.submit(_worker, "run", (t, m, s, experts[key(t, s)], options)): i
                    for i, (t, m, s) in enumerate(jobs)}
            for f in as_completed(futs):
                rows[futs[f]] = f.result()
                if progress:
                    progress(rows[futs[f]])
    order = {m: i for i, m in enumerate(METHODS)}
    tnames = [t.name for t in tasks]
    rows.sort(key=lambda r: (tnames.index(r["task"]), order[r["method"]], r["seed"]))
    return {"schema": SCHEMA, "tasks": [asdict(t) for t in tasks], "methods": list(methods), "seeds": list(seeds),
            "options": {k: _describe(v) for k, v in options.items()}, "level": float(level),
            "experts": [{"task": k[0], "seed": k[1], **v} for k, v in sorted(experts.items())],
            "rows": rows, "summary": summarize(rows), "workers": workers,
            "wall_time_s": time.perf_counter() - t0, "machine": {"cpus": os.cpu_count()}}


def _describe(value):
    return value if isinstance(value, (str, int, float, bool, type(None))) else repr(value)


def _ms(values):
    v = [x for x in values if x is not None]
    if not v:
        return None, None
    return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


def summarize(rows) -> list:
    """Per task and method: runs, how many reached expert level, and mean/sd of the numbers."""
    groups = {}
    for r in rows:
        groups.setdefault((r["task"], r["method"]), []).append(r)
    out = []
    for (task, method), rs in groups.items():
        s = {"task": task, "method": method, "runs": len(rs), "reached": sum(r["reached"] for r in rs),
             "expert_return": float(np.mean([r["expert_return"] for r in rs])),
             "target": float(np.mean([r["target"] for r in rs]))}
        for name, values in (("labels_to_expert", [r["labels_to_expert"] for r in rs]),
                             ("labels", [r["labels"] for r in rs]), ("return", [r["return"] for r in rs]),
                             ("mistakes", [r["mistakes"] for r in rs]), ("wall_time_s", [r["wall_time_s"] for r in rs])):
            s[name], s[name + "_sd"] = _ms(values)
        if task in HIGHWAY_TASKS:
            for k in ("collision_percent", "tv_distance"):
                s[k], s[k + "_sd"] = _ms([(r.get("final") or {}).get(k) for r in rs])
        out.append(s)
    return out


def _fmt(mean, sd, digits=0):
    if mean is None:
        return "-"
    return f"{mean:.{digits}f} ± {sd:.{digits}f}"


def format_table(result) -> str:
    """The summary as a Markdown table."""
    lines = ["| task | method | reached | labels to expert | labels at stop | return at stop | expert / target "
             "| mistakes in training | wall s |", "|---|---|---|---|---|---|---|---|---|"]
    for s in result["summary"]:
        ret = _fmt(s["return"], s["return_sd"], 1)
        if s["task"] in HIGHWAY_TASKS and s.get("collision_percent") is not None:
            ret += f" (coll. {s['collision_percent']:.1f} %, TV {s['tv_distance']:.2f})"
        lines.append(f"| {s['task']} | {s['method']} | {s['reached']}/{s['runs']} | "
                     f"{_fmt(s['labels_to_expert'], s['labels_to_expert_sd'])} | {_fmt(s['labels'], s['labels_sd'])} | "
                     f"{ret} | {s['expert_return']:.1f} / {s['target']:.1f} | "
                     f"{_fmt(s['mistakes'], s['mistakes_sd'])} | {_fmt(s['wall_time_s'], s['wall_time_s_sd'], 1)} |")
    return "\n".join(lines)


def plot(result, path):
    """Learning curves: the return of the policy alone against labels, the mean over seeds per method.

    A run stops at expert level; from there on its last return is carried to the right (so a
    curve's end is where every run of it had stopped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t["name"] for t in result["tasks"]]
    cols = min(3, len(tasks))
    rows_n = (len(tasks) + cols) // cols  # one panel more for the legend
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.6 * cols, 3.4 * rows_n), squeeze=False)
    panels = list(axes.flat)
    for ax, task in zip(panels, tasks):
        rows = [r for r in result["rows"] if r["task"] == task]
        budget = next(t["budget"] for t in result["tasks"] if t["name"] == task)
        for method in result["methods"]:
            curves = [r["curve"] for r in rows if r["method"] == method and r["curve"]]
            if not curves:
                continue
            grid = np.unique(np.concatenate([[p[0] for p in c] for c in curves]))
            ys = []
            for c in curves:
                xs = np.array([p[0] for p in c])
                vs = np.array([p[1] for p in c])
                idx = np.searchsorted(xs, grid, side="right") - 1
                ys.append(np.where(idx >= 0, vs[np.maximum(idx, 0)], np.nan))
            ys = np.array(ys)
            with np.errstate(all="ignore"):
                mean = np.nanmean(ys, axis=0) if np.isfinite(ys).any() else ys[0]
            ax.step(grid, mean, where="post", marker="o", markersize=2.5, label=method)
        ex = [r["expert_return"] for r in rows]
        tg = [r["target"] for r in rows]
        if ex:
            ax.axhline(float(np.mean(ex)), color="k", lw=0.8, ls="--", label="expert")
            ax.axhline(float(np.mean(tg)), color="k", lw=0.8, ls=":", label=f"{result['level']:.0%} level")
        ax.set_title(task)
        ax.set_xlabel("labels")
        ax.set_xlim(0, budget)
        ax.set_ylabel("return of the policy alone")
    handles, labels = panels[0].get_legend_handles_labels()
    for ax in panels[len(tasks):]:
        ax.axis("off")
    title = f"mean over {len(result['seeds'])} seeds; a run stops at the level, its last return carried on"
    panels[-1].legend(handles, labels, loc="center", fontsize=9,
                      title=title if cols > 1 else title.replace("; ", ";\n").replace(", its", ",\nits"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- command line ----------------------------------------------------------------------------------

def parse_tasks(text) -> list:
    """``--tasks``: names of `TASKS` and `EXTRA_TASKS`; ``all`` is every task of `TASKS`, and an
    extra task named beside it is added.

    Example:
        >>> [t.name for t in parse_tasks("all,highway-ahead")][-2:], [t.name for t in parse_tasks("highway-ahead")]
        (['highway', 'highway-ahead'], ['highway-ahead'])
    """
    named = {**TASKS, **EXTRA_TASKS}
    asked = [n.strip().lower() for n in str(text).split(",") if n.strip()]
    others = ",".join(n for n in asked if n != "all")
    chosen = (list(TASKS) if "all" in asked else []) + (_parse_list(others, tuple(named), "task") if others else [])
    if not chosen:
        raise ValueError(f"no task in {text!r}; expected some of {', '.join(named)} or all")
    return [named[n] for n in dict.fromkeys(chosen)]


def _parse_list(text, known, what):
    names = [p.strip().lower().replace("_", "-") for p in str(text).split(",") if p.strip()]
    canon = {k.replace("_", "-"): k for k in known}
    if "all" in names:
        return list(known)
    bad = [n for n in names if n not in canon]
    if bad or not names:
        raise ValueError(f"unknown {what} {', '.join(bad) or repr(text)}; expected some of {', '.join(known)} or all")
    chosen = {canon[n] for n in names}
    return [k for k in known if k in chosen]


def _parse_value(text):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


#: Classifiers ``--policy`` can name, with the parameters ``NAME:key=value,...`` may set.
def _policy(spec):
    from cba.classifiers import CLASSIFIER_NAMES, CellGaussianMixtureClassifier, GaussianMixtureClassifier

    name, _, params = str(spec).partition(":")
    table = {"gmm": GaussianMixtureClassifier, "gmm-cell": CellGaussianMixtureClassifier}
    if not params and name in CLASSIFIER_NAMES:
        return name
    if name not in table:
        raise ValueError(f"--policy: unknown classifier {name!r}; expected one of "
                         f"{', '.join(sorted(set(CLASSIFIER_NAMES) | set(table)))}")
    kw = {}
    for item in filter(None, params.split(",")):
        k, _, v = item.partition("=")
        if not k or not v:
            raise ValueError(f"--policy: parameters look like {name}:key=value,key=value, got {item!r}")
        kw[k.strip()] = _parse_value(v.strip())
    try:
        return table[name](**kw)
    except TypeError as e:
        raise ValueError(f"--policy {spec}: {e}") from None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="all",
                        help=f"some of {', '.join((*TASKS, *EXTRA_TASKS))}, or all ({', '.join(TASKS)}; "
                             f"all,highway-ahead adds the other)")
    parser.add_argument("--methods", default="all", help=f"some of {', '.join(METHODS)} or all")
    parser.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,2")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--quick", action="store_true", help="tiny budgets: checks the output, measures nothing")
    parser.add_argument("--json", action="store_true", help="print the rows and the summary as JSON")
    parser.add_argument("--out", help="also write the JSON to this file")
    parser.add_argument("--plot", help="write the learning curves (PNG) to this file")
    parser.add_argument("--profile", default="defaults", help=f"named learner options: {', '.join(PROFILES)}")
    parser.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                        help="a learner option (cba.CBAOptions), e.g. holdout=0.5 (repeatable; JSON values); "
                             "bc, dagger and hg-dagger take only policy and retrain_every, cd no distance_factor")
    parser.add_argument("--policy", help="the classifier: gmm, random-forest, ..., or gmm:max_components=1")
    parser.add_argument("--reference", type=int, metavar="DRAWS",
                        help="no runs: score the highway teacher's rule, and its most likely action, on the "
                             "agent's observation over DRAWS draws of the noise (the highway tasks of --tasks)")
    parser.add_argument("--noise-draws", type=int, default=1, metavar="K",
                        help="judge a highway policy on the mean of K draws of the observation noise on the same "
                             "traffic (default 1: the evaluation's own draw, the benchmark's rule)")
    parser.add_argument("--level", type=float, default=LEVEL,
                        help=f"the share of the expert's return to reach (default {LEVEL}; 1: all of it)")
    args = parser.parse_args(argv)
    from cba import CBAOptions
    from experiments.section6 import parse_seeds

    try:
        tasks = parse_tasks(args.tasks)
        methods = _parse_list(args.methods, METHODS, "method")
        seeds = parse_seeds(args.seeds)
        if args.profile not in PROFILES:
            raise ValueError(f"unknown profile {args.profile!r}; expected one of {', '.join(PROFILES)}")
        options = dict(PROFILES[args.profile])
        for item in args.option:
            k, _, v = item.partition("=")
            if not k or not v:
                raise ValueError(f"--option needs KEY=VALUE, got {item!r}")
            options[k.strip()] = _parse_value(v.strip())
        if args.policy:
            options["policy"] = _policy(args.policy)
        CBAOptions(**options)  # the learner's own checks, before any run
        if args.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {args.workers}")
        if not 0.0 < args.level <= 1.0:
            raise ValueError(f"--level must be in (0, 1], got {args.level}")
        if args.noise_draws < 1:
            raise ValueError(f"--noise-draws must be >= 1, got {args.noise_draws}")
        if args.noise_draws > 1 and not any(t.highway for t in tasks):
            raise ValueError(f"--noise-draws applies to the highway tasks only, got tasks "
                             f"{', '.join(t.name for t in tasks)}")
        if args.reference is not None and (args.reference < 1 or not any(t.highway for t in tasks)):
            raise ValueError(f"--reference needs DRAWS >= 1 and a highway task, got {args.reference} draws and "
                             f"tasks {', '.join(t.name for t in tasks)}")
    except (ValueError, TypeError) as e:
        parser.error(str(e))
    if args.quick:
        tasks = [t.quick() for t in tasks]
    tasks = [replace(t, noise_draws=args.noise_draws) if t.highway else t for t in tasks]
    if args.reference is not None:
        refs = [highway_reference(t, args.reference, args.level) for t in tasks if t.highway]
        print(json.dumps(refs) if args.json else "\n\n".join(format_reference(r) for r in refs))
        return 0

    def progress(row):
        if not args.json:
            print(f"  {row['task']:<12} {row['method']:<10} seed {row['seed']}: {row['stopped']:<7} "
                  f"labels {row['labels']:5d}  return {row['return'] if row['return'] is None else round(row['return'], 1)}"
                  f"  {row['wall_time_s']:.1f} s", file=sys.stderr, flush=True)

    result = run_all(tasks, methods, seeds, options, workers=args.workers, progress=progress, level=args.level)
    result["command"] = "python bench/tasks.py " + " ".join(sys.argv[1:] if argv is None else argv)
    result["profile"] = args.profile
    if args.out:
        Path(args.out).write_text(json.dumps(result))
    if args.plot:
        plot(result, args.plot)
    if args.json:
        print(json.dumps(result))
    else:
        print(format_table(result))
        cpu = sum(r["cpu_time_s"] for r in result["rows"])
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(f"\n{len(result['rows'])} runs; total wall time {result['wall_time_s']:.0f} s "
              f"({result['wall_time_s'] / 60:.1f} min) on {args.workers} workers; CPU time of the runs {cpu:.0f} s; "
              f"load average at the end {load:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
