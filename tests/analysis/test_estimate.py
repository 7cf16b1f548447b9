"""The study planner (tactopt.analysis.estimate): its noise model against simulated seeds and
episodes, its plan against what the pipeline submits, its run shape against a real smoke run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as st

from tactopt.analysis import estimate as E
from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.evaluators import SyntheticEvaluator
from tactopt.analysis.pipeline import Pipeline, PipelineConfig
from tactopt.store import open_store
from tactopt.training.budget import get_budget

RNG = np.random.default_rng(20261224)


def _simulate_runs(rng, p, seed_sd, episodes, shape):
    """Final successes of training runs: a normal seed effect, then binomial episodes."""
    true = np.clip(p + rng.normal(0, seed_sd, size=shape), 0, 1)
    return rng.binomial(episodes, true) / episodes


# -- the noise model ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed_sd, episodes, seeds", [(0.03, 500, 3), (0.0, 100, 2), (0.06, 6000, 5)])
def test_predicted_se_of_the_difference_matches_simulated_seeds_and_episodes(seed_sd, episodes, seeds):
    """SE^2 = sum over sides of (sigma_seed^2 + p(1-p)/n) / S: the sd of simulated A92-A0 differences."""
    pa, pb, n_sim = 0.45, 0.30, 20_000
    a = _simulate_runs(RNG, pa, seed_sd, episodes, (n_sim, seeds)).mean(1)
    b = _simulate_runs(RNG, pb, seed_sd, episodes, (n_sim, seeds)).mean(1)
    var = lambda p: seed_sd**2 + p * (1 - p) / episodes  # noqa: E731
    predicted = E.se_difference(var(pa), var(pb), seeds, seeds)
    empirical = float(np.std(a - b, ddof=1))
    assert empirical == pytest.approx(predicted, rel=0.03)


def test_the_seed_sd_is_recovered_from_measured_runs_by_the_method_of_moments():
    """SeedNoise.seed_sd: between-seed variance less the runs' episode variance, on average sigma_seed."""
    p, seed_sd, episodes, seeds = 0.42, 0.04, 500, 3
    y = _simulate_runs(RNG, p, seed_sd, episodes, (20_000, seeds))
    s2 = y.var(axis=1, ddof=1)
    episode_var = p * (1 - p) / episodes
    assert float(np.mean(s2 - episode_var)) == pytest.approx(seed_sd**2, rel=0.05)
    # one study's measurement, and its chi-square upper bound, cover the truth about 95 % of the time
    noises = [E.SeedNoise(math.sqrt(v), seeds - 1, episodes, p, "sim", "block", "quick") for v in s2[:4000]]
    covered = np.mean([n.seed_sd_upper >= seed_sd for n in noises])
    assert 0.93 <= covered <= 0.98


def test_the_benchmarks_seed_noise_is_read_from_its_file_with_its_source():
    noise = E.noise_from_benchmark()
    d = json.loads((E.RESULTS_DIR / E.SEED_NOISE_FILE).read_text())["seed_noise"]
    (config, sn), *_ = d.items()
    assert noise.sd_between == pytest.approx(sn["sd_between_seeds"])
    assert noise.df == len(sn["successes"]) - 1
    assert E.SEED_NOISE_FILE in noise.source and config in noise.source
    # its 3 seeds spread no more than their own episodes do: no seed effect is detectable
    assert noise.seed_sd == 0.0 and noise.seed_sd_upper > noise.sd_between


def test_the_mde_is_the_difference_detected_80_percent_of_the_time():
    """At delta = MDE a simulated study rejects in ~80 % (z with known SE; Welch t at seed level)."""
    p, seed_sd, episodes, seeds, n_sim = 0.4, 0.03, 500, 4, 4000
    var = seed_sd**2 + p * (1 - p) / episodes
    se = E.se_difference(var, var, seeds, seeds)
    for delta, test in [(E.mde_z(se), "z"), (E.mde_t(se, 2 * seeds - 2), "t")]:
        a = _simulate_runs(RNG, p + delta, seed_sd, episodes, (n_sim, seeds))
        b = _simulate_runs(RNG, p, seed_sd, episodes, (n_sim, seeds))
        if test == "z":
            reject = np.abs(a.mean(1) - b.mean(1)) / se > E.Z_LEVEL
        else:
            reject = st.ttest_ind(a, b, axis=1, equal_var=False).pvalue < E.LEVEL
        # Welch's df is at most 2S-2, so its power is a little below the pooled t's 80 %
        lo = 0.76 if test == "z" else 0.70
        assert lo <= reject.mean() <= 0.84, (test, reject.mean())
    assert E.power_z(E.mde_z(se), se) == pytest.approx(0.80, abs=1e-3)
    assert E.power_t(E.mde_t(se, 6), se, 6) == pytest.approx(0.80, abs=1e-6)
    assert E.power_t(50 * se, se, 4) == 1.0  # far out, where scipy's noncentral t gives NaN


def test_channel_se_is_the_spread_of_least_squares_coefficients():
    """channel_se against simulated fits; on PB24 (orthogonal) it equals the 2 sigma / sqrt(N) bound."""
    X = plackett_burman(n_channels=21)[:24].astype(float)
    X = np.vstack([X, np.ones(21)])  # + A21 (A0 is PB24's last row)
    seeds, sigma = 3, 0.03
    w = np.full(len(X), seeds)
    se = E.channel_se(X, w, sigma)
    rows = np.repeat(X, seeds, axis=0)
    phi = np.c_[np.ones(len(rows)), rows]
    beta = RNG.normal(0, 0.03, 22)
    fits = np.array(
        [
            np.linalg.lstsq(phi, phi @ beta + RNG.normal(0, sigma, len(rows)), rcond=None)[0]
            for _ in range(3000)
        ]
    )
    np.testing.assert_allclose(fits[:, 1:].std(0, ddof=1), se, rtol=0.08)
    pb = plackett_burman(n_channels=21)[:24].astype(float)
    np.testing.assert_allclose(
        E.channel_se(pb, np.full(24, seeds), sigma), E.orthogonal_channel_se(24 * seeds, sigma)
    )
    assert E.channel_se(X[:10], w[:10], sigma) is None  # 10 configurations cannot fix 22 coefficients


# -- the plan against the pipeline -------------------------------------------------------------


class _Recording:
    """The synthetic evaluator, recording each request under the stage that asked for it."""

    def __init__(self, inner):
        self.inner, self.stage, self.asked = inner, "start", []
        self.name, self.synthetic, self.landscape = inner.name, inner.synthetic, inner.landscape

    def progress(self, event, info):
        if event == "stage":
            self.stage = info["name"]

    def evaluate(self, requests):
        self.asked += [(self.stage, r) for r in requests]
        return self.inner.evaluate(requests)


@pytest.mark.parametrize(
    "strategy, max_evals", [("random", 4), ("plackett_burman", 24)], ids=["random-4", "pb-24"]
)
def test_the_plan_counts_what_the_pipeline_submits(tmp_path, strategy, max_evals):
    """Per stage: evaluations exactly; training runs (distinct configuration, task, seed) exactly
    where the plan says exact, at most where it says so."""
    cfg = PipelineConfig(
        task="block",
        budget="smoke",
        evaluator="synthetic",
        seeds=(0, 1),
        strategy=strategy,
        max_evals=max_evals,
        verify_tasks=("block", "egg"),
        transfer=(("block", "pentagonal-prism"), ("egg", "capsule")),
        n_bootstrap=10,
    )
    store = open_store(tmp_path / "s.db")
    ev = _Recording(SyntheticEvaluator(store))
    Pipeline(store, cfg, ev, ev.progress).run()
    plan = E.plan_pipeline(cfg)
    by_stage = {s.stage: s for s in plan.stages}
    trained: set = set()
    for name in ("stage1", "design", "verification", "transfer"):
        asked = [r for s, r in ev.asked if s == name]
        assert sum(len(r.seeds) for r in asked) == by_stage[name].submitted, name
        new = {(r.config, r.source_task or r.task, s) for r in asked for s in r.seeds} - trained
        trained |= new
        if by_stage[name].exact:
            assert len(new) == by_stage[name].training_runs, name
        else:
            assert len(new) <= by_stage[name].training_runs, name
        zero_shot = sum(len(r.seeds) for r in asked if r.source_task)
        assert by_stage[name].episodes == zero_shot * 1000, name
    assert len(trained) <= plan.training_runs
    assert by_stage["design"].exact
    if strategy == "random":  # its design starts with A21 and A0: measured in stage 1, not retrained
        assert by_stage["design"].training_runs == (max_evals - 2) * 2


def test_a_smoke_run_steps_the_envs_and_the_learner_as_its_run_shape_says(tmp_path, monkeypatch):
    """RunShape: training, test and evaluation env steps and learner batches of one real run."""
    from tactopt.runner import make_spec
    from tactopt.training import train_spec
    from tactopt.training.collect import EnvPool
    from tactopt.training.ddpg_her import DDPGHer

    steps, batches = [], []
    rollout, train_batch = EnvPool.rollout, DDPGHer.train_batch

    def counting_rollout(self, policy, seeds):
        steps.append(len(seeds) * self.horizon)
        return rollout(self, policy, seeds)

    def counting_batch(self):
        batches.append(self.batch_size)
        return train_batch(self)

    monkeypatch.setattr(EnvPool, "rollout", counting_rollout)
    monkeypatch.setattr(DDPGHer, "train_batch", counting_batch)
    store = open_store(tmp_path / "s.db")
    rec = train_spec(make_spec("block", "A0", 0, "smoke"), store, tmp_path / "art", tensorboard=False)
    shape = E.RunShape.of(get_budget("smoke"))
    assert rec.result["env_steps"] == shape.train_env_steps
    assert sum(steps) == shape.env_steps
    assert len(batches) == shape.grad_steps and set(batches) == {shape.batch}


def test_the_paper_study_plan():
    """The done-criterion's study: 6 x 3 stage-1 runs, at most 20 x 3 in stage 2, D-groups on block
    and all nine configurations on egg and pen."""
    cfg = PipelineConfig(task="block", budget="paper", method="paper", seeds=(0, 1, 2), evaluator="rl")
    plan = E.plan_pipeline(cfg)
    by = {s.stage: s for s in plan.stages}
    assert (by["stage1"].training_runs, by["design"].training_runs) == (18, 60)
    assert by["verification"].training_runs == 6 * 3 + 2 * 9 * 3
    assert plan.training_runs == 150 and not plan.exact
    assert plan.run.env_steps == 48_000_000 + 200 * 240 * 100 + 50 * 120 * 100
    assert plan.env_steps() == 150 * plan.run.env_steps


def test_the_amortized_demo_trains_one_conditioned_run():
    cfg = PipelineConfig(
        task="block-rotate-z",
        budget="quick",
        evaluator="amortized",
        seeds=(0,),
        stage1_configs=("A21", "A0"),
        verify_baselines=("A21", "A0"),
        verify_tasks=("block-rotate-z",),
    )
    plan = E.plan_pipeline(cfg)
    assert plan.training_runs == 1  # `tactopt demo`: one conditioned run, every evaluation amortized
    # A21, A0; 23 new design configurations (PB24's A0 is stage 1's); D1..D6: 100 episodes each
    assert plan.episodes == (2 + 23 + 6) * 100


# -- calibration, time, the whole estimate ---------------------------------------------------


def _calibration(**kw) -> E.Calibration:
    key = E.machine_key()
    d = dict(
        cpu=key["cpu"],
        cores=key["cores"],
        version=key["version"],
        task="block",
        n_envs=2,
        env_steps_per_s=500.0,
        batch_sizes=(256, 1024),
        batch_seconds=(0.03, 0.08),
        measured_at="2026-12-24T00:00:00+00:00",
        wall_s=4.0,
        loadavg=(1.0, 1.0, 1.0),
    )
    return E.Calibration(**{**d, **kw})


def test_the_calibration_cache_is_keyed_by_machine(tmp_path):
    path = tmp_path / "c" / "calibration.json"
    assert E.load_calibration(path) is None
    cal = _calibration()
    E.save_calibration(_calibration(cpu="another CPU", env_steps_per_s=1.0), path)
    E.save_calibration(cal, path)
    assert E.load_calibration(path) == cal
    E.save_calibration(_calibration(env_steps_per_s=700.0), path)  # replaces this machine's entry
    assert E.load_calibration(path).env_steps_per_s == 700.0
    assert len(json.loads(path.read_text())["entries"]) == 2
    path.write_text("not json")
    assert E.load_calibration(path) is None


def test_calibrate_times_this_machine():
    cal = E.calibrate(rollouts=1, batches=2)
    assert cal.key == E.machine_key()
    assert cal.env_steps_per_s > 0 and all(s > 0 for s in cal.batch_seconds)
    assert cal.learner_batch_s(3072) >= cal.batch_seconds[0]


def test_time_runs_each_batch_on_the_jobs_and_projects_onto_workers():
    cal = _calibration()
    cfg = PipelineConfig(task="block", budget="quick", evaluator="rl", seeds=(0, 1, 2))
    plan = E.plan_pipeline(cfg)
    t = E.pipeline_time(plan, cal, jobs=2, workers=4)
    run_s = plan.run.env_steps / 500.0 + plan.run.grad_steps * cal.learner_batch_s(plan.run.batch)
    assert t.run_s == pytest.approx(run_s)
    assert t.core_hours == pytest.approx(plan.training_runs * run_s / 3600)
    stage1 = plan.stages[0]
    assert t.stage_wall_hours[0] == pytest.approx(math.ceil(stage1.training_runs / 2) * run_s / 3600)
    assert t.workers_wall_hours < t.wall_hours
    assert cal.learner_batch_s(640) == pytest.approx(0.03 + 0.05 * (640 - 256) / 768)


def test_the_batched_executor_is_timed_with_its_measured_factors(tmp_path):
    """A batched study: exploring env steps and learner batches faster by the factors in
    batched.json (the nearest measured envs a run and batch), the batch's runs on all cores;
    without the file, the pool's model."""
    from tactopt.runner import Executor

    cal = _calibration()
    cfg = PipelineConfig(task="block", budget="quick", evaluator="rl", seeds=(0, 1, 2))
    plan = E.plan_pipeline(cfg)
    (tmp_path / "batched.json").write_text(
        json.dumps(
            {
                "speed": {
                    "speed": [
                        {"batch": 512, "separate_over_batched": 0.8},
                        {"batch": 3072, "separate_over_batched": 1.5},
                    ]
                },
                "collect": {
                    "collect": [
                        {"n_envs_per_run": 4, "separate_over_joint": 1.1},
                        {"n_envs_per_run": 24, "separate_over_joint": 2.0},
                    ]
                },
            }
        )
    )
    t = E.pipeline_time(plan, cal, jobs=2, results_dir=tmp_path, executor=Executor.BATCHED)
    r = plan.run
    assert (r.batch, r.envs) == (512, 4)  # quick: the 512 and 4 rows
    want = (r.train_env_steps / 1.1 + r.test_env_steps + r.eval_env_steps) / 500.0
    want += r.grad_steps * cal.learner_batch_s(r.batch) / 0.8
    assert t.run_s == pytest.approx(want) and t.batched["learner"] == 0.8 and t.batched["collect"] == 1.1
    pool = E.pipeline_time(plan, cal, jobs=2, results_dir=tmp_path)
    assert pool.batched is None and pool.run_s == pytest.approx(cal.run_seconds(r))
    none = E.pipeline_time(plan, cal, jobs=2, results_dir=tmp_path / "nothing", executor=Executor.BATCHED)
    assert none.batched is None and none.run_s == pool.run_s


def test_the_estimate_is_a_stable_json_dict(tmp_path):
    cfg = PipelineConfig(task="block", budget="paper", method="paper", seeds=(0, 1, 2), evaluator="rl")
    est = E.estimate_pipeline(cfg, calibration=_calibration(), workers=3)
    d = json.loads(json.dumps(est.to_dict(), allow_nan=False))
    assert d["schema"] == E.SCHEMA
    assert set(d) >= {"study", "run", "stages", "totals", "time", "detectable", "budget_curve", "gpu"}
    assert d["totals"]["training_runs"] == 150 and d["gpu"] is None
    assert d["time"]["workers_source"] == (
        "projection: 3 x this machine's measured throughput, assumes no scheduling overhead"
    )
    assert "amortized_validation.json" in d["detectable"]["noise_source"]
    assert E.CURVE_FILE in d["budget_curve"]  # the committed curve, or that it does not exist yet
    # the paper's A92-A0 gap on block (A0 at 67.3 % of A92) at A92 success 0.4
    assert d["detectable"]["paper"][1]["delta"] == pytest.approx(0.4 * (1 - 0.673))


def test_seed_noise_and_the_gap_come_from_a_store_with_two_seeds(tmp_path):
    store = open_store(tmp_path / "s.db")
    ev = SyntheticEvaluator(store)
    from tactopt.analysis.evaluators import EvalRequest

    ev.evaluate([EvalRequest(c, "block", (0, 1, 2), "smoke") for c in ("A92", "A21", "A0")])
    cfg = PipelineConfig(task="block", budget="smoke", evaluator="synthetic", seeds=(0, 1))
    est = E.estimate_pipeline(cfg, store=store, store_name="s.db")
    assert est.detectable.noise_source.startswith("measured in s.db: A92 3 seeds")
    assert est.measured_gap.pair == ("A92", "A0") and est.measured_gap.seeds == (3, 3)
    with pytest.raises(E.EstimateError, match="holds no runs of task 'egg'"):
        E.estimate_pipeline(PipelineConfig(task="egg", budget="smoke", evaluator="synthetic"), store=store)


def test_without_any_seed_noise_the_mde_is_said_to_be_a_lower_bound(tmp_path):
    cfg = PipelineConfig(task="block", budget="quick", evaluator="rl", seeds=(0, 1, 2))
    est = E.estimate_pipeline(cfg, results_dir=tmp_path)
    assert est.detectable.noise_source == "unknown" and est.detectable.seed_sd is None
    assert any("lower bound" in n for n in est.detectable.notes)
    assert est.time is None and est.gpu is None


def test_the_budget_curve_line(tmp_path):
    assert "does not exist yet" in E.budget_curve("quick", tmp_path)
    gap = {"diff": 0.02, "se_paired_episodes": 0.03, "seed_level_se": 0.05, "seeds": [0, 1]}
    (tmp_path / E.CURVE_FILE).write_text(
        json.dumps({"curve": [{"env_steps": 100_000}, {"env_steps": 300_000, "A92_minus_A0": gap}]})
    )
    line = E.budget_curve("quick", tmp_path)  # 400k: past the last point
    assert "reaches 300,000" in line and "+0.020 (se 0.050, 2 seed(s))" in line
    assert "extrapolated" in line
    gap2 = {**gap, "diff": -0.01}
    (tmp_path / E.CURVE_FILE).write_text(
        json.dumps(
            {
                "curve": [
                    {"env_steps": 300_000, "A92_minus_A0": gap},
                    {"env_steps": 450_000, "A92_minus_A0": gap2},
                ]
            }
        )
    )
    assert "measured A92 - A0 at 450,000 env steps: -0.010" in E.budget_curve("quick", tmp_path)
    assert "the curve says" not in E.budget_curve("quick", tmp_path)  # no statement in the file
    rows = [{"env_steps": 450_000, "A92_minus_A0": gap2}]
    (tmp_path / E.CURVE_FILE).write_text(json.dumps({"curve": rows, "statement": "no snapshot separates"}))
    assert E.budget_curve("quick", tmp_path).endswith("; the curve says: no snapshot separates")
    (tmp_path / E.CURVE_FILE).write_text(json.dumps({"curve": [{"env_steps": 100_000}]}))
    assert "no A92-A0 point yet" in E.budget_curve("quick", tmp_path)


def test_only_a_result_that_says_it_was_measured_on_a_gpu_counts(tmp_path):
    """``"gpu": "not measured ..."`` (or a CPU ``device`` field) is not a GPU figure."""
    (tmp_path / "a.json").write_text(json.dumps({"gpu": "not measured (no GPU on this machine)"}))
    (tmp_path / "b.json").write_text(json.dumps({"machine": {"device": "cpu"}, "device": "CPU"}))
    assert E.gpu_measurement(tmp_path) is None
    (tmp_path / "c.json").write_text(json.dumps({"measured_on_gpu": "NVIDIA H100"}))
    assert E.gpu_measurement(tmp_path) == {"file": "benchmarks/results/c.json", "device": "NVIDIA H100"}
