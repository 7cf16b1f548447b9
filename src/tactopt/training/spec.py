"""A training run's spec read back as what it trains on: configuration, env config, layout.

Pure functions of a :class:`~tactopt.store.RunSpec` (no torch): the training loop
(``training/run.py``), the policy files (``training/policy.py``), the runner and transfer
all rebuild a run's configuration from its spec through these, so they sit below all of
them and none needs to import another for it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from tactopt.conditioning import ConditionedConfig, MaskDistribution
from tactopt.configs import Config, config_from_dict, resolve
from tactopt.envs.tasks import task_hand
from tactopt.sensors.shadow import NON_TOUCH_OBS_DIM
from tactopt.store import RunSpec

__all__ = ["bool_entries", "env_config", "masked_channels", "spec_config"]


def spec_config(spec: RunSpec) -> Config:
    """The run's configuration, rebuilt from the spec alone (never from a file path).

    Parameters
    ----------
    spec : a training run's spec (:func:`tactopt.runner.make_spec`).

    Returns
    -------
    Config
        From ``params["config"]`` (the channels and their sensors) where the spec carries
        them, else from the canonical name in ``spec.config`` (a built-in, ``BASE[...]``
        or mask; see :func:`tactopt.configs.is_named`).
    """
    hand = task_hand(spec.task)  # "A17" is the Allegro's on allegro-cube
    stored = spec.params.get("config")
    if stored is not None:
        return config_from_dict(stored, source=f"run {spec.key}", hand=hand)
    return resolve(spec.config, hand=hand)


def env_config(spec: RunSpec):
    """What the run's envs are built with: its config, or its conditioned base + mask distribution."""
    config = spec_config(spec)
    cond = spec.params.get("conditioning")
    if cond is None:
        return config
    return ConditionedConfig(config, MaskDistribution.from_dict(cond))


def masked_channels(params: Mapping[str, Any]) -> int:
    """Touch channels of a conditioned run's observation (0 for an ordinary run)."""
    return int(params["n_channels"]) if params.get("conditioning") is not None else 0


def bool_entries(params: Mapping[str, Any], obs_dim: int) -> int:
    """Trailing observation entries that are exactly 0/1 (kept as bits in the replay buffer).

    Boolean touch: every channel (and a conditioned run's mask), i.e. all but the robot and
    object entries (61 on the Shadow Hand); continuous touch: a conditioned run's mask only.
    """
    if params.get("touch", "boolean") == "boolean":
        if "n_channels" not in params:  # a run recorded before params held it: the Shadow Hand's
            return obs_dim - NON_TOUCH_OBS_DIM
        return int(params["n_channels"]) + masked_channels(params)
    return masked_channels(params)
