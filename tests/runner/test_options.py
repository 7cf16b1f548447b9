"""RunOptions (validated once, shared by train_one / run_specs / run_plan) and parse-once plans."""

import pytest

from tactopt.configs import resolve
from tactopt.envs.batched import Stepper
from tactopt.runner import (
    Executor,
    Plan,
    PlanError,
    RunOptions,
    RunOptionsError,
    load_plan,
    make_spec,
    run_plan,
    run_specs,
    train_one,
)
from tactopt.runner.options import options_from
from tactopt.store import SQLiteStore
from tactopt.training import TrainingCallback, get_budget


def test_strings_become_enums_and_defaults_are_documented():
    o = RunOptions(executor="inline", stepper="gym")
    assert o.executor is Executor.INLINE and o.stepper is Stepper.GYM
    d = RunOptions()
    assert (
        d.executor,
        d.torch_threads,
        d.device,
        d.runs_per_gpu,
        d.progress,
        d.tensorboard,
        d.callbacks,
    ) == (
        Executor.POOL,
        None,
        "auto",
        1,
        None,
        True,
        (),
    )
    with pytest.raises(AttributeError):
        d.jobs = 3  # frozen


@pytest.mark.parametrize(
    "field, value",
    [
        ("executor", "slurm"),
        ("jobs", 0),
        ("jobs", 1.5),
        ("env_procs", -1),
        ("torch_threads", True),
        ("stepper", "fast"),
        ("poll_s", 0),
        ("poll_s", float("nan")),
        ("progress", "yes"),
        ("callbacks", [object()]),
        ("steal", "no"),
        ("artifacts_root", 3),
        ("address", ""),
        ("device", "gpu"),
        ("device", "cuda:x"),
        ("runs_per_gpu", 0),
        ("runs_per_gpu", None),
    ],
)
def test_a_bad_option_is_an_input_error_naming_the_field(field, value):
    with pytest.raises(RunOptionsError, match=field):
        RunOptions(**{field: value})
    assert issubclass(RunOptionsError, ValueError)


def test_resolved_fills_machine_defaults_and_drops_in_process_parts(tmp_path):
    class Hook(TrainingCallback):
        pass

    o = RunOptions(executor="inline", progress=print, callbacks=[Hook()])
    r = o.resolved(str(tmp_path), n_todo=5)
    assert r.jobs == 1 and r.env_procs >= 1 and r.artifacts_root == str(tmp_path)
    assert r.torch_threads == r.env_procs  # the learner gets the run's cores
    assert r.progress is None and r.callbacks == ()
    assert RunOptions(jobs=3, env_procs=2).resolved("x", 9).env_procs == 2
    assert RunOptions(jobs=2).resolved("x", 1).jobs == 2


def test_legacy_keywords_build_the_same_options():
    legacy = options_from(None, {"executor": "inline", "jobs": 2, "tensorboard": False}, "run_specs")
    assert legacy == RunOptions(executor="inline", jobs=2, tensorboard=False)
    # the old functions' own defaults still apply to keywords not given
    assert options_from(None, {}, "run_specs", progress=True).progress is True
    with pytest.raises(RunOptionsError, match="not both"):
        options_from(RunOptions(), {"jobs": 2}, "run_specs")
    with pytest.raises(TypeError, match="jbos"):
        options_from(None, {"jbos": 2}, "run_specs")


def test_bad_options_leave_the_store_untouched(tmp_path):
    store = SQLiteStore(tmp_path / "r.db")
    spec = make_spec("block-rotate-z", "A0", 0, "smoke")
    with pytest.raises(RunOptionsError, match="jobs"):
        run_specs([spec], store, jobs=0)
    with pytest.raises(RunOptionsError, match="callbacks"):
        run_specs([spec], store, RunOptions(executor="pool", callbacks=[TrainingCallback()]))
    with pytest.raises(RunOptionsError, match="env_procs"):
        train_one("block-rotate-z", "A0", 0, "smoke", store, env_procs=0)
    with pytest.raises(RunOptionsError, match="executor"):
        run_plan(Plan(("block",), ("A0",), (0,), "smoke"), store, executor="nope")
    assert store.runs() == []


def test_a_plan_resolves_its_configurations_and_budget_once(tmp_path):
    f = tmp_path / "tips.toml"
    f.write_text('name = "tips"\n[[channels]]\nname = "Tip"\nsensors = ["thtip_tip", "fftip_tip"]\n')
    p = tmp_path / "plan.toml"
    p.write_text(f'tasks = ["block"]\nconfigs = ["A21", "{f}"]\nseeds = 2\nbudget = "smoke"\n')
    plan = load_plan(p)
    assert plan.configs[0] == resolve("A21") and plan.budget == get_budget("smoke")
    f.unlink()  # the plan holds the configuration: its specs never read the file again
    specs = plan.specs()
    assert len(specs) == 4 and {s.config for s in specs} == {"A21", "tips"}
    tips = [s for s in specs if s.config == "tips"][0]
    assert resolve("A21") != plan.configs[1] and plan.configs[1].n_channels == 1
    assert tips.params["n_channels"] == 1 and "config" in tips.params
    # objects or names: one plan, the same keys
    same = Plan(("block",), (resolve("A21"), plan.configs[1]), (0, 1), get_budget("smoke"))
    assert [s.key for s in same.specs()] == [s.key for s in specs]


def test_the_cli_passes_resolved_objects_down(tmp_path, monkeypatch):
    """`tactopt train` / `tactopt run` parse once: the runner gets a RunSpec (or Plan) and RunOptions."""
    import tactopt.runner
    from tactopt.cli import main
    from tactopt.configs import Config
    from tactopt.store import RunSpec

    seen = {}

    def fake_train_spec(spec, store, options):
        seen["train"] = (spec, options)
        return store.submit(spec)  # pending: the CLI exits 1

    def fake_run_plan(plan, store, options):
        seen["run"] = (plan, options)
        return []

    monkeypatch.setattr(tactopt.runner, "run_spec", fake_train_spec)
    monkeypatch.setattr(tactopt.runner, "run_plan", fake_run_plan)
    db = str(tmp_path / "s.db")
    main(["train", "--config", "A21[Thumb2]", "--budget", "smoke", "--store", db, "--env-procs", "1"])
    spec, options = seen["train"]
    assert isinstance(spec, RunSpec) and spec == make_spec("block", "A21[Thumb2]", 0, "smoke")
    assert options.env_procs == 1 and options.progress is True and "conditioning" not in spec.params
    p = tmp_path / "p.toml"
    p.write_text('tasks = ["block"]\nconfigs = ["A0"]\nseeds = 1\nbudget = "smoke"\n')
    main(["run", str(p), "--store", db, "--executor", "inline", "-j", "1"])
    plan, options = seen["run"]
    assert isinstance(plan, Plan) and isinstance(plan.configs[0], Config)
    assert options.executor is Executor.INLINE and options.jobs == 1


def test_a_plan_resolves_configurations_for_its_tasks_hand():
    plan = Plan(("allegro-cube",), ("A17",), (0,), "smoke")
    assert plan.configs[0].hand == "allegro" and plan.specs()[0].params["hand"] == "allegro"
    with pytest.raises(PlanError, match="different hands"):
        Plan(("allegro-cube", "block"), ("A0",), (0,), "smoke")


def test_omp_num_threads_caps_the_learners_default_threads(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert RunOptions(env_procs=2).resolved(str(tmp_path), 1).torch_threads == 1
    assert (
        RunOptions(env_procs=2, torch_threads=2).resolved(str(tmp_path), 1).torch_threads == 2
    )  # explicit wins
    monkeypatch.setenv("OMP_NUM_THREADS", "junk")
    assert RunOptions(env_procs=2).resolved(str(tmp_path), 1).torch_threads == 2
