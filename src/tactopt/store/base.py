"""Data model of the results store (Optuna-style: spec, record, state enum)."""

from __future__ import annotations

import abc
import enum
import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from tactopt.errors import TactoptError
from tactopt.store.canonical import canonical_json
from tactopt.store.export import EPOCH_COLUMNS, RUN_COLUMNS, epochs_frame, runs_frame, write_table
from tactopt.store.workers import default_worker, worker_is_dead
from tactopt.version import __version__


class StoreError(TactoptError, RuntimeError):
    """A store operation was refused (e.g. writing to a complete run)."""


class RunState(str, enum.Enum):
    PENDING = "pending"
    RUNNING = "running"
    COMPLETE = "complete"
    FAILED = "failed"


@dataclass(frozen=True)
class RunSpec:
    """What identifies a run. Its :attr:`key` is a hash of the canonical JSON of all fields.

    Parameters
    ----------
    task : short task name (``block``, ``egg``, ...).
    config : canonical configuration name (``A21``, ``A21[Thumb2,Ring2]``, a file's name; a
        name that does not rebuild the configuration comes with its channels in
        ``params["config"]``, see :func:`tactopt.runner.make_spec`).
    seed : random seed.
    budget : budget preset name (``smoke``, ``quick``, ``paper``, ...).
    evaluator : ``rl`` for real training, ``synthetic`` for the known-answer landscape.
    params : everything else that changes the result (algorithm hyperparameters, budget
        numbers, the configuration's channels, the landscape's parameters ...).
    version : tactopt version that produced it.
    """

    task: str
    config: str
    seed: int
    budget: str
    evaluator: str = "rl"
    params: Mapping[str, Any] = field(default_factory=dict)
    version: str = ""

    def __post_init__(self):
        if not self.version:
            object.__setattr__(self, "version", __version__)
        # freeze params into a plain, JSON-round-tripped dict so the key is stable
        object.__setattr__(self, "params", json.loads(canonical_json(dict(self.params))))

    def to_dict(self) -> dict:
        return {
            "task": self.task,
            "config": self.config,
            "seed": int(self.seed),
            "budget": self.budget,
            "evaluator": self.evaluator,
            "params": self.params,
            "version": self.version,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunSpec:
        return cls(
            **{k: d[k] for k in ("task", "config", "seed", "budget", "evaluator", "params", "version")}
        )

    @property
    def key(self) -> str:
        return hashlib.sha256(canonical_json(self.to_dict()).encode()).hexdigest()[:20]


@dataclass(frozen=True)
class RunRecord:
    """A snapshot of one run as stored."""

    key: str
    spec: RunSpec
    state: RunState
    result: dict | None = None
    artifacts: dict = field(default_factory=dict)
    error: str | None = None
    worker: str | None = None
    attempts: int = 0
    created_at: float | None = None
    started_at: float | None = None
    finished_at: float | None = None


@dataclass(frozen=True)
class Claim:
    """What :meth:`Store.acquire` got: the run to compute (``claimed``), or why not.

    ``record`` is the run as it was read: ``complete`` (nothing to do), or held by another
    live worker (``record.worker``) when not ``claimed``.
    """

    claimed: bool
    record: RunRecord

    @property
    def done(self) -> bool:
        return not self.claimed and self.record.state is RunState.COMPLETE


class Store(abc.ABC):
    """Where runs, their per-epoch metrics, results and pipeline state live.

    Concurrency contract (every backend keeps it; ``tests/store`` checks it):

    * Any number of processes may open the same store and write at once; each method is
      atomic.
    * :meth:`submit` is idempotent: submitting a spec that exists returns the existing run.
    * :meth:`claim` atomically moves a run that is not complete to ``running`` and returns
      True to exactly one caller among concurrent ones (unless ``steal`` is given; with
      ``steal_from=W`` a run ``W`` holds goes to exactly one caller too).
    * A ``complete`` run is immutable: :meth:`log_epoch`, :meth:`complete`, :meth:`fail`
      and :meth:`set_artifacts` on it raise :class:`StoreError`, and nothing changes.
    * Per-epoch metrics are keyed by (run, epoch): logging an epoch again (after a resume)
      replaces it, so a resumed run never holds duplicate epochs.
    """

    @abc.abstractmethod
    def submit(self, spec: RunSpec) -> RunRecord: ...

    @abc.abstractmethod
    def get(self, key: str) -> RunRecord | None: ...

    @abc.abstractmethod
    def claim(self, key: str, worker: str, steal: bool = False, steal_from: str | None = None) -> bool:
        """Move the run to ``running`` for ``worker``; True if this call got it.

        Claimable: ``pending`` and ``failed`` runs; with ``steal``, ``running`` ones too; with
        ``steal_from``, a ``running`` run only while ``steal_from`` still holds it."""

    @abc.abstractmethod
    def log_epoch(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None: ...

    @abc.abstractmethod
    def epochs(self, key: str) -> list[dict]: ...

    @abc.abstractmethod
    def complete(
        self, key: str, result: Mapping[str, Any], artifacts: Mapping[str, str] | None = None
    ) -> None: ...

    @abc.abstractmethod
    def fail(self, key: str, error: str) -> None: ...

    @abc.abstractmethod
    def release(self, key: str, worker: str, error: str) -> bool:
        """Mark ``key`` ``failed`` with ``error`` if ``worker`` still holds it ``running``.

        Returns whether it did. Unlike :meth:`claim` then :meth:`fail`, the run's
        ``attempts`` is left as it was: a release is not an attempt to run it. Of two
        processes releasing the same dead worker's run, exactly one does.
        """

    @abc.abstractmethod
    def set_artifacts(self, key: str, artifacts: Mapping[str, str]) -> None: ...

    @abc.abstractmethod
    def runs(self, state: RunState | str | None = None, **spec_filters) -> list[RunRecord]: ...

    @abc.abstractmethod
    def put_meta(self, namespace: str, key: str, value: Any) -> None: ...

    @abc.abstractmethod
    def get_meta(self, namespace: str, key: str, default: Any = None) -> Any: ...

    @abc.abstractmethod
    def meta_keys(self, namespace: str) -> list[str]: ...

    # -- conveniences shared by all backends -------------------------------------------

    def acquire(
        self,
        spec: RunSpec,
        worker: str | None = None,
        steal: bool = False,
        holder_gone: Callable[[str | None], bool] | None = None,
    ) -> Claim:
        """Submit ``spec`` and claim its run for ``worker`` (default: this process): the one
        claim-or-take-over protocol, used by training and by the evaluators alike.

        A pending or failed run is claimed. A ``running`` one is taken over when its holder is
        a process of this host that has ended (:func:`~tactopt.store.workers.worker_is_dead`),
        when ``holder_gone(holder)`` says so (an evaluator's own orphaned runs), or with
        ``steal``; the take-over succeeds only while that same holder still holds it, so of
        two processes that both saw it die exactly one gets it. Otherwise the returned
        :class:`Claim` is not ``claimed``: the run is complete (``done``) or busy elsewhere,
        and the caller waits or says so.
        """
        me = worker or default_worker()
        rec = self.get(spec.key) or self.submit(spec)
        if rec.state is RunState.COMPLETE:
            return Claim(False, rec)
        if self.claim(spec.key, me):
            return Claim(True, rec)
        rec = self.get(spec.key)
        holder = rec.worker
        gone = steal or worker_is_dead(holder) or (holder_gone is not None and holder_gone(holder))
        if rec.state is RunState.RUNNING and gone and self.claim(spec.key, me, steal_from=holder):
            return Claim(True, rec)
        return Claim(False, self.get(spec.key))

    def release_dead_runs(self) -> list[str]:
        """Mark ``failed`` every ``running`` run whose worker was a process of this host that
        has ended (killed, or stopped by a full disk before it could record why).

        Such a run is resumable either way (:meth:`acquire` takes a
        dead worker's run over); this makes the store say so instead of showing a run that
        nobody trains. Workers of other hosts are left alone: their life cannot be checked
        from here. Returns the keys marked.
        """
        marked = []
        for rec in self.runs(state=RunState.RUNNING):
            if worker_is_dead(rec.worker):
                reason = (
                    f"interrupted: worker {rec.worker} ended without recording a result"
                    " (killed, or stopped by a full disk); rerun to resume from its checkpoint"
                )
                if self.release(rec.key, rec.worker, reason):  # only while that worker holds it
                    marked.append(rec.key)
        return marked

    @property
    def store_id(self) -> str | None:
        """This store's identity: a random id made when the store was first opened for
        writing (meta ``("store", "id")``). Artifact folders are claimed with it
        (:mod:`tactopt.store.artifacts`); None for a read-only store that never had one."""
        return self.get_meta("store", "id")

    def dataframe(self, **filters):
        """One row per run, with the columns of the export schema (docs/export.md).

        The same columns and types whatever the store holds; see
        :data:`tactopt.store.export.RUN_COLUMNS`. ``filters`` as for :meth:`runs`.
        """
        return runs_frame(self.runs(**filters), self.epochs)

    def epochs_dataframe(self, **filters):
        """One row per (run, epoch): :data:`tactopt.store.export.EPOCH_COLUMNS`."""
        return epochs_frame(self.runs(**filters), self.epochs)

    def export(self, path, epochs: bool = False, **filters) -> int:
        """Write the runs table (or, with ``epochs``, the epochs table) to ``.csv`` or ``.parquet``.

        Returns the number of rows written. See :func:`tactopt.store.export.write_table`.
        """
        df = self.epochs_dataframe(**filters) if epochs else self.dataframe(**filters)
        write_table(df, path, EPOCH_COLUMNS if epochs else RUN_COLUMNS)
        return len(df)
