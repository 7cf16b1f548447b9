"""What a pipeline will cost and what it can detect, said before anything is trained (issue 24).

:func:`estimate_pipeline` takes the :class:`~tactopt.analysis.pipeline.PipelineConfig` that
``tactopt pipeline`` would run and returns a frozen :class:`PipelineEstimate`:

* **the plan** (:func:`plan_pipeline`): training runs, evaluation-only episodes and env steps, stage
  by stage, counted from the same stage objects and strategy the pipeline runs
  (:func:`~tactopt.analysis.pipeline.pipeline_strategy`). A run already trained by an earlier
  stage (same configuration, task, seed and budget) is read back from the store, not trained
  again, and is not counted twice. Where a stage's configurations are only chosen while it
  runs (the D-groups come from the importance fit, the GP's acquisitions from the values
  told), the count is an upper bound (``exact=False``): a D-group that turns out equal to a
  configuration measured before costs nothing.
* **the time** (:func:`pipeline_time`): from this machine's throughput, measured by
  :func:`calibrate` (env steps of the batched stepper with the actor's forward pass, and
  learner batches at two batch sizes, a few seconds) and cached by :func:`cached_calibration`
  per CPU model, core count and tactopt version. A run's time is extrapolated linearly from
  those rates; the wall time runs each batch of runs the pipeline submits together on
  ``jobs`` cores at one core a run. For ``workers`` machines (a Ray cluster) it is a
  projection: that many times this machine's measured throughput, no scheduling overhead.
* **the detectable effect** (:func:`detectable_effect`): from the seed noise (:class:`SeedNoise`:
  a store's runs, else the committed benchmark, else unknown), the episode noise of the
  pipeline's evaluation episodes, and the design, the smallest A92-A0 difference and the
  smallest per-channel effect the pipeline separates at 95 % (two-sided) with 80 % power, the
  power for the paper's effect sizes on block, and what more seeds or episodes would change.

The noise model, per training run ``r`` of configuration ``c`` (Sec. IV-D's final success,
the mean over ``n`` evaluation episodes)::

    y_r = mu_c + s_r + e_r,   s_r ~ N(0, sigma_seed^2),   Var(e_r) = p (1 - p) / n

so a run's variance is ``sigma_seed^2 + p (1 - p) / n`` and the difference of two
configurations' means over ``S_a`` and ``S_b`` independent seeds has
``SE^2 = Var_a / S_a + Var_b / S_b`` (the unit of the pipeline's anchor test,
:func:`~tactopt.analysis.signal.compare_configs`: Welch's test on independent seeds).
``sigma_seed`` is estimated from measured runs by the method of moments: the between-seed
variance of their final success minus their own episode variance
(:attr:`SeedNoise.seed_sd`), with a chi-square upper bound (:attr:`SeedNoise.seed_sd_upper`).
tests/analysis/test_estimate.py checks the model against simulated seeds and episodes.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from scipy import optimize
from scipy import stats as st

from tactopt.analysis.pipeline import PipelineConfig, pipeline_strategy
from tactopt.configs import builtin, config_to_mask, mask_to_config, resolve
from tactopt.errors import InputError
from tactopt.hands import get_hand
from tactopt.runner import Executor
from tactopt.store import Store
from tactopt.training import DDPGHerArgs
from tactopt.training.budget import Budget, get_budget
from tactopt.training.collect import EnvPool
from tactopt.training.ddpg_her import DDPGHer
from tactopt.training.evaluate import torch_threads
from tactopt.version import __version__

SCHEMA = "tactopt.estimate/1"
#: The committed benchmark results (a source checkout; absent from an installed wheel).
RESULTS_DIR = Path(__file__).resolve().parents[3] / "benchmarks" / "results"
#: The benchmark that measured seed noise: A21 retrained over 3 seeds (issue 13 item 5).
SEED_NOISE_FILE = "amortized_validation.json"
#: The curve of deliverable 1 of issue 24: the A92-A0 gap against the budget.
CURVE_FILE = "touch_vs_budget.json"
#: A measured whole training run, to check the time model against.
MEASURED_RUN_FILE = "training_quick.json"
#: D1..D6 (Sec. V-A; :func:`~tactopt.analysis.importance.verification_groups` always makes six).
GROUPS = ("D1", "D2", "D3", "D4", "D5", "D6")
#: Two-sided 95 %, 80 % power.
LEVEL, POWER = 0.05, 0.80
Z_LEVEL, Z_POWER = float(st.norm.ppf(1 - LEVEL / 2)), float(st.norm.ppf(POWER))
#: The most seeds a configuration :func:`detectable_effect` considers.
MAX_SEEDS = 100
#: Noncentrality beyond which a t-test with 2+ degrees of freedom has power 1 (to 1e-8).
NCP_SURE = 30.0
#: The paper's block results normalized to A92 (Fig. 5b): A21 retains 93.1 % (Sec. VI, "Coarse
#: Pruning Results"), D1 89.7 %, D6 68.0 %, A0 67.3 % (Sec. VI, "Ablation Verification").
PAPER_BLOCK_NORMALIZED = {"A92": 1.0, "A21": 0.931, "D1": 0.897, "D6": 0.680, "A0": 0.673}
#: Absolute block success under DDPG "0.3--0.5" (Sec. III, "Manipulation Tasks and Training
#: Protocol"); the paper gives no absolute A92 value, so its gaps are shown at three levels.
PAPER_BLOCK_A92 = (0.3, 0.4, 0.5)
#: Cache of the calibration: one entry per machine key (:func:`machine_key`).
CALIBRATION_FILE = "calibration.json"


class EstimateError(InputError):
    """An estimate that cannot be made from what was given (the message names it)."""


# -- the plan --------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunShape:
    """One training run at a budget: its env steps and learner batches (:class:`Budget`)."""

    budget: str
    horizon: int
    train_env_steps: int
    test_env_steps: int
    eval_env_steps: int
    grad_steps: int
    #: samples per learner batch: ``args.batch_size * workers`` (Baselines' MPI workers)
    batch: int
    #: exploring episodes a cycle, stepped together (the envs a run steps at once)
    envs: int = 1

    @classmethod
    def of(cls, budget: Budget, args: DDPGHerArgs | None = None) -> RunShape:
        """The run :class:`~tactopt.training.loop.TrainingLoop` trains at ``budget``.

        Training: ``epochs x cycles x workers x episodes_per_worker x T`` env steps and
        ``epochs x cycles x batches`` learner batches; each epoch's ``test_episodes``; after
        the last, ``eval_epochs x eval_episodes`` evaluation episodes (Sec. IV-D).
        """
        args = args or DDPGHerArgs()
        T = budget.horizon()
        return cls(
            budget=budget.name,
            horizon=T,
            train_env_steps=budget.train_env_steps(),
            test_env_steps=budget.epochs * budget.test_episodes * T,
            eval_env_steps=budget.eval_epochs * budget.eval_episodes * T,
            grad_steps=budget.epochs * budget.cycles * budget.batches,
            batch=args.batch_size * budget.workers,
            envs=budget.episodes_per_cycle,
        )

    @property
    def env_steps(self) -> int:
        return self.train_env_steps + self.test_env_steps + self.eval_env_steps


@dataclass(frozen=True)
class StageCost:
    """What one stage of the pipeline trains and evaluates.

    ``submitted`` counts the (configuration, task, seed) evaluations the stage asks the
    evaluator for; ``training_runs`` those that train (a run an earlier stage trained is read
    back), conditioned runs included; ``episodes`` the evaluation-only episodes (amortized
    evaluations, zero-shot transfers). ``exact=False``: an upper bound (see the module
    docstring). ``batches``: training runs per batch the stage submits at once (the
    wall-time model runs each batch on ``jobs`` cores).
    """

    stage: str
    submitted: int
    training_runs: int
    episodes: int
    exact: bool
    batches: tuple[int, ...] = ()
    note: str = ""


@dataclass(frozen=True)
class PipelinePlan:
    """Every stage's cost at one budget; totals over the stages."""

    stages: tuple[StageCost, ...]
    run: RunShape
    #: synthetic evaluator: nothing is trained; the counts are what the rl evaluator would do
    simulated: bool = False

    @property
    def training_runs(self) -> int:
        return sum(s.training_runs for s in self.stages)

    @property
    def episodes(self) -> int:
        return sum(s.episodes for s in self.stages)

    @property
    def exact(self) -> bool:
        return all(s.exact for s in self.stages)

    def env_steps(self, stage: StageCost | None = None) -> int:
        """Env steps of ``stage`` (default all): its runs' and its evaluation episodes'."""
        stages = self.stages if stage is None else (stage,)
        return sum(s.training_runs * self.run.env_steps + s.episodes * self.run.horizon for s in stages)

    def grad_steps(self) -> int:
        return self.training_runs * self.run.grad_steps


def _amortizable(base, name: str) -> bool:
    """Whether ``name`` is a subset of the conditioned ``base`` (a Config; None: nothing is)."""
    if base is None:
        return False
    try:
        channels = resolve(name).channels
    except InputError:
        return False  # another hand's configuration
    of_base = {ch.name: ch for ch in base.channels}
    return all(of_base.get(ch.name) == ch for ch in channels)


def _rounds(n_configs: int, per_round: int, seeds: int) -> tuple[int, ...]:
    """Runs per batch when ``n_configs`` are asked ``per_round`` at a time, ``seeds`` each."""
    full, rest = divmod(max(n_configs, 0), per_round)
    return (per_round * seeds,) * full + ((rest * seeds,) if rest else ())


def plan_pipeline(
    config: PipelineConfig,
    amortized_episodes: int = 100,
    transfer_episodes: int = 1000,
    amortized_base: str = "A21",
) -> PipelinePlan:
    """The training runs and episodes of each stage of ``config``'s pipeline.

    Parameters
    ----------
    config : PipelineConfig
        The pipeline, as ``tactopt pipeline`` parses it.
    amortized_episodes : int
        Episodes per amortized evaluation (``--amortized-episodes``).
    transfer_episodes : int
        Trials per transferred policy (``--transfer-episodes``).
    amortized_base : str
        The conditioned runs' base (``--base``); its subsets are amortized.

    Returns
    -------
    PipelinePlan
    """
    c = config
    run = RunShape.of(get_budget(c.budget))
    S = len(c.seeds)
    amortized = c.evaluator == "amortized"
    base = resolve(amortized_base) if amortized else None
    retrained: set[tuple[str, str]] = set()  # (configuration, task) trained so far
    conditioned: set[str] = set()  # tasks with conditioned runs
    measured: set[tuple[str, str]] = set()  # amortized (configuration, task) so far

    def evaluate(configs: Sequence[str], task: str, seeds: int = S, source: str | None = None):
        """(new training runs, their batches, episodes) of one ``ctx.evaluate`` call."""
        runs, cond, episodes = 0, 0, 0
        for name in configs:
            train_task = source or task
            # D1..D6 are subsets of the base by construction (Sec. V-A)
            subset = _amortizable(base, name) or (base is not None and name in GROUPS)
            if source is None and subset:
                if task not in conditioned:
                    conditioned.add(task)
                    cond = seeds  # one conditioned run per (task, seed)
                if (name, task) not in measured:
                    measured.add((name, task))
                    episodes += seeds * amortized_episodes
                continue
            if (name, train_task) not in retrained:
                retrained.add((name, train_task))
                runs += seeds
            if source is not None:  # the source policy deployed on the target, without training
                episodes += seeds * transfer_episodes
        batches = tuple(b for b in (cond, runs) if b)
        return runs + cond, batches, episodes

    stages: list[StageCost] = []
    hand = c.hand
    # stage 1 (Sec. IV-A): its configurations, all seeds, one batch
    s1 = tuple(c.stage1_configs)
    n, b, e = evaluate(s1, c.task)
    stages.append(StageCost("stage1", len(s1) * S, n, e, True, b))

    # stage 2 (Sec. IV-B): the strategy's initial design first (less what is told before it
    # starts), then its acquisitions, asked batch_size at a time
    strat = pipeline_strategy(c)
    anchors = {get_hand(hand).base_config, "A0"} & set(s1)
    if c.runs_budget is not None:
        plan = c.stage2_plan
        n_cfg, spc = plan["n_configs"], plan["seeds_per_config"]
        told = anchors  # stage 1's base and A0 are told as measured (Design._tell_stage1)
        exact, note = False, f"at most {c.runs_budget} runs: {n_cfg} configurations x {spc} seeds"
    else:
        n_cfg, spc = c.max_evals, S
        told = anchors if c.paper else set()  # the paper's GP is told A21 and A0 of stage 1
        exact = not (c.paper or getattr(strat, "std_threshold", None) is not None)
        note = "" if exact else "at most: stops once the GP's largest std < 0.05"
    _, X = strat.initial_design()
    names = [mask_to_config(m, hand).name for m in X]
    first = [x for x in names if x not in told][:n_cfg]
    later = n_cfg - len(first)  # acquisitions: new configurations, chosen while it runs
    repeats = sum(1 for x in first if (x, c.task) in measured | retrained)
    n, b, e = evaluate(first, c.task, seeds=spc)
    if amortized:
        e += later * spc * amortized_episodes
    else:
        n += later * spc
        b = _rounds(n // spc, c.batch_size, spc)
    if repeats:
        note = "; ".join(x for x in (note, f"{repeats} configuration(s) measured in stage 1") if x)
    stages.append(StageCost("design", n_cfg * spc, n, e, exact, b, note))

    # retrains (amortized, issue 13): K configurations trained for real, all seeds
    if c.retrains:
        k = c.retrains
        stages.append(StageCost("retrain", k * S, k * S, 0, True, _rounds(k, c.batch_size, S)))

    # verification (Sec. V-A): the baselines and D1..D6 on every verification task
    labels = (*c.verify_baselines, *GROUPS)
    sub = runs = eps = 0
    batches: list[int] = []
    for vt in c.verify_tasks:
        n, b, e = evaluate(labels, vt)
        sub, runs, eps, batches = sub + len(labels) * S, runs + n, eps + e, batches + list(b)
    stages.append(
        StageCost(
            "verification", sub, runs, eps, False, tuple(batches), "a D-group equal to a measured one is free"
        )
    )

    # transfer (Sec. V-B): the same configurations trained on the source, deployed zero-shot
    if c.transfer:
        sub = runs = eps = 0
        batches = []
        for src, tgt in c.transfer:
            n, b, e = evaluate(labels, tgt, source=src)
            sub, runs, eps, batches = sub + len(labels) * S, runs + n, eps + e, batches + list(b)
        stages.append(StageCost("transfer", sub, runs, eps, False, tuple(batches)))

    # cross-robot (Sec. V-C): each hand's base, A0, D1 and D6 on its cube task
    if c.cross_robot:
        k = 4 * len(c.cross_robot)
        stages.append(
            StageCost("cross_robot", k * S, k * S, 0, False, (4 * S,) * len(c.cross_robot), "D6 may equal A0")
        )
    return PipelinePlan(tuple(stages), run, simulated=c.evaluator == "synthetic")


# -- calibration: this machine's throughput ----------------------------------------------------


def machine_key() -> dict:
    """What a calibration is valid for: the CPU model, the core count and tactopt's version."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count() or 1, "version": __version__}


@dataclass(frozen=True)
class Calibration:
    """This machine's measured throughput (:func:`calibrate`)."""

    cpu: str
    cores: int
    version: str
    task: str
    n_envs: int
    #: env steps a second of the batched stepper (1 thread) with the actor choosing actions
    env_steps_per_s: float
    #: learner batch sizes timed, and seconds per batch at each (torch on 1 thread)
    batch_sizes: tuple[int, ...]
    batch_seconds: tuple[float, ...]
    measured_at: str
    wall_s: float
    loadavg: tuple[float, ...] | None = None

    @property
    def key(self) -> dict:
        return {"cpu": self.cpu, "cores": self.cores, "version": self.version}

    def learner_batch_s(self, batch: int) -> float:
        """Seconds of one learner batch of ``batch`` samples: linear through the two measured
        sizes, extrapolated beyond them (below the smaller one, at least its per-sample cost)."""
        (b0, b1), (t0, t1) = self.batch_sizes[:2], self.batch_seconds[:2]
        slope = max((t1 - t0) / (b1 - b0), 0.0)
        return max(t0 + slope * (batch - b0), t0 * batch / b0 if batch < b0 else 0.0)

    def run_seconds(self, run: RunShape) -> float:
        """One training run at one core: its env steps and learner batches at the measured rates."""
        return run.env_steps / self.env_steps_per_s + run.grad_steps * self.learner_batch_s(run.batch)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping) -> Calibration:
        d = dict(d)
        for k in ("batch_sizes", "batch_seconds", "loadavg"):
            if d.get(k) is not None:
                d[k] = tuple(d[k])
        return cls(**d)


def calibrate(
    task: str = "block",
    n_envs: int = 2,
    batch_sizes: tuple[int, int] = (256, 1024),
    rollouts: int = 3,
    batches: int = 8,
) -> Calibration:
    """Time env steps and learner batches on this CPU (a few seconds).

    ``rollouts`` episodes of ``n_envs`` envs of ``task`` (A92, the batched stepper on one
    thread) with a fresh DDPG+HER actor choosing exploring actions, after one warm-up
    rollout; then ``batches`` learner batches at each of ``batch_sizes`` after one warm-up
    batch, torch on one thread (the runner's default, :class:`~tactopt.runner.RunOptions`).
    """
    t_start = time.perf_counter()
    load = tuple(round(x, 2) for x in os.getloadavg()) if hasattr(os, "getloadavg") else None
    with torch_threads(1), EnvPool(task, "A92", n_envs=n_envs, procs=1) as pool:
        T = pool.horizon

        def agent(batch: int) -> DDPGHer:
            return DDPGHer(
                pool.obs_dim,
                pool.goal_dim,
                pool.act_dim,
                T,
                DDPGHerArgs(),
                batch,
                20_000,
                pool.compute_reward,
                seed=0,
                max_u=pool.max_u,
            )

        a = agent(batch_sizes[0])
        policy = lambda o, g: a.act(o, g, explore=True)  # noqa: E731
        eps = pool.rollout(policy, np.arange(n_envs))  # warm-up: first steps allocate
        t0 = time.perf_counter()
        for i in range(rollouts):
            eps = pool.rollout(policy, np.arange(n_envs) + (i + 1) * n_envs)
        env_rate = rollouts * n_envs * T / (time.perf_counter() - t0)
        seconds = []
        for b in batch_sizes:
            learner = agent(b)
            learner.store_episodes(eps.o, eps.ag, eps.g, eps.u)
            learner.train_batch()  # warm-up
            t0 = time.perf_counter()
            for _ in range(batches):
                learner.train_batch()
            seconds.append((time.perf_counter() - t0) / batches)
    key = machine_key()
    return Calibration(
        cpu=key["cpu"],
        cores=key["cores"],
        version=key["version"],
        task=task,
        n_envs=n_envs,
        env_steps_per_s=float(env_rate),
        batch_sizes=tuple(int(b) for b in batch_sizes),
        batch_seconds=tuple(float(s) for s in seconds),
        measured_at=datetime.now(UTC).isoformat(timespec="seconds"),
        wall_s=time.perf_counter() - t_start,
        loadavg=load,
    )


def calibration_path() -> Path:
    """``$XDG_CACHE_HOME/tactopt/calibration.json`` (default ``~/.cache/tactopt/``)."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "tactopt" / CALIBRATION_FILE


def load_calibration(path: Path | None = None) -> Calibration | None:
    """The cached calibration of this machine (:func:`machine_key`), or None."""
    path = path or calibration_path()
    try:
        entries = json.loads(path.read_text())["entries"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    want = machine_key()
    for d in entries if isinstance(entries, list) else []:
        try:
            cal = Calibration.from_dict(d)
        except (TypeError, ValueError):
            continue
        if cal.key == want:
            return cal
    return None


def save_calibration(cal: Calibration, path: Path | None = None) -> Path:
    """Write ``cal`` into the cache, replacing the entry of the same machine key."""
    path = path or calibration_path()
    try:
        entries = json.loads(path.read_text()).get("entries", [])
    except (OSError, ValueError, AttributeError):
        entries = []
    entries = [d for d in entries if isinstance(d, dict) and {k: d.get(k) for k in cal.key} != cal.key]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"entries": [*entries, cal.to_dict()]}, indent=1))
    tmp.replace(path)
    return path


def cached_calibration(recalibrate: bool = False, path: Path | None = None) -> tuple[Calibration, bool]:
    """This machine's calibration and whether it came from the cache (else measured now, saved)."""
    cal = None if recalibrate else load_calibration(path)
    if cal is not None:
        return cal, True
    cal = calibrate()
    save_calibration(cal, path)
    return cal, False


# -- time ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PipelineTime:
    """The plan's time on this machine, from its calibration, and the N-worker projection."""

    run_s: float
    """one training run at one core"""
    episode_s: float
    core_hours: float
    wall_hours: float
    jobs: int
    """training runs at once on this machine (one core each)"""
    stage_wall_hours: tuple[float, ...]
    workers: int | None = None
    workers_wall_hours: float | None = None
    #: a whole measured run beside this model's prediction of it (None: no such benchmark)
    check: dict | None = None
    #: the batched executor's measured speed factors (:func:`batched_factors`) when it was modelled
    batched: dict | None = None


BATCHED_FILE = "batched.json"


def batched_factors(run: RunShape, results_dir: Path = RESULTS_DIR) -> dict | None:
    """The measured speed of a batched pipeline against its runs apart (``bench_batched.py``):
    the learner's at the measured batch nearest ``run.batch`` and the joint stepper's at the
    measured envs a run nearest the run's; None where ``batched.json`` lacks either."""
    try:
        d = json.loads((Path(results_dir) / BATCHED_FILE).read_text())
        learn = [(int(r["batch"]), float(r["separate_over_batched"])) for r in d["speed"]["speed"]]
        coll = [(int(r["n_envs_per_run"]), float(r["separate_over_joint"])) for r in d["collect"]["collect"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not learn or not coll:
        return None
    b, fl = min(learn, key=lambda x: abs(math.log(x[0] / run.batch)))
    n, fc = min(coll, key=lambda x: abs(math.log(x[0] / run.envs)))
    return {
        "file": f"benchmarks/results/{BATCHED_FILE}",
        "learner": fl,
        "learner_batch": b,
        "collect": fc,
        "collect_n_envs": n,
    }


def _wall_s(stage: StageCost, run_s: float, episode_s: float, jobs: int) -> float:
    # each batch runs ceil(n / jobs) runs in a row; evaluation episodes run in this process
    return sum(math.ceil(b / jobs) * run_s for b in stage.batches) + stage.episodes * episode_s


def pipeline_time(
    plan: PipelinePlan,
    cal: Calibration,
    jobs: int,
    workers: int | None = None,
    results_dir: Path = RESULTS_DIR,
    executor: Executor = Executor.POOL,
) -> PipelineTime:
    """Core-hours and wall hours of ``plan`` with ``jobs`` runs at once, and on ``workers`` machines.

    Each run takes one core (the pool executor's ``env_procs = cores / jobs``, and as many
    learner threads); its time is :meth:`Calibration.run_seconds`. A batch of fewer runs than
    cores gives each run more cores (``PhaseThreads``), which this model does not count: its
    wall time is then an upper bound. ``workers``: a projection at
    ``workers x jobs`` runs at once, this machine's throughput each, no scheduling overhead.

    ``executor="batched"``: a batch's runs train as one job on all cores, each run's
    exploring env steps faster by the joint stepper's measured factor and its learner
    batches by the batched learner's (:func:`batched_factors`); the model assumes the job's
    threads use the cores as the pool's one-core runs do (the factors were measured on the
    same threads both ways). Without ``batched.json`` it is the pool's model (``batched`` None).
    """
    run_s = cal.run_seconds(plan.run)
    factors = batched_factors(plan.run, results_dir) if executor is Executor.BATCHED else None
    if factors is not None:
        r = plan.run
        other = r.env_steps - r.train_env_steps
        run_s = (r.train_env_steps / factors["collect"] + other) / cal.env_steps_per_s
        run_s += r.grad_steps * cal.learner_batch_s(r.batch) / factors["learner"]
        jobs = cal.cores  # one job; its runs share every core
    episode_s = plan.run.horizon / cal.env_steps_per_s
    core_s = plan.training_runs * run_s + plan.episodes * episode_s
    walls = tuple(_wall_s(s, run_s, episode_s, jobs) / 3600 for s in plan.stages)
    w_wall = None
    if workers:
        w_wall = sum(_wall_s(s, run_s, episode_s, jobs * workers) for s in plan.stages) / 3600
    return PipelineTime(
        run_s=run_s,
        episode_s=episode_s,
        core_hours=core_s / 3600,
        wall_hours=sum(walls),
        jobs=jobs,
        stage_wall_hours=walls,
        workers=workers,
        workers_wall_hours=w_wall,
        check=_measured_run_check(cal, results_dir),
        batched=factors,
    )


def _measured_run_check(cal: Calibration, results_dir: Path) -> dict | None:
    """A whole run measured by ``benchmarks/bench_training_quick.py`` and this model's time for it."""
    path = Path(results_dir) / MEASURED_RUN_FILE
    try:
        d = json.loads(path.read_text())
        budget = Budget.from_dict(d["budget"])
        measured = float(d["result"]["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None
    return {
        "file": f"benchmarks/results/{MEASURED_RUN_FILE}",
        "task": d.get("task"),
        "config": d.get("config"),
        "budget": budget.name,
        "measured_s": measured,
        "predicted_s": cal.run_seconds(RunShape.of(budget)),
    }


def gpu_measurement(results_dir: Path = RESULTS_DIR) -> dict | None:
    """A throughput measured on a GPU in the committed results, or None.

    A result counts when its top level has ``measured_on_gpu`` (the device's name), which the
    scripts that time a CUDA device write when they did (``bench_device.py``,
    ``bench_warp_stepper.py``); none of the committed results has it yet. (Reading any
    ``gpu`` or ``device`` field took "gpu": "not measured ..." for a measurement.)
    """
    for path in sorted(Path(results_dir).glob("*.json")):
        try:
            d = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        dev = d.get("measured_on_gpu") if isinstance(d, dict) else None
        if isinstance(dev, str) and dev:
            return {"file": f"benchmarks/results/{path.name}", "device": dev}
    return None


# -- noise and the detectable effect ---------------------------------------------------------


@dataclass(frozen=True)
class SeedNoise:
    """Between-seed spread of measured runs, and where it was measured.

    ``sd_between`` is the (pooled) standard deviation of the final success between training
    seeds of the same configuration, with ``df`` degrees of freedom; each of those runs was
    evaluated on ``episodes`` episodes at mean success ``success``, so part of the spread is
    their episode noise.
    """

    sd_between: float
    df: int
    episodes: int
    success: float
    source: str
    task: str
    budget: str
    configs: tuple[str, ...] = ()
    #: the runs' own episode noise when the source reports it (an rms standard error)
    within_se: float | None = None

    @property
    def episode_var(self) -> float:
        if self.within_se is not None:
            return self.within_se**2
        return self.success * (1 - self.success) / self.episodes

    @property
    def seed_sd(self) -> float:
        """Method of moments: ``sqrt(max(sd_between^2 - episode variance, 0))``."""
        return math.sqrt(max(self.sd_between**2 - self.episode_var, 0.0))

    @property
    def seed_sd_upper(self) -> float:
        """One-sided 95 % upper bound: ``df s^2 / chi2_{0.05, df}`` less the episode variance."""
        upper = self.df * self.sd_between**2 / float(st.chi2.ppf(LEVEL, self.df))
        return math.sqrt(max(upper - self.episode_var, 0.0))


def _run_episodes(result: Mapping) -> int | None:
    ev = result.get("eval_successes")
    per = result.get("eval_episodes")
    if isinstance(ev, list) and ev and isinstance(per, int):
        return len(ev) * per
    return None


def noise_from_store(
    store: Store, task: str, budget: str, where: str = "the store", evaluator: str = "rl"
) -> SeedNoise | None:
    """The pooled between-seed sd of the store's runs of ``task`` at ``budget``.

    Configurations with at least 2 complete seeds count, among the runs of ``evaluator``
    (``rl``: retrained; ``synthetic``: a synthetic pipeline's; conditioned runs never count:
    they are not one policy trained per configuration). None when there are none.
    """
    by: dict[str, list[tuple[float, int | None]]] = {}
    for rec in store.runs(state="complete", task=task, budget=budget, evaluator=evaluator):
        res = rec.result or {}
        if "conditioning" in rec.spec.params or "final_success" not in res:
            continue
        by.setdefault(rec.spec.config, []).append((float(res["final_success"]), _run_episodes(res)))
    many = {k: v for k, v in by.items() if len(v) >= 2}
    if not many:
        return None
    ss = sum(((np.array([y for y, _ in v]) - np.mean([y for y, _ in v])) ** 2).sum() for v in many.values())
    df = sum(len(v) - 1 for v in many.values())
    ys = [y for v in many.values() for y, _ in v]
    eps = [n for v in many.values() for _, n in v if n]
    b = get_budget(budget)
    n_eps = int(np.median(eps)) if eps else b.eval_epochs * b.eval_episodes
    counts = ", ".join(f"{k} {len(v)} seeds" for k, v in many.items())
    return SeedNoise(
        sd_between=math.sqrt(ss / df),
        df=df,
        episodes=n_eps,
        success=float(np.mean(ys)),
        source=f"measured in {where}: {counts}, {task} at {budget}",
        task=task,
        budget=budget,
        configs=tuple(many),
    )


def noise_from_benchmark(results_dir: Path = RESULTS_DIR) -> SeedNoise | None:
    """The seed noise of ``benchmarks/results/amortized_validation.json`` (its ``seed_noise``)."""
    path = Path(results_dir) / SEED_NOISE_FILE
    try:
        d = json.loads(path.read_text())
        (config, sn), *_ = d["seed_noise"].items()
        budget = str(d["budget"])
        b = get_budget(budget)
        return SeedNoise(
            sd_between=float(sn["sd_between_seeds"]),
            df=len(sn["successes"]) - 1,
            episodes=b.eval_epochs * b.eval_episodes,
            success=float(sn["mean"]),
            source=(
                f"benchmarks/results/{SEED_NOISE_FILE}: {config} over {len(sn['successes'])} seeds, "
                f"{d['task']} at {budget}"
            ),
            task=str(d["task"]),
            budget=budget,
            configs=(str(config),),
            within_se=float(sn["rms_within_run_se"]) if sn.get("rms_within_run_se") else None,
        )
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None


def se_difference(var_a: float, var_b: float, seeds_a: int, seeds_b: int) -> float:
    """SE of the difference of two configurations' means over independent seeds."""
    return math.sqrt(var_a / seeds_a + var_b / seeds_b)


def power_z(delta: float, se: float) -> float:
    """Power of the two-sided z-test at 95 % for a true difference ``delta``."""
    if se <= 0:
        return 1.0
    r = abs(delta) / se
    return float(st.norm.cdf(r - Z_LEVEL) + st.norm.cdf(-r - Z_LEVEL))


def power_t(delta: float, se: float, df: int) -> float | None:
    """Power of the two-sided t-test at 95 % with ``df`` degrees of freedom (noncentral t)."""
    if df < 1:
        return None
    if se <= 0:
        return 1.0
    tc = float(st.t.ppf(1 - LEVEL / 2, df))
    ncp = abs(delta) / se
    if ncp > NCP_SURE:  # the power there is 1 to 1e-8
        return 1.0
    wrong_side = float(st.nct.cdf(-tc, df, ncp))  # scipy gives NaN where it is below ~1e-25
    return float(st.nct.sf(tc, df, ncp)) + (wrong_side if math.isfinite(wrong_side) else 0.0)


def mde_z(se: float) -> float:
    """Minimum detectable effect: ``(z_0.975 + z_0.8) SE`` (two-sided 95 %, 80 % power)."""
    return (Z_LEVEL + Z_POWER) * se


def mde_t(se: float, df: int) -> float | None:
    """The difference the t-test with ``df`` degrees of freedom detects with 80 % power."""
    if df < 1:
        return None
    if se <= 0:
        return 0.0
    return float(optimize.brentq(lambda d: power_t(d, se, df) - POWER, 0.0, NCP_SURE * se))


def channel_se(rows: np.ndarray, weights: np.ndarray, sigma: float) -> np.ndarray | None:
    """SE of each channel's coefficient in ``y = b0 + x'b + e`` fitted by least squares.

    ``rows``: the design's configurations (n x channels, 0/1), each observed ``weights``
    times (its seeds) with noise sd ``sigma``: ``Var(b) = sigma^2 (Phi' W Phi)^{-1}`` with
    ``Phi = [1, X]`` (e.g. Montgomery, *Design and Analysis of Experiments*, 8th ed., Sec.
    10.3). None when the design does not identify every coefficient.
    """
    phi = np.c_[np.ones(len(rows)), np.asarray(rows, float)]
    info = phi.T @ (phi * np.asarray(weights, float)[:, None])
    if np.linalg.matrix_rank(info) < info.shape[0]:
        return None
    return sigma * np.sqrt(np.diag(np.linalg.inv(info))[1:])


def orthogonal_channel_se(n_observations: int, sigma: float) -> float:
    """The smallest SE a two-level design of ``n_observations`` runs gives a 0/1 effect.

    In an orthogonal two-level design (Plackett-Burman, a regular fraction) with ``N`` runs
    coded -1/+1, each coefficient has variance ``sigma^2 / N``; the effect of switching a
    channel on (0 -> 1) is twice the coded coefficient, so ``SE = 2 sigma / sqrt(N)``
    (Box, Hunter & Hunter, *Statistics for Experimenters*, 2nd ed., Sec. 5.5 and 7.1:
    ``V(effect) = 4 sigma^2 / N``). Any other design of ``N`` runs does no better.
    """
    return 2 * sigma / math.sqrt(n_observations)


@dataclass(frozen=True)
class PaperEffect:
    """One of the paper's block differences and this pipeline's power for it."""

    label: str
    delta: float
    power: float
    power_t: float | None
    """with the seed-level t-test (``2S - 2`` df)"""
    power_t_upper: float | None = None
    """the t-test's, with the seed sd at its 95 % upper bound"""


@dataclass(frozen=True)
class WhatIf:
    change: str
    mde: float
    mde_t: float | None


@dataclass(frozen=True)
class Detectable:
    """The smallest differences the pipeline separates at 95 % with 80 % power (module docstring)."""

    pair: tuple[str, str]
    seeds: tuple[int, int]
    success: float
    episodes: int
    """evaluation episodes behind each run's final success at the pipeline's budget"""
    seed_sd: float | None
    seed_sd_upper: float | None
    noise_source: str
    se_diff: float
    mde: float
    mde_t: float | None
    """with the seed-level Welch test the pipeline runs (df = S_a + S_b - 2)"""
    mde_upper: float | None
    """``mde`` with the seed sd at its 95 % upper bound"""
    paper: tuple[PaperEffect, ...]
    channel_se: float | None
    channel_mde: float | None
    channel_design: str
    what_if: tuple[WhatIf, ...]
    seeds_for_paper: int | None
    """seeds per configuration for 80 % power (t-test) on the paper's middle A92-A0 gap
    (None: more than :data:`MAX_SEEDS`, or no paper gap for this pair)"""
    seeds_for_paper_upper: int | None = None
    """the same with the seed sd at its 95 % upper bound"""
    notes: tuple[str, ...] = ()


def _pair(config: PipelineConfig) -> tuple[str, str]:
    base = get_hand(config.hand).base_config
    top = "A92" if "A92" in config.stage1_configs else base
    return (top, "A0") if "A0" in config.stage1_configs else (top, config.stage1_configs[-1])


def _design_rows(config: PipelineConfig) -> tuple[np.ndarray | None, np.ndarray | None, int, int, str]:
    """The importance fit's configurations: stage 1's base and A0, then stage 2's.

    Returns the rows and their seeds when the whole design is known before the pipeline runs
    (else None, None), the number of configurations and of observations (at most), and how
    the design is known, in words.
    """
    c, hand = config, get_hand(config.hand)
    S = len(c.seeds)
    anchors = [x for x in (hand.base_config, "A0") if x in c.stage1_configs]
    rows = {tuple(config_to_mask(builtin(x, hand)).astype(int)): S for x in anchors}
    if c.runs_budget is not None:
        n2, spc = c.stage2_plan["n_configs"], c.stage2_plan["seeds_per_config"]
        n, n_obs = len(rows) + n2, len(rows) * S + n2 * spc
        return None, None, n, n_obs, f"{n} configurations at most, chosen as the budget strategy runs"
    strat = pipeline_strategy(c)
    _, X = strat.initial_design()
    n2 = c.max_evals
    told = set(rows) if c.paper else set()
    first = [tuple(np.asarray(m, int)) for m in X if tuple(np.asarray(m, int)) not in told][:n2]
    for m in first:
        rows.setdefault(m, S)
    early = c.paper or getattr(strat, "std_threshold", None) is not None
    if len(first) == n2 and not early:
        w = np.array(list(rows.values()))
        return np.array(list(rows)), w, len(rows), int(w.sum()), "the design itself"
    n = len(rows) + n2 - len(first)
    return None, None, n, n * S, f"{n} configurations at most, some chosen while the pipeline runs"


def detectable_effect(
    config: PipelineConfig,
    noise: SeedNoise | None,
    amortized_episodes: int = 100,
) -> Detectable:
    """The smallest A92-A0 difference and per-channel effect ``config``'s pipeline separates.

    Parameters
    ----------
    config : PipelineConfig
    noise : SeedNoise or None
        Measured seed noise (None: unknown; episode noise alone, a lower bound on the MDE).
    amortized_episodes : int
        Episodes per amortized evaluation (the amortized evaluator's observations).
    """
    c = config
    b = get_budget(c.budget)
    n_eval = b.eval_epochs * b.eval_episodes
    S = len(c.seeds)
    p = noise.success if noise is not None else 0.5
    seed_sd = noise.seed_sd if noise is not None else 0.0
    upper = noise.seed_sd_upper if noise is not None else None
    notes: list[str] = []
    if noise is None:
        notes.append("seed noise unknown: episode noise alone, so every MDE here is a lower bound")
    elif noise.budget != c.budget or noise.task != c.task:
        notes.append(
            f"seed noise measured on {noise.task} at {noise.budget}, assumed to hold for "
            f"{c.task} at {c.budget} (not measured there)"
        )
    if noise is not None and noise.seed_sd == 0.0:
        notes.append(
            f"the measured seeds' spread {noise.sd_between:.3f} is within their own episode noise "
            f"{math.sqrt(noise.episode_var):.3f}: the seed sd beyond it is estimated as 0"
        )
    amortized = c.evaluator == "amortized"
    base = builtin("A21") if amortized else None
    a, z = _pair(c)

    def var(name: str, sd: float, scale: float = 1.0) -> float:
        """One run's variance: seed noise plus the episode noise of its final success; an
        amortized configuration's episodes are the amortized evaluation's (its seed noise is
        the conditioned run's)."""
        n = amortized_episodes if _amortizable(base, name) else n_eval
        return sd**2 + p * (1 - p) / (n * scale)

    def se_for(seeds: int, sd: float, scale: float = 1.0) -> float:
        return se_difference(var(a, sd, scale), var(z, sd, scale), seeds, seeds)

    se = se_for(S, seed_sd)
    df = 2 * S - 2
    paper = []
    gap = PAPER_BLOCK_NORMALIZED.get(a, None), PAPER_BLOCK_NORMALIZED.get(z, None)
    se_up = se_for(S, upper) if upper is not None else None
    if None not in gap:
        for s92 in PAPER_BLOCK_A92:
            delta = (gap[0] - gap[1]) * s92
            pu = power_t(delta, se_up, df) if se_up is not None else None
            paper.append(
                PaperEffect(
                    f"{a}-{z} at A92 success {s92:.1f}",
                    delta,
                    power_z(delta, se),
                    power_t(delta, se, df),
                    pu,
                )
            )
    mid = paper[len(paper) // 2].delta if paper else None

    def seeds_for(sd: float | None) -> int | None:
        if mid is None or sd is None:
            return None
        return next((k for k in range(2, MAX_SEEDS + 1) if mde_t(se_for(k, sd), 2 * k - 2) <= mid), None)

    what = []
    for k in sorted({2 * S, 10} - {S}):
        if k > S:
            s = se_for(k, seed_sd)
            what.append(WhatIf(f"{k} seeds", mde_z(s), mde_t(s, 2 * k - 2)))
    s = se_for(S, seed_sd, scale=4.0)
    what.append(WhatIf("4x evaluation episodes", mde_z(s), mde_t(s, df)))
    # per-channel effects: the Lasso's observations (one per seed of each configuration)
    sigma = math.sqrt(p * (1 - p) / amortized_episodes if amortized else seed_sd**2 + p * (1 - p) / n_eval)
    if amortized:
        notes.append(
            "amortized channel effects: episode noise of each configuration's episodes; the "
            "conditioned run's seed effect is shared by every configuration and cancels"
        )
    rows, weights, n_cfg, n_obs, how = _design_rows(c)
    ch_se, design = None, how
    if rows is not None:
        se_j = channel_se(rows, weights, sigma)
        if se_j is not None:
            ch_se = float(se_j.max())
            design = f"least squares on {how}: {len(rows)} configurations x seeds (largest SE over channels)"
    if ch_se is None:
        ch_se = orthogonal_channel_se(n_obs, sigma)
        design = f"{how}; the orthogonal-design bound 2 sigma / sqrt({n_obs} observations)"
    n_par = get_hand(c.hand).n_channels + 1
    if n_cfg <= n_par:
        notes.append(
            f"{n_cfg} configurations for {n_par} coefficients: least squares has no residual "
            "degrees of freedom (with fewer it cannot fix them at all); the Lasso's shrinkage "
            "decides, so the per-channel figure is optimistic"
        )
    return Detectable(
        pair=(a, z),
        seeds=(S, S),
        success=p,
        episodes=amortized_episodes if amortized else n_eval,
        seed_sd=seed_sd if noise is not None else None,
        seed_sd_upper=upper,
        noise_source=noise.source if noise is not None else "unknown",
        se_diff=se,
        mde=mde_z(se),
        mde_t=mde_t(se, df),
        mde_upper=mde_z(se_up) if se_up is not None else None,
        paper=tuple(paper),
        channel_se=ch_se,
        channel_mde=mde_z(ch_se),
        channel_design=design,
        what_if=tuple(what),
        seeds_for_paper=seeds_for(seed_sd),
        seeds_for_paper_upper=seeds_for(upper),
        notes=tuple(notes),
    )


# -- the curve of the gap against the budget ---------------------------------------------------


def budget_curve(budget: str, results_dir: Path = RESULTS_DIR) -> str:
    """Where ``budget``'s training steps lie against the measured A92-A0 curve, in one line.

    The curve is ``benchmarks/bench_touch_vs_budget.py``'s: rows of ``env_steps`` with the
    paired ``A92_minus_A0`` difference (its standard error over episodes and, with 2+ seeds,
    over seeds) where both configurations have a snapshot.
    """
    path = Path(results_dir) / CURVE_FILE
    steps = get_budget(budget).train_env_steps()
    if not path.exists():
        return (
            f"benchmarks/results/{CURVE_FILE} does not exist yet: where the A92-A0 gap opens "
            f"against the budget ({steps:,} env steps here) is not measured"
        )
    try:
        d = json.loads(path.read_text())
        rows = {int(r["env_steps"]): r["A92_minus_A0"] for r in d.get("curve", []) if "A92_minus_A0" in r}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return f"benchmarks/results/{CURVE_FILE} could not be read"
    if not rows:
        return f"benchmarks/results/{CURVE_FILE} holds no A92-A0 point yet"
    last = max(rows)
    near = min(rows, key=lambda x: abs(x - steps))
    g = rows[near]
    se = [x for x in (g.get("se_paired_episodes"), g.get("seed_level_se")) if x is not None]
    gap = (
        f"measured A92 - A0 at {near:,} env steps: {g['diff']:+.3f}"
        f" (se {max(se):.3f}, {len(g.get('seeds', []))} seed(s))"
    )
    said = f"; the curve says: {d['statement']}" if isinstance(d.get("statement"), str) else ""
    if steps > last:
        return (
            f"{steps:,} env steps lie beyond the measured curve (benchmarks/results/{CURVE_FILE}"
            f" reaches {last:,}; {gap}): the gap at this budget is extrapolated, not measured{said}"
        )
    return f"{steps:,} env steps: {gap} (benchmarks/results/{CURVE_FILE}){said}"


# -- the whole estimate ----------------------------------------------------------------------


@dataclass(frozen=True)
class MeasuredGap:
    """A difference of two configurations measured in the given store at the pipeline's budget."""

    pair: tuple[str, str]
    diff: float
    se: float | None
    """None with a single seed on a side"""
    seeds: tuple[int, int]


@dataclass(frozen=True)
class PipelineEstimate:
    """:func:`estimate_pipeline`'s result; :meth:`to_dict` is the ``--format json`` form."""

    config: PipelineConfig
    plan: PipelinePlan
    time: PipelineTime | None
    calibration: Calibration | None
    calibration_cached: bool
    detectable: Detectable
    curve: str
    gpu: dict | None
    measured_gap: MeasuredGap | None = None
    executor: str = "pool"

    def to_dict(self) -> dict:
        c, plan = self.config, self.plan
        stages = []
        for i, s in enumerate(plan.stages):
            stages.append(
                {
                    "stage": s.stage,
                    "submitted": s.submitted,
                    "training_runs": s.training_runs,
                    "episodes": s.episodes,
                    "env_steps": plan.env_steps(s),
                    "exact": s.exact,
                    "note": s.note,
                    "wall_hours": None if self.time is None else self.time.stage_wall_hours[i],
                }
            )
        t = self.time
        return {
            "schema": SCHEMA,
            "study": {
                "task": c.task,
                "hand": c.hand,
                "budget": c.budget,
                "method": c.method.value,
                "strategy": c.strategy,
                "evaluator": c.evaluator,
                "seeds": list(c.seeds),
                "verify_tasks": list(c.verify_tasks),
                "transfer": [list(p) for p in c.transfer],
                "executor": self.executor,
            },
            "run": asdict(plan.run) | {"env_steps": plan.run.env_steps},
            "stages": stages,
            "totals": {
                "training_runs": plan.training_runs,
                "episodes": plan.episodes,
                "env_steps": plan.env_steps(),
                "grad_steps": plan.grad_steps(),
                "exact": plan.exact,
                "simulated": plan.simulated,
            },
            "time": None
            if t is None
            else {
                "run_hours": t.run_s / 3600,
                "core_hours": t.core_hours,
                "wall_hours": t.wall_hours,
                "jobs": t.jobs,
                "source": "extrapolated from this machine's measured calibration",
                "batched": t.batched,
                "workers": t.workers,
                "workers_wall_hours": t.workers_wall_hours,
                "workers_source": None
                if t.workers is None
                else f"projection: {t.workers} x this machine's measured throughput, assumes no scheduling overhead",
                "check": t.check,
            },
            "calibration": None
            if self.calibration is None
            else {**self.calibration.to_dict(), "cached": self.calibration_cached},
            "gpu": self.gpu,
            "detectable": asdict(self.detectable),
            "measured_gap": None if self.measured_gap is None else asdict(self.measured_gap),
            "budget_curve": self.curve,
        }


def measured_gap(
    store: Store, pair: tuple[str, str], task: str, budget: str, evaluator: str = "rl"
) -> MeasuredGap | None:
    """``pair``'s difference of mean final success over the store's seeds (both sides >= 1)."""
    sides = []
    for name in pair:
        ys = [
            float(r.result["final_success"])
            for r in store.runs(state="complete", task=task, budget=budget, evaluator=evaluator, config=name)
            if r.result and "final_success" in r.result and "conditioning" not in r.spec.params
        ]
        if not ys:
            return None
        sides.append(np.array(ys))
    a, b = sides
    se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)) if min(len(a), len(b)) > 1 else None
    return MeasuredGap(pair, float(a.mean() - b.mean()), se, (len(a), len(b)))


def check_store(store: Store, task: str, name: str = "the store") -> None:
    """An :class:`EstimateError` when ``store`` holds no runs of ``task``."""
    if not store.runs(task=task):
        raise EstimateError(f"{name} holds no runs of task {task!r}")


def estimate_pipeline(
    config: PipelineConfig,
    *,
    store: Store | None = None,
    store_name: str = "the store",
    calibration: Calibration | None = None,
    calibration_cached: bool = False,
    executor: Executor | str = Executor.POOL,
    jobs: int | None = None,
    workers: int | None = None,
    amortized_episodes: int = 100,
    transfer_episodes: int = 1000,
    results_dir: Path = RESULTS_DIR,
) -> PipelineEstimate:
    """Plan, time and detectable effect of ``config``'s pipeline (see the module docstring).

    Parameters
    ----------
    config : PipelineConfig
    store : Store, optional
        Measured runs: their seed noise (configurations with >= 2 seeds of ``config.task`` at
        ``config.budget``) replaces the benchmark's. A store without runs of the task is an
        :class:`EstimateError`.
    calibration : Calibration, optional
        This machine's (:func:`cached_calibration`); without it no time is estimated.
    executor, jobs : how runs would run here: ``inline`` one at a time, else ``jobs``
        (default the cores) at once.
    workers : int, optional
        Project the wall time onto that many machines like this one.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 0):
        raise EstimateError(f"workers must be a non-negative integer, got {workers!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise EstimateError(f"jobs must be a positive integer, got {jobs!r}")
    executor = Executor.parse(executor)
    noise, gap = None, None
    if store is not None:
        check_store(store, config.task, store_name)
        kind = "synthetic" if config.evaluator == "synthetic" else "rl"
        noise = noise_from_store(store, config.task, config.budget, store_name, kind)
        gap = measured_gap(store, _pair(config), config.task, config.budget, kind)
    noise = noise or noise_from_benchmark(results_dir)
    plan = plan_pipeline(config, amortized_episodes, transfer_episodes)
    cores = calibration.cores if calibration is not None else (os.cpu_count() or 1)
    n_jobs = 1 if executor is Executor.INLINE else (jobs or cores)
    timing = None
    if calibration is not None:
        timing = pipeline_time(plan, calibration, n_jobs, workers or None, results_dir, executor)
    return PipelineEstimate(
        config=config,
        plan=plan,
        time=timing,
        calibration=calibration,
        calibration_cached=calibration_cached,
        detectable=detectable_effect(config, noise, amortized_episodes),
        curve=budget_curve(config.budget, results_dir),
        gpu=gpu_measurement(results_dir),
        measured_gap=gap,
        executor=executor.value,
    )


def format_hours(hours: float) -> str:
    """``42 min``, ``3.5 h``, ``5,875 h``."""
    if hours < 1:
        return f"{hours * 60:.0f} min"
    return f"{hours:,.1f} h" if hours < 100 else f"{hours:,.0f} h"


def summary_line(est: PipelineEstimate) -> str:
    """One line: runs, env steps, hours (when calibrated) and the detectable A92-A0 difference."""
    plan, d = est.plan, est.detectable
    at_most = "" if plan.exact else "at most "
    sim = " (synthetic: simulated; what rl would train)" if plan.simulated else ""
    hours = (
        f", ~{format_hours(est.time.wall_hours)} on this machine ({est.time.core_hours:,.1f} core-h)"
        if est.time is not None
        else " (hours: run `tactopt estimate` once to calibrate this machine)"
    )
    return (
        f"estimate: {at_most}{plan.training_runs} training runs{sim}, {plan.env_steps():,} env steps{hours}; "
        f"detectable {d.pair[0]}-{d.pair[1]} difference {d.mde:.3f} (95%, 80% power; `tactopt estimate` says more)"
    )


__all__ = [
    "Calibration",
    "Detectable",
    "EstimateError",
    "RunShape",
    "SeedNoise",
    "StageCost",
    "PipelineEstimate",
    "PipelinePlan",
    "PipelineTime",
    "cached_calibration",
    "calibrate",
    "calibration_path",
    "check_store",
    "channel_se",
    "detectable_effect",
    "estimate_pipeline",
    "format_hours",
    "load_calibration",
    "machine_key",
    "mde_t",
    "mde_z",
    "noise_from_benchmark",
    "noise_from_store",
    "orthogonal_channel_se",
    "plan_pipeline",
    "power_t",
    "power_z",
    "save_calibration",
    "se_difference",
    "pipeline_time",
    "summary_line",
]
