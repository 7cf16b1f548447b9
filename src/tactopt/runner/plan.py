"""Experiment plans: tasks x configurations x seeds at one budget, from TOML.

.. code-block:: toml

    name = "block-pruning"
    tasks = ["block"]
    configs = ["A92", "A62", "A39", "A29", "A21", "A0"]
    seeds = 3          # 3 -> seeds 0, 1, 2; or an explicit list [0, 1, 2]
    budget = "paper"

A task may also be a hand spec file (``tasks = ["myhand.toml"]``, relative to the plan):
its cube task (:func:`tactopt.envs.spec_tasks.register_cube_task`), registered here and in
every worker (:attr:`tactopt.runner.RunOptions.hand_specs`).

Everything is checked when the plan is built (unknown task, configuration or budget, empty
lists, non-positive counts, duplicates, unknown keys, a value of the wrong type, more runs
than :data:`MAX_RUNS` unless the caller raises the cap): a bad plan is a :class:`PlanError`
before anything runs. Each configuration and the budget are resolved once, there: the plan
holds :class:`~tactopt.configs.Config` and :class:`~tactopt.training.Budget` objects, and its
specs are built from them (a configuration file is read once, not once per run).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactopt.configs import Config, ConfigError, resolve
from tactopt.envs import resolve_task
from tactopt.envs.spec_tasks import register_cube_task
from tactopt.envs.tasks import task_hand
from tactopt.errors import InputError, clip, parse_table_file, read_user_file
from tactopt.hands.spec import load_hand_spec
from tactopt.runner.executors import run_specs
from tactopt.runner.options import RunOptions, options_from
from tactopt.runner.specs import make_spec
from tactopt.store import RunRecord, RunSpec, Store
from tactopt.training import Budget, BudgetError, get_budget


class PlanError(InputError):
    """The plan is invalid; the message says which field and why."""


#: The most runs a plan may expand to unless the caller raises the cap (``tactopt run
#: --max-runs``). The paper's largest stage is 22 configurations x 3 seeds = 66 runs; a
#: thousand is a large pipeline (about 1,000 core-hours at ``quick``), so a plan above it is far
#: more often a typo (``seeds = 100000`` for ``[100000]``) than a wish, and would fill the
#: store with pending runs before the first one trains.
MAX_RUNS = 1000

_ITEM = {"tasks": "a task name or a hand spec file (a string)", "configs": "a configuration (a string)"}


def _check_count(counts: Mapping[str, int], max_runs: int | None, name: str) -> None:
    """Refuse a plan of more than ``max_runs`` runs, before its lists are expanded."""
    n = 1
    for v in counts.values():
        n *= v
    if max_runs is not None and n > max_runs:
        parts = " x ".join(f"{v:,} {k}" for k, v in counts.items())
        raise PlanError(
            f"plan {name!r} expands to {n:,} runs ({parts}), more than the cap of {max_runs:,};"
            f" check the plan, or raise the cap (tactopt run --max-runs {n})"
        )


@dataclass(frozen=True)
class Plan:
    """Runs = every (task, configuration, seed) at ``budget``.

    Parameters
    ----------
    tasks : short task names.
    configs : configurations, as names (``A21``, ``A21[Thumb2]``, a mask, a file) or
        :class:`~tactopt.configs.Config` objects; each is resolved once, and the plan holds
        the objects.
    seeds : non-negative integers.
    budget : a preset name or a :class:`~tactopt.training.Budget`; held as the object.
    name : the plan's name (for messages).
    """

    tasks: tuple[str, ...]
    configs: tuple[Config, ...]
    seeds: tuple[int, ...]
    budget: Budget
    name: str = "plan"
    #: The cap on :attr:`n_runs` (``None``: no cap); not part of the plan's identity.
    max_runs: int | None = field(default=MAX_RUNS, compare=False, repr=False)

    def __post_init__(self):
        for key in ("tasks", "configs", "seeds"):
            v = getattr(self, key)
            if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
                raise PlanError(f"plan {self.name!r}: {key} must be a list, got {clip(v)}")
            if len(v) == 0:
                raise PlanError(f"plan {self.name!r}: {key} is empty")
        _check_count(
            {k: len(getattr(self, k)) for k in ("tasks", "configs", "seeds")}, self.max_runs, self.name
        )
        for key in ("tasks", "configs", "seeds"):
            v = getattr(self, key)
            for item in v:
                ok = (
                    isinstance(item, int) and not isinstance(item, bool)
                    if key == "seeds"
                    else (isinstance(item, str) or (key == "configs" and isinstance(item, Config)))
                )
                if not ok:
                    want = _ITEM.get(key, "a non-negative integer")
                    raise PlanError(f"plan {self.name!r}: each of {key} must be {want}, got {clip(item)}")
            if len(set(v)) != len(v):
                dups = sorted(str(x) for x, n in Counter(v).items() if n > 1)
                raise PlanError(f"plan {self.name!r}: {key} has duplicates: {clip(dups)}")
            object.__setattr__(self, key, tuple(v))
        for t in self.tasks:
            try:
                resolve_task(t)
            except ValueError as e:
                raise PlanError(f"plan {self.name!r}: {e}") from None
        # a configuration name means channels of one hand (A17 on the Allegro hand), so the
        # plan's tasks share one hand and each configuration is resolved for it, once
        hands = sorted({task_hand(t).name for t in self.tasks})
        if len(hands) > 1:
            raise PlanError(
                f"plan {self.name!r}: tasks {list(self.tasks)} are on different hands {hands};"
                " write one plan per hand"
            )
        configs = []
        for c in self.configs:
            try:
                configs.append(resolve(c, hand=hands[0]))
            except ConfigError as e:
                raise PlanError(f"plan {self.name!r}: configuration {c!r}: {e}") from None
        object.__setattr__(self, "configs", tuple(configs))
        canon = [c.name for c in configs]
        if len(set(canon)) != len(canon):
            raise PlanError(f"plan {self.name!r}: configs name the same configuration twice: {canon}")
        for s in self.seeds:
            if not isinstance(s, int) or isinstance(s, bool) or s < 0:
                raise PlanError(f"plan {self.name!r}: seeds must be non-negative integers, got {s!r}")
        try:
            object.__setattr__(self, "budget", get_budget(self.budget))
        except BudgetError as e:
            raise PlanError(f"plan {self.name!r}: {e}") from None

    @property
    def n_runs(self) -> int:
        return len(self.tasks) * len(self.configs) * len(self.seeds)

    def specs(self) -> list[RunSpec]:
        """One spec per (task, configuration, seed), in that nesting order."""
        return [make_spec(t, c, s, self.budget) for t in self.tasks for c in self.configs for s in self.seeds]

    @classmethod
    def from_dict(
        cls, raw: Mapping[str, Any], source: str = "<dict>", max_runs: int | None = MAX_RUNS
    ) -> Plan:
        """The plan of a TOML table; ``max_runs`` as :attr:`max_runs`."""
        allowed = {"name", "tasks", "configs", "seeds", "budget"}
        unknown = set(raw) - allowed
        if unknown:
            raise PlanError(f"{source}: unknown keys {sorted(unknown)}; allowed: {sorted(allowed)}")
        missing = {"tasks", "configs", "seeds", "budget"} - set(raw)
        if missing:
            raise PlanError(f"{source}: missing keys {sorted(missing)}")
        seeds = raw["seeds"]
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            if seeds < 1:
                raise PlanError(f"{source}: seeds must be a positive count or a list, got {seeds}")
            # counted before the list is built: `seeds = 10**12` must not build it
            counts = {k: len(raw[k]) if isinstance(raw[k], list) else 1 for k in ("tasks", "configs")}
            _check_count({**counts, "seeds": seeds}, max_runs, str(raw.get("name", Path(source).stem)))
            seeds = list(range(seeds))
        if not isinstance(raw["budget"], str):
            raise PlanError(f"{source}: budget must be a preset name, got {clip(raw['budget'])}")
        if not isinstance(raw.get("name", ""), str):
            raise PlanError(f"{source}: name must be a string, got {clip(raw['name'])}")
        tasks = raw["tasks"]
        if isinstance(tasks, list):
            base = Path(source).parent
            tasks = [_spec_task(base / t, source) if _is_spec(t) else t for t in tasks]
        return cls(
            tasks=tasks,
            configs=raw["configs"],
            seeds=seeds,
            budget=raw["budget"],
            name=str(raw.get("name", Path(source).stem)),
            max_runs=max_runs,
        )


def _is_spec(task) -> bool:
    return isinstance(task, str) and task.lower().endswith(".toml")


def _spec_task(path: Path, source: str) -> str:
    """The cube task of the hand spec at ``path``, registered in this process."""
    try:
        return register_cube_task(load_hand_spec(path)).name
    except InputError as e:
        raise PlanError(f"{source}: tasks: {e}") from None


def load_plan(path: str | Path, max_runs: int | None = MAX_RUNS) -> Plan:
    """Read and validate a TOML plan; a bad one is a :class:`PlanError`.

    ``max_runs``: refuse a plan of more runs (:data:`MAX_RUNS`; ``None``: no cap).
    """
    p = Path(path)
    # missing, a directory, unreadable, not UTF-8, a name too long for the OS
    text = read_user_file(p, "plan file", PlanError)
    # not TOML, nested too deeply for the parser, or a number of more than 4300 digits
    raw = parse_table_file(text, ".toml", f"plan file {clip(str(p))} is malformed", PlanError)
    return Plan.from_dict(raw, source=str(p), max_runs=max_runs)


def run_plan(
    plan: Plan | str | Path, store: Store, options: RunOptions | None = None, **legacy
) -> list[RunRecord]:
    """Run every spec of ``plan`` (a :class:`Plan` or a TOML path) through :func:`run_specs`.

    A plan path is loaded and validated first, so a bad plan raises :class:`PlanError` before
    the store is touched. ``options`` and ``**legacy`` (the old keyword arguments, for one
    release) as for :func:`run_specs`.
    """
    options = options_from(options, legacy, "run_plan", progress=True)
    if not isinstance(plan, Plan):
        plan = load_plan(plan)
    return run_specs(plan.specs(), store, options)
