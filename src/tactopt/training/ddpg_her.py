"""DDPG + HER with the OpenAI Baselines HER settings, in one readable file (CleanRL style).

Everything an epoch needs is here: the hyperparameters (:class:`DDPGHerArgs`), the running
observation normaliser, actor and critic, the episode replay buffer with vectorised HER
'future' relabelling, and the learner (:class:`DDPGHer`). Collection lives in
:mod:`tactopt.training.collect`, the epoch loop, checkpoints and evaluation in
:mod:`tactopt.training.run`.

Fidelity to ``baselines/her`` (Plappert et al. 2018, "Multi-Goal Reinforcement Learning"):

* actor and critic 3x256 ReLU; actor output ``tanh * max_u``; critic input ``[o, g, u/max_u]``;
  Xavier-uniform weights and zero biases (Baselines' ``tf.layers.dense`` with
  ``xavier_initializer``), not PyTorch's default
* Adam 1e-3 for both; polyak 0.95, target nets updated once per *cycle* (after the batches)
* both gradients from the same pre-update networks, then both steps: Baselines computes the
  critic and actor gradients in one ``sess.run`` before applying either, so the actor's
  gradient is taken through the critic as it was *before* this batch's critic step
* critic target ``r + gamma Q'(o2, g, pi'(o2, g))`` clipped to ``[-1/(1-gamma), 0]``; no
  terminal flags (the hand tasks have no terminal states)
* actor loss ``-Q(o, g, pi) + action_l2 * mean((pi/max_u)^2)`` with ``action_l2 = 1``
* o and g normalised by running mean/std (``eps = 0.01``), raw values clipped to +-200,
  normalised ones to +-5; the stats are updated with HER-relabelled transitions of each new
  batch of episodes, as Baselines' ``_update_normalizer`` does
* exploration: Gaussian noise 0.2 * max_u, then a uniformly random action w.p. 0.3
* HER 'future' with k = 4, i.e. a relabelling probability 1 - 1/(1+k) = 0.8
* replay: once full, new episodes overwrite uniformly random slots (Baselines'
  ``ReplayBuffer._get_storage_idx``); ``replacement="fifo"`` keeps the older ring instead

One deliberate difference: Baselines averages gradients over MPI workers (each sampling its
own batch of 256 from its own buffer). Averaged gradients over W batches of 256 are the
gradient of one batch of ``W*256``, so here one learner takes batches of
``batch_size * workers`` from one shared buffer holding the W workers' capacity (12e6
transitions at the paper preset; its episodes are replaced at random across all of them, not
per worker). Observation entries that are Boolean are stored as bits (memory, measured:
``docs/training.md``); sampling returns the same float32 values. The learner runs in float32
by default. ``bf16=True`` turns on bfloat16 autocast for the forward/backward passes (master
weights, Adam state, losses, the critic's output layer and the TD target stay float32, since
bf16 resolves only 0.25 at |Q| ~ 40; ``tests/training/test_ddpg_her.py`` checks both against
the float32 learner): on a CPU with AMX it was measured 2.7x
faster at batch 3072, on one with AVX512-BF16 but no AMX 3.7x faster
(``learner_precision_avx512.json``), on one with AVX2 only 8-11x *slower*
(``benchmarks/results/learner_precision.json``); its effect on learning is not measured
(``benchmarks/bench_precision_learning.py`` does it, in resumable parts; ``docs/training.md``).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

RewardFn = Callable[[np.ndarray, np.ndarray, object], np.ndarray]


@dataclass(frozen=True)
class DDPGHerArgs:
    """Algorithm hyperparameters (defaults: Baselines HER). All of them enter the run key."""

    hidden: int = 256
    """width of each of the 3 hidden layers of actor and critic"""
    layers: int = 3
    """hidden layers per network"""
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    batch_size: int = 256
    """per Baselines worker; the learner's batch is ``batch_size * workers``"""
    polyak: float = 0.95
    action_l2: float = 1.0
    gamma: float | None = None
    """discount; None means Baselines' ``1 - 1/T`` (0.99 for 100-step episodes)"""
    norm_eps: float = 0.01
    norm_clip: float = 5.0
    clip_obs: float = 200.0
    noise_eps: float = 0.2
    random_eps: float = 0.3
    replay_k: int = 4
    """HER 'future' ratio: relabel with probability ``1 - 1/(1+k)``"""
    bf16: bool = False
    """bfloat16 autocast for the forward/backward passes (float32 master weights). Off by
    default: it only pays on CPUs with AMX, and is 8-11x slower where PyTorch emulates it
    (``benchmarks/bench_learner_precision.py``)"""

    def to_dict(self) -> dict:
        return asdict(self)

    def discount(self, horizon: int) -> float:
        return float(self.gamma) if self.gamma is not None else 1.0 - 1.0 / horizon


# ------------------------------------------------------------------------------------------
# Running mean/std normaliser (baselines/her/normalizer.py)
# ------------------------------------------------------------------------------------------


class Normalizer:
    """``clip((clip(x, +-clip_obs) - mean) / std, +-clip)``, std floored at ``eps``."""

    def __init__(self, size: int, eps: float = 0.01, clip: float = 5.0):
        self.eps, self.clip = eps, clip
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0
        self.mean = np.zeros(size, np.float32)
        self.std = np.ones(size, np.float32)

    def update(self, x: np.ndarray) -> None:
        x = x.reshape(-1, self.sum.shape[0]).astype(np.float64)
        self.sum += x.sum(0)
        self.sumsq += np.square(x).sum(0)
        self.count += x.shape[0]
        mean = self.sum / self.count
        self.mean = mean.astype(np.float32)
        self.std = np.sqrt(np.maximum(self.eps**2, self.sumsq / self.count - np.square(mean))).astype(
            np.float32
        )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"sum": self.sum, "sumsq": self.sumsq, "count": self.count, "mean": self.mean, "std": self.std}

    def load_state_dict(self, d: dict) -> None:
        self.sum, self.sumsq, self.count = d["sum"].copy(), d["sumsq"].copy(), int(d["count"])
        self.mean, self.std = d["mean"].copy(), d["std"].copy()


class MaskedNormalizer(Normalizer):
    """The normaliser of a configuration-conditioned observation ``[..., channels (n), mask (n)]``.

    The last ``2n`` entries are the base's ``n`` touch channels (absent ones zeroed by the
    env) and their presence mask. Design choice, so that the subsets drawn in training are
    not seen as data drift:

    * a channel's mean and std are computed only over the transitions where it is present
      (per-entry counts), so they are the statistics of the signal itself, the same whatever
      the mask distribution or the configuration evaluated;
    * an absent channel is exactly 0 after normalisation (not ``-mean/std``), so its input
      carries no value at all, only the mask says it is absent;
    * the mask passes through unnormalised (0/1), its scale independent of the distribution.

    Every other entry is normalised as by :class:`Normalizer`.
    """

    def __init__(self, size: int, n_masked: int, eps: float = 0.01, clip: float = 5.0):
        if not 0 < 2 * n_masked <= size:
            raise ValueError(f"{n_masked} masked channels do not fit an observation of {size}")
        super().__init__(size, eps, clip)
        self.n_masked = int(n_masked)
        self.count = np.zeros(size, np.float64)  # per entry: rows where it is data

    def _split(self, x):
        n = self.n_masked
        return x[..., -2 * n : -n], x[..., -n:] > 0.5

    def update(self, x: np.ndarray) -> None:
        x = x.reshape(-1, self.sum.shape[0]).astype(np.float64)
        n = self.n_masked
        w = np.ones_like(x)
        _, present = self._split(x)
        w[:, -2 * n : -n] = present
        w[:, -n:] = 0.0  # the mask is not data
        self.sum += (w * x).sum(0)
        self.sumsq += (w * np.square(x)).sum(0)
        self.count += w.sum(0)
        c = np.maximum(self.count, 1.0)
        mean = self.sum / c
        std = np.sqrt(np.maximum(self.eps**2, self.sumsq / c - np.square(mean)))
        mean[-n:], std[-n:] = 0.0, 1.0
        self.mean, self.std = mean.astype(np.float32), std.astype(np.float32)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = super().__call__(x)
        n = self.n_masked
        present = x[..., -n:] > 0.5
        y[..., -2 * n : -n] = np.where(present, y[..., -2 * n : -n], 0.0)
        y[..., -n:] = present
        return y

    def state_dict(self) -> dict:
        return {**super().state_dict(), "n_masked": self.n_masked}

    def load_state_dict(self, d: dict) -> None:
        self.sum, self.sumsq = d["sum"].copy(), d["sumsq"].copy()
        self.count = np.asarray(d["count"], np.float64).copy()
        self.mean, self.std = d["mean"].copy(), d["std"].copy()


# ------------------------------------------------------------------------------------------
# Networks
# ------------------------------------------------------------------------------------------


def mlp(n_in: int, n_out: int, hidden: int, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [nn.Linear(n_in if i == 0 else hidden, hidden), nn.ReLU()]
    mods.append(nn.Linear(hidden, n_out))
    for m in mods:
        if isinstance(m, nn.Linear):  # Baselines: tf xavier_initializer() kernels, zero biases
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    return nn.Sequential(*mods)


class Actor(nn.Module):
    def __init__(self, n_in: int, n_act: int, hidden: int, layers: int, max_u: float = 1.0):
        super().__init__()
        self.net, self.max_u = mlp(n_in, n_act, hidden, layers), max_u

    def forward(self, og: torch.Tensor) -> torch.Tensor:
        return self.max_u * torch.tanh(self.net(og))


class Critic(nn.Module):
    def __init__(self, n_in: int, n_act: int, hidden: int, layers: int, max_u: float = 1.0):
        super().__init__()
        self.net, self.max_u = mlp(n_in + n_act, 1, hidden, layers), max_u

    def forward(self, og: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Q(o, g, u) in float32, whatever autocast is on.

        Under bf16 autocast the hidden layers run in bfloat16 but the output layer runs in
        float32 on float32 activations: bf16's 8 mantissa bits resolve only 0.25 at
        |Q| in [32, 64) and 0.5 in [64, 128) (the clip range is [-100, 0] at the default
        gamma 0.99), coarser than the per-step reward differences the critic has to learn.
        """
        h = self.net[:-1](torch.cat([og, u / self.max_u], dim=-1))
        with torch.autocast(og.device.type, enabled=False):
            return self.net[-1](h.float())


# ------------------------------------------------------------------------------------------
# Episode replay buffer with HER 'future' relabelling (baselines/her/her_sampler.py)
# ------------------------------------------------------------------------------------------


REPLACEMENTS = ("random", "fifo")


def her_indices(
    n: int, horizon: int, rng: np.random.Generator, future_p: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Baselines' ``_sample_her_transitions`` indices for ``n`` transitions of sampled episodes.

    ``t ~ U{0..T-1}``; a fraction ``future_p`` is relabelled (``her``) with the goal achieved at
    ``future_t = t + 1 + floor(U * (T - t))``, later in the same episode.
    """
    t = rng.integers(0, horizon, size=n)
    her = rng.uniform(size=n) < future_p
    future_t = t + 1 + (rng.uniform(size=n) * (horizon - t)).astype(np.int64)
    return t, her, future_t


class EpisodeReplay:
    """Whole episodes: ``o, ag`` have T+1 steps, ``g, u`` have T.

    ``capacity`` counts transitions (Baselines' ``buffer_size``); it holds ``capacity // T``
    episodes, filled in order. Once full, ``replacement="random"`` (Baselines'
    ``ReplayBuffer._get_storage_idx``) writes new episodes to uniformly random slots (drawn
    with replacement, as Baselines does; a batch that overflows a nearly full buffer fills
    the free slots first), ``"fifo"`` overwrites the oldest first (a ring).

    Compact storage: the last ``n_bool`` entries of ``o`` (Boolean touch channels and
    presence masks, exactly 0 or 1; :meth:`store` checks it) are kept as bits
    (``np.packbits``), everything else as float32. :meth:`sample` returns float32
    observations either way; :attr:`nbytes` is what the arrays hold.
    """

    def __init__(
        self,
        capacity: int,
        horizon: int,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        replacement: str = "random",
        n_bool: int = 0,
    ):
        if replacement not in REPLACEMENTS:
            raise ValueError(f"replacement must be one of {REPLACEMENTS}, got {replacement!r}")
        if not 0 <= n_bool <= obs_dim:
            raise ValueError(f"n_bool must be in 0..{obs_dim}, got {n_bool}")
        self.T, self.replacement, self.n_bool = horizon, replacement, int(n_bool)
        self.max_episodes = max(1, capacity // horizon)
        n = self.max_episodes
        self.o = np.zeros((n, horizon + 1, obs_dim - self.n_bool), np.float32)
        self.o_bits = np.zeros((n, horizon + 1, (self.n_bool + 7) // 8), np.uint8)
        self.ag = np.zeros((n, horizon + 1, goal_dim), np.float32)
        self.g = np.zeros((n, horizon, goal_dim), np.float32)
        self.u = np.zeros((n, horizon, act_dim), np.float32)
        self.n_stored = 0  # episodes currently held (slots 0..n_stored-1)
        self.next = 0  # fifo: ring position of the next episode
        self.n_transitions = 0  # ever stored

    @property
    def nbytes(self) -> int:
        """Bytes held by the storage arrays (all of them, allocated at construction)."""
        return sum(a.nbytes for a in (self.o, self.o_bits, self.ag, self.g, self.u))

    def _slots(self, b: int, rng: np.random.Generator | None) -> np.ndarray:
        n, size = self.n_stored, self.max_episodes
        if self.replacement == "fifo":
            return (self.next + np.arange(b)) % size
        if b > size:
            raise ValueError(f"a batch of {b} episodes does not fit a buffer of {size} episodes")
        if n + b <= size:
            return np.arange(n, n + b)
        if rng is None:
            raise ValueError("random replacement needs an rng once the buffer is full")
        if n < size:  # fill the free slots, the overflow replaces random stored ones
            return np.concatenate([np.arange(n, size), rng.integers(0, n, size=b - (size - n))])
        return rng.integers(0, size, size=b)

    def _pack(self, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = np.asarray(o)
        nf = o.shape[-1] - self.n_bool
        if not self.n_bool:
            return o, self.o_bits[:0]
        bits = o[..., nf:]
        if not ((bits == 0) | (bits == 1)).all():
            raise ValueError(
                f"the last {self.n_bool} observation entries must be 0 or 1 to be stored as bits"
            )
        return o[..., :nf], np.packbits(bits.astype(np.uint8), axis=-1, bitorder="little")

    def store(
        self,
        o: np.ndarray,
        ag: np.ndarray,
        g: np.ndarray,
        u: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Store a batch of episodes (leading axis); returns their slots.

        ``rng`` draws the slots of random replacement (needed once the buffer is full).
        """
        b = o.shape[0]
        idx = self._slots(b, rng)
        of, ob = self._pack(o)
        self.o[idx], self.ag[idx], self.g[idx], self.u[idx] = of, ag, g, u
        if self.n_bool:
            self.o_bits[idx] = ob
        self.next = int((self.next + b) % self.max_episodes)
        self.n_stored = min(self.max_episodes, self.n_stored + b)
        self.n_transitions += b * self.T
        return idx

    def obs(self, ep: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Float32 observations ``o[ep, t]`` (the bit-packed entries unpacked)."""
        x = self.o[ep, t]
        if not self.n_bool:
            return x
        bits = np.unpackbits(self.o_bits[ep, t], axis=-1, count=self.n_bool, bitorder="little")
        return np.concatenate([x, bits.astype(np.float32)], axis=-1)

    def sample(
        self,
        batch: int,
        rng: np.random.Generator,
        future_p: float,
        reward_fn: RewardFn,
        episodes: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """A batch of transitions, a fraction ``future_p`` relabelled with a future achieved goal.

        Baselines' ``_sample_her_transitions`` (:func:`her_indices`) over the stored episodes
        (or the slots ``episodes``); rewards are recomputed through the env's vectorised
        ``compute_reward``.
        """
        pool = np.arange(self.n_stored) if episodes is None else episodes
        ep = pool[rng.integers(0, len(pool), size=batch)]
        t, her, future_t = her_indices(batch, self.T, rng, future_p)
        g = self.g[ep, t].copy()
        g[her] = self.ag[ep[her], future_t[her]]
        r = np.asarray(reward_fn(self.ag[ep, t + 1], g, None), np.float32)
        return {"o": self.obs(ep, t), "o2": self.obs(ep, t + 1), "g": g, "u": self.u[ep, t], "r": r}

    def state_dict(self) -> dict:
        """The filled part only, as it is stored (bits packed).

        Arrays go out as torch tensors sharing the buffer's memory, so ``torch.save`` writes
        them without the full in-memory copy pickling a numpy array makes.
        """
        n = self.n_stored
        return {
            **{k: torch.from_numpy(getattr(self, k)[:n]) for k in ("o", "o_bits", "ag", "g", "u")},
            "replacement": self.replacement,
            "n_bool": self.n_bool,
            "n_stored": n,
            "next": self.next,
            "n_transitions": self.n_transitions,
        }

    def load_state_dict(self, d: dict) -> None:
        n = int(d["n_stored"])
        if n > self.max_episodes:
            raise ValueError(f"checkpointed buffer holds {n} episodes; this one {self.max_episodes}")
        if (d["replacement"], int(d["n_bool"])) != (self.replacement, self.n_bool):
            raise ValueError(
                f"checkpointed buffer is {d['replacement']} with {d['n_bool']} bit entries;"
                f" this one {self.replacement} with {self.n_bool}"
            )
        for k in ("o", "o_bits", "ag", "g", "u"):
            getattr(self, k)[:n] = np.asarray(d[k])
        self.n_stored, self.next, self.n_transitions = n, int(d["next"]), int(d["n_transitions"])


# ------------------------------------------------------------------------------------------
# The learner
# ------------------------------------------------------------------------------------------


class DDPGHer:
    """Actor, critic, their targets, optimisers and normalisers; no envs, no loop.

    Parameters
    ----------
    obs_dim, goal_dim, act_dim : sizes of ``observation``, ``desired_goal`` and the action.
    horizon : episode length T (sets the default discount and the buffer layout).
    args : hyperparameters.
    batch_size : the learner's batch (``args.batch_size * workers``).
    buffer_size : replay capacity in transitions.
    reward_fn : the env's vectorised ``compute_reward(achieved, desired, info)``.
    seed : seeds the network initialisation (through a forked torch RNG, so the global
        torch RNG is left as it was) and :attr:`rng`, the generator of all sampling here.
    masked_channels : ``n`` > 0 for a configuration-conditioned observation, whose last
        ``2n`` entries are touch channels and their presence mask (:class:`MaskedNormalizer`).
        HER relabels goals only, so every sampled transition keeps its episode's mask.
    replacement : the buffer's rule once full, ``random`` (Baselines) or ``fifo``
        (:class:`EpisodeReplay`).
    n_bool : trailing observation entries that are Boolean (stored as bits).
    device : where the networks, optimisers and batches live (:mod:`tactopt.training.device`);
        the replay buffer and normalisers stay on the host. The initial weights are drawn on
        the CPU, so they are the same on every device.
    """

    def __init__(
        self,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        horizon: int,
        args: DDPGHerArgs,
        batch_size: int,
        buffer_size: int,
        reward_fn: RewardFn,
        seed: int,
        max_u: float = 1.0,
        masked_channels: int = 0,
        replacement: str = "random",
        n_bool: int = 0,
        device: torch.device | str = "cpu",
    ):
        self.device = torch.device(device)
        self.args, self.T, self.batch_size, self.max_u = args, horizon, batch_size, max_u
        self.gamma = args.discount(horizon)
        self.clip_return = 1.0 / (1.0 - self.gamma)
        self.future_p = 1.0 - 1.0 / (1.0 + args.replay_k)
        self.reward_fn = reward_fn
        self.rng = np.random.default_rng(seed)
        n_in = obs_dim + goal_dim
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.actor = Actor(n_in, act_dim, args.hidden, args.layers, max_u)
            self.critic = Critic(n_in, act_dim, args.hidden, args.layers, max_u)
            self.actor_target = Actor(n_in, act_dim, args.hidden, args.layers, max_u)
            self.critic_target = Critic(n_in, act_dim, args.hidden, args.layers, max_u)
        for net in (self.actor, self.critic, self.actor_target, self.critic_target):
            net.to(self.device)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        for p in [*self.actor_target.parameters(), *self.critic_target.parameters()]:
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=args.lr_actor, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=args.lr_critic, fused=True)
        self.o_norm = (
            MaskedNormalizer(obs_dim, masked_channels, args.norm_eps, args.norm_clip)
            if masked_channels
            else Normalizer(obs_dim, args.norm_eps, args.norm_clip)
        )
        self.g_norm = Normalizer(goal_dim, args.norm_eps, args.norm_clip)
        self.buffer = EpisodeReplay(buffer_size, horizon, obs_dim, goal_dim, act_dim, replacement, n_bool)
        self.act_dim = act_dim

    # -- acting ----------------------------------------------------------------------------

    def _inputs(self, o: np.ndarray, g: np.ndarray) -> torch.Tensor:
        c = self.args.clip_obs
        og = np.concatenate([self.o_norm(np.clip(o, -c, c)), self.g_norm(np.clip(g, -c, c))], axis=-1)
        return torch.as_tensor(og, dtype=torch.float32).to(self.device)

    @torch.no_grad()
    def act(self, o: np.ndarray, g: np.ndarray, explore: bool) -> np.ndarray:
        """Actions for a batch of (o, g); with ``explore``, Baselines' noise + random actions."""
        u = self.actor(self._inputs(o, g)).cpu().numpy()
        if explore:
            n = u.shape[0]
            u = np.clip(
                u + self.args.noise_eps * self.max_u * self.rng.standard_normal(u.shape),
                -self.max_u,
                self.max_u,
            )
            random_u = self.rng.uniform(-self.max_u, self.max_u, size=u.shape)
            pick = self.rng.binomial(1, self.args.random_eps, size=(n, 1))
            u = u + pick * (random_u - u)
        return u.astype(np.float32)

    # -- storing ---------------------------------------------------------------------------

    def store_episodes(self, o: np.ndarray, ag: np.ndarray, g: np.ndarray, u: np.ndarray) -> None:
        """Store episodes and update the normalisers with HER-relabelled samples of them.

        As Baselines' ``_update_normalizer``, the samples come from the new episodes
        themselves (not from their buffer slots, which random replacement may share).
        """
        self.buffer.store(o, ag, g, u, self.rng)
        b = o.shape[0]
        n = b * self.T  # Baselines: num_normalizing_transitions = episodes * T
        ep = self.rng.integers(0, b, size=n)
        t, her, future_t = her_indices(n, self.T, self.rng, self.future_p)
        og = np.asarray(g, np.float32)[ep, t]
        og[her] = np.asarray(ag, np.float32)[ep[her], future_t[her]]
        c = self.args.clip_obs
        self.o_norm.update(np.clip(np.asarray(o, np.float32)[ep, t], -c, c))
        self.g_norm.update(np.clip(og, -c, c))

    # -- learning --------------------------------------------------------------------------

    @torch.no_grad()
    def td_target(self, og2: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
        """The clipped TD target ``clip(r + gamma Q'(o2, g, pi'(o2, g)), -1/(1-gamma), 0)``.

        Parameters
        ----------
        og2 : torch.Tensor
            Normalised next observation and goal, ``(batch, obs_dim + goal_dim)``.
        r : torch.Tensor
            Rewards, ``(batch, 1)``.

        Returns
        -------
        torch.Tensor
            ``(batch, 1)`` float32. With ``bf16`` the target networks' hidden layers run
            under autocast; the critic's output layer, the sum and the clip stay float32.
        """
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.args.bf16):
            q2 = self.critic_target(og2, self.actor_target(og2))
        return torch.clamp(r.float() + self.gamma * q2, -self.clip_return, 0.0)

    def train_batch(self) -> dict[str, float]:
        """One optimisation step of critic and actor on a HER batch.

        As Baselines' single ``sess.run``: both gradients are computed from the pre-update
        networks (the actor's through the critic before its step), then both are applied.
        """
        b = self.buffer.sample(self.batch_size, self.rng, self.future_p, self.reward_fn)
        og, og2 = self._inputs(b["o"], b["g"]), self._inputs(b["o2"], b["g"])
        u = torch.as_tensor(b["u"]).to(self.device)
        r = torch.as_tensor(b["r"]).unsqueeze(-1).to(self.device)
        y = self.td_target(og2, r)
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.args.bf16):
            q = self.critic(og, u)  # float32 output layer (Critic.forward)
        critic_loss = torch.mean((y - q) ** 2)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()

        # the critic is not stepped yet: the actor's gradient goes through the same critic
        self.critic.requires_grad_(False)  # the actor needs dQ/du, not dQ/dw
        try:
            with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.args.bf16):
                pi = self.actor(og)
                q_pi = self.critic(og, pi)
            actor_loss = -q_pi.mean() + self.args.action_l2 * torch.mean(
                torch.square(pi.float() / self.max_u)
            )
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
        finally:
            self.critic.requires_grad_(True)
        self.critic_opt.step()
        self.actor_opt.step()
        return {
            "critic_loss": critic_loss.item(),
            "actor_loss": actor_loss.item(),
            "q": q.detach().mean().item(),
        }

    @torch.no_grad()
    def update_targets(self) -> None:
        """Polyak averaging, once per cycle as in Baselines: target <- p*target + (1-p)*main."""
        p = self.args.polyak
        for net, tgt in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
            for w, wt in zip(net.parameters(), tgt.parameters()):
                wt.mul_(p).add_(w, alpha=1.0 - p)

    # -- state -----------------------------------------------------------------------------

    def state_dict(self, with_buffer: bool = True) -> dict:
        d = {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "o_norm": self.o_norm.state_dict(),
            "g_norm": self.g_norm.state_dict(),
            "rng": self.rng.bit_generator.state,
        }
        if with_buffer:
            d["buffer"] = self.buffer.state_dict()
        return d

    def load_state_dict(self, d: dict) -> None:
        for name in ("actor", "critic", "actor_target", "critic_target"):
            getattr(self, name).load_state_dict(d[name])
        for name in ("actor_opt", "critic_opt"):  # Optimizer.load_state_dict may alias the tensors
            getattr(self, name).load_state_dict(copy.deepcopy(d[name]))
        self.o_norm.load_state_dict(d["o_norm"])
        self.g_norm.load_state_dict(d["g_norm"])
        self.rng.bit_generator.state = copy.deepcopy(d["rng"])
        if "buffer" in d:
            self.buffer.load_state_dict(d["buffer"])
