"""tactopt: which touch sensors does a tactile robot hand need, and how many?

The Python API, for notebooks and scripts: everything below is importable from ``tactopt``
itself, in pipeline order (the README's "Python API" section runs them end to end).

* configurations: :func:`resolve`, :func:`subset`, :func:`builtin`, :data:`BUILTIN_NAMES`,
  :func:`list_configs`, :func:`load_config_file`, :func:`parse_mask`, :func:`mask_to_config`;
* sensors: :func:`shadow_hand_sensors`;
* environments: :func:`make_env`, :data:`TASKS`;
* training: :func:`train` (one run into a store, by path or object), :func:`train_one`,
  :class:`RunOptions`, :func:`get_budget`, :class:`Budget`;
* evaluation: :func:`load_policy`, :func:`evaluate` (a loaded policy),
  :func:`evaluate_policy` (any ``policy(o, g) -> u``), :func:`standard_error`;
* the selection pipeline: :class:`PipelineConfig` (validated once) and :class:`Pipeline`,
  giving a :class:`PipelineRun` whose ``result`` is the typed :class:`PipelineResult`;
  :func:`run_pipeline` (the same from keyword arguments), :class:`SyntheticEvaluator`,
  :class:`SyntheticLandscape`, :func:`make_evaluator`;
* ask/tell strategies: :func:`make_strategy` (``ask`` / ``tell`` / ``tell_many`` /
  ``should_stop`` / ``observations``), :data:`STRATEGIES`;
* results: :func:`open_store`, :func:`runs_frame` / :func:`epochs_frame` (the export schema,
  docs/export.md; ``store.dataframe()`` is the same frame).

Why the attributes are lazy (PEP 562 ``__getattr__``): the CLI imports this package for
every command, and many commands (``configs``, ``runs``, ``--help``) never need torch,
Gymnasium or MuJoCo, which take seconds to import. A name is imported from its module on
first access and cached in this module's namespace, so ``import tactopt`` costs nothing and
``from tactopt import make_env`` imports just what ``make_env`` needs.
"""

from __future__ import annotations

import importlib

from tactopt.version import __version__ as __version__  # re-exported

#: public name -> the module it lives in (imported on first access).
_LAZY: dict[str, str] = {
    # sensors
    "shadow_hand_sensors": "tactopt.sensors",
    "SensorSet": "tactopt.sensors",
    # configurations
    "BUILTIN_NAMES": "tactopt.configs",
    "A21_CHANNELS": "tactopt.configs",
    "Config": "tactopt.configs",
    "Channel": "tactopt.configs",
    "ConfigError": "tactopt.configs",
    "builtin": "tactopt.configs",
    "list_configs": "tactopt.configs",
    "resolve": "tactopt.configs",
    "subset": "tactopt.configs",
    "load_config_file": "tactopt.configs",
    "parse_mask": "tactopt.configs",
    "mask_to_config": "tactopt.configs",
    "config_to_mask": "tactopt.configs",
    # environments
    "TASKS": "tactopt.envs",
    "make_env": "tactopt.envs",
    # training
    "Budget": "tactopt.training.budget",
    "BUDGETS": "tactopt.training.budget",
    "get_budget": "tactopt.training.budget",
    "train_one": "tactopt.runner",
    "RunOptions": "tactopt.runner",
    # evaluation
    "evaluate_policy": "tactopt.training.evaluate",
    "standard_error": "tactopt.training.evaluate",
    "load_policy": "tactopt.training.policy",
    "evaluate": "tactopt.training.policy",
    # the selection pipeline
    "PipelineConfig": "tactopt.analysis.pipeline",
    "PipelineConfigError": "tactopt.analysis.pipeline",
    "PipelineRun": "tactopt.analysis.pipeline",
    "Pipeline": "tactopt.analysis.pipeline",
    "PipelineResult": "tactopt.analysis.result",
    "run_pipeline": "tactopt.analysis.pipeline",
    "SyntheticEvaluator": "tactopt.analysis.evaluators",
    "make_evaluator": "tactopt.analysis.evaluators",
    "SyntheticLandscape": "tactopt.analysis.landscape",
    # ask/tell strategies
    "STRATEGIES": "tactopt.analysis.strategies",
    "DEFAULT_STRATEGY": "tactopt.analysis.strategies",
    "Strategy": "tactopt.analysis.strategies",
    "make_strategy": "tactopt.analysis.strategies",
    # results
    "open_store": "tactopt.store",
    "Store": "tactopt.store",
    "RunRecord": "tactopt.store",
    "runs_frame": "tactopt.store.export",
    "epochs_frame": "tactopt.store.export",
    # errors a caller may catch
    "InputError": "tactopt.errors",
}

# Names defined here (not lazily) are listed too, so ``dir(tactopt)`` and ``import *`` see
# one list.
__all__ = sorted([*_LAZY, "__version__", "train"])


def __getattr__(name: str):
    # PEP 562: only called for names not already in the module's namespace.
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tactopt' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # cache: the next access is a plain attribute lookup
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


def train(task: str, config, seed: int = 0, budget="smoke", store="results/tactopt.db", **kwargs):
    """Train one run into ``store`` (resuming it if it was interrupted) and return its record.

    A friendlier :func:`train_one`: ``store`` may be a path (opened, and closed again when
    this function opened it) and ``budget`` defaults to ``smoke`` (seconds; for trying
    things out). A run already complete in the store is returned without training.

    Parameters
    ----------
    task : str
        A task name (``tactopt tasks``), e.g. ``"block-rotate-z"``.
    config : str or Config
        A configuration (:func:`resolve` accepts the same).
    seed : int
        The run's seed.
    budget : str or Budget
        A budget preset (:data:`BUDGETS`) or a :class:`Budget`.
    store : str, Path or Store
        Where the run, its epochs and its artifacts' paths go.
    **kwargs
        Passed on to :func:`train_one`: how the run executes (``options``, a
        :class:`tactopt.runner.RunOptions`) and what it trains (``args``, ``conditioning``).

    Returns
    -------
    RunRecord
        ``state`` is ``complete`` or ``failed`` (then ``error`` holds the traceback); the
        success rates are in ``result``.
    """
    # imported here: the runner pulls in torch (see the module docstring)
    from tactopt.runner import train_one
    from tactopt.store import Store, open_store

    own = not isinstance(store, Store)
    s = open_store(store) if own else store
    try:
        return train_one(task, config, seed, budget, s, **kwargs)
    finally:
        if own:
            s.close()
