"""Configuration-conditioned observations: one policy for every subset of a base configuration.

A *conditioned* env keeps the base configuration's channel layout, zeroes the channels that
are absent in the current episode and appends the presence mask (1 = channel present), so
actor and critic see which channels exist. Each episode draws its subset from a
:class:`MaskDistribution`:

``keep-p`` (default)
    a keep-probability ``p ~ U(low, high)`` per episode (default ``U(0, 1)``), then each
    channel kept independently with probability ``p``. Every subset size is common, unlike
    ``uniform``, whose subsets concentrate around half the channels.
``uniform``
    uniform over all ``2^n`` subsets (each channel kept with probability 1/2).
``list``
    uniform over an explicit list of subsets of the base (e.g. the paper's design points),
    written ``list:A21[Thumb2,Ring2];A0;A21`` (``;`` separates, since names contain commas).

A fixed configuration ``c`` (evaluation) is the ``list`` of one subset. The subset of an
episode is drawn from that episode's reset seed (:meth:`MaskDistribution.sample`), so
conditioned envs hold no random state that the number of env processes could change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tactopt.configs import Config, canonical_name, resolve
from tactopt.errors import InputError

#: Mixed into each episode's reset seed to draw its subset (a stream separate from the env's).
MASK_STREAM = 0x6D61736B  # "mask"

KINDS = ("keep-p", "uniform", "list")


class MaskDistributionError(InputError):
    """A mask distribution that cannot be sampled (unknown kind, empty list, bad range ...)."""


@dataclass(frozen=True)
class MaskDistribution:
    """How each episode chooses the subset of the base's channels that is present.

    Parameters
    ----------
    kind : ``keep-p``, ``uniform`` or ``list``.
    low, high : range of the per-episode keep-probability (``keep-p`` only), ``0 <= low <= high <= 1``.
    subsets : configuration names (``list`` only); resolved against a base by
        :class:`ConditionedConfig`.
    """

    kind: str = "keep-p"
    low: float = 0.0
    high: float = 1.0
    subsets: tuple[str, ...] = ()

    def __post_init__(self):
        if self.kind not in KINDS:
            raise MaskDistributionError(f"mask distribution {self.kind!r}: choose one of {list(KINDS)}")
        if self.kind == "keep-p":
            lo, hi = float(self.low), float(self.high)
            if not (0.0 <= lo <= hi <= 1.0):
                raise MaskDistributionError(
                    f"mask distribution keep-p: need 0 <= low <= high <= 1, got low={self.low}, high={self.high}"
                )
        if self.kind == "list" and not self.subsets:
            raise MaskDistributionError("mask distribution list: give at least one configuration")
        if self.kind != "list" and self.subsets:
            raise MaskDistributionError(f"mask distribution {self.kind}: subsets are for kind 'list' only")
        object.__setattr__(self, "subsets", tuple(str(s) for s in self.subsets))

    @classmethod
    def parse(cls, text: str) -> MaskDistribution:
        """From ``keep-p``, ``keep-p:LOW:HIGH``, ``uniform`` or ``list:CFG;CFG;...``."""
        t = str(text).strip()
        kind, sep, rest = t.partition(":")
        kind = kind.strip()
        if kind == "list":
            names = [x.strip() for x in rest.split(";") if x.strip()]
            return cls("list", subsets=tuple(names))
        if kind == "keep-p" and sep:
            parts = rest.split(":")
            try:
                lo, hi = (float(x) for x in parts)
            except ValueError:
                raise MaskDistributionError(
                    f"mask distribution {text!r}: write keep-p:LOW:HIGH, e.g. keep-p:0.2:1"
                ) from None
            return cls("keep-p", lo, hi)
        if sep:
            raise MaskDistributionError(
                f"mask distribution {text!r}: only keep-p and list take ':' arguments"
            )
        return cls(kind)

    def to_dict(self) -> dict:
        d: dict = {"kind": self.kind}
        if self.kind == "keep-p":
            d.update(low=float(self.low), high=float(self.high))
        if self.kind == "list":
            d["subsets"] = list(self.subsets)
        return d

    @classmethod
    def from_dict(cls, d) -> MaskDistribution:
        return cls(
            d["kind"], float(d.get("low", 0.0)), float(d.get("high", 1.0)), tuple(d.get("subsets", ()))
        )

    def __str__(self) -> str:
        if self.kind == "keep-p":
            return "keep-p" if (self.low, self.high) == (0.0, 1.0) else f"keep-p:{self.low:g}:{self.high:g}"
        if self.kind == "list":
            return "list:" + ";".join(self.subsets)
        return self.kind


def presence(base: Config, config: Config | str) -> np.ndarray:
    """Presence mask of ``config`` over ``base``'s channels; a channel outside the base is an error."""
    c = resolve(config)
    chans = {ch.name: ch for ch in base.channels}
    for ch in c.channels:
        if chans.get(ch.name) != ch:
            raise InputError(
                f"configuration {c.name!r} is not a subset of the conditioned base {base.name!r} "
                f"(channel {ch.name!r}); its channels are {base.channel_names}"
            )
    names = set(c.channel_names)
    return np.array([n in names for n in base.channel_names], dtype=bool)


@dataclass(frozen=True)
class ConditionedConfig:
    """A base configuration plus the distribution of present subsets (what a conditioned env needs).

    Parameters
    ----------
    base : the configuration whose channel layout the observation keeps (or its name, read here).
    dist : the per-episode subset distribution; ``list`` entries must be subsets of ``base``.
    """

    base: Config
    dist: MaskDistribution = field(default_factory=MaskDistribution)
    masks: tuple[tuple[bool, ...], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        base = resolve(self.base)
        object.__setattr__(self, "base", base)
        if base.n_channels == 0:
            raise MaskDistributionError(f"base configuration {base.name!r} has no channels to condition on")
        masks: tuple = ()
        if self.dist.kind == "list":
            try:
                masks = tuple(tuple(bool(b) for b in presence(base, s)) for s in self.dist.subsets)
            except InputError as e:
                raise MaskDistributionError(f"mask distribution {self.dist}: {e}") from None
        object.__setattr__(self, "masks", masks)

    @classmethod
    def fixed(cls, base: Config | str, config: Config | str) -> ConditionedConfig:
        """Every episode with exactly ``config`` present (how a configuration is evaluated)."""
        return cls(base, MaskDistribution("list", subsets=(canonical_name(config),)))  # base: __post_init__

    @property
    def n_channels(self) -> int:
        """Channels of the base (the observation holds these plus as many mask entries)."""
        return self.base.n_channels

    @property
    def name(self) -> str:
        return f"{self.base.name}|{self.dist}"

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One episode's presence mask (bool, one entry per base channel)."""
        n = self.base.n_channels
        d = self.dist
        if d.kind == "keep-p":
            p = rng.uniform(d.low, d.high)
            return rng.uniform(size=n) < p
        if d.kind == "uniform":
            return rng.integers(0, 2, size=n).astype(bool)
        return np.array(self.masks[int(rng.integers(0, len(self.masks)))], dtype=bool)

    def episode_rng(self, seed: int | None) -> np.random.Generator:
        """The generator an episode reset with ``seed`` draws its subset from."""
        return np.random.default_rng([MASK_STREAM] if seed is None else [int(seed), MASK_STREAM])


def mask_observation(touch_channels: np.ndarray, present: np.ndarray) -> np.ndarray:
    """``[channels * present, present]``: absent channels zeroed, then the presence mask.

    Works on one observation or a batch (last axis = base channels).
    """
    c = np.asarray(touch_channels, dtype=np.float64)
    m = np.broadcast_to(np.asarray(present, dtype=np.float64), c.shape)
    return np.concatenate([np.where(m > 0, c, 0.0), m], axis=-1)
