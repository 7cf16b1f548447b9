"""Several runs' learners as one: K :class:`~tactopt.training.ddpg_her.DDPGHer` optimisation
steps computed together, their networks stacked (issue 27, part 1).

The runs of one pipeline stage share everything but their touch channels, so their learners
differ only in the width of the observation. :class:`BatchedLearner` pads each run's input
to the widest (zeros after its own ``o, g``) and inserts zero columns into its first layer's
weights at the same places, then stacks the K actors, critics and targets
(:func:`torch.func.stack_module_state`) and runs one update for all of them with
:func:`torch.func.vmap` over :func:`torch.func.functional_call`. A padded run computes what
it computes alone: its forward pass adds zero times zero; the zero columns get zero
gradients, so Adam (``exp_avg = exp_avg_sq = 0``, an update of ``0 / (0 + eps)``) never moves
them. Each run keeps its own replay buffer, normalisers and random stream, and samples its
own batch with them in the same order as alone, so the batches are the same; only the
summation order of the batched matrix products differs, and with it float32's last bits
(``tests/training/test_batched.py`` checks the equality to float tolerance).

After each cycle :meth:`BatchedLearner.sync` writes the stacked weights and Adam state back
into the agents, so acting, checkpoints and policy files go through each agent unchanged.
"""

from __future__ import annotations

import contextlib
import copy
import logging
import time
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn
from torch.func import functional_call, stack_module_state, vmap

from tactopt.errors import InputError
from tactopt.store import RunRecord, RunSpec, Store
from tactopt.training.callbacks import CallbackList
from tactopt.training.collect import JointCollector
from tactopt.training.ddpg_her import DDPGHer
from tactopt.training.device import resolve_device
from tactopt.training.evaluate import torch_threads
from tactopt.training.loop import TrainingLoop
from tactopt.training.run import RunSession, claim_run, record_failure

log = logging.getLogger("tactopt.training.run")

_SAME = ("batch_size", "T", "act_dim", "gamma", "clip_return", "future_p", "max_u")


def _first_linear(net: nn.Module) -> nn.Linear:
    return net.net[0]


FIRST = "net.0.weight"  # the one parameter whose columns are the (padded) inputs


def pad_columns(t: torch.Tensor, n_og: int, n_max: int) -> torch.Tensor:
    """``t`` (a first layer's weights, or their Adam moments) with ``n_max - n_og`` zero
    columns inserted after its first ``n_og`` (a run's own ``o, g``; a critic's action
    columns follow them)."""
    if n_og == n_max:
        return t
    pad = torch.zeros(t.shape[0], n_max - n_og, dtype=t.dtype, device=t.device)
    return torch.cat([t[:, :n_og], pad, t[:, n_og:]], dim=1)


def unpad_columns(t: torch.Tensor, n_og: int, n_max: int) -> torch.Tensor:
    """:func:`pad_columns` undone."""
    if n_og == n_max:
        return t
    return torch.cat([t[:, :n_og], t[:, n_max:]], dim=1)


def _padded(net: nn.Module, n_og: int, n_max: int) -> nn.Module:
    """A copy of ``net`` whose first layer takes ``n_max`` inputs where it took ``n_og``."""
    out = copy.deepcopy(net)
    lin = _first_linear(out)
    w = pad_columns(lin.weight.detach(), n_og, n_max)
    new = nn.Linear(w.shape[1], w.shape[0], device=w.device, dtype=w.dtype)
    with torch.no_grad():
        new.weight.copy_(w)
        new.bias.copy_(lin.bias.detach())
    out.net[0] = new
    return out


class BatchedLearner:
    """The optimisation steps of ``agents`` (same hyperparameters, batch and action size;
    any observation widths) as one stacked computation.

    Parameters
    ----------
    agents : the runs' learners, each as it would train alone (fresh or resumed: their
        weights, targets and Adam state are taken over).
    """

    def __init__(self, agents: Sequence[DDPGHer]):
        if not agents:
            raise ValueError("a batched learner needs at least one agent")
        a0 = agents[0]
        for a in agents[1:]:
            diff = [f for f in _SAME if getattr(a, f) != getattr(a0, f)]
            if diff or a.args != a0.args or a.device != a0.device:
                raise ValueError(
                    f"runs learn together only with the same hyperparameters, batch, horizon and device; "
                    f"these differ: {diff or ['args or device']}"
                )
        self.agents = list(agents)
        self.args, self.device = a0.args, a0.device
        self.n_og = [_first_linear(a.actor).in_features for a in agents]
        self.n_max = max(self.n_og)

        def stack(name: str):
            nets = [_padded(getattr(a, name), n, self.n_max) for a, n in zip(agents, self.n_og)]
            params, _ = stack_module_state(nets)
            base = copy.deepcopy(nets[0]).to("meta")
            return params, base

        self.actor_p, self.actor_base = stack("actor")
        self.critic_p, self.critic_base = stack("critic")
        self.actor_tp, _ = stack("actor_target")
        self.critic_tp, _ = stack("critic_target")
        for p in (*self.actor_tp.values(), *self.critic_tp.values()):
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor_p.values(), lr=self.args.lr_actor, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic_p.values(), lr=self.args.lr_critic, fused=True)
        self._load_adam("actor")
        self._load_adam("critic")

    # -- stacking --------------------------------------------------------------------------

    def _pad(self, t: torch.Tensor, k: int, name: str) -> torch.Tensor:
        return pad_columns(t, self.n_og[k], self.n_max) if name == FIRST else t

    def _unpad(self, t: torch.Tensor, k: int, name: str) -> torch.Tensor:
        return unpad_columns(t, self.n_og[k], self.n_max) if name == FIRST else t

    def _load_adam(self, which: str) -> None:
        """The agents' Adam state (a resumed run's), stacked and padded like the weights."""
        opt = getattr(self, f"{which}_opt")
        stacked = getattr(self, f"{which}_p")
        own = [(getattr(a, which), getattr(a, f"{which}_opt")) for a in self.agents]
        if not all(o.state for _, o in own):
            return  # fresh optimisers: nothing to carry over
        for name, sp in stacked.items():
            states = [o.state[dict(net.named_parameters())[name]] for net, o in own]
            opt.state[sp] = {
                "step": states[0]["step"].clone(),
                **{
                    k: torch.stack([self._pad(s[k], i, name) for i, s in enumerate(states)]).clone()
                    for k in ("exp_avg", "exp_avg_sq")
                },
            }

    def sync(self) -> None:
        """Write the stacked weights, targets and Adam state back into each agent."""
        with torch.no_grad():
            for which, stacked, opt in (
                ("actor", self.actor_p, self.actor_opt),
                ("critic", self.critic_p, self.critic_opt),
                ("actor_target", self.actor_tp, None),
                ("critic_target", self.critic_tp, None),
            ):
                for k, a in enumerate(self.agents):
                    net = getattr(a, which)
                    own_opt = getattr(a, f"{which}_opt", None) if opt is not None else None
                    for name, p in net.named_parameters():
                        p.copy_(self._unpad(stacked[name][k], k, name))
                        if own_opt is not None and stacked[name] in opt.state:
                            st = opt.state[stacked[name]]
                            own_opt.state[p] = {
                                "step": st["step"].clone(),
                                **{
                                    key: self._unpad(st[key][k], k, name).clone()
                                    for key in ("exp_avg", "exp_avg_sq")
                                },
                            }

    # -- the update ------------------------------------------------------------------------

    def _pi(self, params, og):
        return vmap(lambda p, x: functional_call(self.actor_base, p, (x,)))(params, og)

    def _q(self, params, og, u):
        return vmap(lambda p, x, a: functional_call(self.critic_base, p, (x, a)))(params, og, u)

    def _batch(self):
        """Each agent's HER batch (its own buffer, normalisers and stream), padded and stacked."""
        ogs, og2s, us, rs = [], [], [], []
        for k, a in enumerate(self.agents):
            b = a.buffer.sample(a.batch_size, a.rng, a.future_p, a.reward_fn)
            og, og2 = a._inputs(b["o"], b["g"]), a._inputs(b["o2"], b["g"])
            pad = self.n_max - self.n_og[k]
            if pad:
                z = torch.zeros(og.shape[0], pad, dtype=og.dtype, device=og.device)
                og, og2 = torch.cat([og, z], dim=1), torch.cat([og2, z], dim=1)
            ogs.append(og), og2s.append(og2)
            us.append(torch.as_tensor(b["u"]).to(self.device))
            rs.append(torch.as_tensor(b["r"]).unsqueeze(-1).to(self.device))
        return torch.stack(ogs), torch.stack(og2s), torch.stack(us), torch.stack(rs)

    def train_batch(self) -> list[dict[str, float]]:
        """One optimisation step of every run, as each takes it alone
        (:meth:`DDPGHer.train_batch`); returns each run's losses."""
        og, og2, u, r = self._batch()
        bf16 = self.args.bf16
        dev = self.device.type
        with torch.no_grad():
            with torch.autocast(dev, dtype=torch.bfloat16, enabled=bf16):
                q2 = self._q(self.critic_tp, og2, self._pi(self.actor_tp, og2))
            y = torch.clamp(r.float() + self.agents[0].gamma * q2, -self.agents[0].clip_return, 0.0)
        with torch.autocast(dev, dtype=torch.bfloat16, enabled=bf16):
            q = self._q(self.critic_p, og, u)
        critic_losses = torch.mean((y - q) ** 2, dim=(1, 2))
        self.critic_opt.zero_grad(set_to_none=True)
        critic_losses.sum().backward()

        for p in self.critic_p.values():  # the actor needs dQ/du, not dQ/dw
            p.requires_grad_(False)
        try:
            with torch.autocast(dev, dtype=torch.bfloat16, enabled=bf16):
                pi = self._pi(self.actor_p, og)
                q_pi = self._q(self.critic_p, og, pi)
            max_u = self.agents[0].max_u
            actor_losses = -q_pi.mean(dim=(1, 2)) + self.args.action_l2 * torch.mean(
                torch.square(pi.float() / max_u), dim=(1, 2)
            )
            self.actor_opt.zero_grad(set_to_none=True)
            actor_losses.sum().backward()
        finally:
            for p in self.critic_p.values():
                p.requires_grad_(True)
        self.critic_opt.step()
        self.actor_opt.step()
        cl, al, qm = critic_losses.tolist(), actor_losses.tolist(), q.detach().mean(dim=(1, 2)).tolist()
        return [{"critic_loss": c, "actor_loss": a, "q": m} for c, a, m in zip(cl, al, qm)]

    @torch.no_grad()
    def update_targets(self) -> None:
        """Polyak averaging of every run's targets, once per cycle (:meth:`DDPGHer.update_targets`)."""
        p = self.args.polyak
        for net, tgt in ((self.actor_p, self.actor_tp), (self.critic_p, self.critic_tp)):
            for name, w in net.items():
                tgt[name].mul_(p).add_(w, alpha=1.0 - p)


# -- several runs in lockstep ----------------------------------------------------------------


def learn_batched(
    loops: Sequence[TrainingLoop], callbacks: Sequence[CallbackList], joint: bool = True
) -> list[list[float]]:
    """:meth:`TrainingLoop.learn` of every loop at once: each cycle, every run collects its
    episodes, then one :class:`BatchedLearner` takes all their optimisation steps; each epoch
    ends with each run's test episodes and callbacks; then each run's final evaluation.

    ``joint``: the runs' exploring episodes are stepped in one stepper
    (:class:`~tactopt.training.collect.JointCollector`, the same episodes), where their
    pools allow it (the ``batched`` or ``warp`` stepper, no configuration-conditioned run);
    else, or with ``joint=False``, each run steps its own pool. Test and final evaluation
    episodes always run in each run's own pool.

    The loops must share a budget; they may resume from different epochs. The batch starts
    with the runs furthest behind, and a run joins it at the epoch it resumes from, when the
    runs in the batch have reached it: all of them have then taken the same number of
    optimisation steps, so one Adam step count (its bias correction) serves them all, and
    the new batch takes over each agent's weights, targets and Adam state exactly. A run's
    ``epoch_time`` is the whole batch's epoch (the runs share its cycles)."""
    if not loops:
        return []
    b = loops[0].budget
    if any(lp.budget != b for lp in loops):
        raise ValueError("runs learn together only with the same budget")
    with contextlib.ExitStack() as stack:
        pools, collector = [lp.pool for lp in loops], None
        if joint and JointCollector.refusal(pools) is None:
            collector = stack.enter_context(JointCollector(pools, b.episodes_per_cycle))
        _learn_epochs(loops, callbacks, collector)
    out = []
    for i, lp in enumerate(loops):
        evals = lp.final_evaluation()
        callbacks[i].on_eval_end(lp.spec.key, evals)
        out.append(evals)
    return out


def _collect(loops: Sequence[TrainingLoop], active: list[int], collector) -> dict[int, float]:
    """One cycle's exploring episodes of the ``active`` runs, their success rates by run."""
    if collector is None:
        return {i: loops[i].collect() for i in active}
    with torch_threads(loops[0].threads.collect):
        policies = [loops[i]._explore for i in active]
        eps = collector.rollout(policies, [loops[i].collect_seeds() for i in active], runs=active)
        return {i: loops[i].keep(e) for i, e in zip(active, eps)}


def _learn_epochs(loops: Sequence[TrainingLoop], callbacks: Sequence[CallbackList], collector) -> None:
    b = loops[0].budget
    active: list[int] = []
    learner = None
    for epoch in range(min(lp.start_epoch for lp in loops), b.epochs):
        joined = [i for i, lp in enumerate(loops) if lp.start_epoch <= epoch]
        if joined != active:  # runs resumed from this epoch join the batch
            active, learner = joined, BatchedLearner([loops[i].agent for i in joined])
        t0 = time.perf_counter()
        success = {i: [] for i in active}
        losses = {i: [] for i in active}
        for _ in range(b.cycles):
            for i, s in _collect(loops, active, collector).items():
                success[i].append(s)
            with torch_threads(loops[0].threads.learn):
                for _ in range(b.batches):
                    for i, d in zip(active, learner.train_batch()):
                        losses[i].append(d)
                learner.update_targets()
            learner.sync()  # each agent acts, and is checkpointed, with its own weights
            for i in active:
                loops[i].grad_steps += b.batches
        for i in active:
            lp = loops[i]
            metrics = lp.end_epoch(t0, success[i], losses[i])
            log.info(
                "run %s epoch %d: test_success %.3f (batched)", lp.spec.key, epoch, metrics["test_success"]
            )
            callbacks[i].on_epoch_end(lp.spec.key, epoch, metrics)


def train_specs_batched(
    specs: Sequence[RunSpec],
    store: Store,
    artifacts_root: str | Path,
    env_procs: int = 1,
    torch_threads: int | None = None,
    tensorboard: bool = True,
    steal: bool = False,
    stepper: str = "batched",
    device: str = "auto",
) -> list[RunRecord]:
    """Train ``specs`` (one task, one budget, one set of hyperparameters; any configurations)
    as one batched job and return their records, in order.

    Complete runs are returned untouched; the others are claimed, resumed from their
    checkpoints (each joins the batch at the epoch it resumes from) and trained in lockstep
    (:func:`learn_batched`),
    each into its own folder ``artifacts_root/<key>``, with its own epochs, checkpoint and
    policy file, exactly as :func:`~tactopt.training.run.train_spec` would leave it. If the
    batch fails, every claimed run is recorded as failed and resumes from its checkpoint.
    """
    specs = list(specs)
    if not specs:
        return []
    first = specs[0]
    for s in specs[1:]:
        for what, a, b in (
            ("task", s.task, first.task),
            ("budget", s.params.get("budget"), first.params.get("budget")),
            ("hyperparameters", s.params.get("args"), first.params.get("args")),
        ):
            if a != b:
                raise InputError(
                    f"one batched job trains runs of one {what}: {s.key} ({s.config}) differs from"
                    f" {first.key} ({first.config}); batch them apart"
                )
    dev = resolve_device(device)
    todo = []
    for s in specs:
        if claim_run(store, s, steal=steal) is None:
            todo.append(s)
    try:
        with contextlib.ExitStack() as stack:
            sessions = [
                stack.enter_context(
                    RunSession(
                        s,
                        store,
                        Path(artifacts_root) / s.key,
                        env_procs,
                        torch_threads,
                        CallbackList(),
                        tensorboard,
                        stepper,
                        dev,
                    )
                )
                for s in todo
            ]
            evals = learn_batched([r.loop for r in sessions], [r.callbacks() for r in sessions])
            results = [r.finish(e) for r, e in zip(sessions, evals)]
    except BaseException:
        for s in todo:
            record_failure(store, s.key)
        raise
    for s, (result, arts) in zip(todo, results):
        store.complete(s.key, result, arts)
    return [store.get(s.key) for s in specs]
