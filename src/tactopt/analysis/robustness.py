"""What a failing sensor costs: a trained policy evaluated with its touch channels broken.

Real tactile skins fail: a sensor dies, sticks or chatters. A configuration-conditioned
policy (:mod:`tactopt.conditioning`) has learnt to act with any subset of its base's
channels missing, so the cost of each failure is one evaluation away, on the same episodes
as the intact policy (common random numbers: the same reset seeds, so the difference is
paired episode by episode, :func:`tactopt.training.evaluate.evaluate_policy`).

Failure modes (:class:`Mode`), applied to the observation the policy sees:

``absent``
    the channel is gone: its reading 0 and, for a conditioned policy, its presence bit 0
    (exactly the conditioned env's own masking, so this is what the amortized evaluator
    measures for the configuration without it; ``tests/analysis/test_robustness.py`` checks
    the two give the same episodes);
``stuck``
    stuck on: the reading is always 1 and the channel is presented as present;
``flicker``
    each step the reading is flipped with probability ``q`` (presented as present); the
    flips come from their own random stream, seeded by the evaluation's seed and the channel.

A plain (unconditioned) run's policy never saw a missing channel, so every result on one is
flagged :attr:`FailureCosts.out_of_distribution`: its numbers say how that policy breaks,
not what a policy trained for missing channels would lose.

:func:`expected_success` answers the deployment question for a configuration whose
channels each fail independently with probability ``p``: Monte Carlo over failure patterns
(``patterns`` draws, each evaluated on the same episodes), with a standard error from the
spread of the pattern means. :func:`most_robust` picks, for each sensor budget, the
candidate configuration with the highest expected success at that ``p``.

The episode runner is a parameter (``run(policy, seeds) -> successes``), so the logic is
tested on a stand-in with a known answer as well as on the real env.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from tactopt.conditioning import ConditionedConfig, presence
from tactopt.configs import Config, resolve
from tactopt.envs.tasks import task_hand
from tactopt.errors import InputError
from tactopt.training.evaluate import episode_seeds, evaluate_policy
from tactopt.training.spec import spec_config

#: ``run(policy, seeds) -> successes``: final-step success of one episode per reset seed.
Runner = Callable[[Callable[[np.ndarray, np.ndarray], np.ndarray], np.ndarray], np.ndarray]


class RobustnessError(InputError):
    """A failure probability outside [0, 1), a channel or mode that does not exist, ..."""


class Mode(enum.StrEnum):
    absent = "absent"
    stuck = "stuck"
    flicker = "flicker"


MODES = tuple(m.value for m in Mode)


def parse_modes(text: str | Sequence[str]) -> tuple[Mode, ...]:
    """``"absent,stuck"`` -> modes; an unknown one names the allowed ones."""
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text) if s.strip()]
    if not items:
        raise RobustnessError(f"no failure mode given; choose from {', '.join(MODES)}")
    out = []
    for s in items:
        try:
            out.append(Mode(s))
        except ValueError:
            raise RobustnessError(f"unknown failure mode {s!r}; choose from {', '.join(MODES)}") from None
    return tuple(dict.fromkeys(out))


def check_probability(p: float, what: str) -> float:
    """``p`` in [0, 1), else a :class:`RobustnessError` naming ``what``."""
    p = float(p)
    if not (0.0 <= p < 1.0) or not np.isfinite(p):
        raise RobustnessError(f"{what} {p:g} is outside [0, 1)")
    return p


@dataclass(frozen=True)
class Layout:
    """Where a policy's channels are in its observation.

    ``non_touch`` entries first, then ``n`` channel readings, then (conditioned policies
    only) ``n`` presence bits (:class:`tactopt.envs.wrappers.ConfiguredTouchObservation`).
    """

    non_touch: int
    channels: tuple[str, ...]
    conditioned: bool

    def index(self, channel: str) -> int:
        try:
            return self.channels.index(channel)
        except ValueError:
            raise RobustnessError(
                f"channel {channel!r} is not in the run's configuration; its channels are "
                f"{', '.join(self.channels)}"
            ) from None

    def reading(self, j: int) -> int:
        return self.non_touch + j

    def presence(self, j: int) -> int | None:
        return self.non_touch + len(self.channels) + j if self.conditioned else None


def faulty(
    policy: Callable[[np.ndarray, np.ndarray], np.ndarray],
    layout: Layout,
    failed: Mapping[str, Mode],
    q: float = 0.1,
    seed: int = 0,
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``policy`` seeing ``failed`` channels broken (each in its mode); ``q``: flicker rate."""
    cols = [(layout.index(c), Mode(m)) for c, m in failed.items()]
    rng = np.random.default_rng([int(seed), 0x666C6963, *[j for j, _ in cols]])  # "flic"

    def act(o: np.ndarray, g: np.ndarray) -> np.ndarray:
        o = np.array(o, copy=True)
        for j, mode in cols:
            r, pres = layout.reading(j), layout.presence(j)
            if mode is Mode.absent:
                o[:, r] = 0.0
                if pres is not None:
                    o[:, pres] = 0.0
            elif mode is Mode.stuck:
                o[:, r] = 1.0
                if pres is not None:
                    o[:, pres] = 1.0
            else:
                flip = rng.uniform(size=len(o)) < q
                o[flip, r] = 1.0 - o[flip, r]
                if pres is not None:
                    o[:, pres] = 1.0
        return policy(o, g)

    return act


def _paired(base: np.ndarray, other: np.ndarray) -> tuple[float, float]:
    """Mean of ``base - other`` and its paired standard error."""
    d = np.asarray(base, float) - np.asarray(other, float)
    se = float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")
    return float(d.mean()), se


@dataclass(frozen=True)
class ChannelCost:
    """The success lost when one channel fails in one mode (paired over the same episodes)."""

    channel: str
    mode: str
    success: float
    cost: float  # intact success - success with the failure
    cost_se: float


def separable_costs(costs: Sequence[ChannelCost], alpha: float = 0.05) -> dict[tuple[str, str], bool]:
    """Which costs differ from 0, Holm-adjusted over all of them (family-wise ``alpha``).

    A table of 21 channels x 3 modes is 63 tests: at 5 % each, about three would pass by
    chance alone, so a cell is marked only when Holm's step-down procedure keeps it (two-sided
    normal p-values from the paired standard errors; a zero standard error with a non-zero
    cost is p = 0, with a zero cost p = 1).
    """
    from scipy.stats import norm

    keys = [(c.channel, c.mode) for c in costs]
    p = []
    for c in costs:
        if not np.isfinite(c.cost_se) or c.cost_se <= 0:
            p.append(0.0 if c.cost != 0 else 1.0)
        else:
            p.append(float(2 * norm.sf(abs(c.cost) / c.cost_se)))
    order = np.argsort(p, kind="stable")
    out = dict.fromkeys(keys, False)
    m = len(p)
    for rank, i in enumerate(order):  # Holm: the k-th smallest against alpha / (m - k)
        if p[i] > alpha / (m - rank):
            break
        out[keys[i]] = True
    return out


def cost_text(c: ChannelCost, separable: bool) -> str:
    """A cost as the CLI table and the report show it: ``+0.060 ± 0.034``, `` n.s.`` unless separable."""
    return f"{c.cost:+.3f} \u00b1 {c.cost_se:.3f}" + ("" if separable else " n.s.")


@dataclass(frozen=True)
class FailureCosts:
    """Every channel's failure cost, the intact success, and how it was measured."""

    intact: float
    intact_se: float
    episodes: int
    seed: int
    q: float
    costs: tuple[ChannelCost, ...]
    out_of_distribution: bool  # a plain run: its policy never saw a missing channel

    def worst(self, mode: str = "absent") -> ChannelCost | None:
        """The channel whose failure in ``mode`` costs the most."""
        rows = [c for c in self.costs if c.mode == mode]
        return max(rows, key=lambda c: (c.cost, c.channel)) if rows else None


def failure_costs(
    run: Runner,
    policy,
    layout: Layout,
    channels: Sequence[str],
    modes: Sequence[Mode] = (Mode.absent,),
    *,
    episodes: int = 100,
    seed: int = 0,
    q: float = 0.1,
    present: Sequence[str] | None = None,
) -> FailureCosts:
    """Success with each of ``channels`` failing in each of ``modes``, on common episodes.

    ``present``: the channels the configuration under test has (a conditioned policy's
    subset of its base; default all of ``layout``); the others are absent throughout, in
    the intact and in every failed evaluation.
    """
    check_probability(q, "flicker probability")
    for c in channels:
        layout.index(c)
    present = list(layout.channels if present is None else present)
    for c in present:
        layout.index(c)
    for c in channels:
        if c not in present:
            raise RobustnessError(
                f"channel {c!r} is not in the configuration under test ({', '.join(present)})"
            )
    seeds = episode_seeds(episodes, seed)
    gone = {c: Mode.absent for c in layout.channels if c not in present}
    intact = np.asarray(run(faulty(policy, layout, gone, q, seed), seeds), float)
    rows = []
    for mode in modes:
        for c in channels:
            s = np.asarray(run(faulty(policy, layout, {**gone, c: Mode(mode)}, q, seed), seeds), float)
            cost, se = _paired(intact, s)
            rows.append(ChannelCost(c, Mode(mode).value, float(s.mean()), cost, se))
    return FailureCosts(
        intact=float(intact.mean()),
        intact_se=float(intact.std(ddof=1) / np.sqrt(len(intact))) if len(intact) > 1 else float("nan"),
        episodes=int(episodes),
        seed=int(seed),
        q=float(q),
        costs=tuple(rows),
        out_of_distribution=not layout.conditioned,
    )


@dataclass(frozen=True)
class ExpectedSuccess:
    """Success of a configuration whose channels each fail (absent) with probability ``p``."""

    channels: tuple[str, ...]
    p: float
    mean: float
    se: float  # from the spread of the pattern means (episode and pattern noise both)
    intact: float
    patterns: int
    episodes: int

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % normal interval of :attr:`mean`."""
        return self.mean - 1.96 * self.se, self.mean + 1.96 * self.se


def expected_success(
    run: Runner,
    policy,
    layout: Layout,
    channels: Sequence[str],
    p: float,
    *,
    patterns: int = 20,
    episodes: int = 20,
    seed: int = 0,
) -> ExpectedSuccess:
    """Monte Carlo over failure patterns: each of ``channels`` absent with probability ``p``.

    Each pattern is evaluated on the same ``episodes`` reset seeds, so patterns differ only
    by which channels failed; the patterns are drawn from ``seed``'s own stream. The
    intact configuration is measured on the same episodes.
    """
    p = check_probability(p, "failure probability")
    if patterns < 2:
        raise RobustnessError(f"patterns must be at least 2 for an interval, got {patterns}")
    channels = list(channels)
    for c in channels:
        layout.index(c)
    seeds = episode_seeds(episodes, seed)
    gone = {c: Mode.absent for c in layout.channels if c not in channels}
    rng = np.random.default_rng([int(seed), 0x70617474])  # "patt"
    cache: dict[tuple[str, ...], float] = {}

    def success_with(failed: tuple[str, ...]) -> float:
        if failed not in cache:
            broken = {**gone, **{c: Mode.absent for c in failed}}
            cache[failed] = float(np.mean(run(faulty(policy, layout, broken, 0.0, seed), seeds)))
        return cache[failed]

    means = []
    for _ in range(patterns):
        fail = rng.uniform(size=len(channels)) < p
        means.append(success_with(tuple(c for c, f in zip(channels, fail) if f)))
    means = np.asarray(means)
    return ExpectedSuccess(
        channels=tuple(channels),
        p=p,
        mean=float(means.mean()),
        se=float(means.std(ddof=1) / np.sqrt(len(means))),
        intact=success_with(()),
        patterns=int(patterns),
        episodes=int(episodes),
    )


def most_robust(
    run: Runner,
    policy,
    layout: Layout,
    candidates: Mapping[int, Sequence[Sequence[str]]],
    p: float,
    **kw,
) -> dict[int, ExpectedSuccess]:
    """For each budget, the candidate configuration (channel list) with the highest expected success."""
    out = {}
    for budget, configs in sorted(candidates.items()):
        scored = [expected_success(run, policy, layout, cfg, p, **kw) for cfg in configs]
        if scored:
            out[int(budget)] = max(scored, key=lambda e: (e.mean, -len(e.channels), e.channels))
    return out


def guide_robustness(
    run: Runner,
    policy,
    layout: Layout,
    guide: Mapping[int, Sequence[str]],
    p: float,
    **kw,
) -> dict[int, ExpectedSuccess]:
    """The deployment guide's robustness column: each budget's configuration (its channels)
    at failure probability ``p`` (:func:`expected_success`; ``**kw`` as there)."""
    return {
        int(b): expected_success(run, policy, layout, chans, p, **kw) for b, chans in sorted(guide.items())
    }


#: Store meta namespace of saved results (``tactopt robustness`` writes, the report reads).
NAMESPACE = "robustness"


def result_dict(policy, config: str, costs: FailureCosts, exp: ExpectedSuccess) -> dict:
    """One robustness result as JSON: what ``tactopt robustness --format json`` prints and the
    store keeps (meta :data:`NAMESPACE`, key :func:`result_key`) for the report."""
    return {
        "run": policy.key,
        "task": policy.task,
        "config": config,
        "conditioned": not costs.out_of_distribution,
        "out_of_distribution": costs.out_of_distribution,
        "episodes": costs.episodes,
        "seed": costs.seed,
        "flicker_q": costs.q,
        "intact": {"success": costs.intact, "se": costs.intact_se},
        "costs": [asdict(c) for c in costs.costs],
        "expected": asdict(exp),
    }


def keep(store, result: Mapping) -> str:
    """Keep ``result`` (:func:`result_dict`) in ``store`` where the report's robustness section
    reads it; its key (:func:`result_key`)."""
    key = result_key(result)
    store.put_meta(NAMESPACE, key, dict(result))
    return key


def result_key(d: Mapping) -> str:
    """The store key of a result: the run, the configuration and every setting that changes it."""
    e = d["expected"]
    return (
        f"{d['run']}|{d['config']}|p={e['p']:g}|q={d['flicker_q']:g}|episodes={d['episodes']}"
        f"|patterns={e['patterns']}|seed={d['seed']}"
    )


# -- a trained run on the real env -----------------------------------------------------------


def policy_layout(policy) -> Layout:
    """The observation layout of a :class:`tactopt.training.policy.Policy`."""
    spec = policy.spec
    base = spec_config(spec)
    hand = task_hand(spec.task)
    return Layout(
        non_touch=int(hand.obs_layout.non_touch),
        channels=tuple(base.channel_names),
        conditioned=spec.params.get("conditioning") is not None,
    )


def config_under_test(policy, config: str | Config | None = None) -> Config:
    """The configuration whose channels fail: default the run's own; of a conditioned run any
    subset of its base (a channel outside it is an error naming it); of a plain run only its
    own, the one its policy was trained on. One without channels is refused."""
    base = spec_config(policy.spec)
    chosen = base if config is None else resolve(config, hand=task_hand(policy.task))
    if policy.spec.params.get("conditioning") is not None:
        presence(base, chosen)
    elif chosen.channel_names != base.channel_names:
        raise RobustnessError(
            f"run {policy.key} is not conditioned: it is tested on its own configuration "
            f"{base.name}, not {chosen.name}"
        )
    if not chosen.channel_names:
        raise RobustnessError(f"configuration {chosen.name!r} has no channel that could fail")
    return chosen


def measure(
    policy,
    config: Config,
    modes: Sequence[Mode],
    *,
    failure_p: float,
    flicker_q: float,
    episodes: int,
    patterns: int,
    seed: int,
    runner: Runner | None = None,
) -> tuple[FailureCosts, ExpectedSuccess]:
    """`tactopt robustness` on the real env: each channel of ``config`` failing in each of
    ``modes`` (:func:`failure_costs`), then the expected success when each fails with
    probability ``failure_p`` (:func:`expected_success`), all on the same episodes. The
    settings are checked first, as the command checks its options (a mode by name is read)."""
    modes = parse_modes(modes)
    check_probability(failure_p, "failure_p")
    check_probability(flicker_q, "flicker_q")
    layout, channels = policy_layout(policy), config.channel_names
    runner = runner or env_runner(policy)
    costs = failure_costs(
        runner, policy, layout, channels, modes, episodes=episodes, seed=seed, q=flicker_q, present=channels
    )
    exp = expected_success(
        runner, policy, layout, channels, failure_p, patterns=patterns, episodes=episodes, seed=seed
    )
    return costs, exp


def env_runner(policy, task: str | None = None, n_envs: int = 10, procs: int | None = None) -> Runner:
    """Episodes of ``policy`` on the real env with every base channel present in the env.

    The failures are applied by :func:`faulty` to what the policy sees; the env itself
    presents the full base (a conditioned policy's whole base, a plain one's configuration).
    """
    spec = policy.spec
    base = spec_config(spec)
    cond = spec.params.get("conditioning") is not None
    config = ConditionedConfig.fixed(base, base) if cond else base
    task = task or spec.task
    if policy.touch != "boolean":
        raise RobustnessError(
            f"run {policy.key} reads continuous touch; failure modes are defined for boolean touch"
        )

    def run(act, seeds):
        return evaluate_policy(
            act,
            task,
            config,
            seeds=seeds,
            touch=policy.touch,
            max_episode_steps=policy.max_episode_steps,
            n_envs=min(n_envs, len(seeds)),
            procs=procs,
        )

    return run
