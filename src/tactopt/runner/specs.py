"""Run specs: (task, configuration, seed, budget) -> a :class:`RunSpec` whose key says it all."""

from __future__ import annotations

from tactopt.configs import Config, is_named, resolve
from tactopt.envs import TouchMode, resolve_task
from tactopt.envs.spec_tasks import task_name
from tactopt.envs.tasks import task_hand
from tactopt.errors import InputError
from tactopt.store import RunSpec
from tactopt.training import Budget, DDPGHerArgs, get_budget, run_params


def make_spec(
    task: str,
    config: str | Config,
    seed: int,
    budget: str | Budget,
    args: DDPGHerArgs | None = None,
    touch: str = "boolean",
    conditioning=None,
) -> RunSpec:
    """The spec of one DDPG+HER training run.

    Parameters
    ----------
    task : short task name (:data:`tactopt.envs.TASKS`), or a hand spec file ``NAME.toml`` (its
        cube task, registered: :func:`tactopt.envs.spec_tasks.task_name`); unknown ->
        ``ValueError`` listing them.
    config : configuration spec (``A21``, ``A21[Thumb2,Ring2]``, a mask, a config file) or a
        :class:`tactopt.configs.Config`; stored under its canonical name, and, unless that name
        alone rebuilds it (:func:`tactopt.configs.is_named`), with its channels' sensors in
        ``params["config"]``; invalid -> :class:`tactopt.configs.ConfigError`.
    seed : random seed.
    budget : preset name (``paper``, ``quick``, ``smoke``) or a :class:`Budget`; unknown ->
        :class:`tactopt.training.BudgetError` listing the presets.
    args : algorithm hyperparameters (default: Baselines HER's).
    touch : ``boolean`` (the paper's) or ``continuous`` touch readings.
    conditioning : a :class:`tactopt.conditioning.MaskDistribution` (or its text, e.g.
        ``keep-p``) for a configuration-conditioned run: ``config`` is then the base whose
        subsets the policy learns, each episode drawing one; the distribution enters the key.
        An unsamplable one -> :class:`tactopt.conditioning.MaskDistributionError`.

    Returns
    -------
    A :class:`RunSpec` whose ``params`` hold the budget's numbers, the hyperparameters and the
    number of channels, so its key changes whenever any of them does.
    """
    task = task_name(task)  # a hand spec NAME.toml: its cube task, registered here
    resolve_task(task)
    hand = task_hand(task)  # once: every use below reads this one Hand
    cfg = resolve(config, hand=hand)  # a config of another hand: error naming it
    b = get_budget(budget)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    touch = TouchMode(touch).value
    if conditioning is not None:
        from tactopt.conditioning import ConditionedConfig, MaskDistribution

        if not isinstance(conditioning, MaskDistribution):
            conditioning = MaskDistribution.parse(str(conditioning))
        ConditionedConfig(cfg, conditioning)  # validates: a list of subsets of this base
    params = run_params(b, args or DDPGHerArgs(), cfg.n_channels, touch, conditioning)
    if cfg.hand != "shadow":  # the robot, for readers of the store (Fig. 7); Shadow keys unchanged
        params["hand"] = cfg.hand
    if hand.model_version != 1:  # a revised packaged model: its runs are other runs
        params["hand_model"] = hand.model_version
    if hand.digest is not None:
        # a hand spec's hand: its content in the key (an edited spec or model is another run),
        # and what a worker matches the spec files against (tactopt.envs.spec_tasks)
        params["hand_spec"] = hand.digest
    if not is_named(cfg):
        # a file's name may not resolve again, and two files may share one: the spec (so the
        # key) carries the channels, and the worker rebuilds the Config from them
        params["config"] = cfg.to_dict()
    return RunSpec(task=task, config=cfg.name, seed=int(seed), budget=b.name, evaluator="rl", params=params)
