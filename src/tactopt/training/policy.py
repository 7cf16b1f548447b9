"""Trained policies as SB3 users expect them: a small file, ``load_policy``, ``predict``.

A run's **policy artifact** (``policy.pt`` beside its checkpoint) holds only what acting
needs: the actor's weights, the observation and goal normalisers, the network shape and the
run's spec. It is a dict of tensors and plain values, so ``torch.load(path,
weights_only=True)`` reads it (no pickled code), and it is ~1% of a checkpoint, which also
holds the critic, the targets, the optimisers and the replay buffer.

* training writes it at the end of every run (:func:`save_policy`);
* :func:`export_policy` writes it from an existing checkpoint, :func:`export_policies` for
  every complete run of a store (runs trained before);
* :func:`load_policy` reads one from a run key (or a unique prefix of one) in a store, a run
  folder, a ``policy.pt`` or a ``checkpoint.pt``;
* :meth:`Policy.predict` takes an observation dict (one or a batch) and returns
  ``(action, None)``, as SB3's ``model.predict`` does;
* :func:`evaluate` runs deterministic episodes on the run's task or, zero-shot (paper,
  Section V-B), on another one.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactopt.envs import resolve_task
from tactopt.envs.tasks import task_hand
from tactopt.errors import InputError
from tactopt.store import RunRecord, RunSpec, RunState, Store, open_store
from tactopt.store.artifacts import default_artifacts_root
from tactopt.training.budget import Budget
from tactopt.training.ddpg_her import DDPGHer, DDPGHerArgs
from tactopt.training.evaluate import evaluate_policy, standard_error
from tactopt.training.files import atomic_save
from tactopt.training.spec import env_config, masked_channels

log = logging.getLogger(__name__)

POLICY_FILE = "policy.pt"
CHECKPOINT_FILE = "checkpoint.pt"
FORMAT, FORMAT_VERSION = "tactopt-policy", 1


def _to_torch(obj):
    """numpy arrays -> tensors, recursively (``weights_only`` loads tensors, not arrays)."""
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(obj))
    if isinstance(obj, Mapping):
        return {k: _to_torch(v) for k, v in obj.items()}
    return obj


def _to_numpy(obj):
    if isinstance(obj, torch.Tensor):
        return obj.numpy()
    if isinstance(obj, Mapping):
        return {k: _to_numpy(v) for k, v in obj.items()}
    return obj


def policy_state(agent: DDPGHer, spec: RunSpec) -> dict:
    """The policy artifact's content for ``agent``, trained as run ``spec``."""
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "key": spec.key,
        "spec": spec.to_dict(),
        "dims": {
            "obs_dim": int(agent.o_norm.mean.shape[0]),
            "goal_dim": int(agent.g_norm.mean.shape[0]),
            "act_dim": int(agent.act_dim),
            "horizon": int(agent.T),
            "max_u": float(agent.max_u),
            "masked_channels": masked_channels(spec.params),
        },
        "actor": {k: v.detach().cpu().clone() for k, v in agent.actor.state_dict().items()},
        "o_norm": _to_torch(agent.o_norm.state_dict()),
        "g_norm": _to_torch(agent.g_norm.state_dict()),
    }


def save_policy(agent: DDPGHer, spec: RunSpec, path: str | Path) -> Path:
    """Write ``agent``'s policy artifact to ``path`` atomically (temp file + rename)."""
    return atomic_save(policy_state(agent, spec), path, "policy file")


@dataclass(frozen=True)
class EvalResult:
    """Success of ``episodes`` deterministic episodes of a policy on ``task``."""

    task: str
    episodes: int
    success_rate: float
    standard_error: float
    successes: np.ndarray


class Policy:
    """A trained actor with its normalisers; acts like SB3's ``model.predict``.

    Build one with :func:`load_policy` (or :meth:`from_file`). Attributes: :attr:`spec`
    (the run's :class:`RunSpec`), :attr:`key`, :attr:`task`, :attr:`config`, :attr:`path`.
    """

    def __init__(self, state: Mapping[str, Any], path: str | Path | None = None):
        if state.get("format") != FORMAT:
            raise InputError(f"{path or 'state'} is not a tactopt policy (no {FORMAT!r} format tag)")
        if int(state.get("version", 0)) > FORMAT_VERSION:
            raise InputError(
                f"{path}: policy format version {state['version']} is newer than this tactopt reads"
                f" ({FORMAT_VERSION}); upgrade tactopt"
            )
        self.spec = RunSpec.from_dict(state["spec"])
        self.key = str(state["key"])
        self.path = str(path) if path is not None else None
        d = state["dims"]
        args = DDPGHerArgs(**self.spec.params["args"])
        T = int(d["horizon"])
        # a DDPGHer with a one-episode buffer: its act() is exactly training's greedy actor
        self._agent = DDPGHer(
            int(d["obs_dim"]),
            int(d["goal_dim"]),
            int(d["act_dim"]),
            T,
            args,
            args.batch_size,
            T,
            lambda *x: None,
            seed=0,
            max_u=float(d["max_u"]),
            masked_channels=int(d["masked_channels"]),
        )
        self._agent.actor.load_state_dict(state["actor"])
        self._agent.o_norm.load_state_dict(_to_numpy(state["o_norm"]))
        self._agent.g_norm.load_state_dict(_to_numpy(state["g_norm"]))
        self._agent.actor.eval()

    # -- construction --------------------------------------------------------------------

    @classmethod
    def from_file(cls, path: str | Path) -> Policy:
        """A policy from a ``policy.pt`` (read with ``weights_only=True``) or a ``checkpoint.pt``.

        A checkpoint holds numpy and RNG state, so it is unpickled in full
        (``weights_only=False``): load checkpoints only from sources you trust; policy files
        need no such trust.
        """
        path = Path(path)
        try:
            state = torch.load(path, weights_only=True, map_location="cpu")
        except Exception as e:  # a checkpoint (pickled numpy state), or not a torch file at all
            state = None
            first_error = e
        if isinstance(state, Mapping) and state.get("format") == FORMAT:
            return cls(state, path)
        try:
            # a checkpoint holds numpy arrays and RNG states: only a full unpickle reads it
            ck = torch.load(path, weights_only=False, map_location="cpu")
            return cls(_state_from_checkpoint(ck), path)
        except (KeyError, TypeError, AttributeError) as e:
            raise InputError(f"{str(path)!r} is neither a tactopt policy nor a checkpoint ({e!r})") from None
        except Exception as e:
            raise InputError(
                f"cannot read policy {str(path)!r}: {type(e).__name__}: {e}"
                + (f" (as weights only: {first_error})" if state is None else "")
            ) from None

    # -- acting --------------------------------------------------------------------------

    @property
    def task(self) -> str:
        return self.spec.task

    @property
    def config(self) -> str:
        return self.spec.config

    @property
    def touch(self) -> str:
        return self.spec.params.get("touch", "boolean")

    @property
    def max_episode_steps(self) -> int | None:
        return self.spec.params.get("budget", {}).get("max_episode_steps")

    def env_config(self):
        """What envs for this policy are built with (its config, or its conditioned base)."""
        return env_config(self.spec)

    def act(self, o: np.ndarray, g: np.ndarray, explore: bool = False) -> np.ndarray:
        """Actions for a batch of observations ``o`` and desired goals ``g`` (as in training)."""
        return self._agent.act(np.asarray(o, np.float32), np.asarray(g, np.float32), explore=explore)

    def __call__(self, o: np.ndarray, g: np.ndarray) -> np.ndarray:
        """The greedy :meth:`act`: a policy is the ``act(o, g) -> u`` function the evaluators take."""
        return self.act(o, g)

    def predict(
        self,
        observation: Mapping[str, np.ndarray],
        state=None,
        episode_start=None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The action for an observation dict, as SB3's ``model.predict`` returns it.

        Parameters
        ----------
        observation : ``{"observation": ..., "desired_goal": ...}`` of one env (1-d arrays)
            or of a batch (2-d, as a vectorised env returns them); other keys are ignored.
        state, episode_start : accepted for SB3's signature; the policy is not recurrent.
        deterministic : True (default): the actor's action. False: with training's
            exploration (Gaussian noise, then a random action with probability
            ``random_eps``).

        Returns
        -------
        (action, None)
            ``action`` of shape ``(act_dim,)`` or ``(n, act_dim)``, float32 in ``[-1, 1]``.
        """
        try:
            o, g = observation["observation"], observation["desired_goal"]
        except (KeyError, TypeError, IndexError):
            raise InputError(
                "predict needs an observation dict with 'observation' and 'desired_goal'"
            ) from None
        o, g = np.asarray(o, np.float32), np.asarray(g, np.float32)
        single = o.ndim == 1
        u = self.act(np.atleast_2d(o), np.atleast_2d(g), explore=not deterministic)
        return (u[0] if single else u), None

    def __repr__(self) -> str:
        return f"Policy(run={self.key}, task={self.task!r}, config={self.config!r}, seed={self.spec.seed})"


def _state_from_checkpoint(ck: Mapping[str, Any]) -> dict:
    """A policy artifact's content from a training checkpoint."""
    spec = RunSpec.from_dict(ck["spec"])
    a = ck["agent"]
    args = DDPGHerArgs(**spec.params["args"])
    T = Budget.from_dict(spec.params["budget"]).horizon()
    agent = DDPGHer(
        a["o_norm"]["mean"].shape[0],
        a["g_norm"]["mean"].shape[0],
        a["actor"][f"net.{2 * args.layers}.bias"].shape[0],
        T,
        args,
        args.batch_size,
        T,
        lambda *x: None,
        seed=0,
        max_u=1.0,  # not in checkpoints; 1 on every Shadow Hand task (its action space)
        masked_channels=masked_channels(spec.params),
    )
    agent.actor.load_state_dict(a["actor"])
    agent.o_norm.load_state_dict(a["o_norm"])
    agent.g_norm.load_state_dict(a["g_norm"])
    return policy_state(agent, spec)


def export_policy(checkpoint: str | Path, out: str | Path | None = None) -> Path:
    """Write the policy artifact of a training checkpoint (default: ``policy.pt`` beside it).

    For runs trained before training wrote one; returns its path.
    """
    checkpoint = Path(checkpoint)
    ck = torch.load(checkpoint, weights_only=False, map_location="cpu")
    out = Path(out) if out is not None else checkpoint.with_name(POLICY_FILE)
    return atomic_save(_state_from_checkpoint(ck), out, "policy file")


def export_policies(store: Store) -> list[Path]:
    """Write ``policy.pt`` beside the checkpoint of every complete run of ``store`` that lacks one.

    The one-off for stores trained before training wrote policies; :func:`policy_path` finds
    them there (a complete run's record is immutable, so it is not updated). Returns the
    files written.
    """
    written = []
    for rec in store.runs(state=RunState.COMPLETE, evaluator="rl"):
        ckpt = (rec.artifacts or {}).get("checkpoint")
        if ckpt and Path(ckpt).is_file() and policy_path(rec) is None:
            written.append(export_policy(ckpt))
            log.info("run %s: wrote %s", rec.key, written[-1])
    return written


# ------------------------------------------------------------------------------------------
# Finding a run's policy
# ------------------------------------------------------------------------------------------


def policy_path(record: RunRecord, store: Store | None = None) -> str | None:
    """The policy file of a run, or None where it has none on this machine.

    The one place that says where a run's policy is: ``artifacts["policy"]``, else
    ``policy.pt`` beside ``artifacts["checkpoint"]``, else (with ``store``) ``policy.pt`` in
    the run's folder under the store's artifact root.
    """
    arts = record.artifacts or {}
    candidates = []
    if arts.get("policy"):
        candidates.append(Path(arts["policy"]))
    if arts.get("checkpoint"):
        candidates.append(Path(arts["checkpoint"]).with_name(POLICY_FILE))
    if store is not None:
        candidates.append(_run_dir(store, record.key) / POLICY_FILE)
    for p in candidates:
        if p.is_file():
            return str(p)
    return None


def _run_dir(store: Store, key: str) -> Path:
    return Path(default_artifacts_root(store)) / key


#: The shortest run-key prefix looked up (shorter ones match too many runs to be meant).
MIN_PREFIX = 4


def _find_record(store: Store, run: str) -> RunRecord:
    rec = store.get(run)
    if rec is not None:
        return rec
    where = getattr(store, "path", "the store")
    if len(run) < MIN_PREFIX:
        raise InputError(
            f"run {run!r}: a run key prefix needs at least {MIN_PREFIX} characters"
            f" (see `tactopt runs` for the keys in store {str(where)!r}), and there is no such file"
        )
    matches = [r for r in store.runs() if r.key.startswith(run)]
    if not matches:
        raise InputError(f"no run {run!r} in store {str(where)!r} (see `tactopt runs`), and no such file")
    if len(matches) > 1:
        raise InputError(
            f"run {run!r} is ambiguous in store {str(where)!r}: "
            f"{', '.join(sorted(r.key for r in matches)[:5])}; give more of the key"
        )
    return matches[0]


def load_policy(run: str | Path | RunRecord, store: Store | str | Path | None = None) -> Policy:
    """The policy of a run: a run key (or a unique prefix) in ``store``, or a file or folder.

    Parameters
    ----------
    run : a run key or a unique prefix of one of at least :data:`MIN_PREFIX` (4) characters
        (``tactopt runs`` lists them), a
        :class:`RunRecord`, a ``policy.pt`` / ``checkpoint.pt`` file, or a run's folder.
    store : a :class:`Store` or a store path (for run keys; default ``results/tactopt.db``).

    Returns
    -------
    Policy
        Has ``predict(obs_dict, deterministic=True) -> (action, None)``.

    Raises
    ------
    InputError : no such run or file, a run without a policy or checkpoint here, an
        unreadable file.
    """
    if not isinstance(run, RunRecord):
        p = Path(run)
        if p.is_dir():
            for name in (POLICY_FILE, CHECKPOINT_FILE):
                if (p / name).is_file():
                    return Policy.from_file(p / name)
            raise InputError(f"folder {str(p)!r} has no {POLICY_FILE} or {CHECKPOINT_FILE}")
        if p.is_file():
            return Policy.from_file(p)
        if p.suffix in (".pt", ".pth"):
            raise InputError(f"policy file {str(p)!r} does not exist")
    if store is None or isinstance(store, (str, Path)):
        path = Path(str(store or "results/tactopt.db").removeprefix("sqlite:///"))
        if not path.is_file():
            raise InputError(f"no file {str(run)!r}, and store {str(path)!r} does not exist to look it up in")
        opened = open_store(path)  # read-only only where not writable, like the CLI
        try:
            return load_policy(run, opened)
        finally:
            opened.close()  # the policy needs nothing more from it
    rec = run if isinstance(run, RunRecord) else _find_record(store, str(run))
    if rec.spec.evaluator != "rl":
        raise InputError(f"run {rec.key} is a {rec.spec.evaluator!r} run; it has no policy")
    found = policy_path(rec, store)
    if found is not None:
        return Policy.from_file(found)
    ckpt = (rec.artifacts or {}).get("checkpoint") or str(_run_dir(store, rec.key) / CHECKPOINT_FILE)
    if Path(ckpt).is_file():
        log.info("run %s has no %s; reading its checkpoint %s", rec.key, POLICY_FILE, ckpt)
        return Policy.from_file(ckpt)
    raise InputError(f"run {rec.key} ({rec.state.value}) has no policy or checkpoint on this machine")


def evaluate(
    policy: Policy,
    task: str | None = None,
    episodes: int = 100,
    seed: int = 0,
    procs: int | None = None,
    stepper: str = "batched",
) -> EvalResult:
    """Success of ``policy`` over ``episodes`` deterministic episodes (reset seeds ``seed + i``).

    ``task`` defaults to the policy's own; another task is zero-shot transfer (every Shadow
    Hand touch task shares the observation layout). The episode length is the run's.
    """
    task = resolve_task(task or policy.task).name
    own, other = task_hand(policy.task).name, task_hand(task).name
    if own != other:  # another robot: other joints, other touch sensors, another observation
        raise InputError(
            f"a policy trained on {policy.task!r} (hand {own!r}) cannot run on task {task!r} (hand {other!r})"
        )
    if episodes < 1:
        raise InputError(f"episodes must be a positive integer, got {episodes}")
    successes = evaluate_policy(
        lambda o, g: policy.act(o, g),
        task,
        policy.env_config(),
        episodes=episodes,
        seed=seed,
        touch=policy.touch,
        max_episode_steps=policy.max_episode_steps,
        procs=procs,
        stepper=stepper,
    )
    return EvalResult(task, int(episodes), float(successes.mean()), standard_error(successes), successes)
